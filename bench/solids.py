"""Benchmark: solid obstacles' 2-D ray casts against PyBullet's, and the wall worlds' scenes.

Run from the repo root:  .venv/bin/python bench/solids.py

Builds a world with one obstacle of every kind (the ``MIXED`` world of tests/test_solids.py:
a wall with a corner, a yawed box, a cylinder, a sphere, a mesh prism with an image texture),
casts 600 random rays at 0.2 m height (the sphere's centre) with ``WorldGeometry.cast_rays``
and ``pybullet.rayTestBatch``, and prints ONE line of JSON:
- ``ray_id_mismatches``: rays whose first obstacle differs (target 0);
- ``ray_err_max_m_<kind>``: largest distance difference per kind;
- ``cast_rays_us_per_ray``: ``cast_rays`` time per ray in ``wall-corridor`` (a fan of 320);
- ``build_s_<world>``, ``render_ms_<world>``: scene build (warm disk cache) and a 320x240
  TinyRenderer frame from the start pose of ``wall-corridor`` and ``wall-corridor-L``.
"""

from __future__ import annotations

import json
import statistics
import sys
import tempfile
import time
from pathlib import Path

import numpy as np
import pybullet as p

_HERE = Path(__file__).resolve().parent  # bench/trials.py would shadow the trials package
sys.path[:] = [q for q in sys.path if Path(q or ".").resolve() != _HERE]
sys.path.insert(0, str(_HERE.parent / "tests"))

from test_solids import _mixed, ray_comparison  # noqa: E402

from worlds.geometry import WorldGeometry  # noqa: E402
from worlds.loader import load_world  # noqa: E402
from worlds.scene import build_scene, render_view  # noqa: E402


def rays() -> dict[str, float]:
    world = _mixed(Path(tempfile.mkdtemp(prefix="loomlab-solids-")))
    kinds = {s.id: s.kind for s in world.solids}
    ids, pb_ids, dist, pb_dist = ray_comparison(world)
    out: dict[str, float] = {"ray_id_mismatches": 0}
    for k, hit in enumerate(pb_ids):
        if hit != ids[k]:
            out["ray_id_mismatches"] += 1
        elif hit is not None:
            key = f"ray_err_max_m_{kinds[hit]}"
            out[key] = max(out.get(key, 0.0), abs(pb_dist[k] - dist[k]))
    return out


def scenes() -> dict[str, float]:
    out: dict[str, float] = {}
    geo = WorldGeometry(load_world("wall-corridor"))
    fan = np.radians(np.linspace(-45, 45, 320))
    t0 = time.perf_counter()
    for _ in range(50):
        geo.distances_along_bearings((5.0, 0.1), 0.02, fan)
    out["cast_rays_us_per_ray"] = (time.perf_counter() - t0) / 50 / len(fan) * 1e6
    for name in ("wall-corridor", "wall-corridor-L"):
        world = load_world(name)
        warm = p.connect(p.DIRECT)
        build_scene(world, warm)  # fills the disk cache
        p.disconnect(physicsClientId=warm)
        client = p.connect(p.DIRECT)
        try:
            t0 = time.perf_counter()
            build_scene(world, client)
            out[f"build_s_{name}"] = time.perf_counter() - t0
            x, y, heading = world.start.pose()
            times = []
            for _ in range(5):
                t0 = time.perf_counter()
                render_view(client, (x, y, 0.25), heading)
                times.append(time.perf_counter() - t0)
            out[f"render_ms_{name}"] = statistics.median(times) * 1e3
        finally:
            p.disconnect(physicsClientId=client)
    return out


if __name__ == "__main__":
    print(json.dumps({**rays(), **scenes()}))
