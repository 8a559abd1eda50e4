"""Frames, rotations, spherical/camera conversions with covariance, geodetic conversions."""

from __future__ import annotations

import math

import numpy as np
import pymap3d
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from perception import geometry as g
from perception.validation import ConfigError

angle = st.floats(-math.pi, math.pi, allow_nan=False)
pitch_ok = st.floats(-1.5, 1.5, allow_nan=False)
FAST = settings(max_examples=60, deadline=None)


def _same_angles(a, b) -> None:
    np.testing.assert_allclose(
        g.wrap_angle(np.asarray(a, dtype=float) - np.asarray(b, dtype=float)), 0.0, atol=1e-9
    )


def _rx(a: float) -> np.ndarray:
    c, s = math.cos(a), math.sin(a)
    return np.array([[1, 0, 0], [0, c, -s], [0, s, c]])


def _ry(a: float) -> np.ndarray:
    c, s = math.cos(a), math.sin(a)
    return np.array([[c, 0, s], [0, 1, 0], [-s, 0, c]])


def _rz(a: float) -> np.ndarray:
    c, s = math.cos(a), math.sin(a)
    return np.array([[c, -s, 0], [s, c, 0], [0, 0, 1]])


# ---- rotations -------------------------------------------------------------------------------


@FAST
@given(angle, pitch_ok, angle)
def test_euler_matrix_quat_round_trips(roll: float, pitch: float, yaw: float) -> None:
    R = g.euler_to_matrix(roll, pitch, yaw)
    np.testing.assert_allclose(R, _rz(yaw) @ _ry(pitch) @ _rx(roll), atol=1e-12)
    np.testing.assert_allclose(R @ R.T, np.eye(3), atol=1e-12)
    assert np.linalg.det(R) == pytest.approx(1.0)
    _same_angles(g.matrix_to_euler(R), (roll, pitch, yaw))
    q = g.euler_to_quat(roll, pitch, yaw)
    np.testing.assert_allclose(g.quat_to_matrix(q), R, atol=1e-12)
    _same_angles(g.quat_to_euler(q), (roll, pitch, yaw))
    q2 = g.matrix_to_quat(R)
    assert abs(abs(float(q2 @ q)) - 1.0) < 1e-12  # same rotation up to sign
    assert q2[3] >= 0


@FAST
@given(st.lists(st.tuples(angle, pitch_ok, angle), min_size=1, max_size=5))
def test_vectorised_matches_scalar(angles: list[tuple[float, float, float]]) -> None:
    a = np.array(angles)
    Rv = g.euler_to_matrix(a[:, 0], a[:, 1], a[:, 2])
    qv = g.euler_to_quat(a[:, 0], a[:, 1], a[:, 2])
    for i, (r, p, y) in enumerate(angles):
        np.testing.assert_allclose(Rv[i], g.euler_to_matrix(r, p, y), atol=1e-12)
        np.testing.assert_allclose(qv[i], g.euler_to_quat(r, p, y), atol=1e-12)
    back = np.stack(g.matrix_to_euler(Rv), axis=-1)
    _same_angles(back, a)
    np.testing.assert_allclose(g.quat_to_matrix(g.matrix_to_quat(Rv)), Rv, atol=1e-12)


@FAST
@given(angle, pitch_ok, angle, angle, pitch_ok, angle)
def test_quat_multiply_is_matrix_product(
    r1: float, p1: float, y1: float, r2: float, p2: float, y2: float
) -> None:
    qa, qb = g.euler_to_quat(r1, p1, y1), g.euler_to_quat(r2, p2, y2)
    np.testing.assert_allclose(
        g.quat_to_matrix(g.quat_multiply(qa, qb)), g.quat_to_matrix(qa) @ g.quat_to_matrix(qb), atol=1e-12
    )
    np.testing.assert_allclose(g.quat_to_matrix(g.quat_conjugate(qa)), g.quat_to_matrix(qa).T, atol=1e-12)


def test_sign_conventions() -> None:
    fwd = np.array([1.0, 0.0, 0.0])
    assert (g.euler_to_matrix(0.0, 0.2, 0.0) @ fwd)[2] < 0  # positive pitch: nose down
    np.testing.assert_allclose(
        g.euler_to_matrix(0.0, 0.0, math.pi / 2) @ fwd, [0, 1, 0], atol=1e-12
    )  # yaw left
    assert (g.euler_to_matrix(0.2, 0.0, 0.0) @ np.array([0.0, 1.0, 0.0]))[
        2
    ] > 0  # positive roll: left wing up


def test_gimbal_lock_and_slerp() -> None:
    R = g.euler_to_matrix(0.3, math.pi / 2, 0.5)
    r, p, y = g.matrix_to_euler(R)
    np.testing.assert_allclose(g.euler_to_matrix(r, p, y), R, atol=1e-9)
    q0, q1 = g.euler_to_quat(0.0, 0.0, 0.0), g.euler_to_quat(0.0, 0.0, 1.0)
    assert g.quat_to_euler(g.slerp(q0, q1, 0.25))[2] == pytest.approx(0.25)
    assert g.quat_to_euler(g.slerp(q0, -q1, 0.5))[2] == pytest.approx(0.5)  # shortest path


def test_euler_rate_matrix_maps_small_changes() -> None:
    e = np.array([0.2, -0.4, 1.1])
    d = np.array([1e-6, -2e-6, 1.5e-6])
    R0, R1 = g.euler_to_matrix(*e), g.euler_to_matrix(*(e + d))
    W = R1 @ R0.T - np.eye(3)  # ≈ [w]x
    w = np.array([W[2, 1], W[0, 2], W[1, 0]])
    np.testing.assert_allclose(w, g.euler_rate_matrix_world(*e) @ d, atol=1e-11)


def test_bad_inputs_name_the_field() -> None:
    with pytest.raises(ValueError, match="q"):
        g.quat_to_matrix(np.zeros(4))
    with pytest.raises(ValueError, match=r"R: shape \(3, 2\)"):
        g.matrix_to_euler(np.zeros((3, 2)))
    with pytest.raises(ValueError, match="Pose.rotation"):
        g.Pose(np.zeros(3), np.ones((3, 3)))
    with pytest.raises(ValueError, match="Mount.offset"):
        g.Mount(offset=(0.0, 1.0))  # type: ignore[arg-type]
    with pytest.raises(ConfigError, match="lat_deg"):
        g.GeodeticOrigin(lat_deg=91.0)


# ---- poses, camera <-> body <-> world --------------------------------------------------------


def test_camera_mount_axes() -> None:
    body = g.Pose.from_euler(np.array([1.0, 2.0, 30.0]), 0.0, 0.0, 0.0)
    cam = g.Mount().camera_pose(body)
    np.testing.assert_allclose(cam.rotation @ [0, 0, 1], [1, 0, 0], atol=1e-12)  # optical axis forward (east)
    np.testing.assert_allclose(cam.rotation @ [1, 0, 0], [0, -1, 0], atol=1e-12)  # image x to the right
    np.testing.assert_allclose(cam.rotation @ [0, 1, 0], [0, 0, -1], atol=1e-12)  # image y down
    tilted = g.Mount.from_deg(pitch_deg=30.0).camera_pose(body)
    axis = tilted.rotation @ [0, 0, 1]
    assert math.degrees(math.asin(axis[2])) == pytest.approx(-30.0)  # gimbal pitch tilts the camera down
    left = g.Mount.from_deg(yaw_deg=90.0).camera_pose(body)
    np.testing.assert_allclose(left.rotation @ [0, 0, 1], [0, 1, 0], atol=1e-12)
    off = g.Mount(offset=(0.1, 0.0, -0.05)).camera_pose(g.Pose.from_euler(np.zeros(3), 0.0, 0.0, math.pi / 2))
    np.testing.assert_allclose(off.position, [0.0, 0.1, -0.05], atol=1e-12)


@FAST
@given(
    angle, pitch_ok, angle, angle, st.floats(-1.4, 1.4), st.floats(-1, 1), st.floats(-1, 1), st.floats(-1, 1)
)
def test_camera_world_round_trip(
    roll: float, pitch: float, yaw: float, gy: float, gp: float, ox: float, oy: float, oz: float
) -> None:
    body = g.Pose.from_euler(np.array([10.0, -5.0, 40.0]), roll, pitch, yaw)
    mount = g.Mount(offset=(ox, oy, oz), pitch=gp, yaw=gy)
    cam = g.camera_pose(body.position, body.quaternion, mount)
    np.testing.assert_allclose(cam.rotation, mount.camera_pose(body).rotation, atol=1e-12)
    pts = np.array([[1.0, 2.0, 30.0], [-5.0, 0.5, 80.0]])
    world = cam.apply(pts)
    np.testing.assert_allclose(cam.apply_inverse(world), pts, atol=1e-9)
    np.testing.assert_allclose(cam.inverse().apply(world), pts, atol=1e-9)
    # the same via body: camera -> body -> world
    np.testing.assert_allclose(body.apply(mount.camera_in_body.apply(pts)), world, atol=1e-9)


# ---- spherical and camera (range, az, el) ----------------------------------------------------


@FAST
@given(st.floats(0.5, 5000), st.floats(0.01, math.pi - 0.01), angle)
def test_spherical_round_trip_and_jacobian(rho: float, theta: float, phi: float) -> None:
    s = np.array([rho, theta, phi])
    p = g.spherical_to_cartesian(s)
    assert p[2] == pytest.approx(rho * math.cos(theta))  # theta from the zenith
    np.testing.assert_allclose(g.cartesian_to_spherical(p), s, atol=1e-9 * max(rho, 1))
    J = g.spherical_jacobian(s)
    h = 1e-6
    num = np.stack(
        [
            (g.spherical_to_cartesian(s + h * e) - g.spherical_to_cartesian(s - h * e)) / (2 * h)
            for e in np.eye(3)
        ],
        axis=1,
    )
    np.testing.assert_allclose(J, num, atol=1e-5 * max(rho, 1))


@FAST
@given(st.floats(0.5, 5000), st.floats(-1.5, 1.5), st.floats(-1.5, 1.5))
def test_camera_rae_round_trip_and_jacobian(d: float, az: float, el: float) -> None:
    rae = np.array([d, az, el])
    p = g.camera_rae_to_xyz(rae)
    assert math.atan2(p[0], p[2]) == pytest.approx(az)
    assert math.atan2(-p[1], math.hypot(p[0], p[2])) == pytest.approx(el)
    np.testing.assert_allclose(g.camera_xyz_to_rae(p), rae, atol=1e-9 * max(d, 1))
    h = 1e-6
    num = np.stack(
        [(g.camera_rae_to_xyz(rae + h * e) - g.camera_rae_to_xyz(rae - h * e)) / (2 * h) for e in np.eye(3)],
        axis=1,
    )
    np.testing.assert_allclose(g.camera_rae_jacobian(rae), num, atol=1e-5 * max(d, 1))


def _mc(fn, mean: np.ndarray, cov: np.ndarray, n: int = 400_000) -> tuple[np.ndarray, np.ndarray]:
    x = np.random.default_rng(12345).multivariate_normal(mean, cov, size=n)
    y = fn(x)
    return y.mean(axis=0), np.cov(y.T)


def _rel(a: np.ndarray, b: np.ndarray) -> float:
    return float(np.linalg.norm(a - b) / np.linalg.norm(b))


@pytest.mark.parametrize("rho", [20.0, 100.0, 1000.0])
def test_jacobian_covariance_matches_monte_carlo(rho: float) -> None:
    s = np.array([rho, math.radians(60), math.radians(30)])
    cov = np.diag([(0.02 * rho) ** 2, math.radians(0.5) ** 2, math.radians(1.0) ** 2])
    mean_mc, cov_mc = _mc(g.spherical_to_cartesian, s, cov)
    m, c = g.spherical_to_cartesian_cov(s, cov)
    assert _rel(c, cov_mc) < 0.02
    np.testing.assert_allclose(m, mean_mc, atol=0.01 * rho * 0.05)
    mu, cu = g.spherical_to_cartesian_ut(s, cov)
    assert _rel(cu, cov_mc) < 0.02
    # camera frame as well
    rae = np.array([rho, math.radians(10), math.radians(-5)])
    cov_c = np.diag([(0.05 * rho) ** 2, math.radians(0.3) ** 2, math.radians(0.3) ** 2])
    _, cc_mc = _mc(g.camera_rae_to_xyz, rae, cov_c)
    assert _rel(g.camera_rae_to_xyz_cov(rae, cov_c)[1], cc_mc) < 0.02
    assert _rel(g.camera_rae_to_xyz_ut(rae, cov_c)[1], cc_mc) < 0.02


@pytest.mark.parametrize("sigma_deg", [15.0, 25.0])
def test_unscented_beats_jacobian_when_nonlinear(sigma_deg: float) -> None:
    s = np.array([100.0, math.radians(60), math.radians(30)])
    cov = np.diag([1.0, math.radians(sigma_deg) ** 2, math.radians(sigma_deg) ** 2])
    mean_mc, cov_mc = _mc(g.spherical_to_cartesian, s, cov)
    mj, cj = g.spherical_to_cartesian_cov(s, cov)
    mu, cu = g.spherical_to_cartesian_ut(s, cov)
    assert _rel(cu, cov_mc) <= _rel(cj, cov_mc)
    assert np.linalg.norm(mu - mean_mc) < 0.2 * np.linalg.norm(mj - mean_mc)  # the UT captures the mean shift
    # a semi-definite input covariance (exact range) still works
    cov0 = np.diag([0.0, 0.01, 0.01])
    m0, c0 = g.unscented_transform(g.spherical_to_cartesian, s, cov0)
    assert np.all(np.isfinite(c0)) and np.all(np.linalg.eigvalsh(c0) > -1e-9)


def test_direction_to_azel() -> None:
    assert g.direction_to_azel(np.array([0.0, 1.0, 0.0])) == pytest.approx((math.pi / 2, 0.0))
    az, el = g.direction_to_azel(np.array([[1.0, 0.0, 1.0], [-1.0, 0.0, 0.0]]))
    np.testing.assert_allclose(az, [0.0, math.pi])
    np.testing.assert_allclose(el, [math.pi / 4, 0.0])


# ---- geodetic ----------------------------------------------------------------------------------

ORIGIN = g.GeodeticOrigin(lat_deg=47.397742, lon_deg=8.545594, alt_m=488.0)


@FAST
@given(st.floats(-5000, 5000), st.floats(-5000, 5000), st.floats(-100, 1000))
def test_geodetic_round_trip(e: float, n: float, u: float) -> None:
    lat, lon, alt = g.enu_to_geodetic(np.array([e, n, u]), ORIGIN)
    np.testing.assert_allclose(g.geodetic_to_enu(lat, lon, alt, ORIGIN), [e, n, u], atol=1e-6)
    ref = pymap3d.enu2geodetic(e, n, u, ORIGIN.lat_deg, ORIGIN.lon_deg, ORIGIN.alt_m)
    np.testing.assert_allclose((lat, lon, alt), ref, atol=1e-9)
    ned = g.geodetic_to_ned(lat, lon, alt, ORIGIN)
    np.testing.assert_allclose(ned, [n, e, -u], atol=1e-6)
    np.testing.assert_allclose(g.ned_to_geodetic(ned, ORIGIN), (lat, lon, alt), atol=1e-9)


@pytest.mark.parametrize("dist", [50.0, 300.0, 1000.0])
@pytest.mark.parametrize("bearing_deg", [0.0, 45.0, 135.0, 270.0])
def test_flat_earth_agrees_at_short_range(dist: float, bearing_deg: float) -> None:
    b = math.radians(bearing_deg)
    enu = np.array([dist * math.cos(b), dist * math.sin(b), 30.0])
    lat, lon, alt = g.enu_to_geodetic(enu, ORIGIN)
    curv = dist * dist / (2 * 6.371e6)
    flat = g.flat_earth_geodetic_to_enu(lat, lon, alt, ORIGIN)
    assert np.linalg.norm(flat[:2] - enu[:2]) <= 2 * curv + 1e-3
    assert flat[2] - enu[2] == pytest.approx(curv, rel=0.05, abs=1e-3)  # curvature drop ignored
    np.testing.assert_allclose(g.flat_earth_enu_to_geodetic(flat, ORIGIN), (lat, lon, alt), atol=1e-10)
    sphere = g.flat_earth_geodetic_to_enu(lat, lon, alt, ORIGIN, radius_m=6.371e6)  # textbook form
    assert np.linalg.norm(sphere[:2] - enu[:2]) < 0.005 * dist
    with pytest.raises(ValueError, match="radius_m"):
        g.flat_earth_geodetic_to_enu(lat, lon, alt, ORIGIN, radius_m=-1.0)


def test_geodetic_vectorised() -> None:
    enu = np.array([[10.0, 20.0, 5.0], [-300.0, 100.0, 50.0]])
    lat, lon, alt = g.enu_to_geodetic(enu, ORIGIN)
    np.testing.assert_allclose(g.geodetic_to_enu(lat, lon, alt, ORIGIN), enu, atol=1e-6)
