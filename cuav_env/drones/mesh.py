"""Turns a list of coloured primitives into one textured triangle mesh (OBJ + palette PNG).

PyBullet allows at most 16 shapes in one visual-shape array and gives a mesh one colour, so
a detailed airframe is written as a single mesh whose texture is a small colour palette:
every part's vertices point at their colour's texel. One body, one mesh, one texture, and
the triangle count stays under our control (TinyRenderer processes every triangle of every
drawn body, even for a tiny region of interest).
"""

from __future__ import annotations

import hashlib
import math
import tempfile
import uuid
from pathlib import Path

import numpy as np

from cuav_env.drones.visuals import Part

PALETTE_CELLS = 8  # palette is PALETTE_CELLS x PALETTE_CELLS colours
CELL_PX = 4
CYLINDER_SEGMENTS = 12
DISC_SEGMENTS = 20  # rotor discs are large and flat: rounder outline
_CACHE_DIR = Path(tempfile.gettempdir()) / "cuav_pursuit_meshes"


def _rot(euler: tuple[float, float, float]) -> np.ndarray:
    r, p, y = euler
    cr, sr, cp, sp, cy, sy = math.cos(r), math.sin(r), math.cos(p), math.sin(p), math.cos(y), math.sin(y)
    rz = np.array([[cy, -sy, 0], [sy, cy, 0], [0, 0, 1]])
    ry = np.array([[cp, 0, sp], [0, 1, 0], [-sp, 0, cp]])
    rx = np.array([[1, 0, 0], [0, cr, -sr], [0, sr, cr]])
    return rz @ ry @ rx


def _box(size: tuple[float, float, float]) -> tuple[np.ndarray, np.ndarray, list[tuple[int, int, int]]]:
    hx, hy, hz = (0.5 * s for s in size)
    verts, norms, faces = [], [], []
    for axis in range(3):
        for sign in (-1.0, 1.0):
            n = np.zeros(3)
            n[axis] = sign
            u, v = [a for a in range(3) if a != axis]
            base = len(verts)
            for du, dv in ((-1, -1), (1, -1), (1, 1), (-1, 1)):
                c = np.zeros(3)
                c[axis] = sign
                c[u], c[v] = du, dv
                verts.append(c * (hx, hy, hz))
                norms.append(n)
            # counter-clockwise seen from outside
            if np.dot(np.cross(verts[base + 1] - verts[base], verts[base + 2] - verts[base]), n) > 0:
                faces += [(base, base + 1, base + 2), (base, base + 2, base + 3)]
            else:
                faces += [(base, base + 2, base + 1), (base, base + 3, base + 2)]
    return np.array(verts), np.array(norms), faces


def _cylinder(radius: float, length: float, segments: int) -> tuple[np.ndarray, np.ndarray, list]:
    verts, norms, faces = [], [], []
    h = 0.5 * length
    angles = [2 * math.pi * i / segments for i in range(segments)]
    for a in angles:  # side ring, smooth normals
        c, s = math.cos(a), math.sin(a)
        verts += [(radius * c, radius * s, -h), (radius * c, radius * s, h)]
        norms += [(c, s, 0.0), (c, s, 0.0)]
    for i in range(segments):
        j = (i + 1) % segments
        a0, a1, b0, b1 = 2 * i, 2 * i + 1, 2 * j, 2 * j + 1
        faces += [(a0, b0, b1), (a0, b1, a1)]
    for z, nz in ((h, 1.0), (-h, -1.0)):  # caps
        centre = len(verts)
        verts.append((0.0, 0.0, z))
        norms.append((0.0, 0.0, nz))
        ring = len(verts)
        for a in angles:
            verts.append((radius * math.cos(a), radius * math.sin(a), z))
            norms.append((0.0, 0.0, nz))
        for i in range(segments):
            j = (i + 1) % segments
            faces.append((centre, ring + i, ring + j) if nz > 0 else (centre, ring + j, ring + i))
    return np.array(verts), np.array(norms), faces


def _sphere(radius: float, rings: int = 5, segments: int = 8) -> tuple[np.ndarray, np.ndarray, list]:
    verts, norms, faces = [], [], []
    for i in range(rings + 1):
        th = math.pi * i / rings
        for j in range(segments):
            ph = 2 * math.pi * j / segments
            n = (math.sin(th) * math.cos(ph), math.sin(th) * math.sin(ph), math.cos(th))
            verts.append(tuple(radius * c for c in n))
            norms.append(n)
    for i in range(rings):
        for j in range(segments):
            a = i * segments + j
            b = i * segments + (j + 1) % segments
            c, d = a + segments, b + segments
            faces += [(a, c, d), (a, d, b)]
    return np.array(verts), np.array(norms), faces


def part_geometry(part: Part) -> tuple[np.ndarray, np.ndarray, list[tuple[int, int, int]]]:
    """Vertices (N, 3), normals (N, 3) and triangles of ``part`` in the body frame."""
    if part.kind == "box":
        v, n, f = _box(part.size)
    elif part.kind == "cylinder":
        radius, length = part.size[0], part.size[1]
        v, n, f = _cylinder(radius, length, DISC_SEGMENTS if radius > 10 * length else CYLINDER_SEGMENTS)
    elif part.kind == "sphere":
        v, n, f = _sphere(part.size[0])
    else:
        raise ValueError(f"part.kind: {part.kind!r} is not allowed; choose one of ['box', 'cylinder', 'sphere']")
    rot = _rot(part.euler)
    return v @ rot.T + np.asarray(part.pos), n @ rot.T, f


def _palette(colors: list[tuple[float, float, float, float]]) -> np.ndarray:
    if len(colors) > PALETTE_CELLS**2:
        raise ValueError(f"mesh colours: {len(colors)} distinct colours; at most {PALETTE_CELLS**2} allowed")
    img = np.zeros((PALETTE_CELLS * CELL_PX, PALETTE_CELLS * CELL_PX, 3), dtype=np.uint8)
    for k, rgba in enumerate(colors):
        r, c = divmod(k, PALETTE_CELLS)
        img[r * CELL_PX:(r + 1) * CELL_PX, c * CELL_PX:(c + 1) * CELL_PX] = np.round(np.array(rgba[:3]) * 255)
    return img


def write_mesh(parts: list[Part], directory: Path | None = None) -> tuple[Path, Path, int]:
    """Write ``parts`` as one OBJ with a palette texture; returns (obj, png, triangle count).

    Files are named by a hash of their content, so identical drones share them and PyBullet's
    mesh cache never serves a stale file.
    """
    import imageio.v3 as iio

    colors: list[tuple[float, float, float, float]] = []
    v_lines, vt_lines, vn_lines, f_lines = [], [], [], []
    offset = 0
    n_tri = 0
    for part in parts:
        if part.color not in colors:
            colors.append(part.color)
        k = colors.index(part.color)
        r, c = divmod(k, PALETTE_CELLS)
        u = (c + 0.5) / PALETTE_CELLS
        v_tex = 1.0 - (r + 0.5) / PALETTE_CELLS
        verts, norms, faces = part_geometry(part)
        v_lines += [f"v {x:.5f} {y:.5f} {z:.5f}" for x, y, z in verts]
        vn_lines += [f"vn {x:.4f} {y:.4f} {z:.4f}" for x, y, z in norms]
        vt_lines.append(f"vt {u:.5f} {v_tex:.5f}")
        t = len(vt_lines)
        for a, b, cc in faces:
            f_lines.append(f"f {a + offset + 1}/{t}/{a + offset + 1} {b + offset + 1}/{t}/{b + offset + 1} "
                           f"{cc + offset + 1}/{t}/{cc + offset + 1}")
        offset += len(verts)
        n_tri += len(faces)
    obj_text = "\n".join(["# cuav-pursuit procedural drone mesh", *v_lines, *vt_lines, *vn_lines, *f_lines]) + "\n"
    palette = _palette(colors)
    digest = hashlib.sha1(obj_text.encode() + palette.tobytes()).hexdigest()[:16]
    directory = directory or _CACHE_DIR
    directory.mkdir(parents=True, exist_ok=True)
    obj_path, png_path = directory / f"{digest}.obj", directory / f"{digest}.png"
    if not obj_path.exists():
        tmp = obj_path.with_suffix(f".{uuid.uuid4().hex}.tmp")
        tmp.write_text(obj_text)
        tmp.replace(obj_path)  # atomic: several processes may build the same drone at once
    if not png_path.exists():
        tmp = png_path.with_suffix(f".{uuid.uuid4().hex}.tmp.png")
        iio.imwrite(tmp, palette)
        tmp.replace(png_path)
    return obj_path, png_path, n_tri
