"""The canonical camera: a crop from a longer focal length is resampled to the training camera's
pixels per radian before the distance regressor sees it (``perception.inputs.canonical_crop``)."""

from __future__ import annotations

import cv2
import numpy as np
import pytest
import torch

from perception.camera_model import Intrinsics
from perception.checkpoints import load_distance, save_checkpoint, save_distance_ensemble, save_with_canonical_fx
from perception.data import CropSet, shared_fx
from perception.distance.models import DistanceConfig, DistanceNet
from perception.evaluate import predict_distance
from perception.inputs import canonical_crop, distance_patch, ranging_patch
from perception.learned import LearnedDistance
from perception.types import Detection, ImagePatch
from tests.script_module import load_script

CFG = DistanceConfig(input_size=32)
F0 = 1104.0


def _scene(scale: int) -> tuple[np.ndarray, tuple[float, float, float, float]]:
    """A textured 'drone' 12 px wide (a checkerboard of 2 x 2 px squares at scale 1) in a 48 x 48 px
    crop, imaged with ``scale`` times the pixels per radian: rendered at 4x and area-averaged."""
    hi = np.full((48 * 4, 48 * 4, 3), 190, np.uint8)
    yy, xx = np.mgrid[0:32, 0:48]
    # placed so that at scale 2 the box's patch_region starts on an even pixel: the region the
    # resampling starts from then lies on the scale-1 camera's pixel grid
    hi[82:114, 74:122] = np.where(((yy // 8) + (xx // 8)) % 2 == 0, 20, 120)[..., None]
    side = 48 * scale
    img = cv2.resize(hi, (side, side), interpolation=cv2.INTER_AREA)
    f = scale / 4
    return img, (74 * f, 82 * f, 122 * f, 114 * f)


def _net(seed: int = 0, canonical_fx: float | None = None) -> DistanceNet:
    torch.manual_seed(seed)
    net = DistanceNet(CFG, canonical_fx=canonical_fx).eval()
    for p in net.head.parameters():  # an untrained head gives ~0 for every input: make it respond
        p.data.normal_(0.0, 0.3)
    return net


def test_a_longer_focal_length_is_resampled_to_the_training_cameras_pixels():
    sim, sim_box = _scene(1)
    fine, fine_box = _scene(2)  # the same scene through a camera with twice the focal length
    same, box = canonical_crop(fine, fine_box, 2 * F0, F0)
    assert same.shape == sim.shape and np.allclose(box, sim_box)
    assert np.abs(same.astype(int) - sim).mean() < 0.5  # what the training camera would have imaged
    net = _net(canonical_fx=F0)
    as_trained = distance_patch(sim, sim_box, CFG).astype(int)
    patch, crop_fx = ranging_patch(fine, fine_box, 2 * F0, net)
    assert np.abs(patch.astype(int) - as_trained).mean() < 0.5
    assert crop_fx == pytest.approx(F0)  # the pixel density the net sees, for its pixel_scale input
    assert ranging_patch(sim, sim_box, F0, net)[1] == F0
    assert np.abs(distance_patch(fine, fine_box, CFG).astype(int) - as_trained).mean() > 2.0  # without it: sharper
    # the resampled pixels follow the box, not the margin the crop came with
    wide = cv2.copyMakeBorder(fine, 7, 3, 5, 11, cv2.BORDER_CONSTANT, value=(190, 190, 190))
    wide_box = (fine_box[0] + 5, fine_box[1] + 7, fine_box[2] + 5, fine_box[3] + 7)
    assert np.array_equal(ranging_patch(wide, wide_box, 2 * F0, net)[0], patch)
    # the training camera itself, one within 1 %, a shorter focal length and no canonical_fx: left alone
    for fx, canonical in ((F0, F0), (1.005 * F0, F0), (0.7 * F0, F0), (2 * F0, None)):
        img, b = canonical_crop(fine, fine_box, fx, canonical)
        assert img is fine and b == fine_box


def test_checkpoints_keep_it_and_the_evaluation_and_the_env_use_it(tmp_path):
    plain = tmp_path / "d.pt"
    save_checkpoint(plain, "distance", _net(), CFG.to_dict(), {"command": "train"})
    assert load_distance(plain).canonical_fx is None  # files written before it: crops as they come
    cfx = tmp_path / "d_cfx.pt"
    save_with_canonical_fx(plain, cfx, F0, {"command": "set"})
    net = load_distance(cfx)
    assert net.canonical_fx == F0 and torch.equal(net.head[0].weight, load_distance(plain).head[0].weight)
    # an ensemble takes its members' camera, and refuses members of different cameras
    ens = tmp_path / "e.pt"
    save_distance_ensemble([cfx, cfx], ens, "combine")
    assert load_distance(ens).canonical_fx == F0
    with pytest.raises(ValueError, match=r"canonical_fx \[.*\] differ"):
        save_distance_ensemble([cfx, plain], tmp_path / "e2.pt", "combine")
    # the evaluation ranges the resampled crop for rows of a longer fx, the crop itself otherwise
    fine, fine_box = _scene(2)
    rows = [{"sample_id": f"s{k}", "sequence": k, "crop_file": "", "crop_x0": 900, "crop_y0": 500,
             "box_x0": 900 + fine_box[0], "box_y0": 500 + fine_box[1], "box_x1": 900 + fine_box[2],
             "box_y1": 500 + fine_box[3], "fx": fx, "image_width": 1920, "image_height": 1080, "distance_m": 30.0,
             "model": "phantom"} for k, fx in enumerate((F0, 2 * F0))]
    data = CropSet(tmp_path, rows, [fine, fine])
    d_plain, _ = predict_distance(load_distance(plain), data)
    d_cfx, _ = predict_distance(net, data)
    assert d_cfx[0] == pytest.approx(d_plain[0]) and abs(d_cfx[1] - d_plain[1]) > 1e-4 * d_plain[1]
    # and so does the env's learned mode
    det = Detection(box=tuple(rows[1][k] for k in ("box_x0", "box_y0", "box_x1", "box_y1")), confidence=1.0, t=0.0)
    patch = ImagePatch(pixels=fine, x0=900.0, y0=500.0, box=det.box)
    intr = Intrinsics(width=1920, height=1080, fx=2 * F0, fy=2 * F0, cx=960.0, cy=540.0)
    for weights, expected in ((cfx, d_cfx[1]), (plain, d_plain[1])):
        assert LearnedDistance(weights).estimate(det, patch, intr)[0] == pytest.approx(expected, rel=1e-4)


def test_the_training_camera_is_read_from_the_data_and_bad_values_are_refused(tmp_path, capsys):
    assert shared_fx([{"fx": F0}, {"fx": F0 * 1.0005}]) == pytest.approx(F0 * 1.00025)
    assert shared_fx([{"fx": F0}, {"fx": 1576.0}]) is None and shared_fx([]) is None
    with pytest.raises(ValueError, match="canonical_fx: 0.5 is not allowed; a focal length in pixels"):
        DistanceNet(CFG, canonical_fx=0.5)
    plain = tmp_path / "d.pt"
    save_checkpoint(plain, "distance", _net(), CFG.to_dict(), {"command": "train"})
    script = load_script("set_canonical_fx")
    with pytest.raises(SystemExit):
        script.main([str(plain), "--fx", "-3", "--out", str(tmp_path / "x.pt")])
    assert "canonical_fx: -3.0 is not allowed" in capsys.readouterr().err
    assert script.main([str(plain), "--fx", "1576.0", "--out", str(tmp_path / "y.pt")]) == 0
    assert load_distance(tmp_path / "y.pt").canonical_fx == 1576.0
