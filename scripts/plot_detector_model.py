"""Plot the detector model: detection probability vs box width, and confidence distributions.

Left: ``pd_curve`` of every preset, with the empirical detection rate of the ``default``
model (Monte Carlo) on top, and the effect of occlusion. Right: the confidence of true
detections of small / large targets vs that of false alarms (``default`` preset).

    .venv/bin/python scripts/plot_detector_model.py --out runs/detector_model.png
"""

from __future__ import annotations

import argparse
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

from cuav_env.sensors.detector import DetectorConfig, DetectorModel, TruthBox, pd_curve  # noqa: E402

SIZE = (1920, 1080)


def empirical_rate(model: DetectorModel, width: float, n: int, rng: np.random.Generator,
                   visible: float = 1.0) -> float:
    """Fraction of ``n`` frames in which a target ``width`` px wide is detected."""
    truth = [TruthBox(0, (900.0, 500.0, 900.0 + width, 500.0 + max(width / 2, 1.0)), visible)]
    hits = sum(any(d.truth_id == 0 for d in model.detect(truth, 0.0, SIZE, rng)) for _ in range(n))
    return hits / n


def confidences(model: DetectorModel, width: float, frames: int, rng: np.random.Generator
                ) -> tuple[list[float], list[float]]:
    """(true-detection confidences, false-alarm confidences) over ``frames`` frames."""
    truth = [TruthBox(0, (900.0, 500.0, 900.0 + width, 500.0 + width / 2))]
    tc, fc = [], []
    for _ in range(frames):
        for d in model.detect(truth, 0.0, SIZE, rng):
            (tc if d.truth_id == 0 else fc).append(d.confidence)
    return tc, fc


def main() -> None:
    """Draw the figure and write it to ``--out``."""
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--out", type=Path, default=Path("runs/detector_model.png"))
    ap.add_argument("--draws", type=int, default=1500, help="Monte Carlo draws per width")
    args = ap.parse_args()
    rng = np.random.default_rng(0)
    fig, (ax0, ax1) = plt.subplots(1, 2, figsize=(12, 4.5))

    w = np.linspace(0, 40, 401)
    for name in sorted(DetectorConfig.PRESETS):
        cfg = DetectorConfig.preset(name)
        ax0.plot(w, pd_curve(w, cfg), label=f"{name} (w50={cfg.w50_px:g} px, k={cfg.k_px:g} px)")
    default = DetectorModel("default")
    ws = np.array([2, 4, 6, 7, 8, 10, 12, 16, 20, 30, 40], dtype=float)
    emp = [empirical_rate(default, x, args.draws, rng) for x in ws]
    ax0.plot(ws, emp, "ko", ms=4, label=f"default, simulated ({args.draws} draws)")
    occl = [empirical_rate(default, x, args.draws, rng, visible=0.5) for x in ws]
    ax0.plot(ws, occl, "s", color="tab:red", ms=4, label="default, 50 % visible (simulated)")
    ax0.set_xlabel("box width (px, 1080p)")
    ax0.set_ylabel("P(detect)")
    ax0.set_title("Detection probability: p_max / (1 + exp(-(w - w50) / k))")
    ax0.grid(alpha=0.3)
    ax0.legend(fontsize=8, loc="lower right")
    ax0.set_ylim(-0.02, 1.02)

    model = DetectorModel(DetectorConfig.preset("default").replace(fa_rate=3.0))
    bins = np.linspace(0, 1, 41)
    fa_all: list[float] = []
    for width, colour in ((8.0, "tab:orange"), (20.0, "tab:green"), (60.0, "tab:blue")):
        tc, fc = confidences(model, width, 3000, rng)
        fa_all += fc
        ax1.hist(tc, bins=bins, density=True, histtype="step", lw=1.8, color=colour,
                 label=f"true, {width:g} px wide (mean {np.mean(tc):.2f})")
    ax1.hist(fa_all, bins=bins, density=True, histtype="stepfilled", alpha=0.35, color="tab:gray",
             label=f"false alarms (mean {np.mean(fa_all):.2f})")
    ax1.set_xlabel("confidence")
    ax1.set_ylabel("density")
    ax1.set_title("Confidence (default preset)")
    ax1.legend(fontsize=8, loc="upper left")
    ax1.grid(alpha=0.3)
    fig.tight_layout()
    args.out.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(args.out, dpi=110)
    print(f"wrote {args.out}")


if __name__ == "__main__":
    main()
