"""perception="surrogate": the learned models' measured errors drawn around the truth, in the loop."""

from __future__ import annotations

import numpy as np
import pytest

from cuav_env.config import EnvConfig
from cuav_env.envs.pursuit import PursuitEnv
from cuav_env.surrogate import DEFAULT_ERROR_MODEL, SurrogateModels, placeholder_patches
from perception.camera_model import Intrinsics
from perception.distance.classical import ClassicalDistance
from perception.surrogate import QUANTILES, Correlation, ErrorModel, WidthBin
from perception.types import Detection
from perception.validation import ConfigError

CLOSE = {"observer_start": (0, 0, 30, 0.0), "target_start": (15, 0, 30, 0.0)}
INTR = Intrinsics.from_hfov(1920, 1080, 82.0)


def _fly(steps: int, seed: int = 0, **target) -> tuple[PursuitEnv, list[dict], list[np.ndarray]]:
    env = PursuitEnv(perception="surrogate", radar=None, navigation="ideal", target=target)
    obs, _ = env.reset(seed=seed, options=CLOSE)
    infos, observations = [], [obs]
    for _ in range(steps):
        obs, _, _, _, info = env.step(np.zeros(4, dtype=np.float32))
        infos.append(info)
        observations.append(obs)
    return env, infos, observations


def test_surrogate_mode_runs_no_model_on_pixels_and_tracks_the_truth(monkeypatch):
    def no_patches(*args, **kwargs):
        raise AssertionError("surrogate mode rendered a patch for the models")

    monkeypatch.setattr("cuav_env.sensors.camera.Camera.render_roi", no_patches)
    env, infos, _ = _fly(45, model="inspire", payload="hanging", payload_color="orange")
    assert env.estimator.needs_crops is False and isinstance(env.estimator.surrogate, SurrogateModels)
    ranges = [i["estimate"]["distance"] / i["truth"]["distance"] for i in infos if i["estimate"]["distance"]]
    env.close()
    assert infos[-1]["estimate"]["has_track"] and len(ranges) > 30
    assert 0.85 < float(np.median(ranges)) < 1.15 and np.std(ranges) > 0  # drawn errors, not the truth itself
    assert infos[-1]["estimate"]["payload_prob"] > 0.8  # a loaded Inspire at 15 m: the classifier is sure


def test_an_unloaded_target_is_believed_unloaded_and_episodes_repeat_per_seed():
    env, infos, obs_a = _fly(45, seed=3, model="phantom", payload="none")
    env.close()
    assert infos[-1]["estimate"]["payload_prob"] < 0.2
    env, _, obs_b = _fly(45, seed=3, model="phantom", payload="none")
    env.close()
    assert np.array_equal(np.array(obs_a), np.array(obs_b))


def test_surrogate_model_option_is_checked_and_named():
    assert EnvConfig(perception="surrogate", surrogate_model=str(DEFAULT_ERROR_MODEL)).surrogate_model
    with pytest.raises(ConfigError, match="surrogate_model: .* only perception='surrogate'"):
        EnvConfig(perception="classical", surrogate_model="x.json")
    with pytest.raises(ConfigError, match="surrogate_model: .*missing.json' is not a file"):
        PursuitEnv(perception="surrogate", surrogate_model="missing.json")


def _model(width_px: float = 20.0, spread: float = 0.1) -> ErrorModel:
    q = np.asarray(QUANTILES)
    ramp = tuple((spread * (q - 0.5)).tolist())  # ln ratio uniform on [-spread / 2, spread / 2]
    probs_loaded = tuple(np.clip(0.7 + 0.3 * q, 0, 1).tolist())
    return ErrorModel((WidthBin(width_px, 100, ramp, 0.05, probs_loaded, tuple(0.1 * q)),), Correlation(),
                      Correlation())


def test_draws_follow_the_error_model_and_clutter_gets_the_classical_answer():
    models = SurrogateModels(_model(), loaded=True, target_id=1)
    models.reset(np.random.default_rng(0))
    ratios, probs = [], []
    for k in range(2000):
        t = float(k)
        target = Detection((100.0, 100.0, 120.0, 110.0), 0.9, t, truth_id=1)
        clutter = Detection((400.0, 300.0, 404.0, 303.0), 0.3, t, truth_id=-1)
        models.begin_frame(t, 50.0, [target, clutter])
        d, sigma = models.distance.estimate(target, None, INTR)
        ratios.append(np.log(d / 50.0))
        assert sigma == pytest.approx(0.05 * d)
        patch, clutter_patch = placeholder_patches([target, clutter])
        probs.append(models.payload.prob_loaded(patch))
        assert models.distance.estimate(clutter, None, INTR) == ClassicalDistance().estimate(clutter, None, INTR)
        assert models.payload.prob_loaded(clutter_patch) == 0.5
    assert min(ratios) >= -0.05 and max(ratios) <= 0.05 and abs(np.mean(ratios)) < 0.005
    assert min(probs) >= 0.7 and np.mean(probs) == pytest.approx(0.85, abs=0.01)
    stale = Detection((100.0, 100.0, 120.0, 110.0), 0.9, 5000.0, truth_id=1)  # not the frame it was told about
    assert models.distance.estimate(stale, None, INTR) == ClassicalDistance().estimate(stale, None, INTR)


def test_the_shipped_error_model_loads_and_says_where_it_came_from():
    model = ErrorModel.load(DEFAULT_ERROR_MODEL)
    assert len(model.bins) >= 4 and model.meta["data_seed"] not in (1, 2)  # not the training or the test set
    assert "scripts/fit_surrogate.py" in model.meta["command"]
    widths = [b.width_px for b in model.bins]
    assert widths == sorted(widths) and widths[0] < 12 < widths[-1]
    # the classifier is surer on large boxes: its median P(loaded) on loaded targets rises with width
    assert model.prob_loaded(widths[-1], True, 0.5) >= model.prob_loaded(widths[0], True, 0.5)


def test_the_aim_point_is_drawn_around_the_true_centre():
    shipped = ErrorModel.load(DEFAULT_ERROR_MODEL)
    models = SurrogateModels(shipped, loaded=False, target_id=1, drone_type="fpv")
    assert models.model.bins == shipped.by_type["fpv"] and hasattr(models.distance, "estimate_aimed")
    models.reset(np.random.default_rng(0))
    det = Detection((100.0, 100.0, 130.0, 112.0), 0.9, 0.0, truth_id=1)  # box centre (115, 106)
    models.begin_frame(0.0, 40.0, [det], true_centre_px=(113.0, 108.0))
    d, sigma, aim = models.distance.estimate_aimed(det, None, INTR)
    assert np.hypot(aim[0] - 113.0, aim[1] - 108.0) < 6.0 and d > 0 and sigma > 0
    models.begin_frame(1.0, 40.0, [det], true_centre_px=None)  # not told where the centre is
    assert models.aim_for(Detection(det.box, 0.9, 1.0, truth_id=1)) == det.center


def test_the_env_tells_the_surrogate_where_the_target_images():
    env, infos, _ = _fly(5, model="phantom", payload="none")
    from cuav_env.sensing import true_centre

    u, v = true_centre(env.truth, env.camera)
    x0, y0, x1, y1 = env.truth.box
    env.close()
    assert x0 - 2 <= u <= x1 + 2 and y0 - 2 <= v <= y1 + 2  # the centre of mass images inside its box


def test_the_surrogate_leaves_the_env_draws_of_the_other_modes_alone():
    """Its draws come from its own stream: the same seed gives the same target manoeuvres, detections
    and navigation readings in classical and surrogate mode (a paired comparison)."""
    def flown(mode: str) -> tuple[np.ndarray, list]:
        env = PursuitEnv(scenario="evasive", perception=mode)
        env.reset(seed=11)
        targets, dets = [], []
        for _ in range(60):
            _, _, _, _, info = env.step(np.full(4, 0.2, dtype=np.float32))
            targets.append(info["truth"]["target_position"])
            frame = env.estimator.last_inputs.frame
            dets.append([d.box for d in frame.detections] if frame is not None else None)
        env.close()
        return np.array(targets), dets

    (t_classical, d_classical), (t_surrogate, d_surrogate) = flown("classical"), flown("surrogate")
    assert np.array_equal(t_classical, t_surrogate) and d_classical == d_surrogate
    assert any(d for d in d_surrogate)  # the target was detected, so the surrogate drew


def test_other_intruders_are_drawn_from_their_own_label_and_stream():
    """An intruder's detection is ranged around its own truth and scored by its own label; the target's draws are
    those of the same seed without it."""
    alone = SurrogateModels(_model(), loaded=True, target_id=1)
    crowd = SurrogateModels(_model(), loaded=True, target_id=1, others=[(2, False, None)])
    alone.reset(np.random.default_rng(3))
    crowd.reset(np.random.default_rng(3))
    other_probs = []
    for k in range(300):
        t = float(k)
        target = Detection((100.0, 100.0, 120.0, 110.0), 0.9, t, truth_id=1)
        other = Detection((500.0, 100.0, 520.0, 110.0), 0.9, t, truth_id=2)
        alone.begin_frame(t, 50.0, [target])
        crowd.begin_frame(t, 50.0, [other, target], others={2: (80.0, None)})
        d_other, _ = crowd.distance.estimate(other, None, INTR)  # drawn first: the target's stream is its own
        assert abs(np.log(d_other / 80.0)) <= 0.05
        other_probs.append(crowd.payload.prob_loaded(placeholder_patches([other])[0]))
        assert crowd.distance.estimate(target, None, INTR) == alone.distance.estimate(target, None, INTR)
        assert crowd.payload.prob_loaded(placeholder_patches([target])[0]) == \
            alone.payload.prob_loaded(placeholder_patches([target])[0])
    # unloaded: P(loaded) drawn from the model's unloaded distribution, not the unknown 0.5
    assert max(other_probs) < 0.5
    with pytest.raises(ValueError, match="truth_id 1 is not allowed twice"):
        SurrogateModels(_model(), loaded=True, target_id=1, others=[(1, False, None)])
