"""Learned perception: factory, architectures, data path, training determinism, checkpoints, metrics."""

from __future__ import annotations

import math
import pickle
import warnings
from pathlib import Path

import numpy as np
import pytest
import torch

from perception.checkpoints import load_distance, load_payload, read_checkpoint, save_checkpoint
from perception.data import (
    SEQUENCE_STRIDE,
    Augment,
    CropSet,
    cut,
    join_crops,
    rotate_hue,
    split_by_sequence,
    square_region,
)
from perception.distance.models import (
    GEOMETRY_COLUMNS,
    N_GEOMETRY,
    PIXEL_SCALE_COLUMN,
    DistanceConfig,
    DistanceNet,
    PublishedDistanceCNN,
    geometry_features,
)
from perception.evaluate import (
    distance_metrics,
    payload_metrics,
    predict_payload,
    predict_payload_classes,
    three_way_metrics,
)
from perception.payload.models import BACKBONES, ClassifierConfig, PayloadNet, build_classifier
from perception.tasks import DistanceTask, PayloadTask, PublishedDistanceTask, log_distance_loss
from perception.train import TrainConfig, train


def _synthetic(n_seq: int = 12, per_seq: int = 4, seed: int = 0) -> CropSet:
    """Crops of a dark blob whose width encodes the distance; 'loaded' adds an orange square below."""
    rng = np.random.default_rng(seed)
    rows, images = [], []
    for s in range(n_seq):
        loaded = s % 2
        dist = float(rng.uniform(10, 80))
        for f in range(per_seq):
            w = max(3.0, 0.5 * 1104 / dist)
            side = int(max(32, 2 * w + 8))
            img = np.full((side, side, 3), 180, np.uint8)
            c = side / 2
            x0, x1 = int(c - w / 2), int(math.ceil(c + w / 2))
            y0, y1 = int(c - w / 4), int(math.ceil(c + w / 4))
            img[y0:y1, x0:x1] = 30
            if loaded:
                img[y1:y1 + max(1, int(w / 3)), int(c - w / 6):int(c + w / 6) + 1] = (250, 120, 20)
            images.append(img)
            y_end = y1 + (int(w / 3) if loaded else 0)
            rows.append({"sample_id": f"s{s}_{f}", "sequence": s, "crop_file": "", "box_x0": 500.0 + x0,
                         "box_y0": 300.0 + y0, "box_x1": 500.0 + x1, "box_y1": 300.0 + y_end,
                         "crop_x0": 500, "crop_y0": 300, "loaded": loaded, "payload": "attached" if loaded else "none",
                         "distance_m": dist, "model": "phantom", "image_width": 1920, "image_height": 1080,
                         "fx": 1104.0})
    return CropSet(Path("."), rows, images)


@pytest.mark.parametrize("backbone", BACKBONES)
def test_every_backbone_builds_untrained_and_runs(backbone):
    torch.manual_seed(0)
    net = build_classifier(ClassifierConfig(backbone=backbone, input_size=32, num_classes=3))
    net.eval()
    with torch.no_grad():
        out = net(torch.rand(2, 3, 32, 32))
    assert out.shape == (2, 3)
    assert all(m.momentum == 0.1 for m in net.modules() if isinstance(m, torch.nn.BatchNorm2d))


def test_classifier_config_errors():
    with pytest.raises(ValueError, match=r"backbone: 'vgg16' is not allowed"):
        ClassifierConfig(backbone="vgg16")
    with pytest.raises(ValueError, match="width_mult: 0.5 is only allowed for mobilenet"):
        ClassifierConfig(backbone="resnet18", width_mult=0.5)


def test_published_distance_cnn_is_the_published_architecture():
    net = PublishedDistanceCNN(with_box_size=True)
    convs = [m for m in net.features if isinstance(m, torch.nn.Conv2d)]
    assert [c.out_channels for c in convs] == [8, 16, 32, 32] and all(c.kernel_size == (3, 3) for c in convs)
    assert sum(isinstance(m, torch.nn.AvgPool2d) for m in net.features) == 3
    assert [m.p for m in net.features if isinstance(m, torch.nn.Dropout)] == [0.2]
    assert net.fc.in_features == 32 * 10 * 18 + 2 and net.fc.out_features == 1
    assert net(torch.rand(4, 3, 80, 150), torch.rand(4, 2)).shape == (4,)
    with pytest.raises(ValueError, match="box_wh"):
        net(torch.rand(1, 3, 80, 150))


def test_geometry_features_are_resolution_and_fov_independent():
    box = torch.tensor([[900.0, 500.0, 930.0, 515.0]])
    g1 = geometry_features(box, torch.tensor([1104.0]), torch.tensor([960.0]), torch.tensor([540.0]))
    g2 = geometry_features(box * 2, torch.tensor([2208.0]), torch.tensor([1920.0]), torch.tensor([1080.0]))
    assert torch.allclose(g1[:, :N_GEOMETRY], g2[:, :N_GEOMETRY], atol=1e-5)
    assert (g2[0, PIXEL_SCALE_COLUMN] - g1[0, PIXEL_SCALE_COLUMN]).item() == pytest.approx(math.log(2.0))
    net = DistanceNet(DistanceConfig(input_size=32))
    mu, log_var = net(torch.rand(3, 3, 32, 32), g1.repeat(3, 1))
    d, sigma = DistanceNet.to_metres(mu, log_var)
    assert (d > 0).all() and (sigma > 0).all()


def test_border_features_mark_a_box_cut_by_the_image_edge_and_only_a_border_net_reads_them():
    fx, cx, cy = torch.tensor([1104.0] * 3), torch.tensor([960.0] * 3), torch.tensor([540.0] * 3)
    boxes = torch.tensor([[900.0, 500.0, 930.0, 515.0],  # well inside
                          [0.0, 500.0, 30.0, 515.0],  # cut by the left edge
                          [900.0, 1070.0, 930.0, 1080.0]])  # cut by the bottom edge
    g = geometry_features(boxes, fx, cx, cy)
    assert g.shape == (3, GEOMETRY_COLUMNS)
    assert g[0, 5:7].tolist() == [1.0, 1.0]
    assert g[1, 5].item() == 0.0 and g[1, 6].item() == 1.0
    assert g[2, 5].item() == 1.0 and g[2, 6].item() == 0.0
    x = torch.rand(3, 3, 32, 32)
    for border in (True, False):
        net = DistanceNet(DistanceConfig(input_size=32, border=border)).eval()
        changed = g.clone()
        changed[:, 5:7] = 0.5
        moved = not torch.allclose(net(x, g)[0], net(x, changed)[0])
        assert moved == border


def test_beta_nll_keeps_fitting_the_mean_where_the_predicted_variance_is_large():
    err = torch.tensor([0.1, 0.1], requires_grad=True)
    log_var = torch.log(torch.tensor([0.01, 1.0]))  # a confident and an uncertain sample, the same error
    grads = {}
    for kind, beta in (("nll", 0.5), ("beta_nll", 1.0), ("beta_nll", 0.5), ("mse", 0.5)):
        err.grad = None
        log_distance_loss(err, log_var, kind, beta).backward()
        grads[kind, beta] = err.grad.clone()
    ratio = {k: (g[1] / g[0]).item() for k, g in grads.items()}
    assert ratio["nll", 0.5] == pytest.approx(0.01)  # plain NLL all but ignores the uncertain sample's error
    assert ratio["beta_nll", 1.0] == pytest.approx(1.0)  # beta = 1: weighted as by a squared error
    assert ratio["beta_nll", 0.5] == pytest.approx(0.1)
    assert ratio["mse", 0.5] == pytest.approx(1.0)
    with pytest.raises(ValueError, match="beta"):
        DistanceConfig(beta=1.5)


def test_cut_is_identity_on_the_whole_image_and_replicates_outside():
    img = np.random.default_rng(0).integers(0, 255, (20, 30, 3), dtype=np.uint8)
    assert np.array_equal(cut(img, (0, 0, 30, 20), (30, 20)), img)
    outside = cut(img, (-5, -5, 0, 0), (5, 5))
    assert np.array_equal(outside, np.broadcast_to(img[0, 0], (5, 5, 3)))
    x0, y0, x1, y1 = square_region((10, 10, 14, 12), 1.6, min_side=4)
    assert x1 - x0 == pytest.approx(6.4) and y1 - y0 == pytest.approx(6.4)


def test_hue_rotation_recolours_a_payload_and_leaves_greys_alone():
    import cv2

    orange = np.zeros((8, 8, 3), np.uint8)
    orange[:] = (255, 128, 0)  # RGB
    greys = np.stack([np.full((8, 8), v, np.uint8) for v in (0, 128, 255)], axis=0).reshape(24, 8, 1).repeat(3, 2)
    turned = rotate_hue(orange, 180.0)
    hue = lambda im: int(cv2.cvtColor(im, cv2.COLOR_RGB2HSV)[0, 0, 0]) * 2  # noqa: E731
    assert abs((hue(turned) - hue(orange)) % 360 - 180) <= 2  # the opposite hue: a blue box
    assert turned[0, 0, 2] > 200 and turned[0, 0, 0] < 30
    assert np.array_equal(rotate_hue(greys, 123.0), greys)  # black, grey and white keep their colour
    assert np.abs(rotate_hue(orange, 360.0).astype(int) - orange).max() <= 2
    # off by default, and then no draw at all: a recipe without it replays exactly as before
    rng_a, rng_b = np.random.default_rng(4), np.random.default_rng(4)
    assert np.array_equal(Augment().image(orange, rng_a), Augment(hue_p=0.0).image(orange, rng_b))
    assert rng_a.random() == rng_b.random()
    always = Augment(hue_p=1.0, blur_p=0, jpeg_p=0, noise_p=0, haze_p=0)
    recoloured = [always.image(orange, np.random.default_rng(k))[0, 0] for k in range(6)]
    assert len({tuple(int(c) // 32 for c in px) for px in recoloured}) >= 3  # several different colours
    assert TrainConfig(hue_p=0.5).hue_p == 0.5
    with pytest.raises(ValueError, match="hue_p"):
        TrainConfig(hue_p=1.5)


def test_split_keeps_sequences_together():
    rows = [{"sequence": i // 5} for i in range(500)]
    tr, va, te = split_by_sequence(rows, (0.7, 0.15, 0.15), seed=3)
    seq = [{rows[i]["sequence"] for i in s} for s in (tr, va, te)]
    assert not (seq[0] & seq[1]) and not (seq[0] & seq[2]) and not (seq[1] & seq[2])
    assert sorted(tr + va + te) == list(range(500)) and 0.5 < len(tr) / 500 < 0.9
    with pytest.raises(ValueError, match="fractions"):
        split_by_sequence(rows, (0.5, 0.5, 0.5))


def test_joined_datasets_keep_every_sequence_whole_and_the_first_split_unchanged():
    a, b = _synthetic(n_seq=30, seed=0), _synthetic(n_seq=30, seed=1)  # both number sequences from 0
    joined = join_crops([a, b])
    assert len(joined) == len(a) + len(b) and joined.images[len(a)] is b.images[0]
    assert {r["sequence"] for r in joined.rows[len(a):]} == {s + SEQUENCE_STRIDE for s in range(30)}
    splits = split_by_sequence(joined.rows, seed=0)
    for s in splits:  # no (dataset, sequence) in two splits, although the raw ids collide
        others = [x for x in splits if x is not s]
        keys = {(joined.rows[i]["dataset"], joined.rows[i]["sequence"]) for i in s}
        assert not any(keys & {(joined.rows[i]["dataset"], joined.rows[i]["sequence"]) for i in o} for o in others)
    alone = split_by_sequence(a.rows, seed=0)
    assert [[i for i in s if i < len(a)] for s in splits] == [list(s) for s in alone]
    with pytest.raises(ValueError, match="no datasets"):
        join_crops([])


def test_training_is_deterministic_and_learns(tmp_path):
    data = _synthetic(n_seq=24)
    cfg = TrainConfig(epochs=2, batch_size=16, seed=5, patience=10, threads=1)
    arch = ClassifierConfig(input_size=32)
    m1, s1 = train(PayloadTask(data, arch), cfg, tmp_path / "a.pt", {"t": 1}, arch_config=arch.to_dict(),
                   progress=False)
    m2, s2 = train(PayloadTask(data, arch), cfg, tmp_path / "b.pt", {"t": 1}, arch_config=arch.to_dict(),
                   progress=False)
    assert all(torch.equal(a, b) for a, b in zip(m1.state_dict().values(), m2.state_dict().values(), strict=True))
    assert s1["history"] == s2["history"] or [h["val_loss"] for h in s1["history"]] == \
        [h["val_loss"] for h in s2["history"]]
    dcfg = DistanceConfig(input_size=32, spatial=False)
    _, ds = train(DistanceTask(data, dcfg), TrainConfig(epochs=6, batch_size=16, seed=0, threads=1),
                  tmp_path / "d.pt", {}, arch_config=dcfg.to_dict(), progress=False)
    assert ds["history"][-1]["train_loss"] < ds["history"][0]["train_loss"]
    _, ps = train(PublishedDistanceTask(data), TrainConfig(epochs=2, batch_size=16, threads=1), tmp_path / "p.pt", {},
                  arch_config={"with_box_size": True}, progress=False)
    assert ps["epochs_run"] == 2


def test_fine_tuning_starts_from_the_given_weights(tmp_path):
    data = _synthetic(n_seq=24)
    arch = ClassifierConfig(input_size=32)
    start, _ = train(PayloadTask(data, arch), TrainConfig(epochs=2, batch_size=16, seed=1, threads=1),
                     tmp_path / "a.pt", {}, arch_config=arch.to_dict(), progress=False)
    init = {k: v.clone() for k, v in start.state_dict().items()}
    tiny = TrainConfig(epochs=1, batch_size=16, seed=2, lr=1e-9, threads=1)  # too small a step to move a weight
    tuned, _ = train(PayloadTask(data, arch), tiny, tmp_path / "b.pt", {}, arch_config=arch.to_dict(),
                     progress=False, init_state=init)
    fresh, _ = train(PayloadTask(data, arch), tiny, tmp_path / "c.pt", {}, arch_config=arch.to_dict(), progress=False)
    weights = [k for k, v in init.items() if v.dtype.is_floating_point and v.dim() == 4]  # conv kernels
    assert weights and all(torch.allclose(tuned.state_dict()[k], init[k], atol=1e-6) for k in weights)
    assert not all(torch.allclose(fresh.state_dict()[k], init[k], atol=1e-3) for k in weights)


def test_distance_variants_spatial_and_type_head_train_and_round_trip(tmp_path):
    data = _synthetic(n_seq=24)
    for i, r in enumerate(data.rows):
        r["model"] = ("phantom", "fpv", "no-such-type")[i % 3]  # unknown types are ignored by the type loss
    arch = DistanceConfig(input_size=32, spatial=True, blocks=4, type_weight=0.5)
    net = DistanceNet(arch)
    mu, log_var, types, aim = net.forward_all(torch.rand(3, 3, 32, 32), torch.rand(3, N_GEOMETRY))
    assert mu.shape == log_var.shape == (3,) and types is not None and types.shape == (3, 5) and aim is None
    plain = DistanceNet(DistanceConfig(input_size=32))
    assert plain.forward_all(torch.rand(1, 3, 32, 32), torch.rand(1, N_GEOMETRY))[2] is None
    task = DistanceTask(data, arch)
    b = task.batch(np.arange(6), None, None)
    assert b["type"].tolist() == [0, 4, -100, 0, 4, -100]
    log = tmp_path / "logs" / "d.csv"  # a folder that does not exist yet
    model, s = train(task, TrainConfig(epochs=3, batch_size=8, seed=0, threads=1), tmp_path / "d.pt", {},
                     log_csv=log, arch_config=arch.to_dict(), progress=False)
    assert s["history"][-1]["train_loss"] < s["history"][0]["train_loss"]
    assert len(log.read_text().splitlines()) == 1 + len(s["history"])
    back = load_distance(tmp_path / "d.pt")
    assert back.cfg == arch
    x, g = torch.rand(2, 3, 32, 32), torch.rand(2, N_GEOMETRY)
    assert all(torch.equal(a, c) for a, c in zip(model(x, g), back(x, g), strict=True))
    with pytest.raises(ValueError, match="type_weight"):
        DistanceConfig(type_weight=-1.0)
    # a checkpoint from before the spatial option (its config lacks the key) is the pooled network
    old = DistanceConfig(input_size=32, spatial=False)
    legacy = {k: v for k, v in old.to_dict().items() if k not in ("spatial", "blocks", "type_weight", "border")}
    save_checkpoint(tmp_path / "old.pt", "distance", DistanceNet(DistanceConfig(input_size=32, spatial=False,
                                                                                border=False)), legacy, {})
    assert load_distance(tmp_path / "old.pt").cfg == DistanceConfig(input_size=32, spatial=False, border=False)


def test_checkpoints_round_trip_and_fail_clearly(tmp_path):
    arch = ClassifierConfig(input_size=32)
    net = PayloadNet(arch)
    net.temperature.fill_(1.7)
    path = tmp_path / "p.pt"
    save_checkpoint(path, "payload", net, arch.to_dict(), {"command": "test"})
    back = load_payload(path)
    assert float(back.temperature) == pytest.approx(1.7)
    assert all(torch.equal(a, b) for a, b in zip(net.state_dict().values(), back.state_dict().values(), strict=True))
    assert read_checkpoint(path, "payload")["meta"]["command"] == "test"
    with pytest.raises(ValueError, match="holds a 'payload' model; expected a 'distance' model"):
        load_distance(path)
    with pytest.raises(ValueError, match="requested architecture is resnet18"):
        load_payload(path, expect=ClassifierConfig(backbone="resnet18", input_size=32))
    bad = tmp_path / "bad.pt"
    bad.write_bytes(b"not a checkpoint")
    with pytest.raises(ValueError, match="is not a loadable checkpoint"):
        load_payload(bad)
    evil = tmp_path / "evil.pt"
    torch.save({"format": "cuav-perception/1", "kind": "payload", "obj": Path(".")}, str(evil))
    with pytest.raises(ValueError, match="is not a loadable checkpoint") as refused:  # weights_only refuses objects
        load_payload(evil)
    # the reason is named; torch's advice to load with weights_only=False (running the file's code) is not passed on
    assert "not a file of plain tensors" in str(refused.value) and "weights_only=True), never as code" in str(
        refused.value)
    assert "weights_only` set to `False`" not in str(refused.value) and "Please" not in str(refused.value)
    plain = tmp_path / "plain.pt"  # a pickle written without torch.save: refused with the reason and no warning
    plain.write_bytes(pickle.dumps({"a": 1}, protocol=4))
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        with pytest.raises(ValueError, match="not a file of plain tensors"):
            load_payload(plain)
    with pytest.raises(ValueError, match="does not exist"):
        load_payload(tmp_path / "missing.pt")


def test_metrics_on_known_predictions():
    data = _synthetic(n_seq=10)
    y = np.array([r["loaded"] for r in data.rows])
    pm = payload_metrics(np.where(y == 1, 0.9, 0.1), data)
    assert pm["accuracy"] == 1.0 and pm["confusion"]["matrix"] == [[20, 0], [0, 20]]
    assert pm["accuracy_ge12px_ci90"] in ([1.0, 1.0], None)  # no error in any resample
    wrong = payload_metrics(np.where(y == 1, 0.1, 0.1), data)  # every loaded sample missed
    pairs = wrong["accuracy_ge12px_by_payload_view"]
    assert pairs["attached/None"]["accuracy"] == 0.0 and pairs["none/None"]["accuracy"] == 1.0
    assert sum(v["n"] for v in pairs.values()) == int((data.box_width() >= 12).sum())
    kind = np.array([("none", "attached", "hanging").index(r["payload"]) for r in data.rows])
    probs = np.full((len(kind), 3), 0.1)
    probs[np.arange(len(kind)), kind] = 0.8
    probs[0] = (0.1, 0.1, 0.8)  # the first (unloaded) sample called hanging
    tw = three_way_metrics(probs, data)
    assert tw["accuracy"] == pytest.approx(1 - 1 / len(kind))
    matrix = np.asarray(tw["confusion"]["matrix"])
    assert np.trace(matrix) == len(kind) - 1 and matrix[kind[0], 2] == 1
    with pytest.raises(ValueError, match=r"expected \(N, 3\)"):
        three_way_metrics(probs[:, :2], data)
    net = PayloadNet(ClassifierConfig(input_size=32, num_classes=3)).eval()
    p3 = predict_payload_classes(net, data)
    assert p3.shape == (len(kind), 3) and np.allclose(p3.sum(axis=1), 1.0, atol=1e-5)
    assert np.allclose(predict_payload(net, data), p3[:, 1:].sum(axis=1))
    true = np.array([r["distance_m"] for r in data.rows])
    dm = distance_metrics(true * 1.1, data)
    assert dm["rel_rmse"] == pytest.approx(0.1) and dm["bias_m"] == pytest.approx(float(np.mean(true * 0.1)))
    assert dm["r2"] < 1.0 and sum(row["n"] for row in dm["error_table"]) == len(true)
    # in the 20-100 m only: the frames outside that range carry all the error here
    inside = (true >= 20) & (true <= 100)
    dm = distance_metrics(np.where(inside, true, true * 2.0), data)
    for key, m in (("rel_rmse_ge12px_20_100m", data.box_width() >= 12), ("rel_rmse_lt12px_20_100m",
                                                                       data.box_width() < 12)):
        assert dm[key] == (0.0 if (m & inside).any() else None)
    assert (~inside).any() and dm["rel_rmse"] > 0.1
    lo, hi = dm["rel_rmse_ge12px_ci90"] or dm["rel_rmse_lt12px_ci90"]  # over resampled sequences
    assert 0.0 <= lo <= hi
    # boxes cut by the image border are reported apart: here they are the only ones that err
    for i, r in enumerate(data.rows):
        r["truncated"] = int(i % 4 == 0)
    cut = np.array([r["truncated"] for r in data.rows], dtype=bool)
    dm = distance_metrics(np.where(cut, true * 1.5, true), data)
    assert dm["n_cut_by_border"] == int(cut.sum()) and dm["rel_rmse"] > 0.2
    tail = dm["rel_error_percentiles"][">=12 px"]
    assert tail["p50"] == 0.0 and tail["p99"] == pytest.approx(0.5)
    wide = data.box_width() >= 12
    assert dm["rel_rmse_ge12px_whole_box"] == (0.0 if (wide & ~cut).any() else None)
    assert dm["rel_rmse_lt12px_whole_box"] == (0.0 if (~wide & ~cut).any() else None)
    assert dm["n_cut_by_border_ge12px"] == int((cut & wide).sum()) > 0
    assert dm["cut_share_of_sq_rel_error_ge12px"] == pytest.approx(1.0)  # they hold all of it here
    level = 1 + 0.5 * np.sqrt((cut & wide).sum() / (~cut & wide).sum())  # the whole boxes' error adds up the same
    half = distance_metrics(np.where(cut, true * 1.5, true * level), data)
    assert half["cut_share_of_sq_rel_error_ge12px"] == pytest.approx(0.5)
    assert distance_metrics(true, data)["cut_share_of_sq_rel_error_ge12px"] is None  # no error to share
    saved = [(r["model"], r["truncated"]) for r in data.rows]
    for i, r in enumerate(data.rows):
        r["model"], r["truncated"] = ("phantom", "fpv")[i % 2], 0
    fpv = np.array([r["model"] == "fpv" for r in data.rows])
    per_type = distance_metrics(np.where(fpv, true * 1.2, true), data)["rel_rmse_by_model"]
    assert set(per_type) == {"phantom", "fpv"} and per_type["fpv"]["n"] + per_type["phantom"]["n"] == len(true)
    assert per_type["fpv"]["ge12px"] is not None or per_type["fpv"]["lt12px"] is not None
    for name, err in (("fpv", 0.2), ("phantom", 0.0)):
        for key, m in (("ge12px", wide), ("lt12px", ~wide)):
            on = m & (fpv if name == "fpv" else ~fpv)
            assert per_type[name][key] == (pytest.approx(err) if on.any() else None)
    for r, (model, truncated) in zip(data.rows, saved, strict=True):
        r["model"], r["truncated"] = model, truncated
    for i, r in enumerate(data.rows):  # the >= 12 px error per view and payload (the rows carry no weather or world)
        r["view"] = ("above", "below")[i % 2]
    above = np.array([r["view"] == "above" for r in data.rows])
    by = distance_metrics(np.where(above, true * 0.9, true), data)["rel_rmse_ge12px_by"]
    assert set(by) == {"view", "payload"} and set(by["view"]) == {"above", "below"}
    for view, err in (("above", 0.1), ("below", 0.0)):
        on = wide & (above if view == "above" else ~above)
        assert by["view"][view]["n"] == int(on.sum())
        assert by["view"][view]["rel_rmse"] == (pytest.approx(err) if on.any() else None)
    assert sum(v["n"] for v in by["payload"].values()) == int(wide.sum())
    for r in data.rows:
        del r["view"]
    colours = wrong["accuracy_ge12px_by_payload_color"]
    assert colours["attached/None"]["accuracy"] == 0.0 and sum(v["n"] for v in colours.values()) == int(wide.sum())
    by_model = wrong["accuracy_ge12px_by_model_payload"]
    assert by_model["phantom/attached"]["accuracy"] == 0.0 and by_model["phantom/none"]["accuracy"] == 1.0


def test_payload_accuracy_is_reported_by_the_payloads_own_size_in_pixels():
    from cuav_env.drones.payload import Payload
    from perception.evaluate import PAYLOAD_SIZE_M

    assert max(Payload().size) == PAYLOAD_SIZE_M  # the generator's payload, which old datasets do not record
    data = _synthetic(n_seq=10)
    for r in data.rows:  # 1104 px focal length: a 15 cm payload is 11 px at 15 m and 1.7 px at 100 m
        r["distance_m"] = 15.0 if r["sequence"] < 5 else 100.0
    near = np.array([r["sequence"] < 5 for r in data.rows])
    y = np.array([r["loaded"] for r in data.rows])
    pm = payload_metrics(np.where(near, y, 1 - y).astype(float), data)  # right when near, wrong when far
    bins = pm["accuracy_by_payload_px"]
    assert bins[">=10 px"] == {"accuracy": 1.0, "n": int(near.sum())}
    assert bins["0-2 px"] == {"accuracy": 0.0, "n": int((~near).sum())}
    data.rows[0]["payload_size_m"] = 0.01  # a row's own payload size wins
    assert payload_metrics(np.where(near, y, 1 - y).astype(float), data)["accuracy_by_payload_px"]["0-2 px"]["n"] \
        == int((~near).sum()) + 1


def test_payload_accuracy_is_reported_against_the_payload_pixels_actually_visible():
    data = _synthetic(n_seq=12)
    assert "accuracy_ge12px_payload_visible" not in payload_metrics(np.full(len(data), 0.5), data)  # old datasets
    y = np.array([r["loaded"] for r in data.rows])
    for r in data.rows:  # loaded sequences 1, 5, 9 show their payload; 3, 7, 11 have it hidden
        r["payload_visible_pixels"] = (40 if r["sequence"] % 4 == 1 else 0) if r["loaded"] else 0
    hidden = np.array([r["loaded"] == 1 and r["payload_visible_pixels"] == 0 for r in data.rows])
    pm = payload_metrics(np.where(hidden, 0.0, y).astype(float), data)  # wrong exactly where the payload is hidden
    width = data.box_width()
    big = width >= 12
    assert pm["accuracy_ge12px"] == pytest.approx(1 - (hidden & big).sum() / big.sum())
    assert pm["accuracy_ge12px_payload_visible"] == 1.0
    assert pm["share_loaded_ge12px_payload_hidden"] == pytest.approx((hidden & big).sum() / (big & (y == 1)).sum())
    bins = pm["accuracy_loaded_by_payload_visible_px"]
    assert bins["0-1 px"] == {"accuracy": 0.0, "n": int(hidden.sum())}
    assert bins["16-64 px"] == {"accuracy": 1.0, "n": int(((y == 1) & ~hidden).sum())}
    near_bins = pm["accuracy_loaded_ge12px_by_payload_visible_px"].values()
    assert sum(b["n"] for b in near_bins) == int((big & (y == 1)).sum())


def test_track_belief_fuses_a_sequences_frames_as_the_pipeline_does():
    from perception.evaluate_sequences import sequence_payload_metrics
    from perception.pipeline.payload_belief import fuse_payload, payload_probability

    data = _synthetic(n_seq=6, per_seq=4)  # sequences 1, 3, 5 loaded
    y = np.array([r["loaded"] for r in data.rows], dtype=float)
    seq = np.array([r["sequence"] for r in data.rows])
    first = np.array([r["sample_id"].endswith("_0") for r in data.rows])
    # sequences 0-3: only the first frame is wrong (0.3 off the truth); sequences 4, 5: every frame is wrong
    prob = np.where(seq >= 4, 1 - y, np.where(first, np.abs(y - 0.8), np.abs(y - 0.1)))
    m = sequence_payload_metrics(prob, data, forgetting=0.9)
    by = m["all"]["by_frames"]
    assert by["1"] == {"accuracy": 0.0, "sequences": 6}
    assert by["4"]["accuracy"] == pytest.approx(4 / 6) and by["4"]["sequences"] == 6
    assert m["all"]["per_frame"] == pytest.approx(12 / 24)
    # the same recursion as the pipeline: a loaded sequence 0.2, 0.9 -> belief after two frames
    belief = fuse_payload(fuse_payload(0.0, 0.2, 0.9), 0.9, 0.9)
    assert (payload_probability(belief) >= 0.5) == (by["2"]["accuracy"] > 0)
    with pytest.raises(ValueError, match="prob: 3 values for 24 samples"):
        sequence_payload_metrics(prob[:3], data)
