"""Worlds: they build, their ground height is what collides, culling changes no pixel but hides
far tiles, a reset never rebuilds them, they are deterministic, ROI renders stay crops."""

from __future__ import annotations

import gc
import math

import numpy as np
import pybullet as p
import pytest

from cuav_env.camera_config import CameraConfig
from cuav_env.config import EnvConfig
from cuav_env.drones.catalog import get_spec
from cuav_env.envs.pursuit import PursuitEnv
from cuav_env.sensors.camera import Camera, CameraPose
from cuav_env.sensors.ground import GroundConfig
from cuav_env.world import World
from cuav_env.worlds import WORLDS, Frustum, build_scene
from cuav_env.worlds.landscape import INNER, LandscapeTerrain

_worlds: dict[str, World] = {}


@pytest.fixture(scope="module")
def worlds():
    yield _worlds
    for w in _worlds.values():
        w.close()
    _worlds.clear()


def get(worlds: dict, name: str) -> World:
    if name not in worlds:
        worlds[name] = World(world=name)
        worlds[name].add_drone(get_spec("phantom"), position=(40.0, 10.0, 25.0))
    return worlds[name]


def look_at(eye, target) -> CameraPose:
    eye, target = np.asarray(eye, dtype=float), np.asarray(target, dtype=float)
    fwd = (target - eye) / np.linalg.norm(target - eye)
    right = np.cross(fwd, [0.0, 0.0, 1.0])
    right /= np.linalg.norm(right)
    return CameraPose(eye, np.column_stack([right, np.cross(fwd, right), fwd]))


def camera_for(world: World, supersample: int = 1, width: int = 480) -> Camera:
    cam = Camera(world.client, CameraConfig(width=width, height=width * 9 // 16, hfov_deg=82.0,
                                            supersample=supersample))
    if world.ground_id is not None:
        cam.ground = (world.ground_id, world.scene.ground_config or GroundConfig())
    return cam


POSES = [((0, 0, 30), (100, 30, 20)), ((50, -40, 60), (150, -150, 10)), ((-20, 10, 15), (-200, 100, 40)),
         ((0, 0, 80), (180, -150, 0)), ((30, 20, 25), (60, 25, 26))]


@pytest.mark.parametrize("name", WORLDS)
def test_every_world_builds_with_its_budget(worlds, name):
    scene = get(worlds, name).scene
    assert scene.name == name
    if name == "flat":
        assert scene.tiles == [] and scene.triangles == 2
        return
    assert len(scene.tiles) > 5 and len(scene.obstacles) > 5
    assert scene.triangles < 200_000, "TinyRenderer pays for every drawn triangle"
    assert max(t.triangles for t in scene.tiles) < 4_000, "a tile is what an ROI pays for when it is in view"
    assert len(scene.tiles) < 800, "every body costs each render, hidden or not"


def _ray_z(world: World, x: float, y: float) -> float:
    hit = p.rayTest([x, y, 2000.0], [x, y, -500.0], physicsClientId=world.client)[0]
    assert hit[0] >= 0, f"no collision geometry under ({x:.1f}, {y:.1f})"
    return hit[3][2]


def test_landscape_ground_height_is_the_collision_surface(worlds):
    world = get(worlds, "landscape")
    terrain = world.scene.terrain
    rng = np.random.default_rng(3)
    wx0, wy0, wx1, wy1 = terrain.water_rect
    pts = np.vstack([rng.uniform(-INNER, INNER, (150, 2)), rng.uniform(-2000, 2000, (80, 2)),
                     np.column_stack([rng.uniform(wx0, wx1, 40), rng.uniform(wy0, wy1, 40)])])
    heights = [world.ground_height(x, y) for x, y in pts]
    errors = [abs(_ray_z(world, x, y) - h) for (x, y), h in zip(pts, heights, strict=True)]
    assert max(errors) < 1e-3
    assert np.ptp(heights) > 50.0, "hills and mountains, not a plane"
    assert any(abs(h - terrain.water_level) < 1e-9 for h in heights), "the lake surface counts as ground"
    assert world.clearance(0.0, 0.0) < 3.0, "the spawn area around the origin is open"


@pytest.mark.parametrize("name", ["blocks", "citypark"])
def test_flat_worlds_collide_at_ground_or_building_top(worlds, name):
    world = get(worlds, name)
    rng = np.random.default_rng(4)
    tops_hit = 0
    for x, y in rng.uniform(-450, 450, (300, 2)):
        z = _ray_z(world, x, y)
        assert world.ground_height(x, y) == 0.0
        if world.scene.obstacles.top(x, y) == -math.inf:
            assert abs(z) < 1e-6
        elif z > 0.5:  # a block or building: its top is what clearance reports (trees do not collide)
            tops_hit += 1
            assert world.clearance(x, y) >= z - 1e-6
    assert tops_hit > 0


@pytest.mark.parametrize("name", ["blocks", "landscape", "citypark"])
def test_culling_changes_no_pixel(worlds, name):
    world = get(worlds, name)
    cam = camera_for(world)
    rois = [(0, 0, 37, 23), (443, 0, 480, 31), (200, 120, 260, 161), (230, 125, 261, 146), (0, 0, 480, 270)]
    for eye, tgt in POSES:
        pose = look_at(eye, tgt)
        for roi in rois:
            cam.cull = None
            world.show_all()
            plain = cam.render_roi(pose, roi)
            cam.cull = world.visible_for
            culled = cam.render_roi(pose, roi)
            assert np.array_equal(plain.seg, culled.seg), "a tile in view was culled"
            d = np.abs(plain.rgb.astype(int) - culled.rgb.astype(int)).max(axis=2)
            if name == "landscape":  # TinyRenderer's textured terrain: one pixel in ~1e6 alternates by
                assert (d > 0).sum() <= 2 and d.max() <= 2  # a level between identical renders
            else:
                assert d.max() == 0
    cam.cull = None


@pytest.mark.parametrize("name", ["landscape", "citypark"])
def test_culling_hides_the_tiles_a_small_roi_cannot_see(worlds, name):
    world = get(worlds, name)
    cam = camera_for(world, width=1920)
    cam.cull = world.visible_for
    k = cam.intrinsics
    hidden = []
    for eye, tgt in POSES:
        cam._raw(look_at(eye, tgt), (int(k.cx) - 15, int(k.cy) - 10, int(k.cx) + 16, int(k.cy) + 11), (31, 21))
        hidden.append(world.scene.hidden_count)
    cam.render(look_at(*POSES[0]), size=(160, 90))
    full = world.scene.hidden_count
    n = len(world.scene.tiles)
    assert min(hidden) > 0.9 * n, f"{hidden} of {n} tiles hidden"
    assert full < min(hidden), "a full frame needs more tiles than a small ROI"
    world.show_all()
    assert world.scene.hidden_count == 0


def test_frustum_box_test_is_exact_for_a_thin_view():
    """Known cases, then random boxes against points sampled inside a thin, tilted frustum:
    a box holding a frustum point is never culled, and the edge-edge axes cull boxes that
    the face planes alone would keep."""
    intr = (1104.0, 1104.0, 960.0, 540.0)
    pose = look_at((0, 0, 10), (100, 0, 10))
    fr = Frustum.from_camera(pose, (959, 539, 961, 541), intr, 0.05, 2000.0)
    centres = np.array([[50.0, 0.0, 10.0], [50.0, 0.0, 5.0], [50.0, 30.0, 10.0], [-50.0, 0.0, 10.0],
                        [3000.0, 0.0, 10.0]])
    halves = np.array([[1.0, 1.0, 1.0], [1.0, 1.0, 4.8], [1.0, 1.0, 1.0], [1.0, 1.0, 1.0], [5.0, 5.0, 5.0]])
    assert fr.intersects(centres, halves).tolist() == [True, False, False, False, False]
    pose = look_at((0, 0, 40), (300, 200, 0))
    fr = Frustum.from_camera(pose, (940, 530, 971, 551), intr, 0.05, 400.0)
    rng = np.random.default_rng(0)
    t = rng.uniform(0, 1, (8000, 1)) ** 0.5  # points in the pyramid: apex + t * (bilinear far point)
    u, v = rng.uniform(0, 1, (2, 8000, 1))
    c = fr.vertices[1:]
    far = (1 - u) * (1 - v) * c[0] + u * (1 - v) * c[1] + u * v * c[2] + (1 - u) * v * c[3]
    pts = fr.vertices[0] + t * (far - fr.vertices[0])
    centres = pts[rng.integers(0, len(pts), 1500)] + rng.normal(0, 8, (1500, 3))
    halves = rng.uniform(0.5, 6, (1500, 3))
    keep = fr.intersects(centres, halves)
    inside = [(np.abs(pts - ctr) <= h).all(axis=1).any() for ctr, h in zip(centres, halves, strict=True)]
    assert all(keep[np.array(inside)]), "a box containing frustum points was culled"
    planes_only = ~Frustum._apart(fr._faces, np.hstack([centres, halves]), 0.01)  # face axes only
    assert (planes_only & ~keep).sum() > 0
    with pytest.raises(ValueError, match="roi"):
        Frustum.from_camera(pose, (10, 10, 5, 20), intr, 0.05, 2000.0)


def test_hidden_keeps_tiles_hidden_through_culling(worlds):
    world = get(worlds, "citypark")
    cam = camera_for(world)
    cam.cull = world.visible_for
    pose = look_at(*POSES[0])
    full = cam.render(pose)
    ids, counts = np.unique(full.seg[full.seg >= 0], return_counts=True)
    tile = next(int(b) for b in ids[np.argsort(-counts)] if world.scene.is_tile(int(b)))
    with world.hidden([tile]):
        assert tile not in cam.render(pose).seg
    assert tile in cam.render(pose).seg
    cam.cull = None


def test_reset_never_rebuilds_and_spawns_clear_of_obstacles():
    env = PursuitEnv(world="citypark")
    try:
        bodies = [t.body for t in env.world.scene.tiles]
        n = p.getNumBodies(physicsClientId=env.world.client)
        for seed in range(3):
            _, info = env.reset(seed=seed)
            pos = info["truth"]["observer_position"]
            assert pos[2] >= env.world.clearance(pos[0], pos[1]) + env.config.observer.start_altitude - 1e-6
        assert [t.body for t in env.world.scene.tiles] == bodies
        assert p.getNumBodies(physicsClientId=env.world.client) == n
    finally:
        env.close()


def test_deterministic_by_seed(worlds):
    city = get(worlds, "citypark").scene  # seed 0
    a, b, c = (p.connect(p.DIRECT) for _ in range(3))
    try:
        again = build_scene("citypark", a, 0)
        blocks0, blocks1 = build_scene("blocks", b, 0), build_scene("blocks", c, 1)
        boxes = [[(t.lo, t.hi, t.triangles) for t in s.tiles] for s in (city, again, blocks0, blocks1)]
        assert boxes[0] == boxes[1] and boxes[2] != boxes[3]
        assert [city.clearance(x, 40.0) for x in range(-300, 300, 7)] == [again.clearance(x, 40.0)
                                                                          for x in range(-300, 300, 7)]
    finally:
        for cid in (a, b, c):
            p.disconnect(cid)
    t0, t1, t2 = (LandscapeTerrain(np.random.default_rng([s, 1])) for s in (0, 0, 1))
    assert np.array_equal(t0.fine.z, t1.fine.z) and not np.array_equal(t0.fine.z, t2.fine.z)
    assert np.array_equal(t0.coarse.z, t1.coarse.z)
    seam = [t0.fine.height(INNER, y) for y in np.linspace(-INNER, INNER, 9)]
    assert seam == [t0.coarse.height(INNER, y) for y in np.linspace(-INNER, INNER, 9)] == [0.0] * 9


def test_building_worlds_does_not_keep_their_mesh_lists():
    """pybullet 3.2.7 keeps the lists a mesh is made from (cuav_env/worlds/mesh_lists.py); a second
    and third build of the same world in one process must not keep more of them."""
    def lists() -> int:
        gc.collect()
        return sum(type(o) is list for o in gc.get_objects())

    clients = [p.connect(p.DIRECT) for _ in range(3)]
    try:
        base = lists()
        counts = []
        for cid in clients:
            build_scene("citypark", cid, 0)
            counts.append(lists() - base)
    finally:
        for cid in clients:
            p.disconnect(cid)
    # (the first build may find its lists made already by another test); before, each build kept
    # another ~490,000 lists (one per vertex, uv and normal)
    assert counts[2] - counts[1] < 1_000 and counts[1] - counts[0] < 1_000


def test_roi_equals_crop_of_the_full_frame_with_a_world(worlds):
    """Blocks (flat faces, flat colours, per-pixel ground): pixel for pixel. Terrain and trees
    are smooth-shaded and textured, and TinyRenderer's float32 interpolation rounds a few
    pixels differently under the ROI's off-axis projection (measured ~3e-5 of raw pixels,
    mostly 1 level; rarely an edge sample flips): bounded here."""
    for name in ("blocks", "landscape", "citypark"):
        world = get(worlds, name)
        cam = camera_for(world, supersample=3, width=320)
        cam.cull = world.visible_for
        diffs, total = 0, 0
        for eye, tgt in POSES[:3]:
            pose = look_at(eye, tgt)
            full = cam.render(pose)
            for x0, y0, x1, y1 in [(0, 0, 37, 23), (283, 0, 320, 31), (140, 80, 181, 111), (150, 85, 171, 99)]:
                part = cam.render_roi(pose, (x0, y0, x1, y1))
                d = np.abs(part.rgb.astype(int) - full.rgb[y0:y1, x0:x1].astype(int))
                diffs += int((d.max(axis=2) > 0).sum())
                total += d.shape[0] * d.shape[1]
                if name == "blocks":
                    assert int(d.max()) == 0
                else:  # one of a pixel's 3x3 sub-samples may flip at an edge: at most 255 / 9 levels
                    assert int(d.max()) <= 29
        assert diffs <= max(1, total // 2000), f"{name}: {diffs} of {total} pixels differ"


def test_bad_names_are_rejected():
    with pytest.raises(ValueError, match="world"):
        build_scene("moon", 0)
    with pytest.raises(ValueError, match="world"):
        EnvConfig(world="moon")
    for name in WORLDS:  # every built world is an allowed env option
        assert EnvConfig(world=name).world == (name,)


def test_world_sun_matches_the_sky():
    from cuav_env.sensors.sky import sun_direction
    from cuav_env.worlds import build_scene as build

    cid = p.connect(p.DIRECT)
    try:
        scene = build("blocks", cid, 0)
        sky = scene.sky_config()
        assert (sky.sun_azimuth_deg, sky.sun_elevation_deg) == (scene.sun_azimuth_deg, scene.sun_elevation_deg)
        assert np.allclose(scene.lighting(sky).direction, sun_direction(sky))
    finally:
        p.disconnect(cid)
