"""Episode recording: per-step truth to CSV, frames to MP4, a summary of closed-loop metrics.

Dataset writers (crops, YOLO/COCO labels, the published annotation line) arrive with the
dataset generator.
"""

from __future__ import annotations

import csv
import json
import math
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import gymnasium as gym
import numpy as np

from cuav_env.estimation import OTHER_TARGET_ID0, TARGET_ID

EPISODE_COLUMNS = ("t", "obs_x", "obs_y", "obs_z", "tgt_x", "tgt_y", "tgt_z", "distance", "azimuth_deg",
                   "elevation_deg", "in_view", "box_x0", "box_y0", "box_x1", "box_y1", "reward",
                   "est_has_track", "est_x", "est_y", "est_z", "est_payload_prob", "est_in_view", "est_truth_id",
                   "est_nees")
"""Per-step columns; ``est_in_view`` is the estimate's ``in_view``: the estimated target's track took a camera
detection of the step's frame (no estimate: 0; the oracle: the target in the image); ``est_truth_id`` is what
the estimate's track mostly followed lately (``Estimate.truth_id``: 1 the target, 2.. another intruder, -1
clutter; nan: no track); ``est_nees`` is the belief's position NEES, eᵀ P⁻¹ e with e the 3D error and P the
belief's 3x3 position covariance (nan: no track, no covariance (the oracle) or P not positive definite)."""

CHI2_3_95 = 7.8147
"""The 95th percentile of χ²(3): a consistent 3D position belief's NEES stays below it on 95 % of the steps
(and its mean is 3, its median 2.37)."""

CAMERA_LOCK = (5, 7)
"""(M, N): the camera has locked on when the estimate's track took a camera detection in M of the last N steps
(the tracker's own confirmation numbers), the acquisition figure's end. Steps, not frames: with the camera
at the control rate (the default) they are the same."""


PAYLOAD_DECISION = 0.9
"""Belief (either way) at which an episode's payload decision is taken for its figures."""


@dataclass
class EpisodeLog:
    """Per-step rows of one episode (truth side), in memory."""

    rows: list[tuple[float, ...]] = field(default_factory=list)
    crash: str | None = None
    loaded: bool | None = None  # the target's true payload label (from info["truth"])
    other_paths: list[list[tuple[float, float, float]]] = field(default_factory=list)  # per other intruder

    def add(self, info: dict[str, Any], reward: float) -> None:
        tr = info["truth"]
        est = info.get("estimate") or {}
        box = tr["box"] or (math.nan, math.nan, math.nan, math.nan)
        pos = est.get("position") or (math.nan, math.nan, math.nan)
        self.rows.append((tr["t"], *tr["observer_position"], *tr["target_position"], tr["distance"],
                          tr["azimuth_deg"], tr["elevation_deg"], float(tr["in_view"]), *box, reward,
                          float(bool(est.get("has_track"))), *pos, float(est.get("payload_prob", math.nan)),
                          float(bool(est.get("in_view"))), _or_nan(est.get("truth_id")),
                          position_nees(pos, tr["target_position"], est.get("covariance"))))
        for k, other in enumerate(info.get("other_targets") or ()):
            if k == len(self.other_paths):
                self.other_paths.append([])
            self.other_paths[k].append(tuple(other["target_position"]))
        if info.get("crash"):
            self.crash = info["crash"]
        if "loaded" in tr:
            self.loaded = bool(tr["loaded"])

    def array(self) -> np.ndarray:
        return np.asarray(self.rows, dtype=float).reshape(-1, len(EPISODE_COLUMNS))

    def column(self, name: str) -> np.ndarray:
        return self.array()[:, EPISODE_COLUMNS.index(name)]

    def write_csv(self, path: Path) -> None:
        with open(path, "w", newline="") as fh:
            w = csv.writer(fh)
            w.writerow(EPISODE_COLUMNS)
            for row in self.rows:
                w.writerow([f"{v:.4f}" if isinstance(v, float) else v for v in row])

    def metrics(self, standoff: tuple[float, float], image_size: tuple[int, int]) -> dict[str, Any]:
        """Closed-loop figures of one episode."""
        a = self.array()
        if len(a) == 0:
            raise ValueError("episode: no steps recorded")
        d = a[:, EPISODE_COLUMNS.index("distance")]
        in_view = a[:, EPISODE_COLUMNS.index("in_view")] > 0.5
        bx = a[:, EPISODE_COLUMNS.index("box_x0"):EPISODE_COLUMNS.index("box_y1") + 1]
        centre = np.stack([(bx[:, 0] + bx[:, 2]) / 2 - image_size[0] / 2,
                           (bx[:, 1] + bx[:, 3]) / 2 - image_size[1] / 2], axis=1)
        seen = bool(in_view.any())  # never in view: the image figures are None
        centre_err = np.linalg.norm(centre[in_view], axis=1) if seen else None
        widths = (bx[:, 2] - bx[:, 0])[in_view] if seen else None
        t = a[:, 0]
        return {
            "steps": int(len(a)),
            "duration_s": float(t[-1] - t[0]) if len(t) > 1 else 0.0,
            "crash": self.crash,
            "in_view_fraction": float(in_view.mean()),
            "range_m": {"mean": float(d.mean()), "median": float(np.median(d)), "min": float(d.min()),
                        "max": float(d.max())},
            "standoff_band_m": list(standoff),
            "in_standoff_fraction": float(((d >= standoff[0]) & (d <= standoff[1])).mean()),
            "centring_error_px": {"mean": float(np.mean(centre_err)) if seen else None,
                                  "p95": float(np.percentile(centre_err, 95)) if seen else None},
            "box_width_px": {"mean": float(np.mean(widths)) if seen else None,
                             "min": float(np.min(widths)) if seen else None},
            "total_reward": float(a[:, EPISODE_COLUMNS.index("reward")].sum()),
            **self._estimate_metrics(a),
            **self._payload_metrics(a),
            **self._acquisition_metrics(a, standoff),
        }

    @staticmethod
    def _acquisition_metrics(a: np.ndarray, standoff: tuple[float, float]) -> dict[str, Any]:
        """Seconds from the first recorded step (a condition met there counts 0 s) to the target's first step
        in the image, the first track of any kind (a radar cue counts), the camera's lock
        (:data:`CAMERA_LOCK`) and the first step inside the stand-off band (None: never)."""
        col = EPISODE_COLUMNS.index
        d = a[:, col("distance")]
        first = {"time_to_first_view_s": a[:, col("in_view")] > 0.5,
                 "time_to_track_s": a[:, col("est_has_track")] > 0.5,
                 "time_to_camera_lock_s": _camera_locked(a),
                 "time_to_standoff_s": (d >= standoff[0]) & (d <= standoff[1])}
        return {name: float(a[int(np.argmax(hit)), 0] - a[0, 0]) if hit.any() else None
                for name, hit in first.items()}

    def _payload_metrics(self, a: np.ndarray) -> dict[str, Any]:
        """How the payload belief decided: the fraction of tracked steps it was on the right side of
        0.5, and the first time it reached ``PAYLOAD_DECISION`` confidence either way (None: never)
        and whether that decision was right (None without the true label or without a decision)."""
        col = EPISODE_COLUMNS.index
        prob = a[:, col("est_payload_prob")]
        has = (a[:, col("est_has_track")] > 0.5) & np.isfinite(prob)
        out: dict[str, Any] = {"payload_right_fraction": None, "payload_decision_s": None,
                               "payload_decision_right": None}
        if self.loaded is None or not has.any():
            return out
        right = prob > 0.5 if self.loaded else prob < 0.5
        out["payload_right_fraction"] = float(right[has].mean())
        sure = has & (np.maximum(prob, 1.0 - prob) >= PAYLOAD_DECISION)
        if sure.any():
            k = int(np.argmax(sure))
            out["payload_decision_s"] = float(a[k, 0] - a[0, 0])
            out["payload_decision_right"] = float(right[k])
        return out

    @staticmethod
    def _estimate_metrics(a: np.ndarray) -> dict[str, Any]:
        """How well the observer's belief matched the truth (meaningful outside oracle mode)."""
        col = EPISODE_COLUMNS.index
        has = a[:, col("est_has_track")] > 0.5
        out: dict[str, Any] = {"track_fraction": float(has.mean())}
        if has.any():
            est = a[has][:, col("est_x"):col("est_z") + 1]
            true = a[has][:, col("tgt_x"):col("tgt_z") + 1]
            err = np.linalg.norm(est - true, axis=1)
            out["position_error_m"] = {"rmse": float(np.sqrt(np.mean(err**2))), "median": float(np.median(err))}
            obs = a[has][:, col("obs_x"):col("obs_z") + 1]
            range_err = np.linalg.norm(est - obs, axis=1) - np.linalg.norm(true - obs, axis=1)
            out["range_error_m"] = {"bias": float(range_err.mean()), "std": float(range_err.std()),
                                    "rmse": float(np.sqrt(np.mean(range_err**2)))}
            out["position_nees"] = nees_summary(a[has][:, col("est_nees")])
            prob = a[:, col("est_payload_prob")]
            out["final_payload_prob"] = float(prob[-1]) if np.isfinite(prob[-1]) else None
        out.update(_followed(a, has))
        # the cue the observer flies to before its own camera has the target: radar (and ground camera) only
        locked = _camera_locked(a)
        cue = has & (np.cumsum(locked) == 0)
        out["cue_position_error_m"] = None
        if cue.any():
            err = np.linalg.norm(a[cue][:, col("est_x"):col("est_z") + 1] - a[cue][:, col("tgt_x"):col("tgt_z") + 1],
                                 axis=1)
            out["cue_position_error_m"] = {"rmse": float(np.sqrt(np.mean(err**2))), "median": float(np.median(err)),
                                           "steps": int(cue.sum())}
        return out


def position_nees(estimate: Any, truth: Any, covariance: Any) -> float:
    """eᵀ P⁻¹ e of a 3D position belief (e = estimate - truth, P the top-left 3x3 of ``covariance``); nan
    without a covariance or where P is not positive definite."""
    if covariance is None:
        return math.nan
    P = np.asarray(covariance, dtype=float)[:3, :3]
    e = np.asarray(estimate, dtype=float) - np.asarray(truth, dtype=float)
    try:
        L = np.linalg.cholesky(P)
    except np.linalg.LinAlgError:
        return math.nan
    z = np.linalg.solve(L, e)
    return float(z @ z)


def nees_summary(nees: np.ndarray) -> dict[str, Any] | None:
    """Position NEES values' mean, median and fraction below :data:`CHI2_3_95` (nan values skipped; None: none
    left). Consistent: mean 3, median 2.37, fraction 0.95; larger means the belief is surer than it is right."""
    nees = nees[np.isfinite(nees)]
    if nees.size == 0:
        return None
    return {"mean": float(nees.mean()), "median": float(np.median(nees)),
            "within_95": float(np.mean(nees <= CHI2_3_95)), "steps": int(nees.size)}


def _or_nan(value: Any) -> float:
    return math.nan if value is None else float(value)


def _followed(a: np.ndarray, has: np.ndarray) -> dict[str, float | None]:
    """Of the tracked steps whose track's truth is known: the fraction on another intruder and the fraction on
    anything but the target (another intruder or clutter); None without such steps."""
    ids = a[:, EPISODE_COLUMNS.index("est_truth_id")]
    known = has & np.isfinite(ids)
    if not known.any():
        return {"other_target_fraction": None, "wrong_track_fraction": None}
    ids = ids[known]
    return {"other_target_fraction": float((ids >= OTHER_TARGET_ID0).mean()),
            "wrong_track_fraction": float((ids != TARGET_ID).mean())}


def _camera_locked(a: np.ndarray) -> np.ndarray:
    """Per step: whether the camera has the lock (:data:`CAMERA_LOCK`) there."""
    m, n = CAMERA_LOCK
    seen = (a[:, EPISODE_COLUMNS.index("est_in_view")] > 0.5).astype(float)
    return np.convolve(seen, np.ones(n))[: len(seen)] >= m  # detections in the last n steps


class VideoWriter:
    """MP4 (H.264 via imageio-ffmpeg) writer that accepts RGB uint8 frames."""

    def __init__(self, path: Path, fps: float):
        import imageio.v2 as imageio

        self.path = Path(path)
        self._writer = imageio.get_writer(str(self.path), fps=fps, codec="libx264", quality=7,
                                          macro_block_size=8, ffmpeg_log_level="error")
        self.frames = 0

    def add(self, frame: np.ndarray) -> None:
        if frame.dtype != np.uint8 or frame.ndim != 3 or frame.shape[2] != 3:
            raise ValueError(f"frame: shape {frame.shape} dtype {frame.dtype} not allowed; expected (h, w, 3) uint8")
        self._writer.append_data(frame)
        self.frames += 1

    def close(self) -> None:
        self._writer.close()


def write_json(path: Path, data: dict[str, Any]) -> None:
    """Write ``data`` as indented JSON to ``path``, creating its folder if needed."""
    Path(path).parent.mkdir(parents=True, exist_ok=True)
    Path(path).write_text(json.dumps(data, indent=2, sort_keys=False) + "\n")


class RecordEpisodeVideo(gym.Wrapper):
    """Writes every ``every``-th episode's ``render()`` frames to ``folder/episode_<n>.mp4``
    (the env must have ``render_mode="rgb_array"``)."""

    def __init__(self, env: gym.Env, folder: Path | str, every: int = 1):
        super().__init__(env)
        if env.render_mode != "rgb_array":
            raise ValueError(f"render_mode: {env.render_mode!r} is not allowed for recording; "
                             "create the env with render_mode='rgb_array'")
        if isinstance(every, bool) or not isinstance(every, int) or every < 1:
            raise ValueError(f"every: {every!r} is not allowed; expected an integer >= 1")
        self.folder = Path(folder)
        self.folder.mkdir(parents=True, exist_ok=True)
        self.every = every
        self.episode = -1
        self.writer: VideoWriter | None = None

    def _close_writer(self) -> None:
        if self.writer is not None:
            self.writer.close()
            self.writer = None

    def reset(self, **kwargs: Any) -> tuple[Any, dict[str, Any]]:
        self._close_writer()
        out = self.env.reset(**kwargs)
        self.episode += 1
        if self.episode % self.every == 0:
            self.writer = VideoWriter(self.folder / f"episode_{self.episode:04d}.mp4",
                                      self.env.metadata.get("render_fps", 30))
            self.writer.add(self.env.render())
        return out

    def step(self, action: Any) -> tuple[Any, float, bool, bool, dict[str, Any]]:
        out = self.env.step(action)
        if self.writer is not None:
            self.writer.add(self.env.render())
        return out

    def close(self) -> None:
        self._close_writer()
        super().close()
