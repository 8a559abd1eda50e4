"""ROI and full-frame render cost per world, with and without frustum culling.

For every world: an observer at several positions looks at a target drone 30, 60 and 100 m
away (from above, level and from below); per view it renders a 31x21 and a 64x48 region of
interest around the target (1080p camera, 82 deg) and a 640x360 full frame, each with and
without culling, and reports the median milliseconds:

- ``tr_*``: the TinyRenderer call alone at native resolution (what culling acts on), the
  culling work included; ``*_first_after_full``: the first ROI after a full frame (many flips);
- ``tr_*_floor``: the same with every world tile hidden (what the target drone, the ground
  plane and the bodies' bookkeeping cost by themselves);
- ``cull_python_*``: the culling work alone (frustum, box tests, flips);
- ``camera_*``: the camera's whole ROI path (its supersampling, sky, ground shading).

    .venv/bin/python scripts/bench_roi_cost.py --json runs/roi_cost.json [--repeats 5]
"""

from __future__ import annotations

import argparse
import json
import math
import platform
import time
from functools import partial
from pathlib import Path

import numpy as np

from cuav_env.camera_config import CameraConfig
from cuav_env.drones.catalog import get_spec
from cuav_env.sensors.camera import Camera, CameraPose
from cuav_env.sensors.ground import GroundConfig
from cuav_env.world import World
from cuav_env.worlds import WORLDS

OBSERVERS = ((0.0, 0.0, 30.0, 0.0), (60.0, -40.0, 45.0, 100.0), (-80.0, 50.0, 25.0, 210.0), (30.0, 90.0, 60.0, 300.0))
DISTANCES = (30.0, 60.0, 100.0)
ELEVATIONS_DEG = (-15.0, 0.0, 10.0)  # target seen from above, level, from below
ROIS = {"roi31x21": (31, 21), "roi64x48": (64, 48)}
FULL = (640, 360)


def look_at(eye: np.ndarray, target: np.ndarray) -> CameraPose:
    fwd = (target - eye) / np.linalg.norm(target - eye)
    right = np.cross(fwd, [0.0, 0.0, 1.0])
    right /= np.linalg.norm(right)
    return CameraPose(eye, np.column_stack([right, np.cross(fwd, right), fwd]))


def _median_ms(fn, repeats: int) -> tuple[float, float]:
    times = []
    for _ in range(repeats):
        t = time.perf_counter()
        fn()
        times.append(time.perf_counter() - t)
    return 1e3 * float(np.median(times)), 1e3 * float(np.max(times))


def views(world: World) -> list[tuple[np.ndarray, np.ndarray, float]]:
    """(observer, target, distance) triples, lifted above whatever stands under them."""
    out = []
    for ox, oy, alt, az in OBSERVERS:
        eye = np.array([ox, oy, world.clearance(ox, oy) + alt])
        for d in DISTANCES:
            for el in ELEVATIONS_DEG:
                a, e = math.radians(az), math.radians(el)
                tgt = eye + d * np.array([math.cos(a) * math.cos(e), math.sin(a) * math.cos(e), math.sin(e)])
                tgt[2] = max(tgt[2], world.clearance(tgt[0], tgt[1]) + 3.0)
                out.append((eye, tgt, d))
    return out


def _enter(world: World, pose: CameraPose, roi: tuple, k: object, near: float, far: float) -> None:
    with world.visible_for(pose, roi, k, near, far):
        pass


def _measure_view(world: World, camera: Camera, pose: CameraPose, repeats: int, rows: dict, cold: dict,
                  hidden: list) -> None:
    """Full frame, then each ROI around the image centre (where the target is), both ways."""
    k = camera.intrinsics
    for cull in (False, True):
        camera.cull = world.visible_for if cull else None
        world.show_all()
        tag = "cull" if cull else "nocull"
        ms, _ = _median_ms(partial(camera.render, pose, size=FULL), 1)
        rows.setdefault(f"full640x360_{tag}", []).append(ms)
        for key, (w, h) in ROIS.items():
            x0, y0 = int(k.cx - w / 2), int(k.cy - h / 2)
            roi = (x0, y0, x0 + w, y0 + h)
            raw = partial(camera._raw, pose, roi, (w, h))
            _, first = _median_ms(raw, 1)  # right after the full frame: many tiles flip
            cold.setdefault(f"tr_{key}_{tag}", []).append(first)
            rows.setdefault(f"tr_{key}_{tag}", []).append(_median_ms(raw, repeats)[0])
            if cull:
                if key == "roi31x21":
                    hidden.append(world.scene.hidden_count)
                near, far = camera.config.near, camera.config.far
                rows.setdefault(f"cull_python_{key}", []).append(
                    _median_ms(partial(_enter, world, pose, roi, k, near, far), repeats)[0])
                with world.scene.held_hidden([t.body for t in world.scene.tiles]):  # the drone and ground only
                    rows.setdefault(f"tr_{key}_floor", []).append(_median_ms(raw, repeats)[0])
            rows.setdefault(f"camera_{key}_{tag}", []).append(_median_ms(partial(camera.render_roi, pose, roi),
                                                                         repeats)[0])


def measure(name: str, repeats: int, seed: int) -> dict:
    t0 = time.perf_counter()
    world = World(world=name, seed=seed)
    build_s = time.perf_counter() - t0
    scene = world.scene
    drone = world.add_drone(get_spec("phantom"))
    sky = scene.sky_config()
    camera = Camera(world.client, CameraConfig.preset("sim"), sky=sky, lighting=scene.lighting(sky))
    if world.ground_id is not None:
        camera.ground = (world.ground_id, scene.ground_config or GroundConfig())
    rows: dict[str, list[float]] = {}
    cold: dict[str, list[float]] = {}
    hidden: list[int] = []
    for eye, tgt, _ in views(world):
        drone.reset(tuple(tgt), 0.3)
        _measure_view(world, camera, look_at(eye, tgt), repeats, rows, cold, hidden)
    world.close()
    result = {"build_s": round(build_s, 2), "triangles": scene.triangles,
              "triangles_by_kind": scene.triangles_by_kind(), "tiles": len(scene.tiles), "views": len(hidden),
              "mean_tiles_hidden_roi": round(float(np.mean(hidden)), 1)}
    for key, vals in sorted(rows.items()):
        result[f"{key}_ms_median"] = round(float(np.median(vals)), 3)
        result[f"{key}_ms_p90"] = round(float(np.percentile(vals, 90)), 3)
    for key, vals in sorted(cold.items()):
        result[f"{key}_first_after_full_ms_median"] = round(float(np.median(vals)), 3)
    return result


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--json", default="runs/roi_cost.json", help="output file")
    ap.add_argument("--repeats", type=int, default=5, help="renders per measurement (median)")
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--worlds", nargs="*", default=list(WORLDS), choices=WORLDS)
    args = ap.parse_args()
    if args.repeats < 1:
        raise ValueError(f"--repeats: {args.repeats!r} is not allowed; need >= 1")
    report = {"machine": platform.processor() or platform.machine(), "python": platform.python_version(),
              "camera": "1920x1080, hfov 82 deg", "distances_m": DISTANCES, "elevations_deg": ELEVATIONS_DEG,
              "observers": len(OBSERVERS), "worlds": {}}
    for name in args.worlds:
        report["worlds"][name] = measure(name, args.repeats, args.seed)
        print(name, json.dumps(report["worlds"][name]))
    out = Path(args.json)
    out.parent.mkdir(parents=True, exist_ok=True)
    out.write_text(json.dumps(report, indent=2))
    print(out)


if __name__ == "__main__":
    main()
