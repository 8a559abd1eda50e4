"""Another observer's camera measurements over a datalink (``Perception.update_teammate``, source 'teammate'):
they fuse into the tracks the pipeline's own sensors began, count no misses, start no track."""

from __future__ import annotations

import math

import numpy as np
import pytest

from perception.pipeline import Perception, PerceptionConfig
from perception.tracking import PositionMeasurement

TARGET = np.array([300.0, 0.0, 40.0])
RADAR_R = np.diag([2.0**2, 3.0**2, 6.0**2])


def _monocular(t: float, origin: np.ndarray, rng: np.random.Generator, rel_range_std: float = 0.08
               ) -> PositionMeasurement:
    """A camera at ``origin`` looking at the target: 0.1° across its line of sight, ``rel_range_std`` along it."""
    d = TARGET - origin
    r = float(np.linalg.norm(d))
    u = d / r
    across = np.linalg.svd(u.reshape(1, 3))[2][1:]  # two unit vectors across the line of sight
    sd_across, sd_along = r * math.radians(0.1), r * rel_range_std
    R = sd_along**2 * np.outer(u, u) + sd_across**2 * (across.T @ across)
    z = TARGET + rng.multivariate_normal(np.zeros(3), R)
    return PositionMeasurement(t, z, R, "teammate", 1, origin)


def _fly(teammate: bool, seed: int, blind: bool = False, config: PerceptionConfig | None = None,
         late: bool = False) -> tuple[np.ndarray, Perception]:
    """A hovering target seen by the radar at 5 Hz and, with ``teammate``, by another observer's camera 60 m
    north of it at 30 Hz (``blind``: that observer sees only a drone 200 m away, which no track follows;
    ``late``: each of its frames arrives a step after it was taken, after the radar's scan of that step).
    Errors over the last 4 of 8 s."""
    rng, mate = np.random.default_rng(seed), np.random.default_rng(seed + 100)  # the same radar noise either way
    per = Perception(config or PerceptionConfig(motion="cv"))
    origin = TARGET + np.array([0.0, 60.0, 0.0])
    errors = []
    for k in range(1, 241):
        t = k / 30.0
        if k % 6 == 0:
            per.update_radar(t, [PositionMeasurement(t, TARGET + rng.multivariate_normal(np.zeros(3), RADAR_R),
                                                     RADAR_R, "radar", 1)])
        if teammate and (not late or k > 1):
            stamp = t - 1.0 / 30.0 if late else t
            m = _monocular(stamp, origin, mate)
            if blind:  # another drone, far from every track: a frame that misses the target
                m = PositionMeasurement(stamp, m.z + np.array([0.0, 0.0, 200.0]), m.R, "teammate", 2, origin)
            per.update_teammate(stamp, [m])
        est = per.estimate(t)
        if est is not None and t > 4.0:
            errors.append(est.position - TARGET)
    return np.array(errors), per


@pytest.mark.parametrize("late", [False, True])
def test_a_teammates_line_of_sight_fixes_what_the_radar_measures_worst(late):
    without = np.vstack([_fly(False, s)[0] for s in range(3)])
    with_mate, per = _fly(True, 0, late=late)
    with_mate = np.vstack([with_mate] + [_fly(True, s, late=late)[0] for s in range(1, 3)])
    assert len(without) == len(with_mate) > 300
    rms = [np.sqrt(np.mean(e**2, axis=0)) for e in (without, with_mate)]
    assert rms[1][0] < 0.5 * rms[0][0] and rms[1][2] < 0.5 * rms[0][2]  # across the teammate's line of sight
    track = per.best_track()
    assert track is not None and track.updates_by_source["teammate"] > 100
    assert per.estimate(8.0).source == "fused"


def test_frames_without_the_target_count_no_misses_and_turned_off_it_changes_nothing():
    radar_only, _ = _fly(False, 4)
    np.testing.assert_array_equal(_fly(True, 4, blind=True)[0], radar_only)  # 240 misses would end the track
    off, per = _fly(True, 4, config=PerceptionConfig(motion="cv", use_teammates=False))
    np.testing.assert_array_equal(off, radar_only)
    assert per.best_track().updates_by_source["teammate"] == 0


def test_it_starts_no_track_and_refuses_other_sources():
    per = Perception()
    rng = np.random.default_rng(2)
    origin = TARGET + np.array([0.0, 60.0, 0.0])
    for k in range(60):
        per.update_teammate(k / 30.0, [_monocular(k / 30.0, origin, rng)])
    assert per.tracks.tracks == [] and per.estimate(2.0) is None
    radar = PositionMeasurement(0.0, TARGET, RADAR_R, "radar", 1)
    with pytest.raises(ValueError, match="expected PositionMeasurement objects with source 'teammate'"):
        per.update_teammate(0.0, [radar])
    with pytest.raises(ValueError, match="t: nan is not allowed"):
        per.update_teammate(float("nan"), [])
