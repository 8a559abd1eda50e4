"""Procedural textures and meshes for the ground, generated in the repo (nothing downloaded).

Files go to a per-user cache directory, named by their content hash, and are regenerated
when missing; the same inputs always give the same pixels.
"""

from __future__ import annotations

import hashlib
import tempfile
import uuid
from pathlib import Path

import numpy as np

CACHE_DIR = Path(tempfile.gettempdir()) / "cuav_pursuit_textures"


def _write_once(name: str, data: bytes) -> Path:
    CACHE_DIR.mkdir(parents=True, exist_ok=True)
    path = CACHE_DIR / name
    if not path.exists():
        tmp = path.with_name(f"{path.stem}.{uuid.uuid4().hex}{path.suffix}")
        tmp.write_bytes(data)
        tmp.replace(path)  # atomic, safe when several processes race
    return path


def value_noise(size: int, cells: int, rng: np.random.Generator) -> np.ndarray:
    """Tileable smooth noise in [0, 1] of shape (size, size) with ``cells`` lattice cells."""
    lattice = rng.random((cells, cells))
    coords = np.arange(size) * cells / size
    i0 = np.floor(coords).astype(int)
    f = coords - i0
    f = f * f * (3 - 2 * f)  # smoothstep
    i1 = (i0 + 1) % cells
    a = lattice[np.ix_(i0, i0)]
    b = lattice[np.ix_(i0, i1)]
    c = lattice[np.ix_(i1, i0)]
    d = lattice[np.ix_(i1, i1)]
    fy, fx = f[:, None], f[None, :]
    return (a * (1 - fx) + b * fx) * (1 - fy) + (c * (1 - fx) + d * fx) * fy


def grass_image(size: int = 256, seed: int = 7) -> np.ndarray:
    """A tileable grass-field texture (RGB uint8) with patches at several scales."""
    rng = np.random.default_rng(seed)
    n = 0.5 * value_noise(size, 4, rng) + 0.3 * value_noise(size, 16, rng) + 0.2 * rng.random((size, size))
    dry = value_noise(size, 3, rng)[..., None]
    green = np.array([70.0, 112.0, 48.0])
    yellow = np.array([122.0, 120.0, 66.0])
    base = green * (1 - 0.45 * dry) + yellow * 0.45 * dry
    img = base * (0.72 + 0.5 * n[..., None])
    return np.clip(img, 0, 255).astype(np.uint8)


def ground_texture(seed: int = 7) -> Path:
    """Path of the grass texture PNG."""
    import imageio.v3 as iio

    img = grass_image(seed=seed)
    data = iio.imwrite("<bytes>", img, extension=".png")
    return _write_once(f"grass_{hashlib.sha1(data).hexdigest()[:12]}.png", data)


def write_ground_mesh(half_size: float, tile: float) -> Path:
    """A square ground OBJ of side ``2*half_size`` m whose texture repeats every ``tile`` m."""
    reps = 2 * half_size / tile
    h = half_size
    text = (f"v {-h} {-h} 0\nv {h} {-h} 0\nv {h} {h} 0\nv {-h} {h} 0\n"
            f"vt 0 0\nvt {reps} 0\nvt {reps} {reps}\nvt 0 {reps}\nvn 0 0 1\n"
            "f 1/1/1 2/2/1 3/3/1\nf 1/1/1 3/3/1 4/4/1\n")
    return _write_once(f"ground_{hashlib.sha1(text.encode()).hexdigest()[:12]}.obj", text.encode())


# --- world textures (issue 3, worlds) ---------------------------------------------------------

def write_png(img: np.ndarray, prefix: str) -> Path:
    """Write an RGB uint8 image as a PNG named by its content hash (encoded only when new)."""
    import cv2

    img = np.ascontiguousarray(img, dtype=np.uint8)
    if img.ndim != 3 or img.shape[2] != 3:
        raise ValueError(f"texture image: shape {img.shape} is not allowed; need (h, w, 3) RGB")
    digest = hashlib.sha1(img.tobytes() + str(img.shape).encode()).hexdigest()[:16]
    path = CACHE_DIR / f"{prefix}_{digest}.png"
    if path.exists():
        return path
    ok, data = cv2.imencode(".png", img[..., ::-1], [cv2.IMWRITE_PNG_COMPRESSION, 1])
    if not ok:  # pragma: no cover - cv2 always encodes uint8 RGB
        raise ValueError(f"texture image {prefix!r}: PNG encoding failed")
    return _write_once(path.name, data.tobytes())


class LatticeNoise:
    """Smooth value noise over the plane, ``noise(x, y)`` in [0, 1] (vectorised, float64).

    A random lattice of ``size`` x ``size`` values, one per ``wavelength`` metres, repeating
    every ``size * wavelength`` m; smoothstep interpolation. Deterministic given ``rng``.
    """

    def __init__(self, rng: np.random.Generator, wavelength: float, size: int = 128):
        if not wavelength > 0:
            raise ValueError(f"noise wavelength: {wavelength!r} is not allowed; need > 0")
        self.wavelength = float(wavelength)
        self.size = size
        self.lattice = rng.random((size, size))
        self.offset = rng.uniform(0, size, 2)

    def __call__(self, x: np.ndarray | float, y: np.ndarray | float) -> np.ndarray:
        gx = np.asarray(x, dtype=float) / self.wavelength + self.offset[0]
        gy = np.asarray(y, dtype=float) / self.wavelength + self.offset[1]
        ix, iy = np.floor(gx), np.floor(gy)
        fx, fy = gx - ix, gy - iy
        fx, fy = fx * fx * (3 - 2 * fx), fy * fy * (3 - 2 * fy)
        n = self.size
        i0, j0 = ix.astype(np.int64) % n, iy.astype(np.int64) % n
        i1, j1 = (i0 + 1) % n, (j0 + 1) % n
        lat = self.lattice
        top = lat[j0, i0] * (1 - fx) + lat[j0, i1] * fx
        bot = lat[j1, i0] * (1 - fx) + lat[j1, i1] * fx
        return top * (1 - fy) + bot * fy


class FractalNoise:
    """Sum of :class:`LatticeNoise` octaves (wavelength halves, weight times ``gain``), in [0, 1]."""

    def __init__(self, rng: np.random.Generator, wavelength: float, octaves: int = 4, gain: float = 0.5):
        self.octaves = [LatticeNoise(rng, wavelength / 2**k) for k in range(octaves)]
        self.weights = np.array([gain**k for k in range(octaves)])
        self.weights /= self.weights.sum()

    def __call__(self, x: np.ndarray | float, y: np.ndarray | float) -> np.ndarray:
        return sum(w * o(x, y) for w, o in zip(self.weights, self.octaves, strict=True))


def tileable_detail(size: int, rng: np.random.Generator, cells: tuple[int, ...] = (8, 32, 64),
                    weights: tuple[float, ...] = (0.5, 0.3, 0.2)) -> np.ndarray:
    """Tileable detail noise (size, size) in [0, 1], mean ~0.5, for breaking up smooth colours."""
    total = sum(w * value_noise(size, c, rng) for c, w in zip(cells, weights, strict=True))
    return total / sum(weights)
