"""Reproduces the shipped perception weights and their model cards, end to end.

    python scripts/train_perception.py --train-frames 24000 --test-frames 6000 --epochs 15 \
        --payload-epochs 18 --payload-classes 3 --aim-weight 20 \
        --train-seed 1 --test-seed 2 --extra-seeds 11 12 --out runs/perception_v4 --install

1. generates the training set (seed --train-seed, 8-frame sequences), one more training set
   per --extra-seeds seed (2-frame sequences: more independent scenes per frame) and a test
   set with a seed never used for training (--test-seed), with `cuav dataset generate`;
2. trains the payload classifier, our distance regressor and the published distance CNN
   on all training sets (split by sequence; early stopping on its validation part);
3. evaluates all three (plus the classical method) on the test set: JSON + PNGs;
4. measures inference speed; writes model cards (the published CNN gets one too: it is the
   comparison `cuav evaluate perception` runs by default); with --install copies the weights and
   cards into perception/weights/ (what the env's learned mode loads by default).

Each card's notes (how a model was really built when it came from a chain of runs) are read from
``--notes FILE`` (the shipped ones: perception/weights/card_notes.md) and ``--*-note`` lines.
"""

from __future__ import annotations

import argparse
import json
import shlex
import shutil
import subprocess
import sys
import time
from pathlib import Path
from typing import Any

from cuav_cli.perception_cmd import train_model
from cuav_cli.perception_eval_cmd import evaluate_perception
from perception.checkpoints import load_distance, load_payload
from perception.distance.sigma_scale import SigmaScale
from perception.speed import inference_speed

ROOT = Path(__file__).resolve().parents[1]
# the quick distance models first: their checkpoints are usable while the payload classifier trains
MODELS = {"distance": ("distance", "ours", "distance.pt"),
          "published": ("distance", "published", "published_distance.pt"),
          "payload": ("payload", "ours", "payload.pt")}


def _generate(out: Path, frames: int, seed: int, sequence_length: int | None = None, run: bool = True,
              workers: int = 1) -> str:
    """Run ``cuav dataset generate`` (it resumes a finished or partial folder) unless ``run`` is
    false; returns its command (without ``--workers``: the folder is the same for any count)."""
    args = ["--out", str(out), "--frames", str(frames), "--seed", str(seed)]
    if sequence_length is not None:
        args += ["--sequence-length", str(sequence_length)]
    if run:
        subprocess.run([sys.executable, "-m", "cuav_cli.main", "dataset", "generate", *args,
                        "--workers", str(workers)], check=True)
    return "cuav dataset generate " + " ".join(args)


LIMITS = ("Targets under ~12 px wide (an FPV beyond ~25 m, a Quadrotor beyond ~65 m with the 82° 1080p "
          "camera) carry only a few pixels of payload; accuracy and range there are bounded by the "
          "information in the image, see the by-width tables above. For the payload classifier the limit "
          "is the payload's own size (15 cm x fx / distance, `accuracy_by_payload_px`), not the box's: a "
          "12 px Inspire is ~80 m away, where its payload is ~2 px.")
BASELINE_LIMITS = ("The published architecture exactly (SPEC §3: 80 x 150 crop, four conv layers, the box width "
                   "and height beside it), trained by our trainer on the same kind of data as ours. It is a "
                   "comparison, not a model to use: the pipeline never loads it; `cuav evaluate perception` "
                   "reports it as `distance.baseline_*`.")


def _scale_text(calibration: dict) -> str:
    return SigmaScale.parse(calibration["sigma_scale"]).describe(calibration.get("fx_px"))


NOTE_SECTIONS = {"payload": "payload.md", "distance": "distance.md", "published_distance": "published_distance.md"}


def read_card_notes(path: Path) -> dict[str, list[str]]:
    """Notes for the cards from a Markdown file: a ``## payload`` / ``## distance`` /
    ``## published_distance`` section per card, each note a ``- `` item at the start of a line (the
    lines after it continue it, so a wrapped line may itself begin with "- " when indented). Text
    before the first section is a preamble and is not copied."""
    notes: dict[str, list[str]] = {}
    section = None
    try:
        lines = path.read_text(encoding="utf-8").splitlines()
    except (OSError, UnicodeDecodeError) as exc:
        raise ValueError(f"--notes: cannot read {path}: {exc}") from None
    for number, raw in enumerate(lines, 1):
        line = raw.strip()
        if line.startswith("## "):
            section = line[3:].strip()
            if section not in NOTE_SECTIONS:
                raise ValueError(f"--notes: {path} line {number}: section {section!r} is not one of "
                                 f"{', '.join(NOTE_SECTIONS)}")
            notes.setdefault(section, [])
        elif section is None or not line:
            continue
        elif raw.startswith("- "):
            notes[section].append(line[2:].strip())
        elif notes[section]:
            notes[section][-1] += " " + line
        else:
            raise ValueError(f"--notes: {path} line {number}: text before the first '- ' note of section "
                             f"{section!r}")
    return notes


def _card(name: str, kind: str, weights: Path, meta: dict, train_cmd: str, data_cmd: str, test_cmd: str,
          metrics: dict, speed: dict, eval_cmd: str, card_cmd: str, notes: list[str] | None = None,
          limits: str = LIMITS) -> str:
    size_mb = weights.stat().st_size / 1e6
    lines = [f"# {name}", "", f"- file: `perception/weights/{weights.name}` ({size_mb:.2f} MB, {kind})",
             f"- trained by: `{train_cmd}`",
             *([f"- fine-tuned from: `{meta['init'].get('weights')}`"
                + (f" (a {meta['init']['input_size']} px input)" if "input_size" in meta["init"] else "")
                + f", itself trained by `{meta['init'].get('command')}`"] if meta.get("init") else []),
             *([f"- sigma calibrated by: `{meta['calibration'].get('command')}` (scale "
                f"{_scale_text(meta['calibration'])}, on {meta['calibration'].get('n')} crops of "
                f"`{meta['calibration'].get('data')}`; the weights are unchanged)"] if meta.get("calibration") else []),
             *([f"- training camera recorded by: `{meta['canonical_fx'].get('command')}` (canonical_fx "
                f"{meta['canonical_fx']['fx']:.1f} px: crops of a longer focal length are resampled to it; the "
                "weights are unchanged)"] if isinstance(meta.get("canonical_fx"), dict) else []),
             f"- training data: `{data_cmd}`",
             f"- test data (seed never used for training): `{test_cmd}`",
             f"- evaluation: `{eval_cmd}`",
             f"- split: by sequence, 70/15/15 (seed {meta.get('seed')}); epochs run {meta.get('epochs_run')}, "
             f"training time {meta.get('train_seconds', 0) / 60:.1f} min on a 2-core CPU",
             f"- this card: `{card_cmd}`",
             *[f"- note: {n}" for n in notes or []], "",
             "## Metrics on the test set", "", "```json", json.dumps(metrics, indent=2), "```", "",
             *(["## Speed (one CPU core)", "", "```json", json.dumps(speed, indent=2), "```", ""] if speed else []),
             "## Limits", "", limits, ""]
    return "\n".join(lines)


def trained_on(meta: dict[str, Any]) -> str:
    """The card's data line for a checkpoint trained on folders this run did not generate: every folder's
    generator configuration (``data_info_all``; checkpoints before it hold the first folder's alone)."""
    every = meta.get("data_info_all")
    info = (f"configurations (per folder) {json.dumps(every, sort_keys=True)}" if every and len(every) > 1
            else f"configuration {json.dumps(meta.get('data_info', {}), sort_keys=True)}")
    return f"trained on {meta.get('data')} (not generated by this run) with the generator {info}"


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--train-frames", type=int, default=24000)
    ap.add_argument("--workers", type=int, default=1, help="processes generating each dataset (the same frames)")
    ap.add_argument("--test-frames", type=int, default=6000)
    ap.add_argument("--train-seed", type=int, default=1)
    ap.add_argument("--test-seed", type=int, default=2)
    ap.add_argument("--extra-seeds", type=int, nargs="*", default=[],
                    help="also generate a training set per seed (into OUT/data_train_sSEED) and train on all")
    ap.add_argument("--extra-frames", type=int, default=18000, help="frames per extra training set")
    ap.add_argument("--extra-sequence-length", type=int, default=2,
                    help="frames per sequence in the extra sets (short: more independent scenes per frame)")
    ap.add_argument("--epochs", type=int, default=20)
    ap.add_argument("--payload-epochs", type=int, default=None, help="epochs of the payload classifier "
                    "(default: --epochs)")
    ap.add_argument("--payload-classes", type=int, default=2, choices=(2, 3),
                    help="payload head: 2 (loaded/unloaded) or 3 (none/attached/hanging; P(loaded) = the sum)")
    ap.add_argument("--aim-weight", type=float, default=None, help="distance: weight of the aim-point head "
                    "(0: none; default: the DistanceConfig default)")
    ap.add_argument("--seed", type=int, default=0, help="training seed")
    ap.add_argument("--out", default="runs/perception")
    ap.add_argument("--install", action="store_true", help="copy weights + cards into perception/weights/")
    ap.add_argument("--only", nargs="*", choices=MODELS, default=list(MODELS),
                    help="train only these models (none: evaluate and write the cards only, without "
                         "generating the training sets); the others must "
                         "already be in --out (their recorded training command is kept)")
    ap.add_argument("--payload-note", action="append", default=[], help="a line for the payload card (repeatable)")
    ap.add_argument("--distance-note", action="append", default=[], help="a line for the distance card (repeatable)")
    ap.add_argument("--published-note", action="append", default=[],
                    help="a line for the published-CNN baseline's card (repeatable)")
    ap.add_argument("--notes", type=Path, default=None, help="a Markdown file of notes for the cards (sections "
                    "'## payload', '## distance', '## published_distance' of '- ' items); they come before the "
                    "--*-note lines")
    args = ap.parse_args(argv)
    try:
        file_notes = read_card_notes(args.notes) if args.notes else {}
    except ValueError as exc:
        ap.error(str(exc))
    card_cmd = shlex.join(["python", "scripts/train_perception.py", *(sys.argv[1:] if argv is None else argv)])
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    t0 = time.perf_counter()
    train_dir, test_dir = out / "data_train", out / "data_test"
    if args.test_seed in (args.train_seed, *args.extra_seeds):
        ap.error(f"--test-seed: {args.test_seed} is also a training seed; the test set needs a seed of its own")
    training = bool(args.only)  # with nothing to train, the training sets are only named, not generated
    data_cmd = _generate(train_dir, args.train_frames, args.train_seed, run=training, workers=args.workers)
    train_dirs = [train_dir]
    for seed in args.extra_seeds:
        train_dirs.append(out / f"data_train_s{seed}")
        data_cmd += "; " + _generate(train_dirs[-1], args.extra_frames, seed, args.extra_sequence_length,
                                     run=training, workers=args.workers)
    test_cmd = _generate(test_dir, args.test_frames, args.test_seed, workers=args.workers)
    from perception.checkpoints import checkpoint_meta

    cmds: dict[str, str] = {}
    data_cmds: dict[str, str] = {}
    for name, (task, arch, file) in MODELS.items():
        data_cmds[file] = data_cmd
        if name not in args.only:
            if not (out / file).is_file():
                ap.error(f"--only: {name} is not trained here and {out / file} does not exist; add {name} to --only")
            meta = checkpoint_meta(out / file, task if arch == "ours" else "published_distance")
            cmds[file] = meta["command"]
            if [Path(d).resolve() for d in str(meta.get("data", "")).split()] != [d.resolve() for d in train_dirs]:
                data_cmds[file] = trained_on(meta)
            continue
        data_args = " ".join(str(d) for d in train_dirs)
        epochs = args.payload_epochs or args.epochs if task == "payload" else args.epochs
        extra = {"payload": f" --classes {args.payload_classes}", "published": " --arch published",
                 "distance": f" --aim-weight {args.aim_weight:g}" if args.aim_weight is not None else ""}[name]
        cmd = f"cuav train {task} --data {data_args} --out {out / file} --epochs {epochs} --seed {args.seed}{extra}"
        cmds[file] = cmd
        train_model(task, train_dirs, out / file, arch=arch, epochs=epochs, seed=args.seed, log=out / f"{file}.csv",
                    command=cmd, classes=args.payload_classes,
                    aim_weight=args.aim_weight if name == "distance" else None)
    eval_cmd = (f"cuav evaluate perception --data {test_dir} --weights-payload {out / 'payload.pt'} "
                f"--weights-distance {out / 'distance.pt'} --baseline {out / 'published_distance.pt'} "
                f"--json {out / 'evaluation.json'} --out {out}")
    result = evaluate_perception(test_dir, out, out / "payload.pt", out / "distance.pt",
                                 out / "published_distance.pt")
    speed = inference_speed(load_payload(out / "payload.pt"), load_distance(out / "distance.pt"))
    result["speed"] = speed
    result["total_minutes"] = (time.perf_counter() - t0) / 60
    (out / "evaluation.json").write_text(json.dumps(result, indent=2) + "\n")

    pm = {k: result["payload"][k] for k in ("accuracy", "accuracy_20_100m", "accuracy_ge12px", "accuracy_lt12px",
                                            "accuracy_ge12px_20_100m",
                                            "accuracy_by_model", "accuracy_by_width", "ece")}
    pm["accuracy_by_payload"] = result["payload"]["accuracy_by_payload"]
    pm["accuracy_by_payload_px"] = result["payload"]["accuracy_by_payload_px"]
    for key in ("accuracy_ge12px_payload_visible", "accuracy_loaded_ge12px_by_payload_visible_px"):
        if key in result["payload"]:  # test sets generated since the manifest has payload_visible_pixels
            pm[key] = result["payload"][key]
    dm = {k: result["distance"][k] for k in ("rmse_m", "rmse_20_100m", "rel_rmse_ge12px", "rel_rmse_lt12px",
                                             "rel_rmse_ge12px_20_100m", "rel_rmse_lt12px_20_100m",
                                             "baseline_rmse_m", "classical_rmse_m", "within_1sigma", "within_2sigma",
                                             "nll_log_range", "rmse_by_bin", "rel_rmse_by_model",
                                             "rel_rmse_ge12px_by")}
    dm["within_1sigma_by_width"] = {k: v["within_1sigma"] for k, v in result["distance"]["by_width"].items()}
    if "detector_boxes" in result["distance"].get("aim", {}):  # aim point vs box centre, detector-like boxes
        dm["aim_detector_boxes"] = {k: v for k, v in result["distance"]["aim"]["detector_boxes"].items()
                                    if k not in ("by_width", "by_payload", "note")}
    three_way = load_payload(out / "payload.pt").cfg.num_classes == 3
    cards = {
        "payload.md": _card("Payload classifier (none / attached / hanging; P(loaded) = attached + hanging)"
                            if three_way else "Payload classifier (loaded / unloaded)", "payload", out / "payload.pt",
                            checkpoint_meta(out / "payload.pt", "payload"), cmds["payload.pt"], data_cmds["payload.pt"],
                            test_cmd, pm, {k: v for k, v in speed.items() if "payload" in k or k == "threads"},
                            eval_cmd, card_cmd, [*file_notes.get("payload", []), *args.payload_note]),
        "distance.md": _card("Distance regressor (focal-normalised, with uncertainty)", "distance",
                             out / "distance.pt", checkpoint_meta(out / "distance.pt", "distance"),
                             cmds["distance.pt"], data_cmds["distance.pt"], test_cmd, dm,
                             {k: v for k, v in speed.items() if "distance" in k or k == "threads"}, eval_cmd,
                             card_cmd, [*file_notes.get("distance", []), *args.distance_note]),
    }
    bm = {k: result["distance"]["baseline"][k] for k in ("rmse_m", "rmse_20_100m", "rel_rmse_ge12px",
                                                         "rel_rmse_lt12px", "rmse_by_bin")}
    cards["published_distance.md"] = _card(
        "Published distance CNN (+ box size): the comparison baseline", "published_distance",
        out / "published_distance.pt", checkpoint_meta(out / "published_distance.pt", "published_distance"),
        cmds["published_distance.pt"], data_cmds["published_distance.pt"], test_cmd, bm, {}, eval_cmd, card_cmd,
        [*file_notes.get("published_distance", []), *args.published_note], limits=BASELINE_LIMITS)
    for name, text in cards.items():
        (out / name).write_text(text)
    if args.install:
        dest = ROOT / "perception" / "weights"
        dest.mkdir(exist_ok=True)
        for name in ("payload.pt", "distance.pt", "published_distance.pt", *cards):
            shutil.copy(out / name, dest / name)
        shutil.copy(out / "evaluation.json", dest / "evaluation.json")
    print(json.dumps({"payload": pm, "distance": dm, "speed": speed}, indent=2))
    return 0


if __name__ == "__main__":
    sys.exit(main())
