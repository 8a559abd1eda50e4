"""Tracking evaluation (``cuav evaluate tracking``): how well the sensor pipeline localises the target.

Scenarios (SPEC §6 flight-test patterns, observer hovering at (0, 0, 30 m) facing east, target a
DJI-Phantom-class drone at 30 m altitude with a random heading):

* ``approach_retreat`` — hovers at 20, 35, 45, 60, 70 and 100 m, out and back;
* ``up_down`` / ``left_right`` — hovers 10 m above/below, left/right of a point 35 m away;
* ``turn_in_place`` — one slow turn on the spot 35 m away (its look, hence its box width, changes);
* ``chase`` — the observer chases a target flying random waypoints, flown by a policy given by the
  caller (``chase_policy``; the CLI uses ``policies.scripted.PurePursuit``) from the *estimated*
  observation, i.e. closed loop.

Each episode runs :class:`~cuav_env.sensing.SensorEstimator` (camera + radar, the default
pipeline) inside :class:`~cuav_env.envs.pursuit.PursuitEnv` and feeds the same sensor data to two
more pipelines, camera only and radar only, so the three are compared on identical data. The
ground radar stands at ``EVAL_RADAR`` (150 m behind the observer, looking at the test area; the
env's default radar at the origin would see the close hovers only above its 40° elevation cover).

Quantities (world frame, "as seen from the observer"): the relative vector target − observer; its
length is the range, its azimuth (from east towards north) and elevation (above the horizon) are
the angles. Estimated relative vectors use the observer's *estimated* position (own-position
filter over the GNSS fixes) — what the observer believes; true ones use the true positions.

* **raw** — each camera detection of the target converted on its own (range from the distance model,
  angles from the box centre, measured pose): the per-measurement error;
* **tracked** — the default pipeline's confirmed track predicted to each control step;
* **camera_only / radar_only / fused** — the three pipelines' tracks, compared over the steps where
  all three have a confirmed track (``position_rmse_m``: 3D error of the target's world position).

Range (``distance_model``) is the learned regressor on full-resolution patches by default
(``"learned"``, its predicted σ as the range noise), or the classical focal-length estimate
(``"classical"``, assumed 0.5 m width) for comparison.
"""

from cuav_env.evaluation.tracking.episode import (
    DURATION_S,
    EVAL_RADAR,
    HOLD_SPEED,
    HOLD_TOLERANCE,
    HOVER_PATTERNS,
    OBSERVER_START,
    PATTERNS,
    START_RANGE_M,
    TARGET_ALTITUDE,
    VARIANTS,
    EpisodeRecord,
)
from cuav_env.evaluation.tracking.evaluate import evaluate_tracking
from cuav_env.evaluation.tracking.metrics import by_hover_distance, summarize
from cuav_env.evaluation.tracking.plots import write_figures
from cuav_env.evaluation.tracking.runner import run_episode

__all__ = [
    "DURATION_S",
    "EVAL_RADAR",
    "HOLD_SPEED",
    "HOLD_TOLERANCE",
    "HOVER_PATTERNS",
    "OBSERVER_START",
    "PATTERNS",
    "START_RANGE_M",
    "TARGET_ALTITUDE",
    "VARIANTS",
    "EpisodeRecord",
    "by_hover_distance",
    "evaluate_tracking",
    "run_episode",
    "summarize",
    "write_figures",
]
