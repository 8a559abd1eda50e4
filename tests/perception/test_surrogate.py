"""The surrogate error model: fitting recovers known errors and correlations, draws follow them, files are checked."""

from __future__ import annotations

import json

import numpy as np
import pytest
from scipy.special import ndtri

from perception.surrogate import QUANTILES, Correlation, ErrorModel, ErrorProcess, fit_error_model


def synthetic(n_seq: int = 400, length: int = 24, rho: float = 0.9, seed: int = 0, persistent: float = 1.0
              ) -> dict[str, np.ndarray]:
    """Sequences of a target at fixed width with errors ``persistent`` AR(1) plus white: sigma of log-range
    0.15 below 12 px, 0.04 above; a classifier right 95 % of the time above 12 px and 70 % below."""
    rng = np.random.default_rng(seed)
    out: dict[str, list] = {k: [] for k in ("true", "width", "pred", "sigma", "prob", "loaded", "seq", "frame")}
    for s in range(n_seq):
        width = float(rng.choice([6.0, 30.0]))
        loaded = s % 2
        true = 1104 * 0.5 / width
        z = np.zeros((length, 2))
        z[0] = rng.standard_normal(2)
        for k in range(1, length):
            z[k] = rho * z[k - 1] + np.sqrt(1 - rho ** 2) * rng.standard_normal(2)
        z = np.sqrt(persistent) * z + np.sqrt(1 - persistent) * rng.standard_normal((length, 2))
        sd = 0.15 if width < 12 else 0.04
        right = 0.7 if width < 12 else 0.95
        for k in range(length):
            p_right = right if z[k, 1] > ndtri(1 - right) else 0.2  # wrong on the lowest (1 - right) scores
            prob = p_right if loaded else 1 - p_right
            out["true"].append(true)
            out["width"].append(width)
            out["pred"].append(true * np.exp(sd * z[k, 0]))
            out["sigma"].append(true * sd)
            out["prob"].append(prob)
            out["loaded"].append(loaded)
            out["seq"].append(s)
            out["frame"].append(k)
    return {k: np.array(v) for k, v in out.items()}


def fit(d: dict[str, np.ndarray], **kw) -> ErrorModel:
    return fit_error_model(d["true"], d["width"], d["pred"], d["sigma"], d["prob"], d["loaded"], d["seq"], d["frame"],
                           **kw)


def test_fit_recovers_the_error_distributions_and_the_correlation():
    model = fit(synthetic())
    assert [b.width_px for b in model.bins] == [6.0, 30.0]
    for width, sd, right in ((6.0, 0.15, 0.7), (30.0, 0.04, 0.95)):
        assert model.log_ratio(width, 0.5) == pytest.approx(0.0, abs=0.2 * sd)
        assert model.log_ratio(width, 0.84) - model.log_ratio(width, 0.16) == pytest.approx(2 * sd, rel=0.15)
        assert model.sigma_log(width) == pytest.approx(sd, rel=0.03)  # sigma / predicted range
        u = np.linspace(0.005, 0.995, 199)
        acc_loaded = np.mean([model.prob_loaded(width, True, x) >= 0.5 for x in u])
        acc_unloaded = np.mean([model.prob_loaded(width, False, x) < 0.5 for x in u])
        assert acc_loaded == pytest.approx(right, abs=0.05) and acc_unloaded == pytest.approx(right, abs=0.05)
    assert model.range_correlation.rho == pytest.approx(0.9, abs=0.03)
    assert model.range_correlation.persistent == pytest.approx(1.0, abs=0.05)
    assert model.payload_correlation.at(1) > 0.5  # two-valued scores of the same AR(1) stream (weaker than 0.9)
    lags = model.meta["lag_correlations"]["range"]
    assert lags[0][0] == 1 and lags[0][1] == pytest.approx(0.9, abs=0.03)


def test_uncorrelated_errors_fit_a_small_correlation():
    assert fit(synthetic(rho=0.0)).range_correlation.at(1) < 0.1


def test_white_plus_persistent_errors_fit_both_parts():
    corr = fit(synthetic(rho=0.97, persistent=0.5, length=32)).range_correlation
    assert corr.persistent == pytest.approx(0.5, abs=0.07) and corr.rho == pytest.approx(0.97, abs=0.02)


def test_widths_between_bins_interpolate_and_outside_hold_the_end_bins():
    model = fit(synthetic())
    lo, hi = model.log_ratio(6.0, 0.9), model.log_ratio(30.0, 0.9)
    mid = model.log_ratio(float(np.sqrt(6.0 * 30.0)), 0.9)  # halfway in log width
    assert mid == pytest.approx(0.5 * (lo + hi))
    assert model.log_ratio(2.0, 0.9) == lo and model.log_ratio(200.0, 0.9) == hi
    with pytest.raises(ValueError, match="width_px"):
        model.log_ratio(0.0, 0.5)


def test_small_bins_are_merged():
    d = synthetic()
    model = fit(d, edges=(0.0, 5.0, 7.0, 12.0, 100.0), min_samples=50)  # the 0-5 px bin is empty
    assert len(model.bins) == 2 and sum(b.n for b in model.bins) == len(d["true"])


def test_bad_fitting_data_is_refused_with_the_field():
    d = synthetic(n_seq=10)
    with pytest.raises(ValueError, match=r"edges: \(100.0, 200.0\) is not allowed"):
        fit(d, edges=(100.0, 200.0))  # would leave every sample out of the bins
    with pytest.raises(ValueError, match="edges"):
        fit(d, edges=(0.0, 20.0))  # the 30 px samples fall outside
    with pytest.raises(ValueError, match="bins: widths"):
        ErrorModel((), Correlation(), Correlation())
    with pytest.raises(ValueError, match="pred_range"):
        fit_error_model(d["true"], d["width"], -d["pred"], d["sigma"], d["prob"], d["loaded"], d["seq"], d["frame"])
    with pytest.raises(ValueError, match="width_px: 3 values"):
        fit_error_model(d["true"], d["width"][:3], d["pred"], d["sigma"], d["prob"], d["loaded"], d["seq"], d["frame"])
    with pytest.raises(ValueError, match="loaded labels 0 and 1"):
        fit_error_model(d["true"], d["width"], d["pred"], d["sigma"], d["prob"], np.ones(len(d["true"])), d["seq"],
                        d["frame"])


def test_error_process_has_the_fitted_correlation_and_uniform_marginal():
    rng = np.random.default_rng(1)
    proc = ErrorProcess(Correlation(1.0, 0.8), 1 / 30)
    u = np.array([proc.draw(k / 30, rng) for k in range(20000)])
    z = ndtri(u)
    assert np.corrcoef(z[:-1], z[1:])[0, 1] == pytest.approx(0.8, abs=0.02)
    assert np.histogram(u, bins=10, range=(0, 1))[0].min() > 1600  # uniform: 2000 per decile
    assert proc.draw(19999 / 30, rng) == u[-1]  # the same instant again: the same draw
    gaps = ErrorProcess(Correlation(1.0, 0.8), 1 / 30)
    pairs = []
    for _ in range(4000):
        gaps.reset()
        pairs.append((gaps.draw(0.0, rng), gaps.draw(3 / 30, rng)))  # three frame intervals apart
    a, b = ndtri(np.array(pairs)).T
    assert np.corrcoef(a, b)[0, 1] == pytest.approx(0.8 ** 3, abs=0.05)
    mixed = ErrorProcess(Correlation(0.5, 0.9), 1 / 30)
    z = ndtri(np.array([mixed.draw(k / 30, rng) for k in range(20000)]))
    assert np.corrcoef(z[:-1], z[1:])[0, 1] == pytest.approx(0.45, abs=0.03)
    assert np.corrcoef(z[:-10], z[10:])[0, 1] == pytest.approx(0.5 * 0.9 ** 10, abs=0.03)
    assert np.std(z) == pytest.approx(1.0, abs=0.05)  # still standard normal scores
    with pytest.raises(ValueError, match="rho"):
        Correlation(1.0, 1.0)
    with pytest.raises(ValueError, match="correlation"):
        ErrorProcess(0.8, 1 / 30)


def test_files_round_trip_and_bad_files_name_the_field(tmp_path):
    model = fit(synthetic(n_seq=100), meta={"command": "test"})
    path = tmp_path / "surrogate.json"
    model.save(path)
    back = ErrorModel.load(path)
    assert back.bins == model.bins and back.range_correlation == model.range_correlation
    assert back.payload_correlation == model.payload_correlation and back.meta["command"] == "test"
    good = json.loads(path.read_text())

    def refused(change, match):
        data = json.loads(json.dumps(good))
        change(data)
        bad = tmp_path / "bad.json"
        bad.write_text(json.dumps(data))
        with pytest.raises(ValueError, match=match):
            ErrorModel.load(bad)

    refused(lambda d: d.update(format="other"), "format: 'other' is not allowed")
    refused(lambda d: d["range_correlation"].update(rho=1.5),
            r"range_correlation.rho: 1.5 is not allowed; expected a number in \[0, 0.9999\]")
    refused(lambda d: d.update(payload_correlation=0.9), "payload_correlation: 0.9 is not allowed")
    refused(lambda d: d["bins"][0].update(log_ratio=d["bins"][0]["log_ratio"][::-1]), r"bins\[0\].log_ratio")
    refused(lambda d: d["bins"][1].update(prob_loaded=[2.0] * len(QUANTILES)), r"bins\[1\].prob_loaded")
    refused(lambda d: d["bins"][1].update(width_px=1.0), r"bins\[1\].width_px: 1.0 is not allowed; expected more")
    refused(lambda d: d.update(bins=[]), "bins")
    refused(lambda d: d.update(aim_corelation={"persistent": 0.5, "rho": 0.9}), "aim_corelation: .* one of the keys")
    refused(lambda d: d["bins"][0].update(widht_px=3.0), r"bins\[0\].widht_px: 3.0 is not allowed")
    refused(lambda d: d.update(quantiles=3), "quantiles: 3 is not allowed")
    refused(lambda d: d["bins"][0].update(sigma_log=10 ** 400), r"bins\[0\].sigma_log")
    refused(lambda d: d["bins"][0].update(log_ratio=[1e300] * len(QUANTILES)), r"bins\[0\].log_ratio")
    refused(lambda d: d.update(by_type={"Phantom": d["bins"]}), "by_type: 'Phantom' is not allowed")
    (tmp_path / "text.json").write_text("import os")
    with pytest.raises(ValueError, match="is not a JSON error model"):
        ErrorModel.load(tmp_path / "text.json")
    with pytest.raises(ValueError, match="is not a file"):
        ErrorModel.load(tmp_path / "missing.json")


def test_aim_offsets_and_drone_types_get_their_own_quantiles():
    d = synthetic(n_seq=400)
    rng = np.random.default_rng(2)
    n = len(d["true"])
    types = np.where(d["seq"] % 4 < 2, "fpv", "quadrotor")
    aim = np.stack([0.1 * d["width"] * rng.standard_normal(n), 0.02 * d["width"] * rng.standard_normal(n)], axis=1)
    spread = np.where(types == "fpv", 3.0, 1.0)  # the FPV ranged three times worse at the same width
    pred = d["true"] * np.exp(np.log(d["pred"] / d["true"]) * spread)
    model = fit_error_model(d["true"], d["width"], pred, d["sigma"], d["prob"], d["loaded"], d["seq"], d["frame"],
                            aim_offset=aim, drone_type=types)
    assert model.has_aim and model.aim_correlation.at(1) < 0.1  # white aim errors
    du_hi, dv_hi = model.aim_offset(30.0, 0.84, 0.84)
    assert du_hi == pytest.approx(0.1 * 30.0, rel=0.15) and dv_hi == pytest.approx(0.02 * 30.0, rel=0.15)
    fpv, quad = model.for_type("fpv"), model.for_type("quadrotor")
    assert sorted(model.by_type) == ["fpv", "quadrotor"] and model.for_type("mavic") is model
    spread_of = {name: m.log_ratio(30.0, 0.84) - m.log_ratio(30.0, 0.16) for name, m in
                 (("fpv", fpv), ("quadrotor", quad), ("pooled", model))}
    assert spread_of["fpv"] == pytest.approx(3 * spread_of["quadrotor"], rel=0.2)
    assert spread_of["quadrotor"] < spread_of["pooled"] < spread_of["fpv"]
    back = ErrorModel.from_dict(json.loads(json.dumps(model.to_dict())))
    assert back.by_type == model.by_type and back.aim_correlation == model.aim_correlation and back.has_aim
    plain = fit(d)
    assert not plain.has_aim and plain.by_type == {}
    with pytest.raises(ValueError, match="no aim model"):
        plain.aim_offset(10.0, 0.5, 0.5)
    with pytest.raises(ValueError, match="aim_offset: shape"):
        fit_error_model(d["true"], d["width"], pred, d["sigma"], d["prob"], d["loaded"], d["seq"], d["frame"],
                        aim_offset=aim[:, :1])
    bad = model.to_dict()
    del bad["by_type"]["fpv"][0]["aim_u"]
    with pytest.raises(ValueError, match=r"by_type.fpv\[0\].aim_u"):
        ErrorModel.from_dict(bad)
