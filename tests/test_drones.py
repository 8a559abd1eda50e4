"""Drone catalog, builder, dynamics and controller: each type flies as specified."""

from __future__ import annotations

import math

import numpy as np
import pybullet as p
import pytest

from cuav_env.drones.catalog import DRONES, TARGET_MODELS, get_spec
from cuav_env.drones.control import CascadedController
from cuav_env.drones.payload import Payload
from cuav_env.world import World

HZ = 240


@pytest.fixture
def world():
    w = World(HZ, control_every=2, outer_every=4)
    yield w
    w.close()


def _fly(world: World, seconds: float) -> None:
    world.step(int(round(seconds * HZ)))


@pytest.mark.parametrize("model", sorted(DRONES))
@pytest.mark.parametrize("payload", ["none", "attached", "hanging"])
def test_every_type_builds_and_hovers(world, model, payload):
    drone = world.add_drone(get_spec(model), Payload(kind=payload), position=(0.0, 0.0, 20.0))
    drone.reset((0.0, 0.0, 20.0), 0.4)
    _fly(world, 10.0)
    state = drone.read_state()
    drift = math.dist(state.position, (0.0, 0.0, 20.0))
    assert drift < 0.1, f"{model}/{payload} drifted {drift:.3f} m in 10 s"
    assert abs(p.getEulerFromQuaternion(state.quaternion)[2] - 0.4) < 0.01  # heading held


@pytest.mark.parametrize("model", sorted(DRONES))
def test_position_hold_recovers_from_a_kick(world, model):
    drone = world.add_drone(get_spec(model), Payload(kind="hanging"), position=(0.0, 0.0, 20.0))
    drone.reset((0.0, 0.0, 20.0), 0.0, velocity=(2.0, -1.0, 0.5))
    drone.command_position(0.0, 0.0, 20.0)
    _fly(world, 10.0)
    assert math.dist(drone.read_state().position, (0.0, 0.0, 20.0)) < 0.1


@pytest.mark.parametrize("model", sorted(DRONES))
def test_velocity_step_response(world, model):
    """90 % of a 5 m/s step within 1.5 s, overshoot at most 20 %."""
    drone = world.add_drone(get_spec(model), position=(0.0, 0.0, 30.0))
    yaw = 0.7
    drone.reset((0.0, 0.0, 30.0), yaw)
    _fly(world, 1.0)
    drone.command_velocity(5.0 * math.cos(yaw), 5.0 * math.sin(yaw), 0.0, 0.0)
    v = []
    for _ in range(4 * HZ):
        world.step(1)
        vel = drone.read_state().velocity
        v.append(vel[0] * math.cos(yaw) + vel[1] * math.sin(yaw))
    v = np.asarray(v)
    t90 = (np.flatnonzero(v >= 4.5)[0] + 1) / HZ
    assert t90 <= 1.5, f"{model}: 90 % reached after {t90:.2f} s"
    assert v.max() <= 6.0, f"{model}: overshoot {100 * (v.max() / 5 - 1):.0f} %"
    assert abs(v[-1] - 5.0) < 0.25  # settles on the set-point


@pytest.mark.parametrize("model", TARGET_MODELS)
@pytest.mark.parametrize("payload", ["attached", "hanging"])
def test_payload_raises_hover_throttle_by_its_mass(world, model, payload):
    free = world.add_drone(get_spec(model), position=(0.0, 0.0, 20.0))
    loaded = world.add_drone(get_spec(model), Payload(kind=payload, mass=0.3), position=(10.0, 0.0, 20.0))
    free.reset((0.0, 0.0, 20.0), 0.0)
    loaded.reset((10.0, 0.0, 20.0), 0.0)
    _fly(world, 3.0)
    spec = get_spec(model)
    assert loaded.throttle > free.throttle
    # hover thrust is weight: the throttle ratio is the mass ratio
    assert loaded.throttle / free.throttle == pytest.approx((spec.mass + 0.3) / spec.mass, rel=0.02)


def test_payload_reduces_agility(world):
    """Same motors, more mass: a loaded Mavic accelerates and climbs more slowly."""
    spec = get_spec("mavic")
    free = world.add_drone(spec, position=(0.0, 0.0, 20.0))
    loaded = world.add_drone(spec, Payload(kind="attached", mass=0.6), position=(0.0, 30.0, 20.0))
    free.reset((0.0, 0.0, 20.0), 0.0)
    loaded.reset((0.0, 30.0, 20.0), 0.0)
    for d in (free, loaded):
        d.command_velocity(0.0, 0.0, spec.max_climb, 0.0)
    _fly(world, 0.6)
    assert loaded.read_state().velocity[2] < 0.9 * free.read_state().velocity[2]


def test_hanging_payload_swings_and_stays_attached(world):
    payload = Payload(kind="hanging", tether_length=0.8, mass=0.3)
    drone = world.add_drone(get_spec("phantom"), payload, position=(0.0, 0.0, 20.0))
    drone.reset((0.0, 0.0, 20.0), 0.0)
    cid, body, link = world.client, drone.body_id, drone.built.payload_link
    p.resetJointStateMultiDof(body, link, targetValue=p.getQuaternionFromEuler((0.35, 0.0, 0.0)),
                              targetVelocity=[0, 0, 0], physicsClientId=cid)
    angles, lengths = [], []
    expected = payload.tether_length + 0.5 * payload.size[2]
    for _ in range(8 * 24):  # 8 s at 24 samples per second
        world.step(HZ // 24)
        joint = p.getJointStateMultiDof(body, link, physicsClientId=cid)[0]
        angles.append(p.getEulerFromQuaternion(joint)[0])
        com = np.array(p.getLinkState(body, link, physicsClientId=cid)[0])
        hook = np.array(p.getLinkState(body, link, physicsClientId=cid)[4])  # joint frame = hook point
        lengths.append(float(np.linalg.norm(com - hook)))
    angles = np.asarray(angles)
    assert angles.max() > 0.1 and angles.min() < -0.1, "the payload should swing through the vertical"
    sign_changes = int(np.sum(np.diff(np.sign(angles)) != 0))
    assert sign_changes >= 6  # several swings in 8 s (period ~ 2 pi sqrt(L/g) ~ 1.9 s)
    assert np.allclose(lengths, expected, atol=0.01), "the tether must keep its length"
    assert math.dist(drone.read_state().position, (0.0, 0.0, 20.0)) < 0.5  # the drone keeps station


def test_mixer_respects_motor_limits():
    spec = get_spec("phantom")
    ctrl = CascadedController(spec, spec.mass)
    w_max = spec.omega_max()
    for thrust, tx, ty, tz in [(1e3, 0, 0, 0), (0, 0, 0, 0), (10, 5, -5, 1), (10, 0, 0, 50), (5, -9, 9, -9)]:
        speeds = ctrl.mix_to_speeds(thrust, tx, ty, tz)
        assert all(0.0 < w <= w_max * (1 + 1e-9) for w in speeds)
    # yaw is sacrificed before roll: a saturated yaw demand keeps the roll differential
    base = ctrl.mix_to_speeds(spec.mass * 9.81, 0.05, 0.0, 0.0)
    with_yaw = ctrl.mix_to_speeds(spec.mass * 9.81, 0.05, 0.0, 100.0)
    roll_diff = lambda w: (w[0] ** 2 + w[1] ** 2) - (w[2] ** 2 + w[3] ** 2)  # noqa: E731
    assert roll_diff(with_yaw) == pytest.approx(roll_diff(base), rel=1e-6)


def test_catalog_matches_published_sizes():
    published = {"phantom": (0.35, 1.38), "inspire": (0.605, 3.44), "mavic": (0.354, 0.907), "fpv": (0.245, 0.795)}
    for name, (diag, mass) in published.items():
        assert get_spec(name).diagonal == pytest.approx(diag)
        assert get_spec(name).mass == pytest.approx(mass)
    assert get_spec("quadrotor").span == pytest.approx(0.70, abs=0.01)  # ~0.70 m wide with propellers
    for spec in DRONES.values():
        assert spec.max_thrust / (spec.mass * 9.81) == pytest.approx(spec.thrust_to_weight)
        assert all(i > 0 for i in spec.inertia)
    with pytest.raises(ValueError, match="phantom5.*choose one of"):
        get_spec("phantom5")


def _view(world: World, model: str, span_px: int) -> tuple[np.ndarray, np.ndarray]:
    """Mask and RGB of ``model`` framed so that its span covers ``span_px`` pixels (image 1.6x wider)."""
    spec = get_spec(model)
    size = int(round(1.6 * span_px))
    drone = world.add_drone(spec, position=(0.0, 0.0, 10.0))
    drone.reset((0.0, 0.0, 10.0), 0.3)
    distance = 4.0
    fov = 2 * math.degrees(math.atan(0.5 * 1.6 * spec.span / distance))
    eye = np.array([0.8, 0.5, 0.3]) / np.linalg.norm([0.8, 0.5, 0.3]) * distance + [0.0, 0.0, 10.0]
    view = p.computeViewMatrix(eye.tolist(), [0, 0, 10.0], [0, 0, 1], physicsClientId=world.client)
    proj = p.computeProjectionMatrixFOV(fov, 1.0, 0.05, 200.0, physicsClientId=world.client)
    _, _, rgb, _, seg = p.getCameraImage(size, size, view, proj, renderer=p.ER_TINY_RENDERER,
                                         physicsClientId=world.client)
    p.removeBody(drone.body_id, physicsClientId=world.client)
    world.drones.remove(drone)
    mask = np.asarray(seg).reshape(size, size) == drone.body_id
    return mask, np.asarray(rgb, dtype=np.uint8).reshape(size, size, 4)[..., :3]


def test_types_look_different_at_200_and_20_px(world):
    """Framed to the same size, the types' silhouettes (200 px) and pixels (20 px) differ."""
    big = {m: _view(world, m, 200) for m in TARGET_MODELS}
    small = {m: _view(world, m, 20) for m in TARGET_MODELS}
    for i, a in enumerate(TARGET_MODELS):
        assert big[a][0].sum() > 2000, f"{a} should fill part of the 200 px view"
        assert small[a][0].sum() > 15, f"{a} should cover pixels at 20 px"
        for b in TARGET_MODELS[i + 1:]:
            ma, mb = big[a][0], big[b][0]
            iou = (ma & mb).sum() / (ma | mb).sum()
            assert iou < 0.8, f"{a} and {b} silhouettes overlap too much at 200 px (IoU {iou:.2f})"
            union = small[a][0] | small[b][0]
            diff = np.abs(small[a][1].astype(int) - small[b][1].astype(int))[union].mean()
            assert diff > 20.0, f"{a} and {b} are indistinguishable at 20 px (mean difference {diff:.1f})"
