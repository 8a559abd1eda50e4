"""Exporters: YOLO and COCO labels, and the published per-frame annotation line.

YOLO/COCO describe the images actually saved: the full frames when the dataset has them,
otherwise the crops (boxes then in crop pixels); YOLO's copy of them is hard links under ``yolo/``.
The published line (SPEC §2) is
``Frame Flag Xtl Ytl Xbr Ybr Xcam Ycam Zcam Xdrone Ydrone Zdrone`` per sequence, boxes in
full-resolution pixels and positions in the NED convention of the published (AirSim) data:
x = north, y = east, z = down, metres, from our ENU world frame.
"""

from __future__ import annotations

import json
import os
import shutil
from collections import defaultdict
from pathlib import Path
from typing import Any

from cuav_env.dataset.manifest import read_manifest

CLASS_SETS = {"drone": ("drone",), "payload": ("drone_unloaded", "drone_loaded")}


def _image_geometry(row: dict[str, Any], use_frames: bool) -> tuple[str, int, int, tuple[float, float, float, float]]:
    """(file, width, height, box in that image's pixels)."""
    box = (row["box_x0"], row["box_y0"], row["box_x1"], row["box_y1"])
    if use_frames:
        return row["frame_file"], row["image_width"], row["image_height"], box
    cx0, cy0 = row["crop_x0"], row["crop_y0"]
    side = row["crop_x1"] - cx0
    return row["crop_file"], side, row["crop_y1"] - cy0, (box[0] - cx0, box[1] - cy0, box[2] - cx0, box[3] - cy0)


def _class_id(row: dict[str, Any], classes: str) -> int:
    return 0 if classes == "drone" else int(row["loaded"])


YOLO_SPLITS = ("train", "val", "test")


def _link_or_copy(src: Path, dst: Path) -> None:
    """``dst`` as a hard link to ``src`` (no second copy of the pixels), or a copy across file systems."""
    if dst.exists():
        dst.unlink()
    try:
        os.link(src, dst)
    except OSError:
        shutil.copy2(src, dst)


def export_yolo(directory: Path, classes: str = "drone", seed: int = 0) -> Path:
    """``yolo/`` in the layout YOLO trainers (Ultralytics, YOLOv5/v7) read: ``images/<split>/<image>`` (hard
    links to the dataset's images), ``labels/<split>/<image>.txt`` (class cx cy w h, normalised) beside
    them, and ``data.yaml``; the train / val / test split is 70/15/15 by *sequence* (``seed``: the split's,
    as ``cuav train`` draws it), so no sequence's near-identical frames sit on both sides. Returns ``yolo/``.

    Note: full frames are written downscaled when ``full_frame_width`` was set; YOLO's
    normalised coordinates are unaffected by that.
    """
    from perception.data import split_by_sequence

    if classes not in CLASS_SETS:
        raise ValueError(f"classes: {classes!r} is not allowed; choose one of {sorted(CLASS_SETS)}")
    directory = Path(directory)
    rows = read_manifest(directory)
    use_frames = bool(rows) and all(r["frame_file"] for r in rows)
    root = directory / "yolo"
    for part in ("images", "labels"):
        for split in YOLO_SPLITS:
            (root / part / split).mkdir(parents=True, exist_ok=True)
    for split, indices in zip(YOLO_SPLITS, split_by_sequence(rows, seed=seed), strict=True):
        for i in indices:
            row = rows[i]
            file, w, h, (x0, y0, x1, y1) = _image_geometry(row, use_frames)
            _link_or_copy(directory / file, root / "images" / split / Path(file).name)
            line = f"{_class_id(row, classes)} {(x0 + x1) / 2 / w:.6f} {(y0 + y1) / 2 / h:.6f} " \
                   f"{(x1 - x0) / w:.6f} {(y1 - y0) / h:.6f}\n"
            (root / "labels" / split / (Path(file).stem + ".txt")).write_text(line)
    names = CLASS_SETS[classes]
    (root / "data.yaml").write_text(
        f"# written by cuav dataset export --format yolo (split by sequence, seed {seed})\npath: {root.resolve()}\n"
        f"train: images/train\nval: images/val\ntest: images/test\nnc: {len(names)}\nnames: {list(names)}\n")
    return root


def export_coco(directory: Path, classes: str = "drone") -> Path:
    """``coco.json`` with images, annotations (bbox x, y, w, h) and per-annotation attributes."""
    if classes not in CLASS_SETS:
        raise ValueError(f"classes: {classes!r} is not allowed; choose one of {sorted(CLASS_SETS)}")
    rows = read_manifest(directory)
    use_frames = bool(rows) and all(r["frame_file"] for r in rows)
    images, annotations = [], []
    for i, row in enumerate(rows):
        file, w, h, (x0, y0, x1, y1) = _image_geometry(row, use_frames)
        images.append({"id": i, "file_name": file, "width": w, "height": h, "sequence": row["sequence"],
                       "frame": row["frame"]})
        annotations.append({
            "id": i, "image_id": i, "category_id": _class_id(row, classes), "iscrowd": 0,
            "bbox": [x0, y0, x1 - x0, y1 - y0], "area": (x1 - x0) * (y1 - y0),
            "attributes": {k: row[k] for k in ("model", "payload", "payload_color", "world", "weather", "view",
                                               "distance_m", "azimuth_deg", "elevation_deg", "visible_fraction")},
        })
    coco = {"info": {"description": "cuav-pursuit air-to-air dataset", "images": "frames" if use_frames else "crops"},
            "images": images, "annotations": annotations,
            "categories": [{"id": k, "name": n} for k, n in enumerate(CLASS_SETS[classes])]}
    path = Path(directory) / "coco.json"
    path.write_text(json.dumps(coco))
    return path


def enu_to_ned(x: float, y: float, z: float) -> tuple[float, float, float]:
    """ENU (east, north, up) -> NED (north, east, down)."""
    return y, x, -z


def published_lines(rows: list[dict[str, Any]]) -> list[str]:
    """Annotation lines of one sequence, ``Frame Flag Xtl Ytl Xbr Ybr Xcam Ycam Zcam Xdrone Ydrone Zdrone``."""
    out = []
    for row in sorted(rows, key=lambda r: r["frame"]):
        cam = enu_to_ned(row["cam_x"], row["cam_y"], row["cam_z"])
        tgt = enu_to_ned(row["tgt_x"], row["tgt_y"], row["tgt_z"])
        out.append(f"{row['frame']} 1 {row['box_x0']:.0f} {row['box_y0']:.0f} {row['box_x1']:.0f} {row['box_y1']:.0f} "
                   + " ".join(f"{v:.3f}" for v in (*cam, *tgt)))
    return out


def export_published(directory: Path) -> Path:
    """``annotations/sequence_<n>.txt``, one per sequence, in the published line format."""
    by_seq: dict[int, list[dict[str, Any]]] = defaultdict(list)
    for row in read_manifest(directory):
        by_seq[row["sequence"]].append(row)
    folder = Path(directory) / "annotations"
    folder.mkdir(exist_ok=True)
    header = "Frame Flag Xtl Ytl Xbr Ybr Xcam Ycam Zcam Xdrone Ydrone Zdrone"
    for seq, rows in by_seq.items():
        (folder / f"sequence_{seq:06d}.txt").write_text("\n".join([header, *published_lines(rows)]) + "\n")
    return folder
