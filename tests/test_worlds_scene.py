"""PyBullet scenes of worlds: ray casts against the world file, keypoints, build/teardown leaks."""

from __future__ import annotations

import gc
import math

import cv2
import numpy as np
import psutil
import pybullet as p
import pytest

from worlds.assets import SceneAssets
from worlds.geometry import WorldGeometry
from worlds.loader import load_world
from worlds.scene import build_scene, landmark_meshes, render_view

RAY_TOLERANCE_M = 0.01  # at scale 1
MIN_KEYPOINTS = 30


@pytest.fixture(scope="module")
def cache_dir(tmp_path_factory):
    return tmp_path_factory.mktemp("world-cache")


@pytest.fixture(scope="module")
def corridor(cache_dir):
    client = p.connect(p.DIRECT)
    world = load_world("bamberger-corridor")
    scene = build_scene(world, client, assets=SceneAssets(client, cache_dir))
    yield world, scene
    p.disconnect(physicsClientId=client)


def _radial_ray_errors(world, scene, heights_frac=(0.1, 0.25, 0.45), n_az=12):
    """Rays from just outside every obstacle toward its axis: (id, |hit radius - radius|)."""
    starts, ends, expect = [], [], []
    for lm in world.obstacles():
        cx, cy = lm.position
        start_r = lm.radius + 0.25 * world.scale  # scenery keeps >= 0.3 m (scaled) clearance
        for f in heights_frac:
            z = f * lm.height
            for k in range(n_az):
                a = 2 * math.pi * k / n_az
                starts.append([cx + start_r * math.cos(a), cy + start_r * math.sin(a), z])
                ends.append([cx, cy, z])
                expect.append(lm)
    results = p.rayTestBatch(starts, ends, physicsClientId=scene.client_id)
    out = []
    for lm, res in zip(expect, results, strict=True):
        body, hit = res[0], res[3]
        assert body == scene.bodies[lm.id], f"ray toward {lm.id} hit body {body}"
        radial = math.hypot(hit[0] - lm.position[0], hit[1] - lm.position[1])
        out.append((lm.id, abs(radial - lm.radius)))
    return out


def test_ray_casts_hit_every_landmark_where_the_file_puts_it(corridor):
    world, scene = corridor
    errors = _radial_ray_errors(world, scene)
    worst = max(e for _, e in errors)
    assert len(errors) == 36 * (len(world.landmarks) + len(world.scenery))
    assert worst < RAY_TOLERANCE_M, worst
    remembered = {i for i, _ in errors} & {lm.id for lm in world.landmarks}
    assert remembered == {lm.id for lm in world.landmarks}


def test_pybullet_rays_agree_with_the_2d_geometry(corridor):
    world, scene = corridor
    geo = WorldGeometry(world)
    rng = np.random.default_rng(11)
    origins = np.column_stack([rng.uniform(-1, 12, 1000), rng.uniform(-3, 3, 1000)])
    origins = origins[geo.clearance(origins) > 0.05]
    ang = rng.uniform(-math.pi, math.pi, len(origins))
    dirs = np.column_stack([np.cos(ang), np.sin(ang)])
    z, reach = 0.3, 30.0  # below the lowest obstacle top (bushes are >= 0.6 m tall)
    starts = np.column_stack([origins, np.full(len(origins), z)])
    ends = np.column_stack([origins + reach * dirs, np.full(len(origins), z)])
    results = p.rayTestBatch(starts.tolist(), ends.tolist(), physicsClientId=scene.client_id)
    n_hits = 0
    for o, d, res in zip(origins, dirs, results, strict=True):
        hit2d = geo.cast_ray(o, d, max_range=reach, include_woods=False)
        if res[0] < 0:
            assert hit2d.id is None
            continue
        n_hits += 1
        assert scene.obstacle_of_body(res[0]) == hit2d.id
        assert abs(res[2] * reach - hit2d.distance) < RAY_TOLERANCE_M
    assert n_hits > 100


def _landmark_keypoints(world, scene, landmark_id, distance=5.0):
    lm = world.landmark(landmark_id)
    # Look at it from the open side: along +x for pole and vine, toward the woods (+y) for
    # wood-edge features.
    approach = (-1.0, 0.0) if lm.kind in ("pole", "vine") else (0.0, -1.0)
    eye = (
        lm.position[0] + distance * approach[0],
        lm.position[1] + distance * approach[1],
        world.start.eye_height,
    )
    rgb, seg = render_view(scene.client_id, eye, math.atan2(-approach[1], -approach[0]))
    assert rgb.shape == (240, 320, 3)
    mask = (seg & 0xFFFFFF) == scene.bodies[landmark_id]  # ground truth only for the test
    kps = cv2.FastFeatureDetector_create().detect(cv2.cvtColor(rgb, cv2.COLOR_RGB2GRAY))
    inside = sum(1 for k in kps if mask[int(k.pt[1]), int(k.pt[0])])
    ground = np.isin(seg & 0xFFFFFF, scene.ground_tiles)  # the ground is drawn by its tiles
    on_ground = sum(1 for k in kps if ground[int(k.pt[1]), int(k.pt[0])])
    return inside, int(mask.sum()), on_ground


@pytest.mark.parametrize("landmark_id", ["pole", "vine", "b", "a"])
def test_fast_finds_keypoints_on_each_landmark_kind_from_5_m(corridor, landmark_id):
    world, scene = corridor
    inside, area, on_ground = _landmark_keypoints(world, scene, landmark_id)
    assert area > 200  # the landmark is in view
    assert inside >= MIN_KEYPOINTS, (landmark_id, inside)
    assert on_ground >= MIN_KEYPOINTS


def test_start_view_shows_pole_vine_and_trees(corridor):
    world, scene = corridor
    x, y, heading = world.start.pose()
    _, seg = render_view(scene.client_id, (x, y, world.start.eye_height), heading)
    visible = set(np.unique(seg & 0xFFFFFF).tolist())
    for lid in ("pole", "vine", "b", "c"):
        assert scene.bodies[lid] in visible, lid


def test_build_remove_cycles_leak_no_bodies_and_no_memory(cache_dir):
    client = p.connect(p.DIRECT)
    try:
        world = load_world("bamberger-corridor")
        baseline = p.getNumBodies(physicsClientId=client)
        assets = SceneAssets(client, cache_dir)
        build_scene(world, client, assets=assets).remove()  # warm-up: loads shapes and textures
        gc.collect()
        rss0 = psutil.Process().memory_info().rss
        for _ in range(10):
            scene = build_scene(world, client, assets=assets)
            assert p.getNumBodies(physicsClientId=client) == baseline + len(scene.body_ids())
            scene.remove()
            scene.remove()  # idempotent
            assert p.getNumBodies(physicsClientId=client) == baseline
        gc.collect()
        growth = psutil.Process().memory_info().rss / rss0 - 1.0
        assert growth < 0.05, growth
    finally:
        p.disconnect(physicsClientId=client)


def test_scene_at_rover_scale_matches_scaled_radii(cache_dir):
    client = p.connect(p.DIRECT)
    try:
        world = load_world("bamberger-corridor", scale=0.1)
        with build_scene(world, client, assets=SceneAssets(client, cache_dir)) as scene:
            errors = _radial_ray_errors(world, scene, n_az=6)
            assert max(e for _, e in errors) < RAY_TOLERANCE_M * 0.1
        assert p.getNumBodies(physicsClientId=client) == 0
    finally:
        p.disconnect(physicsClientId=client)


def test_bad_clients_are_rejected(cache_dir):
    world = load_world("open-field-pole")
    with pytest.raises(ValueError, match="not connected"):
        build_scene(world, 999)
    a, b = p.connect(p.DIRECT), p.connect(p.DIRECT)
    try:
        with pytest.raises(ValueError, match="belong to PyBullet client"):
            build_scene(world, b, assets=SceneAssets(a, cache_dir))
    finally:
        p.disconnect(physicsClientId=a)
        p.disconnect(physicsClientId=b)


def test_visual_meshes_stay_inside_the_footprint_at_flight_height():
    """Below the crown base a tree is its trunk circle; vines stay within `sway` of the axis."""
    world = load_world("bamberger-corridor")
    checked = set()
    for lm in world.obstacles():
        solid, foliage = landmark_meshes(lm)
        v = solid.vertices
        r = np.hypot(v[:, 0], v[:, 1])
        if lm.kind == "tree":
            z_free = lm.visual.crown_base * lm.height
            assert foliage is not None and foliage.vertices[:, 2].min() > z_free
        elif lm.kind == "branch":
            z_free = 0.5 * lm.height
        elif lm.kind == "vine":
            below = v[:, 2] < lm.height - 3 * lm.radius  # the limb it hangs from is at the top
            assert r[below].max() <= lm.radius + lm.visual.sway + 1e-9
            assert r[below].max() > lm.radius + 0.5 * lm.visual.sway  # it is curved
            checked.add(lm.kind)
            continue
        else:
            z_free = lm.height
        low = v[:, 2] <= z_free
        assert r[low].max() <= lm.radius + 1e-9, lm.id
        if lm.kind in ("tree", "branch"):
            assert z_free > world.start.eye_height  # limbs and foliage above flight height
        checked.add(lm.kind)
    assert checked == {"tree", "branch", "vine", "pole", "bush"}
