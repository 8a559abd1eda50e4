"""Mirror augmentation of the range tasks (``TrainConfig.mirror_p``): the scene, its box geometry and
its aim point mirrored together about the image centre."""

import numpy as np
import pytest

from cuav_cli.perception_cmd import train_model
from perception.data import Augment
from perception.distance.models import DistanceConfig
from perception.tasks import DistanceTask
from perception.train import TrainConfig
from tests.perception.test_learned import _synthetic

STILL = dict(box_shift=0.0, box_scale=0.0, blur_p=0.0, jpeg_p=0.0, noise_p=0.0, haze_p=0.0)


class _NoColour(Augment):
    """No photometric change (its draws would shift with the mirror's and change the colours)."""

    def image(self, img, rng):
        return img


def test_a_mirrored_sample_is_the_mirrored_scene_with_its_geometry_and_aim():
    data = _synthetic(n_seq=4, per_seq=2)
    for k, r in enumerate(data.rows):  # the target's centre a little off the box centre, as with a payload
        r["azimuth_deg"], r["elevation_deg"] = 0.5 + 0.1 * k, -0.3
    for img in data.images:  # a left half darker than the right: the synthetic drone alone is symmetric
        img[:, : img.shape[1] // 2] //= 2
    task = DistanceTask(data, DistanceConfig(input_size=32, aim_weight=20.0))
    idx = np.arange(len(data))
    plain = task.batch(idx, np.random.default_rng(1), _NoColour(**STILL))
    mirror = task.batch(idx, np.random.default_rng(1), _NoColour(mirror_p=1.0, **STILL))
    # the crop is mirrored (it is cut square around the box, so it mirrors with the box)
    assert np.allclose(mirror["x"].numpy(), plain["x"].numpy()[..., ::-1], atol=1e-6)
    assert not np.allclose(mirror["x"].numpy(), plain["x"].numpy())
    # the box's horizontal offset from the principal point changes sign; size, aspect, vertical offset,
    # the gaps to the nearer border and the pixel scale do not
    g, gp = mirror["g"].numpy(), plain["g"].numpy()
    assert np.allclose(g[:, 3], -gp[:, 3], atol=1e-6)
    assert not np.allclose(gp[:, 3], 0.0)
    keep = [0, 1, 2, 4, 5, 6, 7]
    assert np.allclose(g[:, keep], gp[:, keep], atol=1e-5)
    # the aim point's horizontal offset from the box centre changes sign, the vertical one not
    assert np.allclose(mirror["aim"][:, 0].numpy(), -plain["aim"][:, 0].numpy(), atol=1e-5)
    assert np.allclose(mirror["aim"][:, 1].numpy(), plain["aim"][:, 1].numpy(), atol=1e-5)
    assert np.allclose(mirror["d"].numpy(), plain["d"].numpy())


def test_mirror_draws_nothing_when_off_and_about_half_at_one_half():
    data = _synthetic(n_seq=6, per_seq=4)
    task = DistanceTask(data, DistanceConfig(input_size=32))
    idx = np.arange(len(data))
    rng_a, rng_b = np.random.default_rng(7), np.random.default_rng(7)
    task.batch(idx, rng_a, Augment())
    task.batch(idx, rng_b, Augment(mirror_p=0.0))
    assert rng_a.random() == rng_b.random()  # older recipes replay exactly
    plain = task.batch(idx, np.random.default_rng(3), Augment(**STILL))
    half = task.batch(idx, np.random.default_rng(3), Augment(mirror_p=0.5, **STILL))
    flipped = ~np.isclose(half["g"][:, 3].numpy(), plain["g"][:, 3].numpy(), atol=1e-6)
    assert 0 < flipped.sum() < len(idx)


def test_mirror_options_are_checked(tmp_path):
    assert TrainConfig(mirror_p=0.5).mirror_p == 0.5
    with pytest.raises(ValueError, match="mirror_p"):
        TrainConfig(mirror_p=1.5)
    with pytest.raises(ValueError, match="mirror_p: 0.5 given for the payload task"):
        train_model("payload", tmp_path, tmp_path / "p.pt", mirror_p=0.5)
