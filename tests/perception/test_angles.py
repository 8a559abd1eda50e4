"""Pinhole angles vs the published linear approximation; pixel round trips; camera -> world angles."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from perception import angles as A
from perception.camera_model import Intrinsics
from perception.geometry import Mount, Pose, camera_rae_to_xyz, direction_to_azel
from perception.types import Detection
from perception.validation import ConfigError

CAM = Intrinsics.from_hfov(1920, 1080, 82.0)
FAST = settings(max_examples=80, deadline=None)


def test_intrinsics() -> None:
    assert CAM.fx == pytest.approx(960 / math.tan(math.radians(41)))
    assert (CAM.cx, CAM.cy) == (960.0, 540.0)
    assert math.degrees(CAM.hfov) == pytest.approx(82.0)
    assert CAM.vfov == pytest.approx(2 * math.atan(math.tan(math.radians(41)) * 1080 / 1920))
    np.testing.assert_allclose(CAM.K @ [0.0, 0.0, 1.0], [960, 540, 1])
    uv = CAM.project(np.array([[1.0, -2.0, 50.0]]))[0]
    ray = CAM.ray(uv[0], uv[1])
    np.testing.assert_allclose(ray * 50.0, [1.0, -2.0, 50.0], atol=1e-9)
    half = CAM.scaled(0.5)
    assert (half.width, half.height) == (960, 540) and half.hfov == pytest.approx(CAM.hfov)
    assert Intrinsics.from_dict(CAM.to_dict()) == CAM
    with pytest.raises(ConfigError, match="hfov_deg"):
        Intrinsics.from_hfov(640, 480, 190.0)
    with pytest.raises(ConfigError, match="width"):
        Intrinsics(width=0, height=10, fx=1.0, fy=1.0, cx=0.0, cy=0.0)
    with pytest.raises(ConfigError, match="fx"):
        Intrinsics.from_dict({"width": 10, "height": 10, "fx": -1, "fy": 1, "cx": 5, "cy": 5})
    with pytest.raises(ValueError, match="points_camera"):
        CAM.project(np.array([0.0, 0.0, -1.0]))


def test_centre_and_edges() -> None:
    assert A.pixel_to_angles(960.0, 540.0, CAM) == (0.0, 0.0)
    assert A.approx_pixel_to_angles(960.0, 540.0, CAM) == (0.0, 0.0)
    # near the centre both agree to a small fraction of a degree (their slopes differ by tan(a)/a)
    for du, dv in [(5, 0), (0, -5), (-5, 5)]:
        ex = np.degrees(A.pixel_to_angles(960.0 + du, 540.0 + dv, CAM))
        ap = np.degrees(A.approx_pixel_to_angles(960.0 + du, 540.0 + dv, CAM))
        assert np.all(np.abs(ex - ap) < 0.05)
    # a pixel right of the centre is positive azimuth, a pixel above is positive elevation
    assert A.pixel_to_angles(970.0, 540.0, CAM)[0] > 0 and A.pixel_to_angles(960.0, 530.0, CAM)[1] > 0
    # the approximation is exact at the middle of each edge ...
    assert A.pixel_to_angles(1920.0, 540.0, CAM)[0] == pytest.approx(math.radians(41))
    assert A.approx_pixel_to_angles(1920.0, 540.0, CAM)[0] == pytest.approx(math.radians(41))
    assert A.pixel_to_angles(960.0, 0.0, CAM)[1] == pytest.approx(CAM.vfov / 2)
    assert A.approx_pixel_to_angles(960.0, 0.0, CAM)[1] == pytest.approx(CAM.vfov / 2)


def test_largest_difference_is_the_expected_amount() -> None:
    u = np.linspace(960.0, 1920.0, 20001)
    diff = np.abs(
        A.pixel_to_angles(u, np.full_like(u, 540.0), CAM)[0]
        - A.approx_pixel_to_angles(u, np.full_like(u, 540.0), CAM)[0]
    )
    bound = A.approx_error_bound(CAM)
    assert diff.max() == pytest.approx(bound, rel=1e-4)
    assert math.degrees(bound) == pytest.approx(3.01, abs=0.01)  # ~3° at 82° hfov, at ~53% of the half width
    # at the corner the exact elevation is smaller: the ray is also off to the side
    t_h, t_v = math.tan(CAM.hfov / 2), math.tan(CAM.vfov / 2)
    el_corner = A.pixel_to_angles(1920.0, 0.0, CAM)[1]
    assert el_corner == pytest.approx(math.atan2(t_v, math.hypot(t_h, 1.0)))
    assert A.approx_pixel_to_angles(1920.0, 0.0, CAM)[1] == pytest.approx(CAM.vfov / 2)
    assert math.degrees(CAM.vfov / 2 - el_corner) == pytest.approx(5.80, abs=0.01)


@FAST
@given(st.floats(0, 1920), st.floats(0, 1080))
def test_pixel_round_trips(u: float, v: float) -> None:
    az, el = A.pixel_to_angles(u, v, CAM)
    assert A.angles_to_pixel(az, el, CAM) == pytest.approx((u, v), abs=1e-6)
    aza, ela = A.approx_pixel_to_angles(u, v, CAM)
    assert A.approx_angles_to_pixel(aza, ela, CAM) == pytest.approx((u, v), abs=1e-6)
    # the exact angles describe the ray through the pixel
    p = camera_rae_to_xyz(np.array([10.0, az, el]))
    assert tuple(CAM.project(p)) == pytest.approx((u, v), abs=1e-6)


def test_vectorised_and_detection() -> None:
    u, v = np.array([100.0, 960.0, 1800.0]), np.array([50.0, 540.0, 1000.0])
    az, el = A.pixel_to_angles(u, v, CAM)
    for i in range(3):
        assert (az[i], el[i]) == pytest.approx(A.pixel_to_angles(float(u[i]), float(v[i]), CAM))
    det = Detection(box=(90.0, 40.0, 110.0, 60.0), confidence=0.9, t=0.0)
    assert A.detection_angles(det, CAM) == pytest.approx(A.pixel_to_angles(100.0, 50.0, CAM))
    assert A.detection_angles(det, CAM, exact=False) == pytest.approx(
        A.approx_pixel_to_angles(100.0, 50.0, CAM)
    )
    with pytest.raises(ValueError, match="azimuth/elevation"):
        A.angles_to_pixel(2.0, 0.0, CAM)


def test_camera_angles_to_world() -> None:
    body = Pose.from_euler(np.zeros(3), 0.0, 0.0, 0.0)  # facing east, level
    R = Mount().camera_pose(body).rotation
    az, el = A.camera_angles_to_world(0.1, 0.05, R)
    assert az == pytest.approx(-0.1) and el == pytest.approx(0.05)  # right of east is towards south
    R = Mount().camera_pose(Pose.from_euler(np.zeros(3), 0.0, 0.0, math.pi / 2)).rotation
    assert A.camera_angles_to_world(0.1, 0.0, R) == pytest.approx((math.pi / 2 - 0.1, 0.0))
    R = Mount.from_deg(pitch_deg=20.0).camera_pose(body).rotation
    assert A.camera_angles_to_world(0.0, 0.05, R) == pytest.approx((0.0, 0.05 - math.radians(20)))
    # general attitude: matches the direction of the camera-frame point mapped to the world
    pose = Mount.from_deg(pitch_deg=10, yaw_deg=-5).camera_pose(Pose.from_euler(np.zeros(3), 0.1, -0.2, 2.0))
    az, el = A.camera_angles_to_world(0.3, -0.1, pose.rotation)
    ref = direction_to_azel(pose.rotation @ camera_rae_to_xyz(np.array([1.0, 0.3, -0.1])))
    assert (az, el) == pytest.approx(ref)
    with pytest.raises(ValueError, match="rotation_world_camera"):
        A.camera_angles_to_world(0.0, 0.0, np.eye(2))
