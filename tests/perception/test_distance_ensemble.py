"""Distance ensembles: the combination rule, checkpoints, errors, and the frozen and learned paths."""

from __future__ import annotations

import numpy as np
import pytest
import torch

from perception.camera_model import Intrinsics
from perception.checkpoints import (
    checkpoint_meta,
    load_distance,
    save_calibrated_distance,
    save_checkpoint,
    save_distance_ensemble,
    save_distance_member,
    save_with_canonical_fx,
)
from perception.distance.ensemble import DistanceEnsemble
from perception.distance.models import DistanceConfig, DistanceNet
from perception.frozen import freeze_distance
from perception.inputs import geometry_tensor
from perception.learned import LearnedDistance
from perception.types import Detection, ImagePatch
from tests.script_module import load_script

CFG = DistanceConfig(aim_weight=20.0)


def _member(tmp_path, seed: int, cfg: DistanceConfig = CFG):
    torch.manual_seed(seed)
    net = DistanceNet(cfg).eval()
    for p in net.head.parameters():  # untrained heads give ~0: make members differ visibly
        p.data.normal_(0.0, 0.3)
    path = tmp_path / f"d{seed}.pt"
    save_checkpoint(path, "distance", net, cfg.to_dict(), {"command": f"train seed {seed}", "seed": seed,
                                                           "train_seconds": 60.0 * (seed + 1), "epochs_run": 3})
    return net, path


def _inputs(n: int = 6):
    boxes = [(900.0 + 10 * k, 500.0, 930.0 + 14 * k, 520.0 + 3 * k) for k in range(n)]
    return torch.rand(n, 3, CFG.input_size, CFG.input_size), geometry_tensor(boxes, [1104.0] * n, [1920.0] * n,
                                                                              [1080.0] * n)


def test_mean_log_range_and_total_variance(tmp_path):
    a, _ = _member(tmp_path, 0)
    b, _ = _member(tmp_path, 1)
    ens = DistanceEnsemble.of([a, b])
    x, g = _inputs()
    with torch.no_grad():
        oa, ob, oe = a.forward_all(x, g), b.forward_all(x, g), ens.forward_all(x, g)
    assert not torch.allclose(oa.mu, ob.mu)
    assert torch.allclose(oe.mu, (oa.mu + ob.mu) / 2, atol=1e-6)
    var = (oa.log_var.exp() + ob.log_var.exp()) / 2 + ((oa.mu - ob.mu) / 2) ** 2
    assert torch.allclose(oe.log_var, var.log().clamp(-12, 4), atol=1e-5)
    assert torch.all(oe.log_var >= torch.minimum(oa.log_var, ob.log_var) - 1e-6)  # disagreement widens sigma
    assert torch.allclose(oe.aim, (oa.aim + ob.aim) / 2, atol=1e-6)


def test_checkpoint_round_trip_keeps_members_and_their_meta(tmp_path):
    a, pa = _member(tmp_path, 0)
    b, pb = _member(tmp_path, 1)
    out = tmp_path / "ens.pt"
    save_distance_ensemble([pa, pb], out, "combine a b")
    loaded = load_distance(out)
    assert isinstance(loaded, DistanceEnsemble) and len(loaded.members) == 2 and loaded.cfg == CFG
    x, g = _inputs()
    with torch.no_grad():
        assert torch.allclose(loaded.forward_all(x, g).mu, DistanceEnsemble.of([a, b]).forward_all(x, g).mu)
    meta = checkpoint_meta(out, "distance")
    assert meta["command"] == "combine a b" and meta["seed"] == "0, 1" and meta["train_seconds"] == 180.0
    assert [m["command"] for m in meta["members"]] == ["train seed 0", "train seed 1"]
    assert isinstance(load_distance(pa), DistanceNet)  # single checkpoints load as before


def test_errors_name_the_problem(tmp_path):
    _, pa = _member(tmp_path, 0)
    _, pb = _member(tmp_path, 1)
    _, pc = _member(tmp_path, 2, DistanceConfig(aim_weight=20.0, width=16))
    with pytest.raises(ValueError, match="at least 2 checkpoints"):
        save_distance_ensemble([pa], tmp_path / "e.pt", "x")
    with pytest.raises(ValueError, match="2 different architectures"):
        save_distance_ensemble([pa, pc], tmp_path / "e.pt", "x")
    save_distance_ensemble([pa, pb], tmp_path / "e.pt", "x")
    with pytest.raises(ValueError, match="an ensemble checkpoint was given"):
        save_distance_ensemble([tmp_path / "e.pt", pa], tmp_path / "e2.pt", "x")
    with pytest.raises(ValueError, match="is an ensemble of 2 regressors.*scripts/split_distance.py"):
        load_distance(tmp_path / "e.pt", expect=CFG)
    with pytest.raises(ValueError, match="members: 1 is not allowed"):
        DistanceEnsemble(CFG, 1)


def test_frozen_and_learned_paths_run_an_ensemble(tmp_path):
    a, pa = _member(tmp_path, 0)
    b, pb = _member(tmp_path, 1)
    out = tmp_path / "ens.pt"
    assert load_script("combine_distance").main([str(pa), str(pb), "--out", str(out)]) == 0
    ens = load_distance(out)
    x, g = _inputs()
    mu, log_var, aim = freeze_distance(ens)(x, g)
    with torch.no_grad():
        ref = ens.forward_all(x, g)
    assert torch.allclose(mu, ref.mu, atol=1e-5) and torch.allclose(aim, ref.aim, atol=1e-5)
    det = Detection(box=(960.0, 530.0, 1000.0, 550.0), confidence=1.0, t=0.0)
    patch = ImagePatch(pixels=np.random.default_rng(0).integers(0, 255, (120, 160, 3), dtype=np.uint8),
                       x0=900.0, y0=480.0, box=det.box)
    intr = Intrinsics(width=1920, height=1080, fx=1104.0, fy=1104.0, cx=960.0, cy=540.0)
    fast, eager = LearnedDistance(out).estimate(det, patch, intr), LearnedDistance(out, frozen=False).estimate(
        det, patch, intr)
    assert fast[0] > 0 and fast[0] == pytest.approx(eager[0], rel=1e-5) and fast[1] == pytest.approx(eager[1], rel=1e-4)


def test_split_gives_back_each_member_with_its_meta_and_camera(tmp_path):
    a, pa = _member(tmp_path, 0)
    b, pb = _member(tmp_path, 1)
    ens_path, cal = tmp_path / "ens.pt", tmp_path / "ens_cal.pt"
    save_distance_ensemble([pa, pb], ens_path, "combine a b")
    fx = tmp_path / "ens_fx.pt"
    save_with_canonical_fx(ens_path, fx, 1104.35, {"command": "set fx"})
    save_calibrated_distance(fx, cal, 0.8, {"command": "calibrate"})
    out = tmp_path / "members"
    assert load_script("split_distance").main([str(cal), "--out-dir", str(out)]) == 0
    x, g = _inputs()
    for k, (net, seed) in enumerate([(a, 0), (b, 1)]):
        member = load_distance(out / f"member_{k}.pt", expect=CFG)  # loads as one regressor of the architecture
        assert isinstance(member, DistanceNet) and member.canonical_fx == pytest.approx(1104.35)
        assert member.sigma_scale.is_identity  # the ensemble's scale belongs to the combined sigma
        with torch.no_grad():
            got, ref = member.forward_all(x, g), net.forward_all(x, g)
        assert torch.equal(got.mu, ref.mu) and torch.equal(got.log_var, ref.log_var) and torch.equal(got.aim, ref.aim)
        meta = checkpoint_meta(out / f"member_{k}.pt", "distance")
        assert meta["command"] == f"train seed {seed}" and meta["seed"] == seed
        assert meta["split_from"]["member"] == k and meta["split_from"]["of"] == 2
        assert meta["split_from"]["command"].startswith("python scripts/split_distance.py")
    # split and combined again: the same ensemble
    again = tmp_path / "again.pt"
    save_distance_ensemble([out / "member_0.pt", out / "member_1.pt"], again, "combine again")
    with torch.no_grad():
        assert torch.equal(load_distance(again).forward_all(x, g).mu, load_distance(ens_path).forward_all(x, g).mu)


def test_split_errors_name_the_problem(tmp_path, capsys):
    _, pa = _member(tmp_path, 0)
    _, pb = _member(tmp_path, 1)
    ens_path = tmp_path / "ens.pt"
    save_distance_ensemble([pa, pb], ens_path, "combine a b")
    with pytest.raises(ValueError, match="single regressor, not an ensemble"):
        save_distance_member(pa, 0, tmp_path / "m.pt", "x")
    with pytest.raises(ValueError, match="member: 2 is not allowed; .* has members 0 to 1"):
        save_distance_member(ens_path, 2, tmp_path / "m.pt", "x")
    with pytest.raises(SystemExit):
        load_script("split_distance").main([str(pa), "--out-dir", str(tmp_path / "m")])
    assert "single regressor, not an ensemble" in capsys.readouterr().err
    with pytest.raises(SystemExit):
        load_script("split_distance").main([str(tmp_path / "missing.pt"), "--out-dir", str(tmp_path / "m")])
    assert "does not exist" in capsys.readouterr().err
