"""Crop datasets for the learned models, from simulated or real data alike.

A dataset is a folder with ``manifest.csv`` and crop images. Required columns (what
``cuav dataset generate`` writes; real data only needs the same columns):
``sample_id, sequence, crop_file, box_x0, box_y0, box_x1, box_y1`` (full-resolution box),
``crop_x0, crop_y0`` (where the crop sits in the full frame), ``loaded, payload,
distance_m, model, image_width, image_height, fx``. Other columns (world, weather, view,
payload_color, ...) are kept for slicing the evaluation.

The network inputs are cut from the crop by the same functions at training and at run
time (:func:`square_region`, :func:`cut`), so what the model sees in the env or on real
frames is what it was trained on.
"""

from __future__ import annotations

import csv
import hashlib
import math
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import cv2
import numpy as np

from perception.angles import angles_to_pixel
from perception.camera_model import Intrinsics

REQUIRED = ("sample_id", "sequence", "crop_file", "box_x0", "box_y0", "box_x1", "box_y1", "crop_x0", "crop_y0",
            "loaded", "payload", "distance_m", "model", "image_width", "image_height", "fx")
_NUMERIC = {"sequence": int, "loaded": int, "image_width": int, "image_height": int, "crop_x0": int, "crop_y0": int,
            "crop_x1": int, "crop_y1": int, "frame": int, "visible_pixels": int, "truncated": int, "occluded": int}


def read_rows(path: Path, required: Sequence[str], convert: Callable[[str, str], Any], what: str = "data"
              ) -> list[dict[str, Any]]:
    """Rows of the CSV ``path`` with values converted by ``convert(column, text)``; ValueError
    naming the file when it is missing, not UTF-8 text or lacks one of the ``required`` columns,
    and naming the row and column of a value ``convert`` refuses."""
    path = Path(path)
    if not path.is_file():
        raise ValueError(f"{what}: {str(path)!r} does not exist; generate a dataset first (cuav dataset generate)")
    try:
        with open(path, newline="", encoding="utf-8") as fh:
            reader = csv.DictReader(fh)
            missing = set(required) - set(reader.fieldnames or ())
            if missing:
                raise ValueError(f"{what}: {str(path)!r} lacks the columns {sorted(missing)}")
            rows = []
            for line, row in enumerate(reader, start=2):  # line 1 is the header
                converted = {}
                for k, v in row.items():
                    try:
                        converted[k] = convert(k, v)
                    except (TypeError, ValueError):
                        raise ValueError(f"{what}: {str(path)!r} line {line}, column {k}: {v!r} is not "
                                         f"{_EXPECTED.get(k, 'a valid value')}") from None
                rows.append(converted)
            return rows
    except UnicodeDecodeError as err:
        raise ValueError(f"{what}: {str(path)!r} is not UTF-8 CSV text ({err.reason} at byte {err.start})") from None


_FLOATS = ("box_x0", "box_y0", "box_x1", "box_y1", "distance_m", "fx")
"""Required columns that must hold numbers (other columns that do not parse as numbers stay text)."""
_EXPECTED = {**{k: "an integer" for k in _NUMERIC}, **{k: "a number" for k in _FLOATS}}
PAYLOADS = ("none", "attached", "hanging")


def _convert(key: str, value: str) -> Any:
    if key in _NUMERIC:
        return _NUMERIC[key](value)
    if key in _FLOATS:
        return float(value)
    try:
        return float(value) if key not in ("sample_id", "crop_file", "frame_file") else value
    except ValueError:
        return value


def check_row(path: Path, line: int, r: dict[str, Any]) -> None:
    """ValueError naming the file, line and column of a value no model can learn from or be scored
    on: a range or focal length that is not a finite positive number, a ``loaded`` other than 0/1,
    a ``payload`` outside :data:`PAYLOADS`, an empty box."""
    where = f"data: {str(path)!r} line {line}"
    for key in ("distance_m", "fx"):
        if not (math.isfinite(r[key]) and r[key] > 0):
            raise ValueError(f"{where}, column {key}: {r[key]!r} is not allowed; expected a finite number > 0")
    if r["loaded"] not in (0, 1):
        raise ValueError(f"{where}, column loaded: {r['loaded']!r} is not allowed; expected 0 or 1")
    if r["payload"] not in PAYLOADS:
        raise ValueError(f"{where}, column payload: {r['payload']!r} is not allowed; choose one of {list(PAYLOADS)}")
    if r["loaded"] != (r["payload"] != "none"):
        raise ValueError(f"{where}: loaded {r['loaded']} contradicts payload {r['payload']!r} (loaded is 1 exactly "
                         "when the payload is attached or hanging)")
    if not (r["box_x1"] > r["box_x0"] and r["box_y1"] > r["box_y0"]):
        raise ValueError(f"{where}: the box ({r['box_x0']}, {r['box_y0']}, {r['box_x1']}, {r['box_y1']}) is empty; "
                         "expected x0 < x1 and y0 < y1")


@dataclass
class CropSet:
    """Crops in memory with their rows (manifest order)."""

    root: Path
    rows: list[dict[str, Any]]
    images: list[np.ndarray]  # RGB uint8 crops

    def __len__(self) -> int:
        return len(self.rows)

    def subset(self, index: Sequence[int]) -> CropSet:
        return CropSet(self.root, [self.rows[i] for i in index], [self.images[i] for i in index])

    def box_in_crop(self, i: int) -> tuple[float, float, float, float]:
        r = self.rows[i]
        return (r["box_x0"] - r["crop_x0"], r["box_y0"] - r["crop_y0"], r["box_x1"] - r["crop_x0"],
                r["box_y1"] - r["crop_y0"])

    def box_width(self) -> np.ndarray:
        return np.array([r["box_x1"] - r["box_x0"] for r in self.rows])


def load_crops(root: Path, limit: int | None = None) -> CropSet:
    """Read ``root/manifest.csv`` and its crops; ValueError naming what is missing."""
    root = Path(root)
    path = root / "manifest.csv"
    rows = read_rows(path, REQUIRED, _convert)
    for line, r in enumerate(rows, start=2):
        check_row(path, line, r)
    if limit is not None:
        rows = rows[:limit]
    if not rows:
        raise ValueError(f"data: {str(path)!r} has no samples")
    images = []
    for r in rows:
        img = cv2.imread(str(root / r["crop_file"]), cv2.IMREAD_COLOR)
        if img is None:
            raise ValueError(f"data: crop {str(root / r['crop_file'])!r} is missing or unreadable")
        images.append(cv2.cvtColor(img, cv2.COLOR_BGR2RGB))
    return CropSet(root, rows, images)


AIM_COLUMNS = ("azimuth_deg", "elevation_deg")


_NORMALISED = Intrinsics(width=1, height=1, fx=1.0, fy=1.0, cx=0.0, cy=0.0)  # pixels = normalised coordinates


def aim_pixels(rows: Sequence[dict[str, Any]]) -> np.ndarray:
    """(N, 2) full-frame pixels (u, v) where each row's target position images: the pinhole
    inverse of its camera-frame ``azimuth_deg`` / ``elevation_deg`` (principal point at the
    image centre, square pixels). ValueError naming the column when a row lacks one."""
    for i, r in enumerate(rows):
        for k in AIM_COLUMNS:
            if not isinstance(r.get(k), float):
                raise ValueError(f"data: row {r.get('sample_id', i)!r} has {k}={r.get(k)!r}; the aim head needs "
                                 f"the target's camera-frame angles in the columns {list(AIM_COLUMNS)}")
    az = np.radians([r["azimuth_deg"] for r in rows])
    el = np.radians([r["elevation_deg"] for r in rows])
    x, y = angles_to_pixel(az, el, _NORMALISED)
    fx = np.array([r["fx"] for r in rows])
    w = np.array([r["image_width"] for r in rows], dtype=float)
    h = np.array([r["image_height"] for r in rows], dtype=float)
    return np.stack([w / 2 + fx * x, h / 2 + fx * y], axis=1)


SEQUENCE_STRIDE = 10_000_000  # sequence ids of the k-th joined dataset are shifted by k x this


def join_crops(sets: Sequence[CropSet]) -> CropSet:
    """One set from several datasets (e.g. generated with different seeds): the k-th set's
    sequence ids are shifted by k x :data:`SEQUENCE_STRIDE` so that a sequence never spans
    two datasets and :func:`split_by_sequence` keeps each one whole; the first set's ids
    (and so its split) are unchanged. Each row gets ``dataset`` = the folder it came from."""
    if not sets:
        raise ValueError("data: no datasets to join")
    rows: list[dict[str, Any]] = []
    images: list[np.ndarray] = []
    for k, s in enumerate(sets):
        if any(r["sequence"] >= SEQUENCE_STRIDE for r in s.rows):
            raise ValueError(f"data: {str(s.root)!r} has sequence ids >= {SEQUENCE_STRIDE}; cannot join it")
        rows += [{**r, "sequence": r["sequence"] + k * SEQUENCE_STRIDE, "dataset": str(s.root)} for r in s.rows]
        images += s.images
    return CropSet(sets[0].root, rows, images)


def split_by_sequence(rows: Sequence[dict[str, Any]], fractions: tuple[float, float, float] = (0.7, 0.15, 0.15),
                      seed: int = 0) -> tuple[list[int], list[int], list[int]]:
    """Train/val/test indices with every sequence wholly in one split (neighbouring frames
    are near copies: splitting by frame would leak the test set into training)."""
    if not math.isclose(sum(fractions), 1.0, abs_tol=1e-6) or min(fractions) < 0:
        raise ValueError(f"fractions: {fractions!r} must be three non-negative numbers summing to 1")
    splits: tuple[list[int], list[int], list[int]] = ([], [], [])
    for i, r in enumerate(rows):
        h = int(hashlib.sha1(f"{seed}:{r['sequence']}".encode()).hexdigest()[:8], 16) / 0xFFFFFFFF
        k = 0 if h < fractions[0] else (1 if h < fractions[0] + fractions[1] else 2)
        splits[k].append(i)
    return splits


def square_region(box: Sequence[float], context: float, min_side: float = 12.0) -> tuple[float, float, float, float]:
    """A square (x0, y0, x1, y1) centred on ``box`` with side = context x its longer side."""
    x0, y0, x1, y1 = box
    side = max(min_side, context * max(x1 - x0, y1 - y0))
    cx, cy = 0.5 * (x0 + x1), 0.5 * (y0 + y1)
    return cx - side / 2, cy - side / 2, cx + side / 2, cy + side / 2


def patch_region(box: tuple[float, float, float, float], context: float = 2.0, min_side: float = 24.0
                 ) -> tuple[int, int, int, int]:
    """The integer full-frame region to render/cut for a detection: wide enough for both
    models' context (their inputs are cut from it with sub-pixel accuracy)."""
    x0, y0, x1, y1 = square_region(box, context, min_side)
    return int(np.floor(x0)) - 1, int(np.floor(y0)) - 1, int(np.ceil(x1)) + 1, int(np.ceil(y1)) + 1


def clipped_patch_region(box: tuple[float, float, float, float], width: int, height: int
                         ) -> tuple[int, int, int, int]:
    """:func:`patch_region` clipped to a ``width`` x ``height`` frame (at least one pixel each way)."""
    x0, y0, x1, y1 = patch_region(box)
    x0, y0 = min(max(0, x0), width - 1), min(max(0, y0), height - 1)
    return x0, y0, min(width, max(x1, x0 + 1)), min(height, max(y1, y0 + 1))


def cut(image: np.ndarray, region: Sequence[float], size: tuple[int, int], interpolation: int = cv2.INTER_LINEAR
        ) -> np.ndarray:
    """``region`` of ``image`` (sub-pixel, edges replicated outside) resampled to ``size`` = (w, h)."""
    x0, y0, x1, y1 = region
    w, h = size
    sx, sy = (x1 - x0) / w, (y1 - y0) / h
    # affine map from output pixel centres to input coordinates
    m = np.array([[sx, 0.0, x0 + 0.5 * sx - 0.5], [0.0, sy, y0 + 0.5 * sy - 0.5]], dtype=np.float64)
    if sx > 1.5 or sy > 1.5:  # shrinking a lot: pre-blur to avoid aliasing
        k = int(2 * round(max(sx, sy) / 2) + 1)
        image = cv2.GaussianBlur(image, (k, k), 0)
    return cv2.warpAffine(image, m, (w, h), flags=interpolation | cv2.WARP_INVERSE_MAP, borderMode=cv2.BORDER_REPLICATE)


def shared_fx(rows: Sequence[dict[str, Any]]) -> float | None:
    """The focal length (px) every frame of ``rows`` shares (within 0.1 %): one camera; else None."""
    fx = np.array([float(r["fx"]) for r in rows])
    if len(fx) == 0 or fx.max() > fx.min() * 1.001:
        return None
    return float(np.median(fx))


def resample_crop(img: np.ndarray, box: Sequence[float], scale: float
                  ) -> tuple[np.ndarray, tuple[float, float, float, float]]:
    """``img`` area-resampled by ``scale`` (< 1: fewer pixels) and ``box`` (in its pixels) with it."""
    h, w = img.shape[:2]
    nw, nh = max(1, round(w * scale)), max(1, round(h * scale))
    sx, sy = nw / w, nh / h
    out = cv2.resize(img, (nw, nh), interpolation=cv2.INTER_AREA)
    return out, (box[0] * sx, box[1] * sy, box[2] * sx, box[3] * sy)


def resampled_fx(fx: float, before: np.ndarray, after: np.ndarray) -> float:
    """Pixels per radian of ``after``, ``before`` (a crop of a camera with focal length ``fx``) resampled."""
    return fx * (after.shape[1] / before.shape[1])


def to_tensor_layout(batch: np.ndarray) -> np.ndarray:
    """(N, H, W, 3) uint8 -> (N, 3, H, W) float32 in [0, 1]."""
    return np.ascontiguousarray(batch.transpose(0, 3, 1, 2), dtype=np.float32) * np.float32(1.0 / 255.0)


@dataclass(frozen=True)
class Augment:
    """Training-time perturbations that matter here: detector-like box jitter, blur, JPEG,
    noise, colour and contrast (haze) changes, horizontal flips (the classifier's ``flip``; for the
    range tasks ``mirror_p``, which mirrors the full-frame geometry too), and optionally a hue
    rotation (``hue_p``) and a lower resolution (``rescale_p``). All draws from ``rng``."""

    box_shift: float = 0.03  # std of the box centre shift, in box sizes (the detector model: 0.03)
    box_scale: float = 0.05  # std of log box scale (the detector model: 0.05)
    blur_p: float = 0.3
    jpeg_p: float = 0.3
    noise_p: float = 0.3
    haze_p: float = 0.2
    flip: bool = True
    hue_p: float = 0.0  # chance of rotating the crop's hue by a uniform angle: payload colours the
    # generator never paints become seen ones (greys, black and white keep theirs: no saturation)
    rescale_p: float = 0.0  # chance of showing the crop as a camera with fewer pixels per radian would
    rescale_min: float = 0.5  # the smallest such scale (log-uniform in [rescale_min, 1])
    mirror_p: float = 0.0  # range tasks: chance of mirroring the scene left-right (box, geometry and aim with it)

    def rescale(self, img: np.ndarray, box: Sequence[float], rng: np.random.Generator
                ) -> tuple[np.ndarray, tuple[float, float, float, float]]:
        """``img`` area-downsampled by a random s in [rescale_min, 1] and ``box`` (in its pixels) with it.

        With one training camera the pixel count of a box *is* its angular size, and a net may learn
        to range from how much detail it sees; another camera breaks that (README, flight camera).
        Downsampling the crop is that scene seen by a camera with fx x s: the focal-normalised
        geometry is unchanged, only the detail goes."""
        return resample_crop(img, box, math.exp(rng.uniform(math.log(self.rescale_min), 0.0)))

    def jitter_box(self, box: Sequence[float], rng: np.random.Generator) -> tuple[float, float, float, float]:
        x0, y0, x1, y1 = box
        w, h = x1 - x0, y1 - y0
        cx = 0.5 * (x0 + x1) + rng.normal(0.0, self.box_shift) * w
        cy = 0.5 * (y0 + y1) + rng.normal(0.0, self.box_shift) * h
        w, h = w * math.exp(rng.normal(0.0, self.box_scale)), h * math.exp(rng.normal(0.0, self.box_scale))
        return cx - w / 2, cy - h / 2, cx + w / 2, cy + h / 2

    def image(self, img: np.ndarray, rng: np.random.Generator) -> np.ndarray:
        out = img
        if self.hue_p > 0 and rng.random() < self.hue_p:  # no draw at hue_p 0: older recipes replay exactly
            out = rotate_hue(out, float(rng.uniform(0.0, 360.0)))
        if rng.random() < self.blur_p:
            out = cv2.GaussianBlur(out, (0, 0), float(rng.uniform(0.3, 1.2)))
        f = out.astype(np.float32)
        gain = rng.uniform(0.8, 1.2) * rng.uniform(0.95, 1.05, size=3)
        mean = f.mean()
        f = (f - mean) * rng.uniform(0.8, 1.2) + mean
        f = f * gain.astype(np.float32)
        if rng.random() < self.haze_p:
            a = rng.uniform(0.05, 0.35)
            f = f * (1 - a) + a * rng.uniform(150, 220)
        if rng.random() < self.noise_p:
            f = f + rng.normal(0.0, rng.uniform(1.0, 5.0), size=f.shape).astype(np.float32)
        out = np.clip(f, 0, 255).astype(np.uint8)
        if rng.random() < self.jpeg_p:
            ok, buf = cv2.imencode(".jpg", out, [cv2.IMWRITE_JPEG_QUALITY, int(rng.integers(40, 96))])
            out = cv2.imdecode(buf, cv2.IMREAD_UNCHANGED) if ok else out
        return out


def rotate_hue(img: np.ndarray, degrees: float) -> np.ndarray:
    """``img`` (H, W, 3 uint8) with every pixel's hue turned by ``degrees``; saturation and value
    are kept, so grey, black and white pixels do not change."""
    hsv = cv2.cvtColor(img, cv2.COLOR_RGB2HSV)  # OpenCV's 8-bit hue runs 0..179 (2 degrees a step)
    hsv[..., 0] = ((hsv[..., 0].astype(np.int32) + int(round(degrees / 2.0))) % 180).astype(np.uint8)
    return cv2.cvtColor(hsv, cv2.COLOR_HSV2RGB)
