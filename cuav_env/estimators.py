"""The estimator for an env's ``perception`` mode (:func:`make_estimator`): the oracle, or the sensors and
pipeline of :class:`~cuav_env.sensing.SensorEstimator` with the focal-length range, the shipped networks or
their surrogate."""

from __future__ import annotations

from typing import Any

from cuav_env.config import EnvConfig
from cuav_env.estimation import TARGET_ID, Estimator, OracleEstimator, other_target_id
from cuav_env.sensing import TARGET_RCS_M2, SensorEstimator
from cuav_env.surrogate import DEFAULT_ERROR_MODEL, SurrogateModels
from perception.surrogate import ErrorModel
from perception.validation import ConfigError


def range_error_booking(model: ErrorModel) -> dict[str, float]:
    """The pipeline settings that book the learned range's persisting error share as ``model`` measured it
    (its ``range_correlation``): {range_correlated_share, range_correlation_time_s}; no share when nothing
    persists. ``radar_range_priority`` (the factor on the camera range σ of radar-supported tracks) is left as
    it is: the zero-mean persisting share is not the networks' whole shared error (on the flight-test
    patterns they overestimate the edge-on Phantom), and with the factor at 1 the tracked 3D error there
    grew from 1.30 to 1.57 m (README, "The learned range's persisting error")."""
    corr = model.range_correlation
    if corr.persistent <= 0.0 or corr.rho <= 0.0:
        return {"range_correlated_share": 0.0}
    return {"range_correlated_share": min(corr.persistent, 0.99),
            "range_correlation_time_s": corr.time_constant_s(model.frame_interval_s)}


def make_estimator(config: EnvConfig, target_loaded: bool) -> Estimator:
    """The estimator for ``config.perception``: ``oracle`` (truth), ``classical`` (sensors +
    pipeline with the focal-length range), ``learned`` (the same with the trained distance
    regressor and payload classifier on full-resolution patches) or ``surrogate`` (the same
    pipeline with the learned models' measured errors drawn around the truth, no rendering)."""
    mode = config.perception
    if mode == "oracle":
        return OracleEstimator(target_loaded)
    if any(config.designation_std) and not config.other_targets:
        raise ConfigError("designation_std", f"{tuple(config.designation_std)!r} is not allowed without other "
                                             "intruders: the target alone is not designated; give (0, 0), or "
                                             "other_targets (in a team: two or more targets)")
    rcs = TARGET_RCS_M2.get(config.target.model, 0.05)
    # with other intruders about, the operator says (unless told not to) which one this observer is sent after
    shared: dict[str, Any] = {"other_target_rcs": [TARGET_RCS_M2.get(tc.model, 0.05) for tc in config.other_targets],
            "designate_target": bool(config.other_targets) and config.designate_target,
            "designation_std": config.designation_std,
            "ground_camera": config.ground_camera}
    if mode == "classical":
        return SensorEstimator(navigation=config.navigation, detector=config.detector, radar=config.radar,
                               target_rcs=rcs, **shared)
    if mode == "learned":
        from perception.learned import DEFAULT_DISTANCE, LearnedDistance, LearnedPayload

        try:
            distance = LearnedDistance(config.distance_weights or DEFAULT_DISTANCE)
        except ValueError as err:
            raise ConfigError("distance_weights", str(err).removeprefix("weights: ")) from None
        try:
            payload = LearnedPayload(config.payload_weights)
        except ValueError as err:
            raise ConfigError("payload_weights", str(err).removeprefix("weights: ")) from None
        if config.range_error == "correlated":
            shared["perception"] = range_error_booking(ErrorModel.load(DEFAULT_ERROR_MODEL))
        return SensorEstimator(navigation=config.navigation, detector=config.detector, radar=config.radar,
                               target_rcs=rcs, distance=distance, payload=payload, **shared)
    if mode == "surrogate":
        try:
            models = SurrogateModels(config.surrogate_model, target_loaded, TARGET_ID, config.target.model,
                                     others=[(other_target_id(i), tc.payload != "none", tc.model)
                                             for i, tc in enumerate(config.other_targets)])
        except ValueError as err:
            raise ConfigError("surrogate_model", str(err).removeprefix("error model: ")) from None
        if config.range_error == "correlated":
            shared["perception"] = range_error_booking(models.model)
        return SensorEstimator(navigation=config.navigation, detector=config.detector, radar=config.radar,
                               target_rcs=rcs, surrogate=models, **shared)
    raise ValueError(f"perception: {mode!r} is not allowed here; choose one of "
                     "['oracle', 'classical', 'learned', 'surrogate']")
