"""Render every world from an observer's view with a target drone in frame.

Per world: the full 1080p frame rendered at 960x540 and the target's region rendered at full
resolution (an ROI), enlarged; written to runs/preview_worlds.png.

    .venv/bin/python scripts/preview_worlds.py [--out runs/preview_worlds.png] [--seed 0]
"""

from __future__ import annotations

import argparse
import math
from pathlib import Path

import cv2
import numpy as np

from cuav_env.camera_config import CameraConfig
from cuav_env.drones.catalog import get_spec
from cuav_env.sensors.camera import Camera, CameraPose
from cuav_env.sensors.ground import GroundConfig
from cuav_env.world import World
from cuav_env.worlds import WORLDS

# (observer xyz, target xyz): level, from above, from below, looking at the interesting parts
VIEWS = {
    "flat": ((0.0, 0.0, 30.0), (45.0, 12.0, 27.0)),
    "blocks": ((0.0, 0.0, 22.0), (40.0, 10.0, 22.0)),
    "landscape": ((-20.0, 30.0, 35.0), (30.0, -20.0, 25.0)),
    "citypark": ((-30.0, -20.0, 40.0), (20.0, 15.0, 30.0)),
}


def look_at(eye: np.ndarray, target: np.ndarray) -> CameraPose:
    """A level camera (no roll) at ``eye`` looking at ``target``."""
    fwd = target - eye
    fwd /= np.linalg.norm(fwd)
    right = np.cross(fwd, [0.0, 0.0, 1.0])
    right /= np.linalg.norm(right)
    down = np.cross(fwd, right)
    return CameraPose(eye, np.column_stack([right, down, fwd]))


def render_world(name: str, seed: int, width: int) -> np.ndarray:
    world = World(world=name, seed=seed)
    try:
        obs, tgt = (np.array(v) for v in VIEWS[name])
        if name == "blocks":  # look past the target toward the nearest block
            centres = [0.5 * (np.array(t.lo) + np.array(t.hi)) for t in world.scene.tiles]
            c = min(centres, key=lambda v: float(np.hypot(v[0], v[1])))
            d = c[:2] / np.linalg.norm(c[:2])
            tgt = np.array([obs[0] + 40 * d[0] + 6 * d[1], obs[1] + 40 * d[1] - 6 * d[0], 24.0])
        lift = world.clearance(*obs[:2])
        obs[2] += max(0.0, lift)
        tgt[2] += max(0.0, world.clearance(*tgt[:2]))
        drone = world.add_drone(get_spec("phantom"), position=tuple(tgt))
        drone.reset(tuple(tgt), math.atan2(obs[1] - tgt[1], obs[0] - tgt[0]) + 0.6)
        scene = world.scene
        sky = scene.sky_config()
        camera = Camera(world.client, CameraConfig.preset("sim"), sky=sky, lighting=scene.lighting(sky))
        if world.ground_id is not None:
            camera.ground = (world.ground_id, scene.ground_config or GroundConfig())
        camera.cull = world.visible_for
        aim = tgt + 0.25 * (tgt - obs) + np.array([0.0, 0.0, -4.0])  # target a little above the centre
        pose = look_at(obs, aim)
        h = width * 9 // 16
        full = camera.render(pose, size=(width, h)).rgb
        box, _ = camera.box_of(np.array([tgt + d for d in np.eye(3) * 0.3] + [tgt - d for d in np.eye(3) * 0.3]),
                               pose)
        k = camera.intrinsics
        cx, cy = (0.5 * (box[0] + box[2]), 0.5 * (box[1] + box[3])) if box else (k.cx, k.cy)
        side = 120
        x0 = int(min(max(0, cx - side / 2), k.width - side))
        y0 = int(min(max(0, cy - side / 2), k.height - side))
        crop = camera.render_roi(pose, (x0, y0, x0 + side, y0 + side)).rgb
        crop = cv2.resize(crop, (h, h), interpolation=cv2.INTER_NEAREST)
        s = width / k.width
        cv2.rectangle(full, (int(x0 * s), int(y0 * s)), (int((x0 + side) * s), int((y0 + side) * s)),
                      (255, 60, 40), 1)
        d = float(np.linalg.norm(tgt - obs))
        row = np.concatenate([full, crop], axis=1)
        label = f"{name}: {scene.triangles} triangles, {len(scene.tiles)} tiles, target at {d:.0f} m"
        cv2.putText(row, label, (8, 22), cv2.FONT_HERSHEY_SIMPLEX, 0.6, (255, 255, 255), 1, cv2.LINE_AA)
        return row
    finally:
        world.close()


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--out", default="runs/preview_worlds.png")
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--width", type=int, default=960)
    ap.add_argument("--worlds", nargs="*", default=list(WORLDS), choices=WORLDS)
    args = ap.parse_args()
    rows = [render_world(name, args.seed, args.width) for name in args.worlds]
    out = Path(args.out)
    out.parent.mkdir(parents=True, exist_ok=True)
    cv2.imwrite(str(out), cv2.cvtColor(np.concatenate(rows, axis=0), cv2.COLOR_RGB2BGR))
    print(out)


if __name__ == "__main__":
    main()
