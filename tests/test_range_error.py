"""range_error='correlated': the learned range's persisting error share booked per track (env and CLI wiring)."""

from __future__ import annotations

import json
import math

import numpy as np
import pytest

from cuav_cli.main import main
from cuav_env.config import EnvConfig
from cuav_env.envs.pursuit import PursuitEnv
from cuav_env.estimators import range_error_booking
from cuav_env.surrogate import DEFAULT_ERROR_MODEL
from perception.surrogate import Correlation, ErrorModel
from perception.validation import ConfigError

CLOSE = {"observer_start": (0, 0, 30, 0.0), "target_start": (25, 0, 30, 0.0)}


def _fly(range_error: str, steps: int = 90) -> tuple[PursuitEnv, dict]:
    env = PursuitEnv(perception="surrogate", radar=None, navigation="ideal", range_error=range_error)
    env.reset(seed=4, options=CLOSE)
    info: dict = {}
    for _ in range(steps):
        _, _, _, _, info = env.step(np.zeros(4, dtype=np.float32))
    return env, info


def _along_sigma(info: dict) -> float:
    """σ (m) of the reported world covariance along the line of sight to the estimate."""
    est, truth = info["estimate"], info["truth"]
    u = np.asarray(truth["target_position"]) - np.asarray(truth["observer_position"])
    u /= np.linalg.norm(u)
    return math.sqrt(float(u @ np.asarray(est["covariance"])[:3, :3] @ u))


def test_the_env_books_the_fitted_share_and_keeps_the_range_uncertain():
    shipped = ErrorModel.load(DEFAULT_ERROR_MODEL).range_correlation
    white_env, white = _fly("white")
    env, corr = _fly("correlated")
    cfg = env.estimator.perception.config
    assert cfg.range_correlated_share == pytest.approx(shipped.persistent)
    assert cfg.range_correlation_time_s == pytest.approx(shipped.time_constant_s(1 / 30))
    track = env.estimator.perception.tracks.tracks[0]
    assert track.kf.C is not None and float(np.linalg.norm(track.kf.C[:3])) > 0.01
    assert white_env.estimator.perception.tracks.tracks[0].kf.C is None
    # three seconds of frames averaged as independent shrink the range σ; the persisting share does not average
    assert _along_sigma(corr) > 1.3 * _along_sigma(white)
    env.close()
    white_env.close()


def test_the_option_is_checked_and_named():
    with pytest.raises(ConfigError, match="range_error: 'correlated' is not allowed with perception='classical'"):
        EnvConfig(perception="classical", range_error="correlated")
    with pytest.raises(ConfigError, match="range_error"):
        EnvConfig(perception="surrogate", range_error="pink")


def test_booking_from_an_error_model():
    assert Correlation(0.5, 0.976).time_constant_s(1 / 30) == pytest.approx(1.3725, rel=1e-3)
    model = ErrorModel.load(DEFAULT_ERROR_MODEL)
    booked = range_error_booking(model)
    assert booked["range_correlated_share"] == pytest.approx(model.range_correlation.persistent)
    assert set(booked) == {"range_correlated_share", "range_correlation_time_s"}  # the σ factor is left alone
    nothing = ErrorModel(model.bins, Correlation(), model.payload_correlation)
    assert range_error_booking(nothing) == {"range_correlated_share": 0.0}


def test_cli_range_error(tmp_path, capsys):
    out = tmp_path / "eval.json"
    assert main(["evaluate", "tracking", "--json", str(out), "--out", str(tmp_path / "figs"), "--patterns",
                 "left_right", "--seconds", "2", "--episodes", "1", "--no-compare", "--range-error", "correlated",
                 "--radar-range-priority", "2"]) == 0
    over = json.loads(out.read_text())["perception_overrides"]
    assert 0 < over["range_correlated_share"] < 1 and over["range_correlation_time_s"] > 0
    assert over["radar_range_priority"] == 2.0
    capsys.readouterr()
    assert main(["evaluate", "tracking", "--json", str(out), "--seconds", "1", "--distance", "classical",
                 "--range-error", "correlated"]) == 2
    assert "--range-error: 'correlated' is not allowed with --distance classical" in capsys.readouterr().err
    assert main(["evaluate", "tracking", "--json", str(out), "--seconds", "1", "--radar-range-priority", "0.5"]) == 2
    assert "--radar-range-priority: 0.5 is not allowed" in capsys.readouterr().err
