"""How many pixels of the target's payload the camera actually sees.

The box width says how big the drone images, not whether its payload can be seen: an attached
box under the body is hidden from above, and at 80 m a 15 cm box is 2 px wide. This counts the
pixels whose first surface is the payload, so the classifier's accuracy can be reported against
what the image holds (``payload_visible_pixels`` in the manifest).

Method: render the target's region once (ids and z-depth, one sample per pixel centre), back-
project every pixel of the target body to 3D, and keep those inside the payload box (in its own
link's frame, with a small tolerance for the depth buffer's precision). No second texture and no
change to the rendered images.
"""

from __future__ import annotations

import numpy as np
import pybullet as p

from cuav_env.drones.builder import BuiltDrone
from cuav_env.sensors.camera import Camera, CameraPose

# the depth buffer resolves ~6 mm at 100 m with the default near plane (0.5 m); the box is 7.8-15 cm
SURFACE_TOLERANCE_M = 0.012


def payload_box_in_world(client: int, built: BuiltDrone) -> tuple[np.ndarray, np.ndarray, np.ndarray] | None:
    """The payload box's centre (world, m), rotation (box-to-world) and size; None without a payload."""
    if built.payload_box is None:
        return None
    link, centre, size = built.payload_box
    if link < 0:
        pos, quat = p.getBasePositionAndOrientation(built.body_id, physicsClientId=client)
    else:
        state = p.getLinkState(built.body_id, link, computeForwardKinematics=True, physicsClientId=client)
        pos, quat = state[4], state[5]  # the link frame, where its visual shapes are placed
    rot = np.asarray(p.getMatrixFromQuaternion(quat), dtype=float).reshape(3, 3)
    return np.asarray(pos, dtype=float) + rot @ np.asarray(centre, dtype=float), rot, np.asarray(size, dtype=float)


def visible_payload_pixels(camera: Camera, pose: CameraPose, box: tuple[float, float, float, float],
                           built: BuiltDrone, margin: int = 2,
                           tolerance_m: float = SURFACE_TOLERANCE_M) -> int:
    """Pixels of the full-resolution image where the payload of ``built`` is the first surface,
    counted in the region ``box`` (the target's box, pixel edges) plus ``margin``; 0 when the
    drone carries none or it is hidden (behind the body or another object)."""
    geometry = payload_box_in_world(camera.client, built)
    if geometry is None:
        return 0
    region = camera.region_around(box, margin)
    if region is None:
        return 0
    seg, depth = camera.ids_and_depth(pose, region)
    rows, cols = np.nonzero(seg == built.body_id)
    if rows.size == 0:
        return 0
    x0, y0 = region[:2]  # the pixel centres' 3D points: rays scaled by the z-depth
    in_camera = camera.intrinsics.ray(x0 + cols + 0.5, y0 + rows + 0.5) * depth[rows, cols, None].astype(float)
    centre, rot, size = geometry
    in_box = (pose.position + in_camera @ pose.rotation.T - centre) @ rot  # world -> the box's own axes
    return int(np.all(np.abs(in_box) <= 0.5 * size + tolerance_m, axis=1).sum())
