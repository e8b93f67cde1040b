"""Benchmark: build the default world's PyBullet scene (target build_s < 2 s).

Run from the repo root:  .venv/bin/python bench/world_build.py [--world NAME] [--reps N]

Prints ONE line of JSON:
- build_s: median time to build the scene on a fresh DIRECT client with the mesh/texture disk
  cache warm (the usual case: every trial process after the first);
- build_cold_s: the first build with an empty cache (meshes and textures generated);
- rebuild_s: median rebuild on the same client reusing its SceneAssets;
- load_world_s: parsing and validating the world file and placing the scenery;
- render_ms_320x240: median TinyRenderer frame from the start pose;
- bodies, triangles: scene size;
- rss_growth_pct_10_cycles: RSS growth over 10 build/remove cycles (shared assets) after a
  warm-up cycle;
- ray_error_max_m: largest |hit radius - landmark radius| of rays cast at every obstacle;
- keypoints_*: FAST keypoints on pole / vine / tree / branch seen from 5 m at 320x240.
"""

from __future__ import annotations

import argparse
import gc
import json
import math
import statistics
import tempfile
import time
from pathlib import Path

import cv2
import psutil
import pybullet as p

from worlds.assets import SceneAssets
from worlds.loader import DEFAULT_WORLD, load_world
from worlds.scene import build_scene, render_view


def _timed(fn):
    t = time.perf_counter()
    out = fn()
    return time.perf_counter() - t, out


def _ray_error(world, scene) -> float:
    starts, ends, items = [], [], []
    for lm in world.obstacles():
        for k in range(12):
            a = 2 * math.pi * k / 12
            r = lm.radius + 0.25 * world.scale
            z = 0.25 * lm.height
            starts.append([lm.position[0] + r * math.cos(a), lm.position[1] + r * math.sin(a), z])
            ends.append([lm.position[0], lm.position[1], z])
            items.append(lm)
    worst = 0.0
    for lm, res in zip(items, p.rayTestBatch(starts, ends, physicsClientId=scene.client_id),
                       strict=True):  # fmt: skip
        if res[0] != scene.bodies[lm.id]:
            return math.inf
        hit = res[3]
        err = abs(math.hypot(hit[0] - lm.position[0], hit[1] - lm.position[1]) - lm.radius)
        worst = max(worst, err)
    return worst


def _keypoints(world, scene, lid: str) -> int:
    lm = world.landmark(lid)
    approach = (-1.0, 0.0) if lm.kind in ("pole", "vine") else (0.0, -1.0)
    eye = (lm.position[0] + 5 * approach[0], lm.position[1] + 5 * approach[1],
           world.start.eye_height)  # fmt: skip
    rgb, seg = render_view(scene.client_id, eye, math.atan2(-approach[1], -approach[0]))
    mask = (seg & 0xFFFFFF) == scene.bodies[lid]
    kps = cv2.FastFeatureDetector_create().detect(cv2.cvtColor(rgb, cv2.COLOR_RGB2GRAY))
    return sum(1 for k in kps if mask[int(k.pt[1]), int(k.pt[0])])


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--world", default=DEFAULT_WORLD)
    ap.add_argument("--reps", type=int, default=5)
    args = ap.parse_args()

    load_s, world = _timed(lambda: load_world(args.world))
    with tempfile.TemporaryDirectory() as tmp:
        cache = Path(tmp)
        builds = []
        for _ in range(args.reps + 1):
            client = p.connect(p.DIRECT)
            dt, scene = _timed(lambda c=client: build_scene(world, c, assets=SceneAssets(c, cache)))
            builds.append(dt)
            p.disconnect(physicsClientId=client)
        cold, warm = builds[0], builds[1:]

        client = p.connect(p.DIRECT)
        assets = SceneAssets(client, cache)
        scene = build_scene(world, client, assets=assets)
        x, y, heading = world.start.pose()
        eye = (x, y, world.start.eye_height)
        render_view(client, eye, heading)
        renders = [_timed(lambda: render_view(client, eye, heading))[0] for _ in range(10)]
        triangles = 0
        for bid in scene.body_ids():
            for vs in p.getVisualShapeData(bid, physicsClientId=client):
                obj = Path(vs[4].decode())
                if obj.suffix == ".obj":
                    triangles += sum(1 for ln in obj.read_text().splitlines() if ln[:2] == "f ")
        ray_error = _ray_error(world, scene)
        kp = {}
        for lid, name in (("pole", "pole"), ("vine", "vine"), ("b", "tree_b"), ("a", "branch_a")):
            if lid in scene.bodies:
                kp[f"keypoints_{name}"] = _keypoints(world, scene, lid)
        scene.remove()
        rebuilds = []
        gc.collect()
        rss0 = psutil.Process().memory_info().rss
        for _ in range(10):
            dt, sc = _timed(lambda: build_scene(world, client, assets=assets))
            rebuilds.append(dt)
            sc.remove()
        gc.collect()
        rss_growth = psutil.Process().memory_info().rss / rss0 - 1.0
        bodies = 1 + len(scene.bodies)
        p.disconnect(physicsClientId=client)

    print(json.dumps({
        "world": world.name,
        "build_s": round(statistics.median(warm), 4),
        "build_cold_s": round(cold, 4),
        "rebuild_s": round(statistics.median(rebuilds), 4),
        "load_world_s": round(load_s, 4),
        "render_ms_320x240": round(1000 * statistics.median(renders), 2),
        "bodies": bodies,
        "triangles": triangles,
        "rss_growth_pct_10_cycles": round(100 * rss_growth, 3),
        "ray_error_max_m": ray_error,
        **kp,
    }))  # fmt: skip


if __name__ == "__main__":
    main()
