"""Scenery of the wooded areas: trees and undergrowth placed along each wood edge from a seed.

The world file gives only each region's edge polyline (or polygon) and densities;
:func:`generate_scenery` turns them into concrete obstacles, deterministically from each
region's ``seed``, so the 2-D geometry and the PyBullet scene (which both read
``World.scenery``) always agree.

Placement (all in world-file metres), per region:
- scenery trees: ``round(tree_density * edge length)`` of them, stratified along the edge's arc
  length, each set back behind the edge (into the woods: +y for an edge with the woods on the
  left, -y for one on the right, inward for a polygon) by a depth drawn uniformly in
  ``[0.3, depth]`` m; trunk radius and height uniform in ``tree_radius`` and ``tree_height``;
- bushes (undergrowth): ``round(foliage_density * edge length)``, at 0.2-1.2 m behind the
  edge, radius 0.35-0.8 m, height 0.6-1.4 m.
An item is redrawn (up to 20 times, then dropped) if its footprint would come within 0.3 m of
another obstacle, within 1.5 m of a landmark (bushes: so they never hide a landmark's trunk),
or leave the world's bounds. Items of the first region are ``woods-tree-NN`` and
``woods-bush-NN``; of region ``k`` (from 1) ``woods{k}-tree-NN`` and ``woods{k}-bush-NN``.

:func:`scenery_count` is the number of items a world's regions ask for, known before any is
placed, so a loader can refuse a world whose scenery would be too large.
"""

from __future__ import annotations

import sys
from collections.abc import Sequence

import numpy as np

from worlds.types import Bounds, Landmark, Visual, WoodEdge

_CLEARANCE_M = 0.3
_LANDMARK_CLEARANCE_M = 1.5
_TRIES = 20


def _edge_frame(
    points: np.ndarray, s: np.ndarray, side: float = 1.0
) -> tuple[np.ndarray, np.ndarray]:
    """Points on the polyline at arc lengths ``s`` and the unit normals toward the woods
    (left of the direction of the polyline for ``side`` +1, right for -1)."""
    seg = np.diff(points, axis=0)
    seg_len = np.linalg.norm(seg, axis=1)
    cum = np.concatenate([[0.0], np.cumsum(seg_len)])
    idx = np.clip(np.searchsorted(cum, s, side="right") - 1, 0, len(seg) - 1)
    t = (s - cum[idx]) / seg_len[idx]
    pos = points[idx] + t[:, None] * seg[idx]
    tangent = seg[idx] / seg_len[idx, None]
    normal = np.stack([-tangent[:, 1], tangent[:, 0]], axis=1)  # left of +x travel: toward +y
    return pos, side * normal


def region_outline(region: WoodEdge) -> tuple[np.ndarray, float]:
    """The polyline scenery is placed along (a polygon's ring closed) and the side of it, +1
    left or -1 right, on which the woods lie."""
    pts = np.asarray(region.points, float)
    if not region.closed:
        return pts, float(region.side)
    ring = np.vstack([pts, pts[:1]])
    area2 = float(np.sum(ring[:-1, 0] * ring[1:, 1] - ring[1:, 0] * ring[:-1, 1]))
    return ring, (1.0 if area2 > 0 else -1.0)  # counter-clockwise: the inside is on the left


def _length(points: np.ndarray) -> float:
    return float(np.sum(np.linalg.norm(np.diff(points, axis=0), axis=1)))


def scenery_count(regions: Sequence[WoodEdge]) -> int:
    """How many scenery items (trees and bushes) ``regions`` ask for before placement."""
    total = 0.0
    for r in regions:
        length = _length(region_outline(r)[0])
        total += (r.tree_density + r.foliage_density) * length
        if not np.isfinite(total):
            return sys.maxsize
    return int(min(total + len(regions), sys.maxsize))


def generate_scenery(
    wood_edge: WoodEdge | Sequence[WoodEdge] | None,
    landmarks: tuple[Landmark, ...],
    bounds: Bounds,
) -> tuple[Landmark, ...]:
    """Scenery trees and bushes along each wooded region (none for ``None`` or ``()``).

    ``wood_edge`` is one region or a sequence of them; each is seeded by its own seed, and
    items of later regions keep their clearance from those already placed. Returns landmarks
    with ``remembered=False`` (ids in the module docstring).
    """
    if wood_edge is None:
        return ()
    regions = (wood_edge,) if isinstance(wood_edge, WoodEdge) else tuple(wood_edge)
    placed: list[Landmark] = []
    for k, region in enumerate(regions):
        _place_region(region, "woods" if k == 0 else f"woods{k}", landmarks, bounds, placed)
    return tuple(placed)


def _place_region(
    wood_edge: WoodEdge,
    prefix: str,
    landmarks: tuple[Landmark, ...],
    bounds: Bounds,
    placed: list[Landmark],
) -> None:
    rng = np.random.default_rng(wood_edge.seed)
    pts, side = region_outline(wood_edge)
    length = _length(pts)
    lm_centres = np.array([lm.position for lm in landmarks]).reshape(-1, 2)
    lm_radii = np.array([lm.radius for lm in landmarks])
    counts: dict[str, int] = {}
    cache: list[np.ndarray] = [np.empty((0, 2)), np.empty(0)]

    def free(centre: np.ndarray, radius: float) -> bool:
        if not bounds.contains((float(centre[0]), float(centre[1])), margin=-radius):
            return False
        if len(lm_radii):
            gap = np.linalg.norm(lm_centres - centre, axis=1) - lm_radii - radius
            if np.any(gap < _LANDMARK_CLEARANCE_M):
                return False
        if placed:
            n = len(placed)
            if len(cache[0]) != n:  # arrays of the placed footprints, rebuilt when one is added
                cache[0] = np.array([o.position for o in placed], float)
                cache[1] = np.array([o.radius for o in placed], float)
            rel = centre - cache[0]
            gap = np.hypot(rel[:, 0], rel[:, 1]) - cache[1] - radius
            if np.any(gap < _CLEARANCE_M):
                return False
        return True

    def place(kind: str, count: int, depth_range: tuple[float, float], draw_size) -> None:
        for k in range(count):
            for _ in range(_TRIES):
                s = (k + rng.random()) / count * length
                pos, normal = _edge_frame(pts, np.array([s]), side)
                depth = rng.uniform(*depth_range)
                radius, height = draw_size()
                centre = pos[0] + (depth + radius) * normal[0]
                if free(centre, radius):
                    n = counts.get(kind, 0)
                    counts[kind] = n + 1
                    placed.append(
                        Landmark(
                            id=f"{prefix}-{kind}-{n:02d}",
                            kind=kind,
                            position=(float(centre[0]), float(centre[1])),
                            radius=float(radius),
                            height=float(height),
                            side=0,
                            visual=Visual(
                                seed=int(rng.integers(1 << 31)),
                                texture="bark" if kind == "tree" else "foliage",
                                tile=0.6,
                                branches=int(rng.integers(4, 8)),
                                foliage=int(rng.integers(6, 11)),
                                crown_base=float(rng.uniform(0.35, 0.5)),
                            ),
                            remembered=False,
                        )
                    )
                    break

    n_trees = round(wood_edge.tree_density * length)
    n_bushes = round(wood_edge.foliage_density * length)
    r_lo, r_hi = wood_edge.tree_radius
    h_lo, h_hi = wood_edge.tree_height
    place(
        "tree",
        n_trees,
        (0.3, max(wood_edge.depth, 0.31)),
        lambda: (rng.uniform(r_lo, r_hi), rng.uniform(h_lo, h_hi)),
    )
    place("bush", n_bushes, (0.2, 1.2), lambda: (rng.uniform(0.35, 0.8), rng.uniform(0.6, 1.4)))
