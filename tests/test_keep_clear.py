"""The autopilot's keep-clear (``EnvConfig.keep_clear_m``): the policy's velocity changed near other drones it
knows of, in the single env and in a team."""

from __future__ import annotations

import math

import numpy as np
import pytest

from cuav_env.config import ConfigError, EnvConfig
from cuav_env.envs.keep_clear import keep_clear
from cuav_env.envs.pursuit import PursuitEnv
from cuav_env.envs.team import TeamPursuitEnv

LIMITS = {"max_speed": 15.0, "max_climb": 5.0, "max_descent": 3.0}
OWN = np.zeros(3)


def test_far_drones_and_an_unknown_own_position_leave_the_setpoint_alone():
    assert keep_clear((10.0, 0.0, 1.0), OWN, [np.array([25.0, 0.0, 0.0])], 10.0, **LIMITS) == (10.0, 0.0, 1.0)
    assert keep_clear((10.0, 0.0, 1.0), None, [np.array([5.0, 0.0, 0.0])], 10.0, **LIMITS) == (10.0, 0.0, 1.0)


def test_closing_is_cancelled_towards_the_radius_and_pushed_back_inside_it():
    ahead = [np.array([15.0, 0.0, 0.0])]  # 5 m outside R: closing at most what brakes to a stop by R
    assert keep_clear((10.0, 0.0, 0.0), OWN, ahead, 10.0, **LIMITS) == pytest.approx((math.sqrt(2 * 2.0 * 5), 0, 0))
    assert keep_clear((4.0, 0.0, 0.0), OWN, ahead, 10.0, **LIMITS) == (4.0, 0.0, 0.0)  # slow enough already
    at_r = [np.array([10.0, 0.0, 0.0])]  # at R: no closing left
    assert keep_clear((10.0, 3.0, 0.0), OWN, at_r, 10.0, **LIMITS) == pytest.approx((0.0, 3.0, 0.0))
    inside = [np.array([5.0, 0.0, 0.0])]  # inside R: pushed away at half the full speed
    assert keep_clear((0.0, 0.0, 0.0), OWN, inside, 10.0, **LIMITS) == pytest.approx((-7.5, 0.0, 0.0))
    assert keep_clear((-4.0, 0.0, 0.0), OWN, ahead, 10.0, **LIMITS) == (-4.0, 0.0, 0.0)  # moving away: untouched
    below = [np.array([0.0, 0.0, -2.0])]  # a push is clipped to the climb limit
    assert keep_clear((0.0, 0.0, 0.0), OWN, below, 10.0, **LIMITS)[2] == 5.0


def _closing(v, own, other):
    away = (own - other) / np.linalg.norm(own - other)
    return -float(np.asarray(v) @ away)


def test_two_drones_at_once_and_a_climb_limit_leave_no_closing():
    r = 10.0
    a, b = np.array([r, 0.0, 0.0]), r * np.array([-0.5, 0.866, 0.0])  # both at R: neither may be closed on
    v = keep_clear((1.0, 1.0, 0.0), OWN, [a, b], r, **LIMITS)
    assert max(_closing(v, OWN, a), _closing(v, OWN, b)) < 0.02
    below = r * np.array([0.7071, 0.0, -0.7071])  # ahead and 45 deg below, at R, while the climb is limited to 5 m/s
    v = keep_clear((15.0, 0.0, 0.0), OWN, [below], r, **LIMITS)
    assert _closing(v, OWN, below) < 0.1 and v[2] <= 5.0


def test_the_own_target_is_never_an_obstacle():
    """Only the target in the air: chasing it inside 2R, the keep-clear must change nothing, step for step."""
    from policies.scripted import PurePursuit

    runs = []
    for radius in (None, 12.0):
        env, chase = PursuitEnv(perception="surrogate", scenario="chase", keep_clear_m=radius), PurePursuit()
        obs, _ = env.reset(seed=3)
        seen, ranges = [obs], []
        for _ in range(240):
            obs, _, _, _, info = env.step(chase(obs))
            seen.append(obs)
            ranges.append(info["truth"]["distance"])
        runs.append((np.array(seen), min(ranges)))
        env.close()
    np.testing.assert_array_equal(runs[0][0], runs[1][0])
    assert runs[1][1] < 2 * 12.0  # it flew inside 2R of its target: an obstacle there would have changed the flight


@pytest.mark.parametrize("perception", ["oracle", "surrogate"])
def test_an_observer_flying_at_an_intruder_stops_short_of_it(perception):
    def fly(radius):
        env = PursuitEnv(perception=perception, scenario="hover", other_targets=["inspire"], keep_clear_m=radius)
        env.reset(seed=0, options={"observer_start": (0, 0, 30, 0), "target_start": (80, 0, 30, 0)})
        intruder = env.intruders[0]  # hovering on the observer's line to its target, 20 m ahead
        intruder.drone.reset((20.0, 0.0, 30.0), 0.0)
        intruder.behaviour.hold = np.array([20.0, 0.0, 30.0])
        closest, crash = np.inf, None
        for _ in range(150):
            _, _, done, _, info = env.step(np.array([0.6, 0.0, 0.0, 0.0], dtype=np.float32))
            gap = np.subtract(info["other_targets"][0]["target_position"], info["truth"]["observer_position"])
            closest = min(closest, float(np.linalg.norm(gap)))
            if done:
                crash = info["crash"]
                break
        env.close()
        return closest, crash

    assert fly(None)[1] == "collision"
    closest, crash = fly(8.0)
    assert crash is None and closest > 5.0


def test_in_a_team_an_observer_keeps_clear_of_another_observer():
    def fly(radius):
        env = TeamPursuitEnv(targets=["phantom", "phantom"], env={"scenario": "hover", "keep_clear_m": radius})
        env.reset(seed=0)
        first, yaw = env.team.observers[0].read_state(), env.truth("observer_0").observer_yaw
        ahead = np.asarray(first.position) + 15.0 * np.array([np.cos(yaw), np.sin(yaw), 0.0])
        env.team.observers[1].reset(tuple(ahead), 0.0)
        hit = None
        for _ in range(120):
            if "observer_0" not in env.agents:
                break
            acts = {a: np.array([0.6 if a == "observer_0" else 0.0, 0.0, 0.0, 0.0], dtype=np.float32)
                    for a in env.agents}
            _, _, _, _, infos = env.step(acts)
            hit = hit or infos.get("observer_0", {}).get("collided_with")
        env.close()
        return hit

    assert fly(None) == "observer_1"
    assert fly(8.0) is None


def test_a_bad_radius_names_the_field():
    with pytest.raises(ConfigError, match="keep_clear_m: 0.0 is out of range"):
        EnvConfig(keep_clear_m=0.0)
