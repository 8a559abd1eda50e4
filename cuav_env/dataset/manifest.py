"""The dataset manifest: one CSV row per sample, typed reading back.

Coordinates: world ENU (m); angles of the target in the camera frame (deg, see
docs/conventions.md); boxes in full-resolution pixels (x0, y0, x1, y1 pixel edges).
"""

from __future__ import annotations

import csv
from collections.abc import Iterable
from pathlib import Path
from typing import Any

from perception.data import read_rows

MANIFEST = "manifest.csv"
EMPTY_SEQUENCES = "empty_sequences.txt"
COLUMNS: tuple[tuple[str, type], ...] = (
    ("sample_id", str), ("sequence", int), ("frame", int), ("crop_file", str), ("frame_file", str),
    ("model", str), ("payload", str), ("loaded", int), ("payload_color", str), ("world", str),
    ("weather", str), ("view", str), ("mount", str),
    ("box_x0", float), ("box_y0", float), ("box_x1", float), ("box_y1", float),
    ("crop_x0", int), ("crop_y0", int), ("crop_x1", int), ("crop_y1", int),
    ("visible_pixels", int), ("visible_fraction", float), ("truncated", int), ("occluded", int),
    ("payload_visible_pixels", int),
    ("cam_x", float), ("cam_y", float), ("cam_z", float), ("tgt_x", float), ("tgt_y", float), ("tgt_z", float),
    ("distance_m", float), ("azimuth_deg", float), ("elevation_deg", float),
    ("observer_roll_deg", float), ("observer_pitch_deg", float), ("observer_yaw_deg", float),
    ("image_width", int), ("image_height", int), ("hfov_deg", float), ("fx", float), ("seed", int),
)
COLUMN_NAMES = tuple(c for c, _ in COLUMNS)
# columns added after datasets were already generated without them: reading does not require them,
# and resuming such a dataset keeps its own header (the new column stays absent there)
OPTIONAL_COLUMNS = ("payload_visible_pixels",)
_TYPES = dict(COLUMNS)


class ManifestWriter:
    """Appends rows a whole sequence at a time, then flushes, so an interrupted run resumes
    with complete sequences only."""

    def __init__(self, directory: Path):
        self.path = Path(directory) / MANIFEST
        new = not self.path.exists() or self.path.stat().st_size == 0
        fields = COLUMN_NAMES
        if not new:
            with open(self.path, newline="") as fh:
                fields = tuple(next(csv.reader(fh)))
        self._fh = open(self.path, "a", newline="")
        self._writer = csv.DictWriter(self._fh, fieldnames=fields,
                                      extrasaction="raise" if fields == COLUMN_NAMES else "ignore")
        if new:
            self._writer.writeheader()

    def write(self, rows: Iterable[dict[str, Any]]) -> None:
        for row in rows:
            self._writer.writerow({k: (f"{v:.6g}" if isinstance(v, float) else v) for k, v in row.items()})
        self._fh.flush()

    def close(self) -> None:
        self._fh.close()


def _typed(column: str, text: str) -> Any:
    return _TYPES[column](text) if text != "" and column in _TYPES else (None if column in _TYPES else text)


def read_manifest(directory: Path) -> list[dict[str, Any]]:
    """All rows with their types restored; ValueError naming the file if it is not a manifest."""
    required = [c for c in COLUMN_NAMES if c not in OPTIONAL_COLUMNS]
    rows = read_rows(Path(directory) / MANIFEST, required, _typed, what="dataset")
    return [{k: v for k, v in row.items() if k in _TYPES} for row in rows]


def done_sequences(directory: Path) -> set[int]:
    """Sequences already written (rows are written a whole sequence at a time)."""
    path = Path(directory) / MANIFEST
    done: set[int] = set()
    if path.is_file():
        done |= {row["sequence"] for row in read_manifest(directory)}
    empty = Path(directory) / EMPTY_SEQUENCES
    if empty.is_file():
        done |= {int(line) for line in empty.read_text().split()}
    return done


def mark_empty(directory: Path, sequence: int) -> None:
    """Record a sequence in which the target was never visible (so a resume skips it)."""
    with open(Path(directory) / EMPTY_SEQUENCES, "a") as fh:
        fh.write(f"{sequence}\n")
