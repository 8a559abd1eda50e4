"""Fit the error model of ``perception="surrogate"`` from the shipped learned models' outputs on a
held-out dataset, and write it with a figure (README, surrogate; :mod:`perception.surrogate`).

    cuav dataset generate --out runs/surrogate_v1/data_s70 --frames 9600 --seed 70 \\
        --sequence-length 32 --workers 2
    python scripts/fit_surrogate.py --data runs/surrogate_v1/data_s70 \\
        --out perception/weights/surrogate.json --png runs/surrogate_v1/surrogate.png --seed 0

Each sample's box is first passed through the env's detector model (``cuav_env.sensors.detector``,
preset ``default``, generator seeded by ``--seed``): a missed target is dropped (the models never
see it) and the others keep the jittered box the env would hand the models; both models then run
on the crop around that box, exactly as in ``perception="learned"``. Long sequences (``--sequence-
length 32``: about a second at 30 fps) let the frame-to-frame correlation of the errors be measured.
``--data`` must come from a seed none of the shipped models was trained on.
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
import torch  # noqa: E402

from cuav_env.sensors.detector import DetectorConfig, DetectorModel, TruthBox  # noqa: E402
from perception.checkpoints import load_distance, load_payload  # noqa: E402
from perception.data import CropSet, aim_pixels, load_crops  # noqa: E402
from perception.evaluate import forward_distance, predict_payload  # noqa: E402
from perception.learned import DEFAULT_DISTANCE, default_payload  # noqa: E402
from perception.surrogate import QUANTILES, ErrorModel, fit_error_model  # noqa: E402

FPS = 30.0


def detected_boxes(data: CropSet, preset: str, seed: int) -> tuple[list[int], list[tuple[float, ...]]]:
    """Indices of the samples the detector model detects, and its (jittered) box for each."""
    model = DetectorModel(DetectorConfig.preset(preset, field="detector"))
    rng = np.random.default_rng(seed)
    keep, boxes = [], []
    for i, r in enumerate(data.rows):
        tb = TruthBox(1, (r["box_x0"], r["box_y0"], r["box_x1"], r["box_y1"]), float(r["visible_fraction"]),
                      bool(r["truncated"]))
        dets = [d for d in model.detect([tb], r["frame"] / FPS, (int(r["image_width"]), int(r["image_height"])), rng)
                if d.truth_id == 1]
        if dets:
            keep.append(i)
            boxes.append(dets[0].box)
    return keep, boxes


def figure(model: ErrorModel, width: np.ndarray, rel_err: np.ndarray, correct: np.ndarray, path: Path) -> None:
    """Range error quantiles against width with the samples; payload accuracy by bin; the correlations."""
    fig, ax = plt.subplots(1, 3, figsize=(16, 4.6))
    ax[0].scatter(width, 100 * rel_err, s=2, alpha=0.15, color="0.4", label="samples (learned models)")
    w = np.geomspace(max(1.0, width.min()), width.max(), 200)
    for lo, hi, alpha in ((0.05, 0.95, 0.2), (0.25, 0.75, 0.35)):
        ax[0].fill_between(w, [100 * np.expm1(model.log_ratio(x, lo)) for x in w],
                           [100 * np.expm1(model.log_ratio(x, hi)) for x in w], alpha=alpha, color="C0",
                           label=f"surrogate {int(lo * 100)}-{int(hi * 100)} %")
    ax[0].plot(w, [100 * np.expm1(model.log_ratio(x, 0.5)) for x in w], color="C0", label="surrogate median")
    ax[0].plot(w, [100 * model.sigma_log(x) for x in w], "--", color="C3", label="reported 1-sigma (%)")
    ax[0].set(xscale="log", xlabel="detector box width (px)", ylabel="range error (%)", ylim=(-40, 40),
              title="range error of the distance regressor")
    ax[0].legend(fontsize=7)
    centres = [b.width_px for b in model.bins]
    acc = [float(np.mean(correct[_bin_of(model, width) == k])) for k in range(len(model.bins))]
    sur = [0.5 * (np.mean(np.array(b.prob_loaded) >= 0.5) + np.mean(np.array(b.prob_unloaded) < 0.5))
           for b in model.bins]
    ax[1].plot(centres, acc, "o-", label="classifier (threshold 0.5)")
    ax[1].plot(centres, sur, "x--", label="surrogate (balanced, from its quantiles)")
    ax[1].set(xscale="log", xlabel="box width (px, bin median)", ylabel="accuracy", ylim=(0.4, 1.01),
              title="payload accuracy per frame")
    ax[1].legend(fontsize=8)
    for key, corr, c in (("range", model.range_correlation, "C0"), ("payload", model.payload_correlation, "C1"),
                         ("aim", model.aim_correlation, "C2")):
        if corr is None:
            continue
        lags = np.array([x[0] for x in model.meta["lag_correlations"][key]])
        r = np.array([x[1] for x in model.meta["lag_correlations"][key]])
        ax[2].plot(lags, r, "o", color=c, ms=3, label=f"{key}: measured")
        ax[2].plot(lags, [corr.at(lag) for lag in lags], "-", color=c,
                   label=f"{key}: {corr.persistent:.2f} x {corr.rho:.4f}^lag")
    ax[2].set(xlabel="lag (frames at 30 fps)", ylabel="correlation of normal scores", ylim=(0, 1.01),
              title="frame-to-frame correlation of the errors")
    ax[2].legend(fontsize=8)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


def _bin_of(model: ErrorModel, width: np.ndarray) -> np.ndarray:
    """Index of the nearest bin centre in log width (for the figure's per-bin accuracy)."""
    centres = np.log([b.width_px for b in model.bins])
    return np.abs(np.log(width)[:, None] - centres[None, :]).argmin(axis=1)


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--data", type=Path, required=True, help="dataset folder (cuav dataset generate)")
    ap.add_argument("--out", type=Path, required=True, help="error model JSON to write")
    ap.add_argument("--png", type=Path, default=None, help="figure (default: beside --out)")
    ap.add_argument("--card", type=Path, default=None, help="also write a model card (markdown) of the fit")
    ap.add_argument("--detector", default="default", help="detector model preset whose boxes the models see")
    ap.add_argument("--seed", type=int, default=0, help="seed of the detector model's draws")
    ap.add_argument("--threads", type=int, default=1)
    args = ap.parse_args(argv)
    torch.set_num_threads(args.threads)
    start = time.time()
    try:
        data = load_crops(args.data)
    except ValueError as err:
        print(f"error: {err}", file=sys.stderr)
        return 2
    total = len(data)
    keep, boxes = detected_boxes(data, args.detector, args.seed)
    data = data.subset(keep)
    dist, sigma, aims = forward_distance(load_distance(DEFAULT_DISTANCE), data, boxes=boxes)
    prob = predict_payload(load_payload(default_payload()), data, boxes=boxes)
    rows = data.rows
    width = np.array([b[2] - b[0] for b in boxes])
    true = np.array([r["distance_m"] for r in rows])
    loaded = np.array([r["loaded"] for r in rows])
    info = json.loads((args.data / "dataset.json").read_text()).get("config", {})
    command = "python scripts/fit_surrogate.py " + " ".join(argv if argv is not None else sys.argv[1:])
    meta = {"data": str(args.data), "data_seed": info.get("seed"), "sequence_length": info.get("sequence_length"),
            "samples": len(rows), "missed_by_detector": total - len(rows), "detector": args.detector,
            "seed": args.seed, "distance_weights": DEFAULT_DISTANCE.name, "payload_weights": default_payload().name,
            "command": command}
    aim_offset = None if aims is None else aims - aim_pixels(rows)  # the aim head against the true centre
    model = fit_error_model(true, width, dist, sigma, prob, loaded, np.array([r["sequence"] for r in rows]),
                            np.array([r["frame"] for r in rows]), aim_offset=aim_offset,
                            drone_type=[r["model"] for r in rows], frame_interval_s=1.0 / FPS, meta=meta)
    args.out.parent.mkdir(parents=True, exist_ok=True)
    model.save(args.out)
    rel = dist / true - 1.0
    correct = (prob >= 0.5) == (loaded == 1)
    png = args.png or args.out.with_suffix(".png")
    figure(model, width, rel, correct, png)
    print(f"{len(rows)} detected samples of {total} ({total - len(rows)} missed by the detector model), "
          f"{len(model.bins)} width bins")
    lines = [f"| {'bin centre (px)':>15} | {'n':>5} | rel. RMSE | median error | reported sigma | accuracy |",
             "|---|---|---|---|---|---|"]
    for k, b in enumerate(model.bins):
        m = _bin_of(model, width) == k
        lines.append(f"| {b.width_px:15.1f} | {b.n:5d} | {100 * np.sqrt(np.mean(rel[m] ** 2)):8.1f} % | "
                     f"{100 * np.expm1(b.log_ratio[len(QUANTILES) // 2]):11.1f} % | {100 * b.sigma_log:13.1f} % | "
                     f"{np.mean(correct[m]):8.3f} |")
    types = np.array([r["model"] for r in rows])
    lines += ["", "| drone type | n | own bins | rel. RMSE < 12 px | rel. RMSE >= 12 px | accuracy |",
              "|---|---|---|---|---|---|"]
    for t in sorted(set(types.tolist())):
        m = types == t
        small, large = m & (width < 12), m & (width >= 12)
        cells = [f"{100 * np.sqrt(np.mean(rel[k] ** 2)):.1f} %" if k.any() else "n/a" for k in (small, large)]
        lines.append(f"| {t} | {int(m.sum())} | {'yes' if t in model.by_type else 'no (pooled)'} | {cells[0]} | "
                     f"{cells[1]} | {np.mean(correct[m]):.3f} |")
    if aim_offset is not None:
        off = np.linalg.norm(aim_offset, axis=1)
        centre = np.array([((b[0] + b[2]) / 2, (b[1] + b[3]) / 2) for b in boxes])
        box_off = np.linalg.norm(centre - aim_pixels(rows), axis=1)
        lines.append(f"\naim point: median {np.median(off):.2f} px from the true centre (the box centre: "
                     f"{np.median(box_off):.2f} px); per type bins for {sorted(model.by_type)}")
    for key, corr in (("range", model.range_correlation), ("payload", model.payload_correlation),
                      ("aim", model.aim_correlation)):
        if corr is None:
            continue
        lines.append(f"\n{key} errors: correlation {corr.persistent:.3f} x {corr.rho:.4f}^lag (lag in frames at "
                     f"30 fps; measured at lag 1: {model.meta['lag_correlations'][key][0][1]:.3f})")
    print("\n".join(lines))
    seconds = time.time() - start
    if args.card is not None:
        generate = (f"cuav dataset generate --out {args.data} --frames {info.get('frames')} --seed {info.get('seed')} "
                    f"--sequence-length {info.get('sequence_length')}")
        args.card.write_text("\n".join([
            "# Surrogate error model (perception=\"surrogate\")", "",
            f"- file: `{args.out}` ({args.out.stat().st_size / 1e3:.0f} kB, JSON: loading it runs no code)",
            f"- fitted by: `{command}` ({seconds:.0f} s on a 2-core CPU)",
            f"- data: `{generate}` (a seed no shipped model was trained or tested on); {total} frames, "
            f"{len(rows)} detected by the detector model `{args.detector}` (seed {args.seed}), "
            f"{total - len(rows)} missed",
            f"- describes: `{DEFAULT_DISTANCE.name}` (range and sigma) and `{default_payload().name}` "
            "(P(loaded)), run on the crop around each detector box as in perception=\"learned\"",
            "- per bin of detector box width, pooled and for each drone type with enough samples: quantiles of "
            "ln(range / true range), the median reported sigma of log-range, quantiles of P(loaded) per true "
            "label and of the aim head's offset from the true centre (in box widths); between bin centres "
            "interpolated in log width; correlations over frames as below",
            "- checked in the loop against perception=\"learned\" on the same seeded episodes by "
            "`scripts/compare_surrogate.py`: the README's \"Surrogate perception\" section has its command and "
            "figures; refit whenever a shipped model changes", "",
            "## Fitted figures (the samples it was fitted on)", "", *lines, "",
        ]) + "\n")
    print(f"wrote {args.out} and {png}" + (f" and {args.card}" if args.card else "") + f" in {seconds:.0f} s")
    return 0


if __name__ == "__main__":
    sys.exit(main())
