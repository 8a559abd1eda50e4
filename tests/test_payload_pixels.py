"""Visible payload pixels: the payload's own first-surface pixels, 0 where the body hides it."""

from __future__ import annotations

import numpy as np
import pybullet as p
import pytest

from cuav_env.camera_config import CameraConfig
from cuav_env.dataset.payload_pixels import payload_box_in_world, visible_payload_pixels
from cuav_env.drones.builder import build_drone
from cuav_env.drones.catalog import get_spec
from cuav_env.drones.payload import Payload
from cuav_env.sensors.camera import Camera, CameraPose

TARGET = np.array([0.0, 0.0, 20.0])


@pytest.fixture(scope="module")
def client():
    cid = p.connect(p.DIRECT)
    yield cid
    p.disconnect(cid)


def _look_at(eye, target, up_hint=(0.0, 0.0, 1.0)) -> CameraPose:
    """Camera at ``eye`` looking at ``target``: columns x right, y down, z forward."""
    z = np.asarray(target, float) - np.asarray(eye, float)
    z /= np.linalg.norm(z)
    up = np.asarray(up_hint, float)
    if abs(z @ up) > 0.99:
        up = np.array([0.0, 1.0, 0.0])
    x = np.cross(z, up)
    x /= np.linalg.norm(x)
    return CameraPose(np.asarray(eye, float), np.stack([x, np.cross(z, x), z], axis=1))


def _count(client, camera, built, eye) -> tuple[int, int]:
    """(visible payload pixels, target pixels) seen from ``eye``."""
    pose = _look_at(eye, TARGET)
    k = camera.intrinsics
    box = (0.0, 0.0, float(k.width), float(k.height))
    seg, _ = camera.ids_and_depth(pose, (0, 0, k.width, k.height))
    return visible_payload_pixels(camera, pose, box, built), int((seg == built.body_id).sum())


def test_attached_box_is_seen_from_the_side_and_below_and_hidden_from_above(client):
    camera = Camera(client, CameraConfig(width=320, height=240, hfov_deg=20.0))
    built = build_drone(client, get_spec("phantom"), Payload("attached"), position=tuple(TARGET))
    try:
        side, side_all = _count(client, camera, built, TARGET + (6.0, 0.0, 0.0))
        below, _ = _count(client, camera, built, TARGET + (0.3, 0.2, -6.0))
        above, above_all = _count(client, camera, built, TARGET + (0.3, 0.2, 6.0))
        # from the side: about the box's 9 x 15 cm face at f / d px per m
        f = camera.intrinsics.fx
        face = 0.09 * 0.15 * (f / 6.0) ** 2
        assert 0.6 * face < side < 1.3 * face < side_all
        assert below > 0.6 * 0.078 * 0.09 * (f / 6.0) ** 2
        assert above_all > 0 and above <= 0.02 * above_all  # under the body: hidden
    finally:
        p.removeBody(built.body_id, physicsClientId=client)


def test_no_payload_counts_zero_and_a_hanging_box_is_found_on_its_link(client):
    camera = Camera(client, CameraConfig(width=320, height=240, hfov_deg=20.0))
    none = build_drone(client, get_spec("mavic"), Payload("none"), position=tuple(TARGET))
    assert payload_box_in_world(client, none) is None
    assert _count(client, camera, none, TARGET + (6.0, 0.0, 0.0))[0] == 0
    p.removeBody(none.body_id, physicsClientId=client)
    hanging = build_drone(client, get_spec("quadrotor"), Payload("hanging"), position=tuple(TARGET))
    try:
        centre, _, size = payload_box_in_world(client, hanging)
        assert centre[2] < TARGET[2] - 0.6 and np.allclose(size, Payload().size)
        seen, _ = _count(client, camera, hanging, TARGET + (6.0, 0.0, -0.6))
        assert seen > 0.6 * 0.09 * 0.15 * (camera.intrinsics.fx / 6.0) ** 2
    finally:
        p.removeBody(hanging.body_id, physicsClientId=client)
