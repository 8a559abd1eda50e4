"""The demo's episode metrics: how well the belief matched the truth."""

import warnings

import numpy as np
import pytest

from cuav_env.recording import EpisodeLog


def _info(t: float, target: tuple[float, float, float], estimate: tuple[float, float, float] | None) -> dict:
    truth = {"t": t, "observer_position": (0.0, 0.0, 10.0), "target_position": target,
             "distance": float(np.linalg.norm(np.subtract(target, (0.0, 0.0, 10.0)))), "azimuth_deg": 0.0,
             "elevation_deg": 0.0, "in_view": True, "box": (10.0, 10.0, 30.0, 20.0)}
    est = {"has_track": estimate is not None, "position": estimate, "payload_prob": 0.9}
    return {"truth": truth, "estimate": est}


def test_estimate_metrics_split_the_range_error_from_the_position_error():
    log = EpisodeLog()
    log.add(_info(0.0, (20.0, 0.0, 10.0), None), 0.0)  # no track yet: not counted
    log.add(_info(0.1, (20.0, 0.0, 10.0), (22.0, 0.0, 10.0)), 0.0)  # 2 m long along the line of sight
    log.add(_info(0.2, (30.0, 0.0, 10.0), (32.0, 0.0, 10.0)), 0.0)
    log.add(_info(0.3, (25.0, 0.0, 10.0), (25.0, 3.0, 10.0)), 0.0)  # 3 m across it: range error ~0.18 m
    m = log.metrics((15.0, 40.0), (640, 360))
    assert m["track_fraction"] == pytest.approx(0.75)
    across = np.hypot(25.0, 3.0) - 25.0
    r = m["range_error_m"]
    assert r["bias"] == pytest.approx((2 + 2 + across) / 3)
    assert r["rmse"] == pytest.approx(np.sqrt((4 + 4 + across**2) / 3))
    assert m["position_error_m"]["median"] == pytest.approx(2.0)
    assert m["final_payload_prob"] == pytest.approx(0.9)


def test_a_target_never_in_view_leaves_the_image_figures_empty_without_warnings():
    log = EpisodeLog()
    for t in (0.0, 0.1):
        info = _info(t, (20.0, 0.0, 10.0), None)
        info["truth"].update(in_view=False, box=None)
        log.add(info, 0.5)
    with warnings.catch_warnings():
        warnings.simplefilter("error")  # numpy's "mean of empty slice" was one
        m = log.metrics((15.0, 40.0), (640, 360))
    assert m["in_view_fraction"] == 0.0 and m["total_reward"] == 1.0
    assert m["centring_error_px"] == {"mean": None, "p95": None}
    assert m["box_width_px"] == {"mean": None, "min": None}
    seen = EpisodeLog()
    seen.add(_info(0.0, (20.0, 0.0, 10.0), None), 0.0)
    assert seen.metrics((15.0, 40.0), (640, 360))["box_width_px"] == {"mean": 20.0, "min": 20.0}


def test_payload_figures_score_the_belief_against_the_true_label():
    def episode(probs: list[float], loaded: bool | None) -> dict:
        log = EpisodeLog()
        for k, p in enumerate(probs):
            info = _info(0.1 * k, (20.0, 0.0, 10.0), (20.0, 0.0, 10.0) if k else None)  # no track at step 0
            info["estimate"]["payload_prob"] = p
            if loaded is not None:
                info["truth"]["loaded"] = loaded
            log.add(info, 0.0)
        return log.metrics((15.0, 40.0), (640, 360))

    m = episode([0.5, 0.5, 0.6, 0.3, 0.95, 0.99], loaded=True)
    assert m["payload_right_fraction"] == pytest.approx(3 / 5)  # 0.5 has not decided; step 0 untracked
    assert m["payload_decision_s"] == pytest.approx(0.4) and m["payload_decision_right"] == 1.0
    wrong = episode([0.5, 0.5, 0.92, 0.2, 0.05], loaded=False)  # first sure the wrong way
    assert wrong["payload_decision_s"] == pytest.approx(0.2) and wrong["payload_decision_right"] == 0.0
    assert wrong["payload_right_fraction"] == pytest.approx(2 / 4)
    undecided = episode([0.5, 0.6, 0.4], loaded=False)
    assert undecided["payload_decision_s"] is None and undecided["payload_decision_right"] is None
    assert episode([0.5, 0.9], loaded=None)["payload_right_fraction"] is None  # no label, no score


def test_the_cue_error_is_the_belief_before_the_camera_first_locks():
    log = EpisodeLog()
    log.add(_info(0.0, (20.0, 0.0, 10.0), None), 0.0)  # no belief yet: not counted
    for k in range(1, 4):  # a radar cue 3 m off and 4 m off, the camera not seeing it
        log.add(_info(k / 10, (20.0, 0.0, 10.0), (20.0, 3.0 if k < 3 else 4.0, 10.0)), 0.0)
    for k in range(4, 12):  # the camera detects it every step: the lock comes on the 5th of them (k = 8)
        info = _info(k / 10, (20.0, 0.0, 10.0), (20.0, 0.5, 10.0))
        info["estimate"]["in_view"] = True
        log.add(info, 0.0)
    m = log.metrics((15.0, 40.0), (640, 360))
    assert m["time_to_camera_lock_s"] == pytest.approx(0.8)
    cue = m["cue_position_error_m"]
    assert cue["steps"] == 3 + 4  # the cue steps and the four detected steps before the lock
    assert cue["rmse"] == pytest.approx(np.sqrt((9 + 9 + 16 + 4 * 0.25) / 7))
    assert cue["median"] == pytest.approx(0.5)
    locked_at_once = EpisodeLog()
    for k in range(6):
        info = _info(k / 10, (20.0, 0.0, 10.0), (20.0, 0.5, 10.0))
        info["estimate"]["in_view"] = True
        locked_at_once.add(info, 0.0)
    assert locked_at_once.metrics((15.0, 40.0), (640, 360))["cue_position_error_m"]["steps"] == 4
    never = EpisodeLog()
    never.add(_info(0.0, (20.0, 0.0, 10.0), None), 0.0)
    assert never.metrics((15.0, 40.0), (640, 360))["cue_position_error_m"] is None


def test_position_nees_is_the_error_in_the_beliefs_own_sigmas():
    from cuav_env.recording import position_nees
    P = np.diag([4.0, 1.0, 0.25, 9.0, 9.0, 9.0])  # 6x6: the position block is the top-left 3x3
    assert position_nees((2.0, 0.0, 0.0), (0.0, 0.0, 0.0), P) == pytest.approx(1.0)
    assert position_nees((0.0, 1.0, 0.5), (0.0, 0.0, 0.0), P) == pytest.approx(2.0)
    assert np.isnan(position_nees((1.0, 0.0, 0.0), (0.0, 0.0, 0.0), None))  # the oracle: no covariance
    assert np.isnan(position_nees((1.0, 0.0, 0.0), (0.0, 0.0, 0.0), np.diag([1.0, 0.0, 1.0])))  # singular


@pytest.mark.parametrize("scale, consistent", [(1.0, True), (0.25, False)])
def test_nees_figures_tell_an_honest_covariance_from_an_overconfident_one(scale, consistent):
    rng = np.random.default_rng(3)
    P = np.array([[4.0, 1.0, 0.0], [1.0, 2.0, 0.3], [0.0, 0.3, 1.0]])  # the truth's spread around the belief
    reported = np.zeros((6, 6))
    reported[:3, :3] = scale * P
    reported[3:, 3:] = np.eye(3)
    log = EpisodeLog()
    log.add(_info(0.0, (20.0, 0.0, 10.0), None), 0.0)  # no track: no NEES
    for k, e in enumerate(rng.multivariate_normal(np.zeros(3), P, size=4000)):
        target = (20.0, 0.0, 10.0)
        info = _info(0.1 * (k + 1), target, tuple(np.add(target, e)))
        info["estimate"]["covariance"] = reported.tolist()
        log.add(info, 0.0)
    nees = log.metrics((15.0, 40.0), (640, 360))["position_nees"]
    assert nees["steps"] == 4000
    if consistent:  # chi-square(3): mean 3, median 2.37, 95 % below 7.81
        assert nees["mean"] == pytest.approx(3.0, rel=0.06)
        assert nees["median"] == pytest.approx(2.366, rel=0.06)
        assert nees["within_95"] == pytest.approx(0.95, abs=0.012)
    else:  # sigmas half the truth's: NEES four times larger
        assert nees["mean"] == pytest.approx(12.0, rel=0.06)
        assert nees["within_95"] < 0.55


def test_a_belief_without_a_covariance_has_no_nees_figures():
    log = EpisodeLog()
    log.add(_info(0.0, (20.0, 0.0, 10.0), (21.0, 0.0, 10.0)), 0.0)
    assert log.metrics((15.0, 40.0), (640, 360))["position_nees"] is None
