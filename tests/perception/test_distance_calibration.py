"""Sigma calibration: the fitted scale, the scaled networks, the calibrated checkpoint and its errors."""

from __future__ import annotations

import math

import numpy as np
import pytest
import torch

from perception.checkpoints import checkpoint_meta, load_distance, save_calibrated_distance, save_checkpoint
from perception.distance.calibration import (
    ONE_SIGMA,
    TWO_SIGMA,
    coverage,
    coverage_curve,
    fit_sigma_scale,
    fit_width_sigma_scale,
    log_range_nll,
    plot_coverage,
    scaled_sigma,
)
from perception.distance.ensemble import DistanceEnsemble
from perception.distance.models import DistanceConfig, DistanceNet
from perception.distance.sigma_scale import SigmaScale
from perception.frozen import freeze_distance
from perception.inputs import geometry_tensor

CFG = DistanceConfig(input_size=32, aim_weight=5.0)


def _lognormal_sample(n: int, true_sigma: float, claimed_sigma: float, seed: int = 0):
    rng = np.random.default_rng(seed)
    true = rng.uniform(20.0, 100.0, n)
    pred = true * np.exp(rng.normal(0.0, true_sigma, n))
    sigma = pred * np.sqrt(np.expm1(np.full(n, claimed_sigma**2)))  # DistanceNet.to_metres of that log-sigma
    return true, pred, sigma


def test_scale_undoes_a_sigma_claimed_too_wide_and_reaches_the_gaussian_coverages():
    true, pred, sigma = _lognormal_sample(20000, 0.10, 0.14)
    assert coverage(true, pred, sigma) > 0.8  # over-covering, as the two-member ensemble did
    scale = fit_sigma_scale(true, pred, sigma)
    assert scale == pytest.approx(0.10 / 0.14, rel=0.03)
    calibrated = scaled_sigma(pred, sigma, scale)
    assert coverage(true, pred, calibrated) == pytest.approx(ONE_SIGMA, abs=0.002)
    assert coverage(true, pred, calibrated, 2.0) == pytest.approx(TWO_SIGMA, abs=0.01)
    # too narrow is widened; the scale of an already calibrated sigma is 1
    assert fit_sigma_scale(*_lognormal_sample(20000, 0.10, 0.05)) == pytest.approx(2.0, rel=0.03)
    assert fit_sigma_scale(*_lognormal_sample(20000, 0.10, 0.10)) == pytest.approx(1.0, rel=0.03)


def test_gross_errors_barely_move_the_scale():
    true, pred, sigma = _lognormal_sample(5000, 0.10, 0.10, seed=1)
    clean = fit_sigma_scale(true, pred, sigma)
    wild = pred.copy()
    wild[:150] *= 2.5  # 3 % ranged as another type
    assert fit_sigma_scale(true, wild, sigma) == pytest.approx(clean, rel=0.06)
    z = np.log(wild / true) / np.sqrt(np.log1p((sigma / wild) ** 2))
    assert math.sqrt(np.mean(z**2)) > 1.5 * clean  # what a likelihood (RMS) fit would have done


def test_bad_input_is_named():
    true, pred, sigma = _lognormal_sample(100, 0.1, 0.1)
    with pytest.raises(ValueError, match="at least 20 samples"):
        fit_sigma_scale(true[:10], pred[:10], sigma[:10])
    with pytest.raises(ValueError, match="at least 20 samples"):
        fit_sigma_scale(true, pred[:50], sigma)
    with pytest.raises(ValueError, match="target: 1.5 is not allowed"):
        fit_sigma_scale(true, pred, sigma, target=1.5)
    with pytest.raises(ValueError, match="finite and positive"):
        fit_sigma_scale(true, pred, np.zeros_like(sigma))


def _inputs(n: int = 5):
    boxes = [(900.0 + 10 * k, 500.0, 930.0 + 14 * k, 520.0 + 3 * k) for k in range(n)]
    return torch.rand(n, 3, CFG.input_size, CFG.input_size), geometry_tensor(boxes, [1104.0] * n, [1920.0] * n,
                                                                              [1080.0] * n)


@pytest.mark.parametrize("ensemble", [False, True])
def test_scaled_network_shifts_only_the_log_variance(ensemble):
    torch.manual_seed(0)
    nets = [DistanceNet(CFG).eval() for _ in range(2)]
    for n in nets:
        for p in n.head.parameters():
            p.data.normal_(0.0, 0.3)
    plain = DistanceEnsemble.of(nets) if ensemble else nets[0]
    scaled = DistanceEnsemble(CFG, 2, sigma_scale=0.8) if ensemble else DistanceNet(CFG, sigma_scale=0.8)
    scaled.load_state_dict(plain.state_dict())
    scaled.eval()
    x, g = _inputs()
    with torch.no_grad():
        a, b = plain.forward_all(x, g), scaled.forward_all(x, g)
    assert torch.equal(a.mu, b.mu) and torch.equal(a.aim, b.aim)
    assert torch.allclose(b.log_var - a.log_var, torch.full_like(a.log_var, 2 * math.log(0.8)), atol=1e-5)
    mu, log_var, aim = freeze_distance(scaled)(x, g)
    assert torch.allclose(log_var, b.log_var, atol=1e-5) and torch.allclose(mu, b.mu, atol=1e-5)


def test_calibrated_checkpoint_round_trip_and_errors(tmp_path):
    torch.manual_seed(1)
    net = DistanceNet(CFG).eval()
    src, dst = tmp_path / "d.pt", tmp_path / "d_cal.pt"
    save_checkpoint(src, "distance", net, CFG.to_dict(), {"command": "train", "seed": 0})
    meta = save_calibrated_distance(src, dst, 0.75, {"data": "calib", "n": 100})
    assert meta["calibration"] == {"sigma_scale": 0.75, "data": "calib", "n": 100} and meta["command"] == "train"
    loaded = load_distance(dst)
    assert isinstance(loaded, DistanceNet) and loaded.sigma_scale == SigmaScale((0.75,))
    assert load_distance(src).sigma_scale.is_identity
    assert all(torch.equal(v, net.state_dict()[k]) for k, v in loaded.state_dict().items())
    with pytest.raises(ValueError, match="is already calibrated"):
        save_calibrated_distance(dst, tmp_path / "again.pt", 1.1, {})
    binned = SigmaScale((0.9, 0.7), (0.012,))
    save_calibrated_distance(src, tmp_path / "binned.pt", binned, {"data": "calib"})
    assert load_distance(tmp_path / "binned.pt").sigma_scale == binned
    assert binned.describe(1104.0) == "0.900 / 0.700 by box width, bins split at 13.2 px (fx 1104 px)"
    assert SigmaScale((0.75,)).describe() == "0.750" and SigmaScale.parse(binned.to_config()) == binned
    assert checkpoint_meta(tmp_path / "binned.pt", "distance")["calibration"]["sigma_scale"] == {
        "scales": [0.9, 0.7], "edges": [0.012]}
    with pytest.raises(ValueError, match="sigma_scale: 0.0 is not allowed; a sigma scale is a number from 0.1 to 10"):
        save_calibrated_distance(src, tmp_path / "zero.pt", 0.0, {})
    with pytest.raises(ValueError, match="sigma_scale: True is not allowed"):
        DistanceNet(CFG, sigma_scale=True)
    # an ensemble is combined from the sigmas as trained, then calibrated as a whole
    with pytest.raises(ValueError, match="calibrated regressor.* combine uncalibrated regressors"):
        DistanceEnsemble.of([loaded, net])


def test_coverage_curve_follows_the_gaussian_for_a_calibrated_sigma_and_is_plotted(tmp_path):
    true, pred, sigma = _lognormal_sample(20000, 0.10, 0.10, seed=2)
    ks, observed, ideal = coverage_curve(true, pred, sigma)
    assert ks[0] == 0.0 and ks[-1] == 3.0 and observed[0] == 0.0
    assert np.all(np.diff(observed) >= 0) and np.max(np.abs(observed - ideal)) < 0.02
    _, wide, _ = coverage_curve(true, pred, 1.5 * sigma)
    assert wide[10] > ideal[10] + 0.1  # a too-wide sigma covers more than the Gaussian at 1 sigma
    width = np.where(np.arange(len(true)) % 2 == 0, 8.0, 30.0)
    plot_coverage(true, pred, sigma, width, tmp_path / "cov.png")
    assert (tmp_path / "cov.png").stat().st_size > 10_000


def _width_dependent_sample(n: int = 30000, seed: int = 3):
    """Log-normal errors of 0.10 whose claimed sigma is right for small boxes and 1.5x too wide
    for large ones (as the shipped ensemble's was, more mildly)."""
    rng = np.random.default_rng(seed)
    angular = np.exp(rng.uniform(np.log(0.002), np.log(0.05), n))  # 2 to 55 px at fx 1104
    true = rng.uniform(20.0, 100.0, n)
    pred = true * np.exp(rng.normal(0.0, 0.10, n))
    claimed = np.where(angular > 0.01, 0.15, 0.10)
    return true, pred, pred * np.sqrt(np.expm1(claimed**2)), angular


def test_width_bins_calibrate_each_width_where_one_scale_cannot():
    true, pred, sigma, angular = _width_dependent_sample()
    large = angular > 0.01
    one = fit_sigma_scale(true, pred, sigma)
    single = scaled_sigma(pred, sigma, one)
    assert coverage(true[~large], pred[~large], single[~large]) < ONE_SIGMA - 0.05  # small boxes: too narrow
    assert coverage(true[large], pred[large], single[large]) > ONE_SIGMA + 0.05  # large ones: too wide
    scale = fit_width_sigma_scale(true, pred, sigma, angular, bins=4)
    assert len(scale.scales) == 4 and len(scale.edges) == 3
    assert np.all(np.bincount(scale.bin_of(angular)) == len(true) // 4)  # equal-count bins
    assert scale.scales[0] == pytest.approx(1.0, rel=0.04) and scale.scales[-1] == pytest.approx(0.10 / 0.15, rel=0.04)
    binned = scaled_sigma(pred, sigma, scale.for_widths(angular))
    for m in (~large, large):
        assert coverage(true[m], pred[m], binned[m]) == pytest.approx(ONE_SIGMA, abs=0.02)
    # whole-pixel widths: each edge lies between two of them, so no box sits on an edge
    px = np.round(angular * 1104.0)
    on_pixels = fit_width_sigma_scale(true, pred, sigma, px / 1104.0, bins=4)
    assert np.allclose(np.array(on_pixels.edges) * 1104.0 % 1.0, 0.5)
    # one bin is the single scale
    assert fit_width_sigma_scale(true, pred, sigma, angular, bins=1) == SigmaScale((one,))


def test_width_bins_bad_input_is_named():
    true, pred, sigma, angular = _width_dependent_sample(200)
    with pytest.raises(ValueError, match="bins: 0 is not allowed"):
        fit_width_sigma_scale(true, pred, sigma, angular, bins=0)
    with pytest.raises(ValueError, match="bins: 20 bins of 200 samples leave fewer than 20 per bin"):
        fit_width_sigma_scale(true, pred, sigma, angular, bins=20)
    with pytest.raises(ValueError, match="angular_width: 199 values for 200 samples"):
        fit_width_sigma_scale(true, pred, sigma, angular[:-1])
    with pytest.raises(ValueError, match="need distinct box widths"):
        fit_width_sigma_scale(true, pred, sigma, np.full_like(angular, 0.01), bins=3)
    with pytest.raises(ValueError, match="2 scales and 0 edges given"):
        SigmaScale((0.9, 0.8))
    with pytest.raises(ValueError, match=r"sigma_scale.edges: \[0.02, 0.01\] is not allowed"):
        SigmaScale((0.9, 0.8, 0.7), (0.02, 0.01))
    with pytest.raises(ValueError, match=r"sigma_scale.scales\[1\]: 20.0 is not allowed"):
        SigmaScale((0.9, 20.0), (0.01,))
    with pytest.raises(ValueError, match="a width-binned scale is"):
        SigmaScale.parse({"scale": [0.9]})


@pytest.mark.parametrize("ensemble", [False, True])
def test_binned_scale_steps_the_log_variance_by_box_width_in_the_frozen_graph_too(ensemble):
    torch.manual_seed(2)
    plain = DistanceEnsemble(CFG, 2).eval() if ensemble else DistanceNet(CFG).eval()
    edges = (32.0 / 1104.0, 40.0 / 1104.0)  # between the test boxes' widths (30, 34, 38, 42, 46 px)
    binned = SigmaScale((1.2, 0.9, 0.6), edges)
    scaled = DistanceEnsemble(CFG, 2, sigma_scale=binned) if ensemble else DistanceNet(CFG, sigma_scale=binned)
    scaled.load_state_dict(plain.state_dict())
    scaled.eval()
    x, g = _inputs()
    with torch.no_grad():
        a, b = plain.forward_all(x, g), scaled.forward_all(x, g)
    widths = torch.tensor([30.0 + 4 * k for k in range(5)])  # the boxes of _inputs
    expected = 2 * torch.log(torch.tensor([1.2 if w <= 32 else 0.9 if w <= 40 else 0.6 for w in widths]))
    assert torch.equal(a.mu, b.mu)
    assert torch.allclose(b.log_var - a.log_var, expected, atol=1e-5)
    assert np.allclose(binned.for_widths(widths.numpy() / 1104.0) ** 2, torch.exp(expected).numpy(), atol=1e-5)
    _, log_var, _ = freeze_distance(scaled)(x, g)
    assert torch.allclose(log_var, b.log_var, atol=1e-5)


def test_log_range_nll_is_lowest_for_the_true_sigma():
    true, pred, sigma = _lognormal_sample(20000, 0.10, 0.10, seed=4)
    right = log_range_nll(true, pred, sigma)
    assert right == pytest.approx(0.5 * math.log(2 * math.pi * 0.01) + 0.5, abs=0.02)  # a Gaussian of sigma 0.1
    for wrong in (0.6, 1.6):
        assert log_range_nll(true, pred, scaled_sigma(pred, sigma, wrong)) > right + 0.05
