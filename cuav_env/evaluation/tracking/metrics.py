"""Error metrics over episode records: raw / tracked / per-variant errors of range, angles and 3D
position (:func:`summarize`), per hover distance (:func:`by_hover_distance`), per-episode diagnostics."""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from cuav_env.evaluation.tracking.episode import HOLD_SPEED, HOLD_TOLERANCE, OBSERVER_START, VARIANTS, EpisodeRecord
from cuav_env.recording import nees_summary
from cuav_env.scenarios.behaviours import ApproachRetreat


def range_az_el(rel: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Range, azimuth (from east towards north) and elevation of relative vectors (N, 3)."""
    rng = np.linalg.norm(rel, axis=1)
    return rng, np.arctan2(rel[:, 1], rel[:, 0]), np.arctan2(rel[:, 2], np.hypot(rel[:, 0], rel[:, 1]))


def _wrap(a: np.ndarray) -> np.ndarray:
    return (a + np.pi) % (2 * np.pi) - np.pi


def _rmse(e: np.ndarray) -> float | None:
    e = np.asarray(e, dtype=float)
    return float(np.sqrt(np.mean(e * e))) if e.size else None


def _stats(e: np.ndarray) -> dict[str, float | None]:
    """Published table format: mean error, standard deviation, RMSE."""
    e = np.asarray(e, dtype=float)
    if e.size == 0:
        return {"mean_error": None, "std": None, "rmse": None, "n": 0}
    return {"mean_error": float(e.mean()), "std": float(e.std()), "rmse": _rmse(e), "n": int(e.size)}


@dataclass
class _Errors:
    """Concatenated per-sample errors (range m, azimuth rad, elevation rad, 3D position m)."""

    range: list = field(default_factory=list)
    az: list = field(default_factory=list)
    el: list = field(default_factory=list)
    pos: list = field(default_factory=list)

    def add(self, est_rel: np.ndarray, true_rel: np.ndarray, est_pos: np.ndarray, true_pos: np.ndarray) -> None:
        if len(est_rel) == 0:
            return
        r1, a1, e1 = range_az_el(est_rel)
        r0, a0, e0 = range_az_el(true_rel)
        self.range.append(r1 - r0)
        self.az.append(_wrap(a1 - a0))
        self.el.append(e1 - e0)
        self.pos.append(np.linalg.norm(est_pos - true_pos, axis=1))

    def cat(self, name: str) -> np.ndarray:
        parts = getattr(self, name)
        return np.concatenate(parts) if parts else np.zeros(0)

    def summary(self) -> dict[str, Any]:
        return {"range_rmse_m": _rmse(self.cat("range")), "range_mean_error_m": _mean(self.cat("range")),
                "azimuth_rmse_deg": _deg(_rmse(self.cat("az"))), "azimuth_mean_error_deg": _deg(_mean(self.cat("az"))),
                "elevation_rmse_deg": _deg(_rmse(self.cat("el"))),
                "elevation_mean_error_deg": _deg(_mean(self.cat("el"))),
                "position_rmse_m": _rmse(self.cat("pos")), "n": int(self.cat("pos").size)}


def _mean(e: np.ndarray) -> float | None:
    return float(np.mean(e)) if np.size(e) else None


def _deg(x: float | None) -> float | None:
    return None if x is None else math.degrees(x)


def _tracked_mask(rec: EpisodeRecord, variant: str) -> np.ndarray:
    return np.all(np.isfinite(rec.est[variant]), axis=1)


def _hover_stop(rec: EpisodeRecord) -> np.ndarray:
    """Per step: the approach/retreat stop (m) the target hovers at, nan while it flies."""
    d = np.hypot(rec.target[:, 0] - OBSERVER_START[0], rec.target[:, 1] - OBSERVER_START[1])
    stops = np.asarray(ApproachRetreat.STOPS)
    nearest = stops[np.argmin(np.abs(d[:, None] - stops[None, :]), axis=1)]
    holding = (np.abs(d - nearest) < HOLD_TOLERANCE) & (rec.target_speed < HOLD_SPEED)
    return np.where(holding, nearest, np.nan)


def summarize(records: Sequence[EpisodeRecord]) -> dict[str, Any]:
    """Raw / tracked / per-variant metrics over ``records`` (all patterns pooled)."""
    raw, tracked, seen = _Errors(), _Errors(), _Errors()
    variant = {v: _Errors() for v in VARIANTS}
    common = {v: _Errors() for v in VARIANTS}
    radar_raw: list[np.ndarray] = []
    nees: dict[str, list[np.ndarray]] = {v: [] for v in VARIANTS}
    n_steps = n_common = 0
    for rec in records:
        raw.add(rec.raw_rel, rec.raw_target - rec.raw_observer, rec.raw, rec.raw_target)
        if len(rec.radar):
            radar_raw.append(np.linalg.norm(rec.radar - rec.radar_target, axis=1))
        masks = {v: _tracked_mask(rec, v) for v in VARIANTS}
        both = masks["fused"] & masks["camera_only"] & masks["radar_only"]
        n_steps += len(rec.t)
        n_common += int(both.sum())
        for v in VARIANTS:
            m = masks[v]
            variant[v].add(rec.est_rel[v][m], rec.true_rel[m], rec.est[v][m], rec.target[m])
            common[v].add(rec.est_rel[v][both], rec.true_rel[both], rec.est[v][both], rec.target[both])
            if v in rec.nees:
                nees[v].append(rec.nees[v][m])
        iv = masks["fused"] & rec.in_view
        seen.add(rec.est_rel["fused"][iv], rec.true_rel[iv], rec.est["fused"][iv], rec.target[iv])
        tracked = variant["fused"]
    radar_e = np.concatenate(radar_raw) if radar_raw else np.zeros(0)
    return {
        "raw": raw.summary(),
        "tracked": tracked.summary(),
        "tracked_in_view": seen.summary(),
        "variants": {v: variant[v].summary() for v in VARIANTS},
        "variants_on_common_steps": {v: common[v].summary() for v in VARIANTS},
        "raw_radar_position_rmse_m": _rmse(radar_e),
        "track_coverage": {v: (variant[v].cat("pos").size / n_steps if n_steps else 0.0) for v in VARIANTS},
        "common_step_fraction": n_common / n_steps if n_steps else 0.0,
        "position_nees": {v: nees_summary(np.concatenate(nees[v]) if nees[v] else np.zeros(0)) for v in VARIANTS},
    }


def by_hover_distance(records: Sequence[EpisodeRecord]) -> list[dict[str, Any]]:
    """Per approach/retreat hover distance: range errors in the published table format, angles, 3D."""
    out = []
    recs = [r for r in records if r.pattern == "approach_retreat"]
    for stop in ApproachRetreat.STOPS:
        raw, tracked = _Errors(), _Errors()
        variant = {v: _Errors() for v in VARIANTS}
        for rec in recs:
            label = _hover_stop(rec)
            at = label == stop
            t_hold = rec.t[at]
            if len(rec.raw_t) and len(t_hold):
                raw_at = np.isin(rec.raw_t, t_hold)
                raw.add(rec.raw_rel[raw_at], (rec.raw_target - rec.raw_observer)[raw_at], rec.raw[raw_at],
                        rec.raw_target[raw_at])
            for v in VARIANTS:
                m = at & _tracked_mask(rec, v)
                variant[v].add(rec.est_rel[v][m], rec.true_rel[m], rec.est[v][m], rec.target[m])
        tracked = variant["fused"]
        row = {"distance_m": stop,
               "range_raw": _stats(raw.cat("range")), "range_tracked": _stats(tracked.cat("range")),
               "azimuth_rmse_deg": {"raw": _deg(_rmse(raw.cat("az"))), "tracked": _deg(_rmse(tracked.cat("az")))},
               "elevation_rmse_deg": {"raw": _deg(_rmse(raw.cat("el"))),
                                      "tracked": _deg(_rmse(tracked.cat("el")))},
               "position_rmse_m": {"raw": _rmse(raw.cat("pos")), "tracked": _rmse(tracked.cat("pos")),
                                   "camera_only": _rmse(variant["camera_only"].cat("pos")),
                                   "radar_only": _rmse(variant["radar_only"].cat("pos"))},
               "detections": int(raw.cat("pos").size)}
        out.append(row)
    return out


def diagnostics(records: Sequence[EpisodeRecord]) -> dict[str, Any]:
    """Per episode: the navigation yaw bias next to the tracked azimuth bias, and the classical range bias."""
    rows = []
    for rec in records:
        m = _tracked_mask(rec, "fused")
        e = _Errors()
        e.add(rec.est_rel["fused"][m], rec.true_rel[m], rec.est["fused"][m], rec.target[m])
        cam = _tracked_mask(rec, "camera_only")
        c = _Errors()
        c.add(rec.est_rel["camera_only"][cam], rec.true_rel[cam], rec.est["camera_only"][cam], rec.target[cam])
        raw_ratio = None
        if len(rec.raw):
            r_est = np.linalg.norm(rec.raw_rel, axis=1)
            r_true = np.linalg.norm(rec.raw_target - rec.raw_observer, axis=1)
            raw_ratio = float(np.median(r_est / r_true) - 1.0)
        rows.append({"pattern": rec.pattern, "seed": rec.seed, "navigation": rec.navigation,
                     "yaw_bias_deg": rec.yaw_bias_deg,
                     "tracked_azimuth_mean_error_deg": _deg(_mean(e.cat("az"))),
                     "tracked_elevation_mean_error_deg": _deg(_mean(e.cat("el"))),
                     "raw_range_median_relative_error": raw_ratio,
                     "camera_only_range_mean_error_m": _mean(c.cat("range")),
                     "steps": rec.steps, "crash": rec.crashed})
    return {"episodes": rows}
