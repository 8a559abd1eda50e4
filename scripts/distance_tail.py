"""Where the distance regressor's error tail lives, and whether the payload classifier knows it.

On each test set: the relative RMSE per drone type (with each type's share of the squared error
at >= 12 px, the figure without it, and without its boxes cut by the image border) and what the
predicted sigma says about the cut boxes and about the frames more than 20 % off. Then two checks of whether
the payload network's pooled features (the trunk the pipeline runs anyway) hold the missing cue:

* a linear probe of the drone type on those features;
* a stacking test: a small MLP on the features, the regressor's log-range and sigma and its own box
  geometry inputs (``perception.inputs.geometry_tensor``), fitted to the regressor's log error on
  ``--fit`` sets (sets neither model was trained on), then applied to the test sets.

    python scripts/distance_tail.py --fit runs/perception_v10/data_train_s19 runs/perception_v10/data_train_s20 \\
        runs/perception_v10/data_train_s21 --test runs/perception_v10/data_test_s2 runs/perception_v10/data_test_s6 \\
        --json runs/perception_v11/distance_tail.json
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

import numpy as np
import torch
from tqdm import tqdm

from perception.checkpoints import load_distance, load_payload
from perception.data import CropSet, load_crops
from perception.evaluate import _batches, distance_metrics, predict_distance
from perception.inputs import geometry_tensor, images_to_tensor, payload_patch
from perception.learned import DEFAULT_DISTANCE, DEFAULT_PAYLOAD

TAIL = 0.2  # a frame "in the tail" is more than 20 % off


def extract(payload, distance, data: CropSet, label: str) -> dict[str, np.ndarray]:
    """Pooled payload features, the regressor's range and sigma, and the truth of every sample."""
    pooled: dict[str, torch.Tensor] = {}
    hook = payload.backbone.avgpool.register_forward_hook(lambda m, i, o: pooled.__setitem__("x", o.flatten(1)))
    feats = []
    with torch.no_grad():
        for s in tqdm(_batches(len(data), 256), desc=f"features {label}", leave=False):
            payload(images_to_tensor([payload_patch(data.images[i], data.box_in_crop(i), payload.cfg)
                                      for i in range(s.start, s.stop)]))
            feats.append(pooled["x"].numpy())
    hook.remove()
    d, sigma = predict_distance(distance, data)
    rows = data.rows
    geometry = geometry_tensor([(r["box_x0"], r["box_y0"], r["box_x1"], r["box_y1"]) for r in rows],
                               [r["fx"] for r in rows], [r["image_width"] for r in rows],
                               [r["image_height"] for r in rows]).numpy()
    return {"f": np.concatenate(feats), "d": d, "sigma": sigma, "w": data.box_width(), "geometry": geometry,
            "true": np.array([r["distance_m"] for r in rows], float),
            "cut": np.array([bool(r.get("truncated", 0)) for r in rows]),
            "model": np.array([str(r["model"]) for r in rows])}


def sigma_report(z: dict[str, np.ndarray]) -> dict[str, dict[str, float]]:
    """Within-1-sigma fraction and the median sigma / range of slices at >= 12 px."""
    rel = np.abs(z["d"] - z["true"]) / z["true"]
    zscore = np.abs(z["d"] - z["true"]) / z["sigma"]
    wide = z["w"] >= 12
    out = {}
    for name, m in (("all", wide), ("cut_by_border", wide & z["cut"]), ("tail", wide & (rel > TAIL))):
        if m.any():
            out[name] = {"n": int(m.sum()), "within_1sigma": float(np.mean(zscore[m] <= 1)),
                         "median_sigma_rel": float(np.median(z["sigma"][m] / z["d"][m])),
                         "median_abs_z": float(np.median(zscore[m]))}
    return out


def type_breakdown(z: dict[str, np.ndarray]) -> dict[str, dict[str, float | int | None]]:
    """Per drone type at >= 12 px: its share of the squared relative error, the set's relative RMSE
    without it, its own without the boxes cut by the border, and its cut boxes' count and error."""
    wide = z["w"] >= 12
    sq = ((z["d"] - z["true"]) / z["true"]) ** 2
    out = {}
    for name in sorted(set(z["model"])):
        is_type = wide & (z["model"] == name)
        out[name] = {"share_of_sq_error": float(sq[is_type].sum() / sq[wide].sum()) if wide.any() else None,
                     "rel_rmse_without_it": _rel_rmse(z["d"], z["true"], wide & (z["model"] != name)),
                     "rel_rmse_whole_box": _rel_rmse(z["d"], z["true"], is_type & ~z["cut"]),
                     "n_cut": int((is_type & z["cut"]).sum()),
                     "rel_rmse_cut": _rel_rmse(z["d"], z["true"], is_type & z["cut"])}
    return out


def _rel_rmse(pred: np.ndarray, true: np.ndarray, mask: np.ndarray) -> float | None:
    return float(np.sqrt(np.mean(((pred[mask] - true[mask]) / true[mask]) ** 2))) if mask.any() else None


def _inputs(z: dict[str, np.ndarray]) -> np.ndarray:
    own = np.stack([np.log(z["d"]), np.log(z["sigma"] / z["d"])], 1)  # the regressor's output
    return np.concatenate([z["f"], own, z["geometry"]], 1).astype(np.float32)


def type_probe(fit: dict[str, np.ndarray], tests: dict[str, dict[str, np.ndarray]], epochs: int, seed: int
               ) -> dict[str, float | None]:
    """Accuracy at >= 12 px of a linear probe of the drone type on the payload features (None
    where a test set has no box that wide of a type seen in ``fit``)."""
    torch.manual_seed(seed)
    types = sorted(set(fit["model"]))
    mu, sd = fit["f"].mean(0), fit["f"].std(0) + 1e-6
    x = torch.tensor((fit["f"] - mu) / sd, dtype=torch.float32)
    y = torch.tensor([types.index(t) for t in fit["model"]])
    probe = torch.nn.Linear(x.shape[1], len(types))
    opt = torch.optim.AdamW(probe.parameters(), 1e-2, weight_decay=1e-4)
    for _ in range(epochs):
        for b in torch.randperm(len(x)).split(1024):
            loss = torch.nn.functional.cross_entropy(probe(x[b]), y[b])
            opt.zero_grad()
            loss.backward()
            opt.step()
    out = {}
    with torch.no_grad():
        for name, z in tests.items():
            pred = probe(torch.tensor((z["f"] - mu) / sd, dtype=torch.float32)).argmax(1).numpy()
            known = np.isin(z["model"], types) & (z["w"] >= 12)
            truth = np.array([types.index(t) if t in types else -1 for t in z["model"]])
            out[name] = float(np.mean(pred[known] == truth[known])) if known.any() else None
    return out


def stacking(fit: dict[str, np.ndarray], tests: dict[str, dict[str, np.ndarray]], epochs: int, seed: int
             ) -> dict[str, list[dict[str, float | None]]]:
    """Relative RMSE at >= / < 12 px of the regressor corrected by an MLP fitted to its log error,
    every 5 epochs (one row per check; None where a test set has no box of that width)."""
    torch.manual_seed(seed)
    xs = _inputs(fit)
    mu, sd = xs.mean(0), xs.std(0) + 1e-6
    x = torch.tensor((xs - mu) / sd)
    y = torch.tensor(np.log(fit["true"] / fit["d"]), dtype=torch.float32)
    net = torch.nn.Sequential(torch.nn.Linear(x.shape[1], 256), torch.nn.ReLU(), torch.nn.Dropout(0.2),
                              torch.nn.Linear(256, 1))
    opt = torch.optim.AdamW(net.parameters(), 1e-3, weight_decay=1e-3)
    rng = np.random.default_rng(seed)
    out: dict[str, list[dict[str, float | None]]] = {name: [] for name in tests}
    for epoch in tqdm(range(1, epochs + 1), desc="stacking", leave=False):
        net.train()
        for b in np.array_split(rng.permutation(len(x)), max(1, len(x) // 512)):
            loss = torch.nn.functional.smooth_l1_loss(net(x[b]).squeeze(1), y[b], beta=0.05)
            opt.zero_grad()
            loss.backward()
            opt.step()
        if epoch % 5:
            continue
        net.eval()
        with torch.no_grad():
            for name, z in tests.items():
                corrected = z["d"] * np.exp(net(torch.tensor((_inputs(z) - mu) / sd)).squeeze(1).numpy())
                wide = z["w"] >= 12
                out[name].append({"epoch": epoch, "rel_rmse_ge12px": _rel_rmse(corrected, z["true"], wide),
                                  "rel_rmse_lt12px": _rel_rmse(corrected, z["true"], ~wide)})
    return out


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--fit", nargs="+", required=True, help="dataset folders neither model was trained on")
    ap.add_argument("--test", nargs="+", required=True, help="test dataset folders")
    ap.add_argument("--weights-payload", default=str(DEFAULT_PAYLOAD))
    ap.add_argument("--weights-distance", default=str(DEFAULT_DISTANCE))
    ap.add_argument("--epochs", type=int, default=30, help="epochs of the stacking MLP and the type probe")
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--threads", type=int, default=2)
    ap.add_argument("--json", required=True)
    args = ap.parse_args(argv)
    torch.set_num_threads(args.threads)
    payload, distance = load_payload(Path(args.weights_payload)), load_distance(Path(args.weights_distance))
    parts = [extract(payload, distance, load_crops(Path(f)), Path(f).name) for f in args.fit]
    fit = {k: np.concatenate([p[k] for p in parts]) for k in parts[0]}
    tests, per_type, sigma = {}, {}, {}
    for folder in args.test:
        data = load_crops(Path(folder))
        z = tests[folder] = extract(payload, distance, data, Path(folder).name)
        metrics = distance_metrics(z["d"], data)
        per_type[folder] = {"rel_rmse_ge12px": metrics["rel_rmse_ge12px"], "by_model": metrics["rel_rmse_by_model"],
                            "ge12px_breakdown": type_breakdown(z)}
        sigma[folder] = sigma_report(z)
    result = {"command": "python scripts/distance_tail.py " + " ".join(argv if argv is not None else sys.argv[1:]),
              "weights": {"payload": args.weights_payload, "distance": args.weights_distance},
              "fit_samples": int(len(fit["d"])), "seed": args.seed, "per_type": per_type, "sigma": sigma,
              "type_probe_accuracy_ge12px": type_probe(fit, tests, args.epochs, args.seed),
              "stacking": stacking(fit, tests, args.epochs, args.seed)}
    Path(args.json).parent.mkdir(parents=True, exist_ok=True)
    Path(args.json).write_text(json.dumps(result, indent=2))
    for folder in args.test:
        stacked = [s["rel_rmse_ge12px"] for s in result["stacking"][folder] if s["rel_rmse_ge12px"] is not None]
        print(f"{folder}: rel. RMSE >= 12 px {per_type[folder]['rel_rmse_ge12px']}; stacked, over the epochs: "
              f"{[round(v, 4) for v in stacked]}; type probe {result['type_probe_accuracy_ge12px'][folder]}; "
              f"sigma at >= 12 px: {sigma[folder]}")
    print(f"wrote {args.json}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
