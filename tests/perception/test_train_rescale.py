"""Resolution augmentation (``TrainConfig.rescale_p``): a training crop seen by a camera with fewer pixels."""

import numpy as np
import pytest

from perception.data import Augment
from perception.distance.models import N_GEOMETRY, PIXEL_SCALE_COLUMN, DistanceConfig
from perception.tasks import DistanceTask
from perception.train import TrainConfig
from tests.perception.test_learned import _synthetic


def _dark_extent(img: np.ndarray) -> tuple[int, int, int, int]:
    ys, xs = np.nonzero(img[..., 0] < 100)
    return int(xs.min()), int(ys.min()), int(xs.max()) + 1, int(ys.max()) + 1


def test_rescale_keeps_the_box_on_the_drone_and_draws_scales_in_range():
    img = np.full((48, 64, 3), 200, np.uint8)
    img[10:26, 20:40] = 20  # the "drone": box (20, 10, 40, 26) in pixel-edge coordinates
    aug = Augment(rescale_min=0.5)
    scales = []
    for k in range(40):
        out, box = aug.rescale(img, (20.0, 10.0, 40.0, 26.0), np.random.default_rng(k))
        s = out.shape[1] / img.shape[1]
        scales.append(s)
        assert out.shape[0] == pytest.approx(48 * s, abs=1.0)
        extent = _dark_extent(out)  # a pixel the edge cuts is grey: within one pixel either way
        assert np.allclose(extent, box, atol=1.0), (extent, box)
    assert 0.49 <= min(scales) < 0.7 and 0.85 < max(scales) <= 1.0


def test_distance_batch_keeps_the_geometry_and_loses_the_detail():
    data = _synthetic(n_seq=4, per_seq=2)
    cfg = DistanceConfig(input_size=32)
    task = DistanceTask(data, cfg)
    idx = np.arange(len(data))
    still = dict(box_shift=0.0, box_scale=0.0, blur_p=0.0, jpeg_p=0.0, noise_p=0.0, haze_p=0.0)
    plain = task.batch(idx, np.random.default_rng(1), Augment(**still))
    low = task.batch(idx, np.random.default_rng(1), Augment(rescale_p=1.0, rescale_min=0.25, **still))
    # the focal-normalised geometry is that of the full-resolution box: a camera with fx x s sees the same angles
    assert np.allclose(low["g"][:, :N_GEOMETRY].numpy(), plain["g"][:, :N_GEOMETRY].numpy(), atol=1e-5)
    # only the crop's pixels per radian (what pixel_scale reads) falls, by the drawn scale in [0.25, 1)
    drop = (low["g"][:, PIXEL_SCALE_COLUMN] - plain["g"][:, PIXEL_SCALE_COLUMN]).numpy()
    assert (drop < 0).all() and (drop > np.log(0.25) - 0.05).all()
    assert np.allclose(low["d"].numpy(), plain["d"].numpy())
    assert not np.allclose(low["x"].numpy(), plain["x"].numpy())  # but the crop has less detail
    # off by default, and then no draw: older recipes replay exactly
    rng_a, rng_b = np.random.default_rng(7), np.random.default_rng(7)
    task.batch(idx, rng_a, Augment())
    task.batch(idx, rng_b, Augment(rescale_p=0.0))
    assert rng_a.random() == rng_b.random()


def test_rescale_options_are_checked():
    assert TrainConfig(rescale_p=0.5, rescale_min=0.4).rescale_min == 0.4
    with pytest.raises(ValueError, match="rescale_p"):
        TrainConfig(rescale_p=2.0)
    with pytest.raises(ValueError, match="rescale_min"):
        TrainConfig(rescale_min=0.0)
