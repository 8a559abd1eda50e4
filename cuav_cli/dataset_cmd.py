"""``cuav dataset generate | stats | export``."""

from __future__ import annotations

import argparse
import json
from pathlib import Path

from perception.validation import check_output


def _generate(args: argparse.Namespace) -> int:
    from cuav_env.dataset.config import DatasetConfig
    from cuav_env.dataset.generator import generate
    from cuav_env.dataset.stats import dataset_stats, plot_stats

    options = {"frames": args.frames, "seed": args.seed, "sequence_length": args.sequence_length,
               "full_frames": args.full_frames}
    for name in ("models", "payloads", "colors", "worlds", "weathers", "views", "mounts"):
        if getattr(args, name):
            options[name] = getattr(args, name)
    if args.distance:
        options["distance_m"] = args.distance
    if args.border_p:
        options["border_p"] = args.border_p
    if args.camera:
        options["camera"] = {"preset": args.camera}
    if args.full_frame_width is not None:
        options["full_frame_width"] = args.full_frame_width
    cfg = DatasetConfig.from_dict(options)
    out = check_output("out", args.out, folder=True)
    summary = generate(cfg, out, workers=args.workers)
    stats = dataset_stats(out)
    plot_stats(out, out / "stats.png")
    print(json.dumps({"run": summary, "dataset": stats}, indent=2))
    print(f"wrote {out}/manifest.csv, crops/, stats.png")
    return 0


def _stats(args: argparse.Namespace) -> int:
    from cuav_env.dataset.stats import dataset_stats, plot_stats

    out = check_output("out", args.out, folder=False) if args.out else Path(args.dir) / "stats.png"
    stats = dataset_stats(Path(args.dir))
    plot_stats(Path(args.dir), out)
    print(json.dumps(stats, indent=2))
    print(f"wrote {out}")
    return 0


def _export(args: argparse.Namespace) -> int:
    from cuav_env.dataset.exporters import export_coco, export_published, export_yolo

    d = Path(args.dir)
    if args.format == "published" and args.classes is not None:
        raise ValueError(f"--classes: {args.classes!r} given with --format published, whose layout has no classes "
                         "(YOLO and COCO have)")
    classes = args.classes or "drone"
    if args.format == "yolo":
        where = export_yolo(d, classes)
    elif args.format == "coco":
        where = export_coco(d, classes)
    else:
        where = export_published(d)
    print(f"wrote {where}")
    return 0


def add_dataset_parser(sub: argparse._SubParsersAction) -> None:
    ds = sub.add_parser("dataset", help="air-to-air dataset: generate, stats, export")
    dsub = ds.add_subparsers(dest="dataset_command", required=True)
    gen = dsub.add_parser("generate", help="render crops (and full frames) with a CSV manifest; resumable")
    gen.add_argument("--out", required=True)
    gen.add_argument("--frames", type=int, required=True)
    gen.add_argument("--seed", type=int, default=0)
    gen.add_argument("--workers", type=int, default=1,
                     help="processes rendering sequences at once (the folder is the same for any number)")
    gen.add_argument("--sequence-length", type=int, default=8, help="consecutive frames per sequence (30 fps)")
    gen.add_argument("--models", nargs="+", help="drone types (default: all five)")
    gen.add_argument("--payloads", nargs="+", help="none attached hanging")
    gen.add_argument("--colors", nargs="+", help="payload colours (default: black orange grey)")
    gen.add_argument("--worlds", nargs="+")
    gen.add_argument("--weathers", nargs="+")
    gen.add_argument("--views", nargs="+", help="above level below")
    gen.add_argument("--mounts", nargs="+", help="gimbal fixed")
    gen.add_argument("--distance", nargs=2, type=float, metavar=("MIN", "MAX"))
    gen.add_argument("--border-p", type=float, default=0.0,
                     help="chance of planning a sequence's target on an image edge, its box cut by it (default 0)")
    gen.add_argument("--camera", help="camera preset: sim (1080p, 82 deg), flight (1080p, 62.7 deg) "
                                      "or hd720 (720p, 82 deg)")
    gen.add_argument("--full-frames", action="store_true", help="also save every full frame (JPEG)")
    gen.add_argument("--full-frame-width", type=int, help="downscale saved full frames to this width")
    gen.set_defaults(func=_generate)
    st = dsub.add_parser("stats", help="dataset-statistics figure (PNG) and counts")
    st.add_argument("dir")
    st.add_argument("--out", help="PNG path (default DIR/stats.png)")
    st.set_defaults(func=_stats)
    ex = dsub.add_parser("export", help="YOLO labels, COCO JSON or the published annotation lines")
    ex.add_argument("dir")
    ex.add_argument("--format", choices=("yolo", "coco", "published"), required=True)
    ex.add_argument("--classes", choices=("drone", "payload"), default=None,
                    help="one class (drone, the default), or unloaded/loaded (YOLO, COCO)")
    ex.set_defaults(func=_export)
