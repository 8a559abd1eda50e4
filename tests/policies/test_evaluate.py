"""Closed-loop policy evaluation: paired seeds, the figures, crashes and clear errors."""

from __future__ import annotations

import math

import numpy as np
import pytest

from perception.validation import ConfigError
from policies.evaluate import evaluate_policies, summarise
from policies.figures import plot_policy_comparison
from policies.scripted import HoverAndWatch, PurePursuit


def _dive(obs: np.ndarray) -> np.ndarray:
    return np.array([0.0, 0.0, -1.0, 0.0], dtype=np.float32)


def test_every_policy_meets_the_same_seeded_episodes():
    result = evaluate_policies({"a": PurePursuit(), "b": PurePursuit(), "c": HoverAndWatch()}, scenarios=("chase",),
                               episodes=2, seed=7, seconds=3.0, progress=False)
    a, b, c = ([e for e in result["episodes"] if e["policy"] == p] for p in "abc")
    assert [e["seed"] for e in a] == [7, 8] == [e["seed"] for e in b] == [e["seed"] for e in c]
    for ea, eb, ec in zip(a, b, c, strict=True):
        assert ea["start_range_m"] == eb["start_range_m"] == ec["start_range_m"]  # every policy: the same start
        assert ea["range_m"] == eb["range_m"] and ea["total_reward"] == eb["total_reward"]  # same policy, same run
        assert ea["range_m"] != ec["range_m"]  # another policy flies another episode from there
    assert a[0]["start_range_m"] != a[1]["start_range_m"]  # another seed, another start
    assert result["config"]["steps_per_episode"] == 90


def test_pure_pursuit_keeps_the_target_better_than_hovering_and_the_summary_says_so():
    result = evaluate_policies({"pursuit": PurePursuit(), "hover": HoverAndWatch()}, scenarios=("chase",),
                               episodes=3, seconds=12.0, progress=False)
    pursuit = result["by_policy"]["pursuit"]["by_scenario"]["chase"]
    hover = result["by_policy"]["hover"]["by_scenario"]["chase"]
    assert pursuit["in_view_fraction"]["mean"] > 0.9
    assert pursuit["reward_per_step"]["mean"] > hover["reward_per_step"]["mean"]
    assert pursuit["in_view_fraction"]["mean"] > hover["in_view_fraction"]["mean"]
    lo, hi = pursuit["reward_per_step"]["ci90"]
    assert lo <= pursuit["reward_per_step"]["mean"] <= hi
    assert result["by_policy"]["pursuit"]["overall"]["episodes"] == 3


def test_a_crash_ends_the_episode_and_counts(tmp_path):
    result = evaluate_policies({"dive": _dive}, scenarios=("hover",), episodes=1, seconds=20.0, progress=False)
    (ep,) = result["episodes"]
    assert ep["crash"] is not None and ep["crashed"] == 1.0
    assert ep["steps"] < 600 and ep["planned_steps"] == 600  # stopped at the crash, not at 20 s
    # the lost time counts: out of view and out of the band after the crash
    assert ep["in_view_fraction"] <= ep["steps"] / 600 and ep["in_standoff_fraction"] <= ep["steps"] / 600
    assert ep["reward_per_step"] == pytest.approx(ep["total_reward"] / 600)
    assert result["by_policy"]["dive"]["overall"]["crashed"]["mean"] == 1.0
    plot_policy_comparison(result, tmp_path / "policies.png")
    assert (tmp_path / "policies.png").stat().st_size > 10_000


def test_summary_skips_undefined_figures_and_needs_three_episodes_for_an_interval():
    base = {"in_view_fraction": 0.5, "in_standoff_fraction": 1.0, "track_fraction": 1.0, "reward_per_step": 1.0,
            "position_rmse_m": None, "centring_error_px": math.nan, "time_to_first_view_s": 0.0, "crashed": 0.0}
    two = summarise([base, {**base, "in_view_fraction": 1.0, "position_rmse_m": 2.0}])
    assert two["in_view_fraction"]["mean"] == 0.75 and two["in_view_fraction"]["ci90"] is None
    assert two["position_rmse_m"] == {"n": 1, "mean": 2.0, "std": 0.0, "min": 2.0, "max": 2.0, "ci90": None}
    assert two["centring_error_px"]["n"] == 0 and two["centring_error_px"]["mean"] is None
    three = summarise([base, base, {**base, "in_view_fraction": 1.0}])
    lo, hi = three["in_view_fraction"]["ci90"]
    assert 0.5 <= lo <= hi <= 1.0


@pytest.mark.parametrize("kwargs, field", [
    ({"scenarios": ("chaos",)}, "scenarios"),
    ({"scenarios": ()}, "scenarios"),
    ({"episodes": 0}, "episodes"),
    ({"seconds": -1.0}, "seconds"),
    ({"env_options": {"scenario": "chase"}}, "env_options.scenario"),
    ({"env_options": {"obs_mode": "image"}}, "obs_mode"),
    ({"env_options": {"world": "moon"}}, "world"),
])
def test_bad_arguments_name_the_field(kwargs, field):
    with pytest.raises(ConfigError) as err:
        evaluate_policies({"p": PurePursuit()}, **{"seconds": 1.0, "progress": False, **kwargs})
    assert err.value.field == field


def test_a_flight_plan_takes_one_scenario_and_image_policies_are_refused(tmp_path):
    from cuav_env.scenarios.flight_plan import write_flight_plan

    plan = write_flight_plan(tmp_path / "plan.txt", {1: np.array([[30.0, 0.0, 25.0], [60.0, 0.0, 25.0]])})
    with pytest.raises(ConfigError, match="replaces every scenario") as err:
        evaluate_policies({"p": PurePursuit()}, {"target": {"flight_plan": str(plan)}}, scenarios=("chase", "hover"),
                          seconds=1.0, progress=False)
    assert err.value.field == "scenarios"

    class ImagePolicy:
        env_options = {"obs_mode": "image"}

        def __call__(self, obs):
            return np.zeros(4, dtype=np.float32)

    with pytest.raises(ConfigError, match="trained on obs_mode 'image'") as err:
        evaluate_policies({"img": ImagePolicy()}, seconds=1.0, progress=False)
    assert err.value.field == "policies.img"


def test_a_policy_must_be_callable():
    with pytest.raises(ConfigError, match="not callable") as err:
        evaluate_policies({"p": "pure_pursuit"}, seconds=1.0, progress=False)
    assert err.value.field == "policies.p"
    with pytest.raises(ConfigError, match="at least one"):
        evaluate_policies({}, seconds=1.0, progress=False)


def _first_sight(radar: object, seconds: float = 2.5) -> float | None:
    """Seconds until PurePursuit, starting with the target 60 m behind it, has it in the image."""
    from cuav_env.envs.pursuit import PursuitEnv

    env = PursuitEnv(scenario="hover", perception="classical", radar=radar)
    try:
        obs, _ = env.reset(seed=0, options={"observer_start": (0.0, 0.0, 30.0, math.pi),
                                            "target_start": (60.0, 10.0, 35.0, 0.0)})
        policy = PurePursuit()
        for i in range(int(seconds * 30)):
            obs, _, _, _, info = env.step(policy(obs))
            if info["truth"]["in_view"]:
                return i / 30.0
        return None
    finally:
        env.close()


def test_pure_pursuit_turns_to_a_radar_cue_and_acquires_a_target_behind_it():
    with_radar = _first_sight("default")
    assert with_radar is not None and with_radar < 2.0  # cue in 0.2 s, then the turn
    assert _first_sight(None) is None  # searching by turning slowly, it is still looking elsewhere


def test_the_summary_scores_the_beliefs_covariance_where_there_is_one():
    kwargs = {"scenarios": ("chase",), "episodes": 1, "seconds": 4.0, "progress": False}
    sensed = evaluate_policies({"p": PurePursuit()}, env_options={"perception": "surrogate"}, **kwargs)
    (ep,) = sensed["episodes"]
    assert ep["position_nees"]["steps"] > 60 and 0.0 < ep["position_nees"]["median"] == ep["position_nees_median"]
    assert 0.0 < ep["nees_within_95_fraction"] <= 1.0
    assert sensed["by_policy"]["p"]["overall"]["position_nees_median"]["n"] == 1
    oracle = evaluate_policies({"p": PurePursuit()}, **kwargs)  # the truth has no covariance
    assert oracle["episodes"][0]["position_nees_median"] is None
    assert oracle["by_policy"]["p"]["overall"]["nees_within_95_fraction"]["n"] == 0
