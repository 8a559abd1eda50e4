"""Dataset generator: balanced, deterministic, resumable; exporters and stats."""

from __future__ import annotations

import json
import math
from collections import Counter

import cv2
import pytest

from cuav_env.dataset.config import VIEW_ELEVATION_DEG, DatasetConfig
from cuav_env.dataset.exporters import enu_to_ned, export_coco, export_published, export_yolo
from cuav_env.dataset.generator import INFO_FILE, crop_region, generate
from cuav_env.dataset.manifest import read_manifest
from cuav_env.dataset.sampling import plan_sequence
from cuav_env.dataset.stats import dataset_stats, plot_stats
from perception.payload.quantized import engine_available

SMALL = {"frames": 40, "sequence_length": 4, "seed": 11, "weathers": ["sunny", "foggy"]}


@pytest.fixture(scope="module")
def dataset(tmp_path_factory):
    out = tmp_path_factory.mktemp("ds")
    summary = generate(DatasetConfig.from_dict(SMALL), out, progress=False)
    return out, summary


def test_plans_are_deterministic_balanced_and_within_the_requested_ranges():
    cfg = DatasetConfig.from_dict({"frames": 400, "sequence_length": 4, "seed": 5})
    plans = [plan_sequence(cfg, i) for i in range(cfg.sequences)]
    assert plans[17] == plan_sequence(cfg, 17)  # the same whatever came before
    pairs = Counter((pl.model, pl.loaded) for pl in plans)
    assert len(set(pairs.values())) == 1 and len(pairs) == 10  # each (type, loaded) equally often
    for pl in plans:
        lo, hi = cfg.distance_m
        assert lo <= pl.distance <= hi
        los = [t - o for t, o in zip(pl.target_position, pl.observer_position, strict=True)]
        el = math.degrees(math.atan2(los[2], math.hypot(los[0], los[1])))
        a, b = VIEW_ELEVATION_DEG[pl.view]
        assert a - 3 <= el <= b + 3, (pl.view, el)  # the camera offset shifts it a little
        assert pl.observer_position[2] >= 3.9 and pl.target_position[2] >= 3.0
    assert DatasetConfig.from_dict({"frames": 1, "sequence_length": 1}).sequences == 10


def test_generated_samples_are_consistent(dataset):
    out, summary = dataset
    rows = read_manifest(out)
    assert summary["frames_written"] == len(rows) > 30
    assert abs(sum(r["loaded"] for r in rows) / len(rows) - 0.5) < 0.15
    for r in rows:
        img = cv2.imread(str(out / r["crop_file"]))
        side = r["crop_x1"] - r["crop_x0"]
        assert img.shape[:2] == (r["crop_y1"] - r["crop_y0"], side) and side >= 32
        # the exact box lies inside its crop and has the reported visible pixels
        assert r["crop_x0"] <= r["box_x0"] < r["box_x1"] <= r["crop_x1"]
        assert r["crop_y0"] <= r["box_y0"] < r["box_y1"] <= r["crop_y1"]
        assert 0 < r["visible_pixels"] <= (r["box_x1"] - r["box_x0"]) * (r["box_y1"] - r["box_y0"])
        d = math.dist((r["cam_x"], r["cam_y"], r["cam_z"]), (r["tgt_x"], r["tgt_y"], r["tgt_z"]))
        assert d == pytest.approx(r["distance_m"], rel=1e-3)
        assert r["weather"] in ("sunny", "foggy")
        # the payload's own visible pixels: none without a payload, never more than the target's
        assert 0 <= r["payload_visible_pixels"] <= r["visible_pixels"]
        if r["payload"] == "none":
            assert r["payload_visible_pixels"] == 0
    assert any(r["payload_visible_pixels"] > 0 for r in rows if r["loaded"])


def test_resume_skips_done_sequences_and_reproduces_a_lost_one(dataset, tmp_path):
    out, _ = dataset
    first_run = json.loads((out / INFO_FILE).read_text())["last_run"]
    again = generate(DatasetConfig.from_dict(SMALL), out, progress=False)
    assert again["sequences_generated"] == 0
    assert json.loads((out / INFO_FILE).read_text())["last_run"] == first_run  # the run that wrote it is kept
    # copy, drop the last sequence from the manifest, regenerate: identical pixels
    import shutil

    copy = tmp_path / "copy"
    shutil.copytree(out, copy)
    lines = (copy / "manifest.csv").read_text().splitlines()
    last_seq = read_manifest(copy)[-1]["sequence"]
    kept = [ln for ln in lines if f"s{last_seq:06d}_" not in ln]
    (copy / "manifest.csv").write_text("\n".join(kept) + "\n")
    lost = [r for r in read_manifest(out) if r["sequence"] == last_seq]
    for r in lost:
        (copy / r["crop_file"]).unlink()
    summary = generate(DatasetConfig.from_dict(SMALL), copy, progress=False)
    assert summary["sequences_generated"] == 1
    for r in lost:
        assert (copy / r["crop_file"]).read_bytes() == (out / r["crop_file"]).read_bytes()
    with pytest.raises(ValueError, match="different configuration"):
        generate(DatasetConfig.from_dict({**SMALL, "seed": 12}), out, progress=False)


def test_an_interrupted_folder_is_resumed_only_with_the_same_options(tmp_path, monkeypatch):
    from cuav_env.dataset import generator as gen

    real = gen.DatasetGenerator._results

    def interrupted(self, todo, workers):  # the first sequence is written, then Ctrl-C
        for k, item in enumerate(real(self, todo, workers)):
            if k == 1:
                raise KeyboardInterrupt
            yield item

    monkeypatch.setattr(gen.DatasetGenerator, "_results", interrupted)
    out = tmp_path / "cut"
    with pytest.raises(KeyboardInterrupt):
        generate(DatasetConfig.from_dict(SMALL), out, progress=False)
    monkeypatch.setattr(gen.DatasetGenerator, "_results", real)
    assert read_manifest(out)  # some rows, no final summary yet
    with pytest.raises(ValueError, match="different configuration"):  # before: mixed the two silently
        generate(DatasetConfig.from_dict({**SMALL, "seed": 12}), out, progress=False)
    assert generate(DatasetConfig.from_dict(SMALL), out, progress=False)["sequences_done_before"] == 1


def test_two_workers_write_the_same_folder_as_one(dataset, tmp_path):
    out, serial = dataset
    par = tmp_path / "par"
    summary = generate(DatasetConfig.from_dict(SMALL), par, progress=False, workers=2)
    assert summary["workers"] == 2 and summary["frames_written"] == serial["frames_written"]
    assert (par / "manifest.csv").read_bytes() == (out / "manifest.csv").read_bytes()
    for r in read_manifest(out):
        assert (par / r["crop_file"]).read_bytes() == (out / r["crop_file"]).read_bytes(), r["crop_file"]
    assert sorted(p.name for p in (par / "crops").iterdir()) == sorted(p.name for p in (out / "crops").iterdir())
    with pytest.raises(ValueError, match="workers: 0 is not allowed"):
        generate(DatasetConfig.from_dict(SMALL), par, progress=False, workers=0)


def test_a_dataset_written_before_the_payload_pixel_column_reads_and_resumes(dataset, tmp_path):
    import csv
    import shutil

    out, _ = dataset
    old = tmp_path / "old"
    shutil.copytree(out, old)
    with open(old / "manifest.csv", newline="") as fh:
        rows = list(csv.DictReader(fh))
    last_seq = rows[-1]["sequence"]
    with open(old / "manifest.csv", "w", newline="") as fh:  # as generated before the column existed
        fields = [k for k in rows[0] if k != "payload_visible_pixels"]
        writer = csv.DictWriter(fh, fieldnames=fields, extrasaction="ignore")
        writer.writeheader()
        writer.writerows(r for r in rows if r["sequence"] != last_seq)
    assert all("payload_visible_pixels" not in r for r in read_manifest(old))
    assert generate(DatasetConfig.from_dict(SMALL), old, progress=False)["sequences_generated"] == 1
    back = read_manifest(old)
    assert len(back) == len(rows) and all("payload_visible_pixels" not in r for r in back)


def test_exporters_and_stats(dataset):
    out, _ = dataset
    rows = read_manifest(out)
    yolo = export_yolo(out, classes="payload")
    r = rows[0]
    # the layout YOLO trainers read: each image's label at the same path with images/ -> labels/
    images = sorted(yolo.glob("images/*/*.png"))
    assert len(images) == len(rows) and all((yolo / "labels" / i.parent.name / f"{i.stem}.txt").is_file()
                                            for i in images)
    split_of = {i.stem: i.parent.name for i in images}
    by_seq: dict[int, set[str]] = {}
    for row in rows:
        by_seq.setdefault(row["sequence"], set()).add(split_of[row["sample_id"]])
    assert all(len(v) == 1 for v in by_seq.values())  # every sequence wholly in one split
    assert (yolo / "images" / split_of[r["sample_id"]] / f"{r['sample_id']}.png").read_bytes() == \
        (out / r["crop_file"]).read_bytes()
    assert "train: images/train\nval: images/val" in (yolo / "data.yaml").read_text()
    label = yolo / "labels" / split_of[r["sample_id"]] / f"{r['sample_id']}.txt"
    cls, cx, cy, w, h = (float(v) for v in label.read_text().split())
    side = r["crop_x1"] - r["crop_x0"]
    assert cls == r["loaded"] and w == pytest.approx((r["box_x1"] - r["box_x0"]) / side, abs=1e-5)
    assert cx == pytest.approx(((r["box_x0"] + r["box_x1"]) / 2 - r["crop_x0"]) / side, abs=1e-5)
    coco = json.loads(export_coco(out).read_text())
    assert len(coco["images"]) == len(coco["annotations"]) == len(rows)
    folder = export_published(out)
    first = (folder / f"sequence_{r['sequence']:06d}.txt").read_text().splitlines()
    assert first[0] == "Frame Flag Xtl Ytl Xbr Ybr Xcam Ycam Zcam Xdrone Ydrone Zdrone"
    fields = first[1].split()
    assert len(fields) == 12 and fields[1] == "1"
    assert float(fields[8]) == pytest.approx(-r["cam_z"], abs=1e-3)  # NED: z down
    assert enu_to_ned(1.0, 2.0, 3.0) == (2.0, 1.0, -3.0)
    stats = dataset_stats(out)
    assert stats["samples"] == len(rows) and set(stats["by_weather"]) <= {"sunny", "foggy"}
    plot_stats(out, out / "stats.png")
    assert cv2.imread(str(out / "stats.png")).shape[0] > 400


def test_crop_region_stays_inside_the_frame():
    assert crop_region((0.0, 0.0, 4.0, 4.0), 0.5, 32, 1920, 1080) == (0, 0, 32, 32)
    assert crop_region((1900.0, 1070.0, 1920.0, 1080.0), 0.5, 32, 1920, 1080) == (1880, 1040, 1920, 1080)
    x0, y0, x1, y1 = crop_region((900.0, 500.0, 1000.0, 540.0), 0.5, 32, 1920, 1080)
    assert x1 - x0 == y1 - y0 == 200


def test_bad_dataset_options_are_named():
    with pytest.raises(ValueError, match=r"models: 'drone' is not allowed; choose from \['phantom'"):
        DatasetConfig.from_dict({"models": ["drone"]})
    with pytest.raises(ValueError, match=r"distance_m: \(50\.0, 20\.0\) must be \(min, max\)"):
        DatasetConfig.from_dict({"distance_m": [50, 20]})
    with pytest.raises(ValueError, match="does not exist"):
        read_manifest(__import__("pathlib").Path("/nonexistent"))


def test_cuav_train_joins_several_datasets_into_one_run(dataset, tmp_path, capsys):
    from cuav_cli.main import main
    from perception.checkpoints import checkpoint_meta, load_payload

    first, _ = dataset
    second = tmp_path / "ds2"
    generate(DatasetConfig.from_dict({**SMALL, "frames": 40, "sequence_length": 2, "seed": 13}), second, progress=False)
    out = tmp_path / "payload.pt"
    assert main(["train", "payload", "--data", str(first), str(second), "--out", str(out), "--epochs", "1",
                 "--input-size", "32", "--batch-size", "16", "--hue-p", "0.5", "--threads", "1",
                 "--weight-decay", "0.05", "--mixup", "0.4"]) == 0
    meta = checkpoint_meta(out, "payload")
    assert meta["train_config"]["hue_p"] == 0.5 and "--hue-p 0.5" in meta["command"]
    assert meta["train_config"]["threads"] == 1 and meta["train_config"]["weight_decay"] == 0.05
    assert meta["train_config"]["mixup"] == 0.4
    assert meta["data"] == f"{first} {second}"
    assert meta["data_info_all"][str(second)]["seed"] == 13 and meta["data_info"]["seed"] == SMALL["seed"]
    assert load_payload(out).cfg.input_size == 32
    assert main(["train", "payload", "--data", str(first), "--out", str(tmp_path / "bad.pt"), "--hue-p", "2"]) != 0
    assert "hue_p: 2.0" in capsys.readouterr().err and not (tmp_path / "bad.pt").exists()
    assert main(["train", "payload", "--data", str(first), "--out", str(tmp_path / "bad.pt"), "--threads", "0"]) != 0
    assert "threads: 0" in capsys.readouterr().err and not (tmp_path / "bad.pt").exists()
    assert main(["train", "payload", "--data", str(first), "--out", str(tmp_path / "bad.pt"), "--weight-decay",
                 "-1"]) != 0
    assert "weight_decay: -1.0" in capsys.readouterr().err and not (tmp_path / "bad.pt").exists()
    assert main(["train", "distance", "--data", str(first), "--out", str(tmp_path / "bad.pt"), "--mixup", "0.4"]) != 0
    assert "mixup: 0.4 given for the distance task" in capsys.readouterr().err and not (tmp_path / "bad.pt").exists()


def test_cuav_train_init_fine_tunes_a_matching_checkpoint_and_names_a_mismatch(dataset, tmp_path, capsys):
    import torch

    from cuav_cli.main import main
    from perception.checkpoints import checkpoint_meta, load_payload

    first, _ = dataset
    second = tmp_path / "ds2"
    generate(DatasetConfig.from_dict({**SMALL, "frames": 40, "sequence_length": 2, "seed": 15}), second, progress=False)
    base = ["train", "payload", "--data", str(first), str(second), "--epochs", "1", "--input-size", "32",
            "--batch-size", "16"]
    start, tuned = tmp_path / "start.pt", tmp_path / "tuned.pt"
    assert main([*base, "--out", str(start), "--seed", "3"]) == 0
    assert main([*base, "--out", str(tuned), "--init", str(start), "--lr", "5e-4"]) == 0
    init = checkpoint_meta(tuned, "payload")["init"]
    assert init["weights"] == str(start) and init["seed"] == 3 and "--seed 3" in init["command"]
    assert main([*base, "--out", str(tmp_path / "x.pt"), "--init", str(start), "--classes", "3"]) != 0
    err = capsys.readouterr().err
    assert "is a mobilenet_v3_small at 32 px with 2 classes" in err and "with 3 classes" in err
    assert not (tmp_path / "x.pt").exists()
    # a payload net may be fine-tuned at another input size: the weights carry over, the new size is kept
    wider = tmp_path / "wider.pt"
    assert main([*base[:-3], "48", *base[-2:], "--out", str(wider), "--init", str(start), "--lr", "1e-9"]) == 0
    assert load_payload(wider).cfg.input_size == 48
    assert checkpoint_meta(wider, "payload")["init"]["input_size"] == 32
    before, after = load_payload(start).state_dict(), load_payload(wider).state_dict()
    first_conv = next(k for k, v in before.items() if v.ndim == 4)
    torch.testing.assert_close(after[first_conv], before[first_conv])
    assert main([*base, "--out", str(tmp_path / "y.pt"), "--init", str(start), "--backbone", "resnet18"]) != 0
    assert "the requested architecture is resnet18" in capsys.readouterr().err
    # a drone-type head is added to a classifier trained without one; its trunk carries over
    typed = tmp_path / "typed.pt"
    assert main([*base, "--out", str(typed), "--init", str(start), "--type-weight", "0.5", "--lr", "1e-9"]) == 0
    assert load_payload(typed).cfg.n_types == 5
    torch.testing.assert_close(load_payload(typed).state_dict()[first_conv], before[first_conv])
    assert main([*base, "--out", str(tmp_path / "z.pt"), "--init", str(typed)]) != 0
    assert "with 2 classes and a drone-type head; the requested architecture is" in capsys.readouterr().err
    assert main(["train", "distance", "--arch", "published", "--data", str(first), "--out", str(tmp_path / "z.pt"),
                 "--type-weight", "0.5"]) != 0
    assert "type_weight: options of our distance regressor" in capsys.readouterr().err
    assert not (tmp_path / "x.pt").exists()


@pytest.mark.skipif(not engine_available("x86"), reason="this torch build has no x86 quantized engine")
def test_cuav_train_quantize_fine_tunes_a_float_classifier_into_an_int8_one(dataset, tmp_path, capsys):
    import numpy as np
    import torch

    from cuav_cli.main import main
    from perception.checkpoints import checkpoint_meta, load_payload
    from perception.learned import LearnedPayload
    from perception.types import ImagePatch

    first, _ = dataset
    second = tmp_path / "ds2"
    generate(DatasetConfig.from_dict({**SMALL, "frames": 40, "sequence_length": 2, "seed": 16}), second, progress=False)
    base = ["train", "payload", "--data", str(first), str(second), "--epochs", "1", "--input-size", "32",
            "--batch-size", "16", "--classes", "3", "--backbone", "mobilenet_v3_large", "--threads", "1"]
    start, int8 = tmp_path / "float.pt", tmp_path / "int8.pt"
    assert main([*base, "--out", str(start)]) == 0
    assert main([*base, "--out", str(int8), "--init", str(start), "--quantize", "x86", "--lr", "1e-4"]) == 0
    net = load_payload(int8)
    assert net.cfg.quantize == "x86" and net.cfg.input_size == 32
    assert any(v.dtype == torch.qint8 for v in net.state_dict().values() if isinstance(v, torch.Tensor))
    meta = checkpoint_meta(int8, "payload")
    assert meta["init"]["weights"] == str(start) and "--quantize x86" in meta["command"] and meta["temperature"] > 0
    assert int8.stat().st_size < 0.4 * start.stat().st_size
    crop = ImagePatch(np.random.default_rng(0).integers(0, 255, (60, 60, 3), dtype=np.uint8), 0.0, 0.0,
                      (20.0, 20.0, 40.0, 40.0))
    p = LearnedPayload(int8).prob_loaded(crop)  # the env's path: the frozen int8 graph
    assert 0.0 <= p <= 1.0 and p == pytest.approx(LearnedPayload(int8, frozen=False).prob_loaded(crop), abs=1e-5)
    bad = tmp_path / "bad.pt"
    small = [*base[:-3], "mobilenet_v3_small", *base[-2:]]
    assert main([*small, "--out", str(bad), "--quantize", "x86"]) != 0
    assert "quantize: 'x86' needs a backbone torchvision can quantize" in capsys.readouterr().err
    assert main([*base, "--out", str(bad), "--init", str(int8), "--quantize", "x86"]) != 0
    assert "int8 (x86); the requested architecture is mobilenet_v3_large at 32 px" in capsys.readouterr().err
    assert main(["train", "distance", "--data", str(first), "--out", str(bad), "--quantize", "x86"]) != 0
    assert "quantize: 'x86' is an option of the payload classifier" in capsys.readouterr().err
    assert not bad.exists()


def test_cuav_train_distance_with_aim_head_and_evaluate_its_angles(dataset, tmp_path, capsys):
    import json

    from cuav_cli.main import main
    from perception.checkpoints import load_distance

    first, _ = dataset
    second = tmp_path / "ds2"  # 2-frame sequences: enough of them for a train/val split
    generate(DatasetConfig.from_dict({**SMALL, "frames": 40, "sequence_length": 2, "seed": 14}), second, progress=False)
    out = tmp_path / "distance.pt"
    assert main(["train", "distance", "--data", str(first), str(second), "--out", str(out), "--epochs", "1",
                 "--batch-size", "16", "--aim-weight", "20", "--input-size", "32", "--width", "16",
                 "--blocks", "4"]) == 0
    net = load_distance(out)  # the size options reach the checkpoint; evaluation below runs it at its own size
    assert net.has_aim and (net.cfg.input_size, net.cfg.width, net.cfg.blocks) == (32, 16, 4)
    assert main(["train", "distance", "--data", str(first), "--out", str(tmp_path / "bad.pt"), "--width", "4"]) != 0
    assert "width: 4" in capsys.readouterr().err and not (tmp_path / "bad.pt").exists()
    for misplaced in (["payload", "--blocks", "4"], ["distance", "--arch", "published", "--input-size", "64"]):
        assert main(["train", *misplaced[:1], "--data", str(first), "--out", str(tmp_path / "bad.pt"),
                     *misplaced[1:]]) != 0
        assert "options of our distance regressor" in capsys.readouterr().err and not (tmp_path / "bad.pt").exists()
    report = tmp_path / "eval.json"
    assert main(["evaluate", "perception", "--data", str(first), "--weights-distance", str(out), "--json", str(report),
                 "--out", str(tmp_path / "figs")]) == 0
    result = json.loads(report.read_text())
    aim = result["distance"]["aim"]
    # the sigma's calibration: per width bin, and as a coverage curve beside the scatter
    assert all(0.0 <= row["within_1sigma"] <= 1.0 for row in result["distance"]["by_width"].values())
    assert result["distance"]["within_1sigma"] <= result["distance"]["within_2sigma"]
    assert {"distance.png", "distance_sigma.png"} <= {f.name for f in (tmp_path / "figs").iterdir()}
    belief = result["payload"]["track_belief"]  # the shipped classifier's belief over each sequence's frames
    assert belief["all"]["sequences"] == len({r["sequence"] for r in read_manifest(first)})
    assert 0.0 <= belief["all"]["by_frames"]["1"]["accuracy"] <= 1.0
    assert "payload_visible_pixels" in read_manifest(first)[0]
    assert "accuracy_loaded_by_payload_visible_px" in result["payload"]  # new datasets have the column
    for key in ("exact_boxes", "detector_boxes"):
        assert aim[key]["n"] == len(read_manifest(first)) and aim[key]["centre_rmse_px_v"] > 0
        assert aim[key]["aim_rmse_deg_u"] >= 0 and "by_width" in aim[key]
    # the published CNN is compared by default (the shipped baseline, with its training command)
    assert result["distance"]["baseline_rmse_m"] > 0 and result["distance"]["baseline"]["n"] == aim["exact_boxes"]["n"]
    assert "--arch published" in result["training"]["baseline"]["command"]
    args = ["evaluate", "perception", "--data", str(first), "--json", str(report), "--out", str(tmp_path / "figs")]
    capsys.readouterr()
    assert main([*args, "--baseline", "none"]) == 0
    assert "baseline_rmse_m" not in json.loads(report.read_text())["distance"]
    printed = capsys.readouterr().out  # the headline figures, rounded, and what was not run said so
    assert "published CNN not run (--baseline none)" in printed and "relative RMSE >= 12 px" in printed
    missing = tmp_path / "published.pt"
    assert main([*args, "--baseline", str(missing)]) != 0
    assert f"--baseline: '{missing}' does not exist" in capsys.readouterr().err


def test_border_p_plans_targets_on_an_image_edge_and_changes_nothing_else():
    import numpy as np

    from cuav_env.dataset.sampling import BORDER_SPAN_M, _on_border
    from perception.camera_model import Intrinsics

    base = DatasetConfig.from_dict({"frames": 40, "sequence_length": 2, "seed": 5})
    edge = DatasetConfig.from_dict({"frames": 40, "sequence_length": 2, "seed": 5, "border_p": 1.0})
    assert DatasetConfig.from_dict({"frames": 40, "sequence_length": 2, "seed": 5, "border_p": 0.0}) == base
    changed = 0
    for i in range(base.sequences):
        a, b = plan_sequence(base, i), plan_sequence(edge, i)
        # the same sequence in every respect but where the target sits in the image
        assert (a.model, a.payload, a.world, a.weather, a.view, a.distance, a.target_yaw, a.rng_seed) == \
               (b.model, b.payload, b.world, b.weather, b.view, b.distance, b.target_yaw, b.rng_seed)
        changed += a.target_position != b.target_position
    assert changed == base.sequences
    k = Intrinsics.from_hfov(1920, 1080, 82.0)
    on_edge = []
    for s in range(200):
        u, v = _on_border(np.random.default_rng(s), 1.0, k, 20.0, 960.0, 540.0)
        half = 0.5 * k.fx * BORDER_SPAN_M / 20.0
        gaps = [u, k.width - u, v, k.height - v]
        moved = [g for g in gaps if g < 500]  # the one coordinate moved onto an edge
        assert len(moved) == 1 and -0.5 * half - 1e-9 <= moved[0] <= half + 1e-9
        on_edge.append(gaps.index(moved[0]))
    assert set(on_edge) == {0, 1, 2, 3}  # all four edges
    assert _on_border(np.random.default_rng(0), 0.0, k, 20.0, 960.0, 540.0) == (960.0, 540.0)
    with pytest.raises(ValueError, match="border_p"):
        DatasetConfig.from_dict({"frames": 4, "border_p": 1.5})


def test_a_border_set_is_mostly_cut_boxes_and_an_older_folder_resumes(dataset, tmp_path):
    out = tmp_path / "edge"
    cfg = DatasetConfig.from_dict({**SMALL, "frames": 20, "sequence_length": 2, "border_p": 1.0})
    generate(cfg, out, progress=False)
    rows = read_manifest(out)
    assert rows and sum(r["truncated"] for r in rows) >= 0.8 * len(rows)
    # a folder written before the option existed resumes: a missing option counts at its default
    import shutil
    old = tmp_path / "old"
    shutil.copytree(dataset[0], old)
    info = old / INFO_FILE
    data = json.loads(info.read_text())
    data["config"].pop("border_p")
    info.write_text(json.dumps(data))
    assert generate(DatasetConfig.from_dict(SMALL), old, progress=False)["sequences_generated"] == 0
