"""Proportional navigation, the radar-cued search, the astern turn and the radar_cue scenario."""

from __future__ import annotations

import math

import numpy as np
import pytest

from cuav_env.config import load_env_config
from cuav_env.envs.pursuit import PursuitEnv
from cuav_env.envs.spaces import OBS_FIELDS, OBS_INDEX
from cuav_env.scenarios.presets import SCENARIOS, sample_start
from perception.validation import ConfigError
from policies import SCRIPTED, make_policy
from policies.evaluate import evaluate_policies, run_episode
from policies.scripted import HoverAndWatch, ProportionalNavigation, PurePursuit, RadarCuedSearch

_SCALE = {name: scale for name, _, scale in OBS_FIELDS}


def _obs(**fields: float) -> np.ndarray:
    """An observation vector from physical values by field name (the rest 0)."""
    obs = np.zeros(len(OBS_FIELDS), dtype=np.float32)
    for name, value in fields.items():
        obs[OBS_INDEX[name]] = value / _SCALE[name]
    return obs


def _track(fwd: float, left: float, up: float = 0.0, **more: float) -> np.ndarray:
    return _obs(target_has_track=1.0, target_pos_fwd=fwd, target_pos_left=left, target_pos_up=up, **more)


def test_pn_accelerates_across_the_sight_line_with_its_rate_and_holds_range_along_it():
    pn = ProportionalNavigation(standoff=25.0, nav_gain=3.0, response_s=0.5, min_closing=0.0)
    # 100 m ahead, closing at 10 m/s and drifting left at 2 m/s: sight-line rate 0.02 rad/s to the left
    a = pn(_track(100.0, 0.0, target_vel_fwd=-10.0, target_vel_left=2.0, own_vel_fwd=10.0))
    accel = 3.0 * 10.0 * 0.02  # N x closing speed x sight-line rate
    assert a[1] * 22.0 == pytest.approx(0.5 * accel, rel=1e-4)  # across: own 0 + response_s x accel
    # along: the target's own speed there (0) + gain x (100 - 25), limited to what full speed leaves
    assert a[0] * 22.0 == pytest.approx(math.sqrt(22.0**2 - (0.5 * accel) ** 2), rel=1e-5)
    # drifting right instead: the lead is to the right, by as much
    b = pn(_track(100.0, 0.0, target_vel_fwd=-10.0, target_vel_left=-2.0, own_vel_fwd=10.0))
    assert b[1] == pytest.approx(-a[1], rel=1e-4)
    # no sight-line rotation (the target drifts left with the observer): the lateral speed is kept
    c = pn(_track(100.0, 0.0, target_vel_fwd=-10.0, own_vel_fwd=10.0, own_vel_left=3.0))
    assert c[1] * 22.0 == pytest.approx(3.0, rel=1e-4)
    # at the stand-off with a target that moves with it: hold (along 0), no sight-line rate
    d = pn(_track(25.0, 0.0, own_vel_fwd=4.0, target_vel_fwd=0.0))
    assert d[0] * 22.0 == pytest.approx(4.0, rel=1e-4) and d[1] == pytest.approx(0.0, abs=1e-6)
    # PN leads where pure pursuit points at the target: across the sight line it asks for less at first
    # (an acceleration), pure pursuit for the target's whole lateral speed at once
    pp = PurePursuit(standoff=25.0)(_track(100.0, 0.0, target_vel_fwd=-10.0, target_vel_left=2.0, own_vel_fwd=10.0))
    assert pp[1] * 22.0 == pytest.approx(2.0, rel=1e-4) and abs(a[1]) < abs(pp[1])


def test_pn_limits_its_horizontal_speed_as_a_whole_and_keeps_the_lead():
    pn = ProportionalNavigation()
    # far off the nose (150 m ahead, 40 m right), crossing left: the approach alone would saturate both axes
    obs = _track(150.0, -40.0, target_vel_left=4.0, own_vel_fwd=10.0)
    a = pn(obs)
    v = np.array([a[0], a[1]]) * 22.0
    assert np.linalg.norm(v) == pytest.approx(22.0, rel=1e-4)  # full speed, not more (no per-axis clip)
    r = np.array([150.0, -40.0])
    u = r / np.linalg.norm(r)
    n = np.array([-u[1], u[0]])
    rate = (150.0 * 4.0) / (r @ r)  # sight-line rate (rad/s): the target drifts left
    closing = -(r @ np.array([0.0, 4.0])) / np.linalg.norm(r)  # the relative velocity is (0, 4)
    lead = (np.array([10.0, 0.0]) @ n) + 0.5 * 3.0 * max(closing, 3.0) * rate
    assert v @ n == pytest.approx(lead, rel=1e-3)  # the lead across the line survives the limit
    assert v @ u > 0.0


def test_guidance_accepts_numpy_numbers_and_refuses_bad_limits_and_presets():
    assert ProportionalNavigation(nav_gain=np.float32(4.0)).nav_gain == 4.0
    from policies.scripted import ObserverLimits

    with pytest.raises(ConfigError, match=r"^max_speed:"):
        ObserverLimits(max_speed=0.0)
    with pytest.raises(ConfigError, match=r"^bearing_from:"):
        type(SCENARIOS["radar_cue"])("x", "hover", (1.0, 2.0), (0.0, 0.0), (10.0, 20.0), bearing_from="East")
    with pytest.raises(ConfigError, match=r"^control_hz:"):
        make_policy("radar_cued_search", control_hz=True)


def test_pn_keeps_nulling_the_sight_line_rate_when_it_holds_the_stand_off():
    pn = ProportionalNavigation(min_closing=3.0)
    # not closing at all (holding range) and the target crosses: the floor keeps the law alive
    a = pn(_track(25.0, 0.0, target_vel_left=2.0))
    assert a[1] > 0.0
    assert ProportionalNavigation(min_closing=0.0)(_track(25.0, 0.0, target_vel_left=2.0))[1] == 0.0


@pytest.mark.parametrize("field,value", [("nav_gain", 0.0), ("standoff", -5.0), ("response_s", math.nan),
                                         ("min_closing", -1.0), ("gain", math.inf), ("yaw_gain", "2")])
def test_pn_refuses_bad_gains_by_name(field, value):
    with pytest.raises(ConfigError, match=rf"^{field}:"):
        ProportionalNavigation(**{field: value})


@pytest.mark.parametrize("field,value", [("dt", 0.0), ("search_radius", -1.0), ("extrapolate_s", -1.0),
                                         ("give_up_s", math.nan), ("scan_rate", 0.0), ("chase", HoverAndWatch()),
                                         ("approach_speed", True)])
def test_search_refuses_bad_settings_by_name(field, value):
    with pytest.raises(ConfigError, match=rf"^{field}:"):
        RadarCuedSearch(**{field: value})


def test_a_target_dead_astern_is_turned_to_one_way_not_chattered_at():
    for policy in (PurePursuit(), ProportionalNavigation(), HoverAndWatch(), RadarCuedSearch()):
        # bearing just past -180 (right), but the last turn was to the left: keep turning left
        left_turn = policy(_track(-30.0, -0.5, prev_action_yaw=0.8))[3]
        right_turn = policy(_track(-30.0, -0.5, prev_action_yaw=-0.8))[3]
        first = policy(_track(-30.0, -0.5))[3]  # no previous turn: the short way (right)
        assert left_turn > 0.5 and right_turn < -0.5 and first < -0.5, type(policy).__name__
        # off astern (a plain right turn) the previous turn does not matter
        assert policy(_track(-10.0, -20.0, prev_action_yaw=0.8))[3] < 0.0, type(policy).__name__


def test_search_chases_a_track_and_flies_to_where_it_was_when_it_is_gone():
    search = RadarCuedSearch(dt=0.1, extrapolate_s=2.0, search_radius=5.0, give_up_s=3.0)
    # a track 40 m ahead, 10 m left, 5 m up, moving left at 2 m/s: chased as pure pursuit chases it
    seen = _track(40.0, 10.0, 5.0, target_vel_left=2.0, own_altitude=30.0)
    np.testing.assert_array_equal(search(seen), search.chase(seen))
    # gone: fly towards it (forward and left), climbing to its altitude, the camera turned left to it
    a = search(_obs(own_altitude=30.0))
    assert a[0] > 0.0 and a[1] > 0.0 and a[2] > 0.0 and a[3] > 0.0
    bearing_then = math.atan2(a[1], a[0])
    # the remembered point moves on with the target's velocity (to the left) for up to extrapolate_s
    for _ in range(10):
        b = search(_obs(own_altitude=30.0))
    assert math.atan2(b[1], b[0]) > bearing_then
    # having turned 90 degrees left (yaw rate over dt) the point is now to the right of the nose
    turned = RadarCuedSearch(dt=0.1)
    turned(_track(40.0, 0.0))
    for _ in range(10):
        c = turned(_obs(own_yaw_rate=math.pi / 2))
    assert c[1] < 0.0 and c[3] < 0.0  # to the right, turning right
    # the target's height is kept in the dead-reckoned frame, not above the ground under the observer:
    # flying on level over falling ground (own altitude above ground rising, vertical speed 0), it still
    # climbs to the target's last height, 5 m above where it was seen from
    level = RadarCuedSearch(dt=0.1)
    level(_track(40.0, 0.0, 5.0, own_altitude=30.0))
    assert level(_obs(own_altitude=50.0))[2] > 0.0
    # arrived (within search_radius): hold still and scan round
    close = RadarCuedSearch(dt=0.1, search_radius=5.0)
    close(_track(3.0, 0.0))
    d = close(_obs())
    assert d[0] == 0.0 and d[1] == 0.0 and d[3] == pytest.approx(math.radians(60.0) / math.pi)
    # after give_up_s without a track: hover and scan; reset() forgets everything
    for _ in range(40):
        e = search(_obs(own_altitude=30.0))
    assert e[0] == 0.0 and e[1] == 0.0 and e[2] == 0.0 and e[3] > 0.0
    search.reset()
    assert search._target is None


def test_run_episode_resets_a_policy_with_memory():
    class Counting:
        resets = 0

        def reset(self) -> None:
            self.resets += 1

        def __call__(self, obs: np.ndarray) -> np.ndarray:
            return np.zeros(4, dtype=np.float32)

    policy = Counting()
    env = PursuitEnv(load_env_config({"scenario": "hover"}))
    try:
        run_episode(env, policy, seed=0, steps=2)
        run_episode(env, policy, seed=1, steps=2)
    finally:
        env.close()
    assert policy.resets == 2


def test_make_policy_knows_every_scripted_name_and_sets_the_stand_off():
    made = {name: make_policy(name, standoff=21.0, control_hz=20.0) for name in SCRIPTED}
    assert isinstance(made["proportional_navigation"], ProportionalNavigation)
    assert made["proportional_navigation"].standoff == 21.0
    assert made["radar_cued_search"].chase.standoff == 21.0 and made["radar_cued_search"].dt == 0.05
    with pytest.raises(ConfigError, match="control_hz"):
        make_policy("radar_cued_search", control_hz=0.0)


def _reacquire_s(policy, turn: float) -> float | None:
    """Seconds until a hovering target is in view again after the observer looked away: it turns
    120 degrees at full rate, holds for 4 s (the coasting track is dropped), then ``policy`` flies."""
    env = PursuitEnv(load_env_config({"perception": "classical", "scenario": "hover", "radar": None,
                                      "detector": {"fa_rate": 0.0}}))
    try:
        obs, _ = env.reset(seed=3, options={"observer_start": (0.0, 0.0, 30.0, 0.0),
                                            "target_start": (35.0, 0.0, 30.0, 0.0)})
        if hasattr(policy, "reset"):
            policy.reset()
        had_track_at_hand_back = None
        for k in range(330):
            action = policy(obs)  # called every step, so a policy with memory keeps dead-reckoning
            if 60 <= k < 80:
                action = np.array([0.0, 0.0, 0.0, turn], dtype=np.float32)
            elif 80 <= k < 200:
                action = np.zeros(4, dtype=np.float32)
            obs, _, _, _, info = env.step(action)
            if k == 199:
                had_track_at_hand_back = info["estimate"]["has_track"]
            if k >= 200 and info["truth"]["in_view"]:
                assert not had_track_at_hand_back  # the search had nothing but its memory
                return (k - 200) / 30.0
        return None
    finally:
        env.close()


def test_the_search_turns_back_to_a_lost_target_where_pure_pursuit_spins_the_long_way():
    for turn in (1.0, -1.0):  # looked away to the left, then to the right
        t = _reacquire_s(RadarCuedSearch(), turn)
        assert t is not None and t < 1.2, turn
    slow = _reacquire_s(PurePursuit(), 1.0)  # it searches by turning left: 240 degrees to go
    assert slow is None or slow > 2.5


def test_radar_cue_starts_far_inside_the_radar_beam_and_the_cue_brings_the_observer_in():
    preset = SCENARIOS["radar_cue"]
    rng = np.random.default_rng(0)
    for _ in range(100):
        obs, yaw, target, _ = sample_start(preset, rng, 30.0)
        dist = math.hypot(*(target[:2] - obs[:2]))
        assert 150.0 <= dist <= 250.0
        assert -45.0 <= math.degrees(math.atan2(target[1], target[0])) <= 45.0  # from east, whatever the yaw
    result = evaluate_policies({"search": make_policy("radar_cued_search", standoff=25.0)},
                               {"perception": "classical"}, scenarios=("radar_cue",), episodes=1, seconds=25.0,
                               progress=False)
    (ep,) = result["episodes"]
    assert ep["start_range_m"] > 150.0
    assert ep["time_to_track_s"] < 0.5  # the cue: two radar scans at 5 Hz
    # the camera locks on as the observer closes in, after the cue and before the band
    assert ep["time_to_camera_lock_s"] is not None
    assert ep["time_to_track_s"] < ep["time_to_camera_lock_s"] < ep["time_to_standoff_s"]
    assert ep["time_to_standoff_s"] is not None and 5.0 < ep["time_to_standoff_s"] < 20.0


def test_the_oracle_has_a_track_from_the_start_and_locks_on_after_five_frames():
    result = evaluate_policies({"pursuit": PurePursuit()}, scenarios=("chase",), episodes=1, seconds=1.0,
                               progress=False)
    (ep,) = result["episodes"]
    assert ep["time_to_track_s"] == 0.0 and ep["time_to_standoff_s"] == 0.0  # this seed starts inside the band
    assert ep["time_to_camera_lock_s"] == pytest.approx(4 / 30)  # the 5th recorded step, in view from the start


def test_camera_lock_needs_five_detections_in_seven_steps():
    from cuav_env.recording import EPISODE_COLUMNS, EpisodeLog

    log = EpisodeLog()
    pattern = [1, 0, 1, 0, 1, 0, 1, 0, 1, 1, 0, 1, 1, 1, 0]  # 4 of 7 at best until step 12
    for k, seen in enumerate(pattern):
        row = [0.0] * len(EPISODE_COLUMNS)
        row[EPISODE_COLUMNS.index("t")] = k / 30
        row[EPISODE_COLUMNS.index("distance")] = 100.0
        row[EPISODE_COLUMNS.index("est_in_view")] = float(seen)
        row[EPISODE_COLUMNS.index("est_truth_id")] = float("nan")
        log.rows.append(tuple(row))
    figures = log.metrics((15.0, 40.0), (1920, 1080))
    window = [sum(pattern[max(0, k - 6):k + 1]) for k in range(len(pattern))]
    assert figures["time_to_camera_lock_s"] == pytest.approx(window.index(5) / 30)
    assert window.index(5) == 12
    assert figures["time_to_standoff_s"] is None and figures["time_to_track_s"] is None
