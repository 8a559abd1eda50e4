"""Generates an air-to-air dataset: flies short sequences and films the target.

Per sequence (see :mod:`cuav_env.dataset.sampling`) the target is built with its payload and
colour, both drones start at the planned geometry and fly their planned velocities with the
real dynamics (so a hanging payload swings), and every frame the exact target box comes from
the segmentation mask of an ROI render. The saved crop is an ROI of the *full-resolution*
frame (with the sequence's weather and sensor effects), so it holds exactly the pixels a
detector crop of a real 1080p frame would.
"""

from __future__ import annotations

import json
import math
import multiprocessing as mp
import time
from collections.abc import Iterator
from pathlib import Path
from typing import Any

import cv2
import numpy as np
import pybullet as p
from tqdm import tqdm

from cuav_env.dataset.config import DatasetConfig
from cuav_env.dataset.manifest import ManifestWriter, done_sequences, mark_empty
from cuav_env.dataset.payload_pixels import visible_payload_pixels
from cuav_env.dataset.sampling import SequencePlan, plan_sequence
from cuav_env.drones.catalog import get_spec
from cuav_env.drones.drone import Drone
from cuav_env.drones.payload import Payload
from cuav_env.envs.conditions import draw_conditions
from cuav_env.sensors.camera import Camera, CameraPose
from cuav_env.truth import Truth, compute_truth
from cuav_env.world import World

INFO_FILE = "dataset.json"
SUBSTEPS = 8  # 240 Hz physics, 30 fps


def crop_region(box: tuple[float, float, float, float], margin: float, min_side: int, width: int, height: int
                ) -> tuple[int, int, int, int]:
    """A square region around ``box``: side = box side x (1 + 2 margin), at least
    ``min_side``, shifted (not shrunk) to stay inside the frame."""
    x0, y0, x1, y1 = box
    side = int(math.ceil(max(min_side, (1.0 + 2.0 * margin) * max(x1 - x0, y1 - y0))))
    side = min(side, width, height)
    cx, cy = 0.5 * (x0 + x1), 0.5 * (y0 + y1)
    rx0 = int(min(max(0, round(cx - side / 2)), width - side))
    ry0 = int(min(max(0, round(cy - side / 2)), height - side))
    return rx0, ry0, rx0 + side, ry0 + side


class DatasetGenerator:
    """Writes ``cfg`` into ``out``; resumable (sequences already in the manifest are skipped)."""

    def __init__(self, cfg: DatasetConfig, out: Path):
        self.cfg = cfg
        self.out = Path(out)
        self._worlds: dict[str, tuple[World, Drone]] = {}
        self._target: tuple[World, Drone] | None = None

    def _check_resume(self) -> dict[str, Any] | None:
        """ValueError when the folder was written with other options; else its last run's record (or None)."""
        info = self.out / INFO_FILE
        if not info.is_file():
            return None
        written = json.loads(info.read_text())
        previous = written.get("config")
        # an option added since that folder was written counts at its default
        defaults = json.loads(json.dumps(DatasetConfig().to_dict()))
        if previous is not None and {**defaults, **previous} != json.loads(json.dumps(self.cfg.to_dict())):
            raise ValueError(f"dataset: {str(self.out)!r} was generated with a different configuration; "
                             "use a new --out folder or the same options")
        return written.get("last_run")

    def _world(self, name: str) -> tuple[World, Drone]:
        if name not in self._worlds:
            world = World(240.0, control_every=2, outer_every=4, world=name)
            observer = world.add_drone(get_spec("observer"), position=(0.0, 0.0, 30.0))
            self._worlds[name] = (world, observer)
        return self._worlds[name]

    def _build_target(self, world: World, plan: SequencePlan) -> Drone:
        if self._target is not None:  # one target at a time: remove the previous one
            old_world, old = self._target
            p.removeBody(old.body_id, physicsClientId=old_world.client)
            old_world.drones.remove(old)
        payload = Payload(kind=plan.payload, color=plan.color)
        target = world.add_drone(get_spec(plan.model), payload, position=plan.target_position)
        self._target = (world, target)
        return target

    def run(self, progress: bool = True, workers: int = 1) -> dict[str, Any]:
        """Generate every missing sequence; returns (and writes to dataset.json) a summary.

        ``workers`` > 1 renders sequences in that many processes; a sequence depends only on
        (seed, index), and rows are written in sequence order, so the folder is the same as with one."""
        if not isinstance(workers, int) or isinstance(workers, bool) or workers < 1:
            raise ValueError(f"workers: {workers!r} is not allowed; expected an integer >= 1")
        cfg = self.cfg
        self.out.mkdir(parents=True, exist_ok=True)
        (self.out / "crops").mkdir(exist_ok=True)
        if cfg.full_frames:
            (self.out / "frames").mkdir(exist_ok=True)
        before = self._check_resume()
        info_file = self.out / INFO_FILE
        # the configuration goes in first, so that an interrupted run is resumed only with the same options
        info_file.write_text(json.dumps({"config": self.cfg.to_dict(), "last_run": before}, indent=2))
        done = done_sequences(self.out)
        todo = [i for i in range(cfg.sequences) if i not in done]
        writer = ManifestWriter(self.out)
        t0 = time.perf_counter()
        frames = skipped = 0
        bar = tqdm(total=len(todo), desc="dataset", unit="seq", disable=not progress)
        try:
            for index, (rows, missed) in self._results(todo, workers):
                if rows:
                    writer.write(rows)
                else:
                    mark_empty(self.out, index)
                frames += len(rows)
                skipped += missed
                bar.update(1)
                bar.set_postfix(frames=frames, skipped=skipped)
        finally:
            bar.close()
            writer.close()
            self.close()
        elapsed = time.perf_counter() - t0
        summary = {"sequences_total": cfg.sequences, "sequences_done_before": len(done),
                   "sequences_generated": len(todo), "frames_written": frames, "frames_not_visible": skipped,
                   "seconds": elapsed, "frames_per_second": frames / elapsed if elapsed > 0 else None,
                   "workers": workers}
        # a run with nothing left to do keeps the record of the run that wrote the folder
        last_run = summary if todo or before is None else before
        info_file.write_text(json.dumps({"config": self.cfg.to_dict(), "last_run": last_run}, indent=2))
        return summary

    def close(self) -> None:
        """Disconnect the worlds this generator built."""
        for world, _ in self._worlds.values():
            world.close()
        self._worlds.clear()
        self._target = None

    def _results(self, todo: list[int], workers: int) -> Iterator[tuple[int, tuple[list[dict[str, Any]], int]]]:
        """(index, (rows, frames not visible)) for each sequence of ``todo``, in that order."""
        if workers == 1 or len(todo) < 2:
            for index in todo:
                yield index, self._sequence(plan_sequence(self.cfg, index))
            return
        # spawn, not fork: each worker starts its own pybullet clients (a forked client is not safe)
        ctx = mp.get_context("spawn")
        with ctx.Pool(min(workers, len(todo)), initializer=_worker_start, initargs=(self.cfg, str(self.out))
                      ) as pool:
            yield from zip(todo, pool.imap(_worker_sequence, todo, chunksize=1), strict=True)

    def _sequence(self, plan: SequencePlan) -> tuple[list[dict[str, Any]], int]:
        cfg = self.cfg
        world, observer = self._world(plan.world)
        target = self._build_target(world, plan)
        camera = Camera(world.client, cfg.camera.replace(tilt_deg=max(-90.0, min(90.0, plan.tilt_deg)),
                                                         mount=plan.mount))
        world.attach(camera)
        conditions = draw_conditions((plan.weather,), cfg.sensor, np.random.default_rng(plan.rng_seed))
        camera.sky, camera.lighting = conditions.sky, conditions.lighting
        # the plan assumes flat ground: lift both drones together above whatever stands under them,
        # which keeps the planned line of sight (and so the view class and image position)
        obs_p, tgt_p = np.asarray(plan.observer_position), np.asarray(plan.target_position)
        lift = max(world.clearance(obs_p[0], obs_p[1]), world.clearance(tgt_p[0], tgt_p[1]))
        obs_p, tgt_p = obs_p + (0.0, 0.0, lift), tgt_p + (0.0, 0.0, lift)
        observer.reset(tuple(obs_p), plan.observer_yaw, velocity=plan.observer_velocity, roll=plan.observer_roll,
                       pitch=plan.observer_pitch)
        observer.command_velocity(*plan.observer_velocity, 0.0)
        target.reset(tuple(tgt_p), plan.target_yaw, velocity=plan.target_velocity, swing=plan.swing)
        target.command_velocity(*plan.target_velocity, 0.0)
        rows, missed = [], 0
        for frame in range(cfg.sequence_length):
            if frame:
                world.step(SUBSTEPS)
            obs_state, tgt_state = observer.read_state(), target.read_state()
            pose = camera.pose(obs_state.position, obs_state.quaternion)
            truth = compute_truth(frame / 30.0, camera, pose, obs_state, target, tgt_state, exact=True,
                                  hide=world.hidden)
            if truth.box is None:
                missed += 1
                continue
            payload_px = visible_payload_pixels(camera, pose, truth.box, target.built)
            rows.append(self._write_sample(plan, frame, camera, pose, truth, conditions.effects(frame), payload_px))
        return rows, missed

    def _write_sample(self, plan: SequencePlan, frame: int, camera: Camera, pose: CameraPose, truth: Truth,
                      effects: Any, payload_px: int) -> dict[str, Any]:
        cfg = self.cfg
        k = camera.intrinsics
        roi = crop_region(truth.box, cfg.crop_margin, cfg.min_crop_px, k.width, k.height)
        crop = camera.render_roi(pose, roi, effects=effects).rgb
        sample_id = f"s{plan.index:06d}_f{frame:03d}"
        crop_file = f"crops/{sample_id}.png"
        cv2.imwrite(str(self.out / crop_file), cv2.cvtColor(crop, cv2.COLOR_RGB2BGR), [cv2.IMWRITE_PNG_COMPRESSION, 1])
        frame_file = ""
        if cfg.full_frames:
            size = None
            if cfg.full_frame_width is not None:
                size = (cfg.full_frame_width, round(cfg.full_frame_width * k.height / k.width))
            full = camera.render(pose, size=size, effects=effects).rgb
            frame_file = f"frames/{sample_id}.jpg"
            cv2.imwrite(str(self.out / frame_file), cv2.cvtColor(full, cv2.COLOR_RGB2BGR),
                        [cv2.IMWRITE_JPEG_QUALITY, 95])
        rpy = p.getEulerFromQuaternion(truth.observer.quaternion)
        x0, y0, x1, y1 = truth.box
        return {
            "sample_id": sample_id, "sequence": plan.index, "frame": frame, "crop_file": crop_file,
            "frame_file": frame_file, "model": plan.model, "payload": plan.payload, "loaded": int(plan.loaded),
            "payload_color": plan.color_name if plan.loaded else "", "world": plan.world, "weather": plan.weather,
            "view": plan.view, "mount": plan.mount, "box_x0": x0, "box_y0": y0, "box_x1": x1, "box_y1": y1,
            "crop_x0": roi[0], "crop_y0": roi[1], "crop_x1": roi[2], "crop_y1": roi[3],
            "visible_pixels": truth.visible_pixels, "visible_fraction": truth.visible_fraction,
            "truncated": int(truth.truncated), "occluded": int(truth.occluded), "payload_visible_pixels": payload_px,
            "cam_x": float(pose.position[0]), "cam_y": float(pose.position[1]), "cam_z": float(pose.position[2]),
            "tgt_x": truth.target.position[0], "tgt_y": truth.target.position[1], "tgt_z": truth.target.position[2],
            "distance_m": truth.distance, "azimuth_deg": math.degrees(truth.azimuth),
            "elevation_deg": math.degrees(truth.elevation), "observer_roll_deg": math.degrees(rpy[0]),
            "observer_pitch_deg": math.degrees(rpy[1]), "observer_yaw_deg": math.degrees(rpy[2]),
            "image_width": k.width, "image_height": k.height, "hfov_deg": camera.config.hfov_deg, "fx": k.fx,
            "seed": cfg.seed,
        }


_WORKER: DatasetGenerator | None = None  # one generator per worker process (its worlds are cached)


def _worker_start(cfg: DatasetConfig, out: str) -> None:
    global _WORKER
    _WORKER = DatasetGenerator(cfg, Path(out))


def _worker_sequence(index: int) -> tuple[list[dict[str, Any]], int]:
    assert _WORKER is not None
    return _WORKER._sequence(plan_sequence(_WORKER.cfg, index))


def generate(cfg: DatasetConfig, out: Path, progress: bool = True, workers: int = 1) -> dict[str, Any]:
    """Generate (or finish) the dataset ``cfg`` in ``out``, in ``workers`` processes."""
    return DatasetGenerator(cfg, out).run(progress, workers)
