"""The 2-D geometry of a world: what ground truth and collision checks use. Plain numpy.

:class:`WorldGeometry` holds, at the world's scale,
- the obstacle *footprints*: one circle per landmark and per scenery item (the base circle of
  the pole, vine strand, trunk or bush; limbs and foliage above the crown base are not in it);
- the wooded regions, each an obstacle region of its own: an edge polyline with the woods on
  the left of travel (``y > edge(x)``, up to the top of the bounds) or on the right
  (``y < edge(x)``, down to the bottom), or a closed polygon; woods on both sides of a
  corridor are two regions;
- the solid obstacles (``World.solids``: boxes, walls, cylinders, spheres, meshes), their
  footprints convex polygons or circles (:mod:`worlds.solid_geometry`);
- queries: signed clearance of points, nearest obstacle, segment-vs-obstacle checks and 2-D
  ray casting, one ray (:meth:`WorldGeometry.cast_ray`) or a fan of them
  (:meth:`WorldGeometry.cast_rays`, :meth:`WorldGeometry.distances_along_bearings`).

Distances are metres; clearance is positive outside every obstacle and negative inside.
Importing this module does not import PyBullet.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

import numpy as np

from worlds.point_queries import nearest_circle, segments_distance
from worlds.solid_geometry import SolidGeometry, _ray_circles, _ray_segments
from worlds.solids import Footprint2D
from worlds.types import Bounds, World

#: The id reported for the wooded area in ray hits and nearest-obstacle queries.
WOODS = "woods"
_MEMO_SIZE = 32  # single-point query answers a WorldGeometry keeps (then it starts afresh)
#: :meth:`WorldGeometry.entry_span` ends lie at most this far (m) inside the exact clear ends.
ENTRY_SPAN_TOL_M = 1e-6
_ENTRY_SPAN_STEPS = 10_000  # sphere-tracing steps per end (then it stops where it is: clear)


@dataclass(frozen=True)
class Footprint:
    """The 2-D footprint of one obstacle: a circle."""

    id: str
    kind: str
    centre: tuple[float, float]
    radius: float
    remembered: bool


@dataclass(frozen=True)
class RayHit:
    """The first obstacle a 2-D ray meets.

    Attributes:
        distance: metres from the origin to the hit (``inf`` when nothing is hit).
        id: the obstacle's id, :data:`WOODS` for the wood edge, ``None`` when nothing is hit.
        point: ``(x, y)`` of the hit, ``None`` when nothing is hit.
    """

    distance: float
    id: str | None
    point: tuple[float, float] | None


class WorldGeometry:
    """Footprints, wood edge and queries of one :class:`~worlds.types.World`.

    Args:
        world: the world (already at the wanted scale).
        include_scenery: include the generated woods trees and bushes as obstacles.
    """

    def __init__(self, world: World, *, include_scenery: bool = True):
        self.world = world
        self.bounds: Bounds = world.bounds
        items = list(world.landmarks) + (list(world.scenery) if include_scenery else [])
        self.footprints: tuple[Footprint, ...] = tuple(
            Footprint(lm.id, lm.kind, lm.position, lm.radius, lm.remembered) for lm in items
        )
        self.ids: tuple[str, ...] = tuple(f.id for f in self.footprints)
        self._index = {i: k for k, i in enumerate(self.ids)}
        self.centres = np.array([f.centre for f in self.footprints], float).reshape(-1, 2)
        self.radii = np.array([f.radius for f in self.footprints], float)
        self._circles = [tuple(r) for r in np.column_stack(
            [self.centres, self.radii]).tolist()]  # (cx, cy, r) for the one-point queries
        #: every region's edge (a polygon's ring closed), and the polygon each region covers
        self.wood_edges: tuple[np.ndarray, ...] = ()
        self.woods_polygons: tuple[np.ndarray, ...] = ()
        self._regions: list[tuple[np.ndarray, int, bool]] = []  # (points, side, closed)
        b = self.bounds
        for region in world.wooded_regions:
            pts = np.asarray(region.points, float)
            if region.closed:
                edge, polygon = np.vstack([pts, pts[:1]]), pts
            elif region.side >= 0:
                edge = pts
                top = max(b.y_max, float(pts[:, 1].max())) + 1.0
                polygon = np.vstack([pts, [pts[-1, 0], top], [pts[0, 0], top]])
            else:
                edge = pts
                bottom = min(b.y_min, float(pts[:, 1].min())) - 1.0
                polygon = np.vstack([pts, [pts[-1, 0], bottom], [pts[0, 0], bottom]])
            self.wood_edges += (edge,)
            self.woods_polygons += (polygon,)
            self._regions.append((pts, 1 if region.side >= 0 else -1, region.closed))
        #: the first region's edge and polygon (``None`` without woods): ``wood_edge is None``
        #: says the world has no woods at all
        self.wood_edge: np.ndarray | None = self.wood_edges[0] if self.wood_edges else None
        self.woods_polygon: np.ndarray | None = (
            self.woods_polygons[0] if self.woods_polygons else None
        )
        if self.wood_edges:
            self._seg_a = np.vstack([e[:-1] for e in self.wood_edges])
            self._seg_b = np.vstack([e[1:] for e in self.wood_edges])
            self._seg_ab = self._seg_b - self._seg_a
            self._seg_ab2 = np.einsum("kd,kd->k", self._seg_ab, self._seg_ab)
            self._segments = [tuple(r) for r in np.column_stack(
                [self._seg_a, self._seg_ab, self._seg_ab2]).tolist()]
        #: the solid obstacles' queries, and their footprints (convex polygons or circles)
        self.solids = SolidGeometry(world.solids)
        self.solid_footprints: tuple[Footprint2D, ...] = self.solids.footprints
        # Single-point answers of the woods and clearance queries, by (query, x, y): a trial
        # asks them for the same pose several times a tick (collision, woods, clearance log).
        self._memo: dict[tuple[Any, ...], Any] = {}

    def _one_point(self, key: tuple[Any, ...], points: np.ndarray,
                   compute: Callable[[np.ndarray], Any]) -> Any:
        """``compute(p)`` of the (N, 2) points; for a single point remembered by ``key`` and
        the point (the answer is the same; the caller gets its own copy)."""
        p = np.atleast_2d(np.asarray(points, float))
        if p.shape != (1, 2):
            return compute(p)
        k = (*key, float(p[0, 0]), float(p[0, 1]))
        hit = self._memo.get(k)
        if hit is None:
            if len(self._memo) >= _MEMO_SIZE:
                self._memo.clear()
            hit = self._memo[k] = compute(p)
        if isinstance(hit, tuple):
            return list(hit[0]), hit[1].copy()
        return hit.copy()

    # -- landmarks ------------------------------------------------------------------------

    def position(self, obstacle_id: str) -> np.ndarray:
        """``(x, y)`` of a landmark's (or scenery item's) axis."""
        return self.centres[self._lookup(obstacle_id)].copy()

    def radius(self, obstacle_id: str) -> float:
        return float(self.radii[self._lookup(obstacle_id)])

    def _lookup(self, obstacle_id: str) -> int:
        try:
            return self._index[obstacle_id]
        except KeyError:
            raise KeyError(f"no obstacle {obstacle_id!r} in world {self.world.name!r}") from None

    @property
    def landmark_ids(self) -> tuple[str, ...]:
        """Ids of the remembered landmarks (the world file's), in file order."""
        return tuple(f.id for f in self.footprints if f.remembered)

    # -- woods ------------------------------------------------------------------------------

    def in_woods(self, points: np.ndarray) -> np.ndarray:
        """Boolean per point: inside any wooded region (beyond an edge on its side, within the
        edge's x range; or inside a polygon)."""
        return self._one_point(("in_woods",), points, self._in_woods)

    def _in_woods(self, p: np.ndarray) -> np.ndarray:
        if len(p) == 1 and not any(closed for _, _, closed in self._regions):
            px, py = p[0].tolist()  # one point, in floats: the same comparisons
            inside = False
            for e, side, _ in self._regions:
                if e[0, 0] <= px <= e[-1, 0]:
                    y_edge = float(np.interp(px, e[:, 0], e[:, 1]))
                    inside = inside or (py > y_edge if side > 0 else py < y_edge)
            return np.array([inside])
        out = np.zeros(len(p), bool)
        for e, side, closed in self._regions:
            if closed:
                out |= _inside_polygon(p, e)
                continue
            inside_x = (p[:, 0] >= e[0, 0]) & (p[:, 0] <= e[-1, 0])
            y_edge = np.interp(p[:, 0], e[:, 0], e[:, 1])
            out |= inside_x & ((p[:, 1] > y_edge) if side > 0 else (p[:, 1] < y_edge))
        return out

    def distance_to_wood_edge(self, points: np.ndarray) -> np.ndarray:
        """Unsigned distance from each point to the nearest wood edge (``inf`` without one)."""
        return self._one_point(("wood_edge",), points, self._distance_to_wood_edge)

    def _distance_to_wood_edge(self, p: np.ndarray) -> np.ndarray:
        if self.wood_edge is None:
            return np.full(len(p), np.inf)
        if len(p) == 1:
            return np.array([segments_distance(*p[0].tolist(), self._segments)])
        a, ab = self._seg_a, self._seg_ab
        t = np.einsum("nkd,kd->nk", p[:, None, :] - a[None], ab) / self._seg_ab2
        t = np.clip(t, 0.0, 1.0)
        nearest = a[None] + t[..., None] * ab[None]
        return np.linalg.norm(p[:, None, :] - nearest, axis=2).min(axis=1)

    # -- clearance --------------------------------------------------------------------------

    def clearance(self, points: np.ndarray, *, include_woods: bool = True) -> np.ndarray:
        """Signed distance from each point to the nearest obstacle surface (negative inside)."""
        return self.nearest(points, include_woods=include_woods)[1]

    def nearest(
        self, points: np.ndarray, *, include_woods: bool = True
    ) -> tuple[list[str | None], np.ndarray]:
        """The nearest obstacle id (``WOODS`` for the woods) and signed clearance per point."""
        return self._one_point(("nearest", include_woods), points,
                               lambda p: self._nearest(p, include_woods))

    def _nearest(self, p: np.ndarray, include_woods: bool
                 ) -> tuple[list[str | None], np.ndarray]:
        best_id: list[str | None]
        if include_woods and self.wood_edge is not None:  # the obstacles' answer, then woods
            best_id, best = self.nearest(p, include_woods=False)
            dw = self.distance_to_wood_edge(p)
            if len(p) == 1:  # the common case (a trial's pose), in floats: the same comparison
                d = -float(dw[0]) if self.in_woods(p)[0] else float(dw[0])
                return ([WOODS], np.array([d])) if d < best[0] else (best_id, best)
            dw = np.where(self.in_woods(p), -dw, dw)
            closer = dw < best
            best = np.where(closer, dw, best)
            best_id = [WOODS if c else i for c, i in zip(closer, best_id, strict=True)]
            return best_id, best
        n = len(p)
        if n == 1 and not len(self.solids):  # one point among circles only, in floats
            k, d = nearest_circle(*p[0].tolist(), self._circles)
            return [self.ids[k] if k >= 0 else None], np.array([d])
        best = np.full(n, np.inf)
        best_id = [None] * n
        if len(self.radii):
            d = np.linalg.norm(p[:, None, :] - self.centres[None], axis=2) - self.radii[None]
            k = np.argmin(d, axis=1)
            best = d[np.arange(n), k]
            best_id = [self.ids[i] for i in k]
        if len(self.solids):
            who, ds = self.solids.nearest(p)
            closer = ds < best
            best = np.where(closer, ds, best)
            best_id = [self.solids.ids[w] if c else i
                       for c, w, i in zip(closer, who, best_id, strict=True)]
        return best_id, best

    # -- the entry line ---------------------------------------------------------------------

    def entry_span(self, margin: float) -> tuple[float, float]:
        """The clear part of the world's entry line around its mean entry point.

        Returns ``(lo, hi)``, arc lengths (m) along ``world.start.entry`` from ``entry[0]``:
        the longest stretch containing ``start.mean`` on which every point's clearance is at
        least ``margin`` (a vehicle's footprint radius), to within :data:`ENTRY_SPAN_TOL_M`
        inside the exact ends. :meth:`worlds.types.StartRegion.sample` clips its draws to it.

        Found by sphere tracing from the mean toward each end: clearance is 1-Lipschitz, so a
        step of ``clearance - margin`` never passes a point closer than ``margin`` to an
        obstacle or the woods; every point visited has its clearance measured.

        Raises:
            WorldFileError: ``start.mean`` itself is closer than ``margin`` to an obstacle or
                the woods (no vehicle of that size can enter there).
        """
        if not (isinstance(margin, int | float) and 0.0 <= margin < math.inf):
            raise ValueError(f"entry_span: margin must be a finite number >= 0 (m), got "
                             f"{margin!r}")
        st = self.world.start
        p0, u, length = np.asarray(st.entry[0], float), st.direction, st.length
        s0 = min(max(st.mean_along, 0.0), length)

        def gap(s: float) -> float:
            return float(self.clearance((p0 + s * u)[None])[0]) - margin

        if gap(s0) < 0:
            from worlds.tables import WorldFileError

            raise WorldFileError(
                self.world.source or self.world.name, "start.mean",
                f"the mean entry point has clearance {gap(s0) + margin:.3g} m, less than the "
                f"vehicle's footprint radius {margin:.3g} m: no vehicle can enter there")
        ends = []
        for sign, limit in ((-1.0, 0.0), (1.0, length)):
            s, g = s0, gap(s0)
            for _ in range(_ENTRY_SPAN_STEPS):
                if g < ENTRY_SPAN_TOL_M or s == limit:
                    break
                step = g - ENTRY_SPAN_TOL_M / 2  # lands at least TOL/2 clear of the margin
                nxt = max(s - step, limit) if sign < 0 else min(s + step, limit)
                g_next = gap(nxt)
                if g_next < 0:  # only where clearance is not Lipschitz (an edge's open end)
                    break
                s, g = nxt, g_next
            ends.append(s)
        return ends[0], ends[1]

    # -- segments and rays ------------------------------------------------------------------

    def segment_hit(
        self, p0: np.ndarray, p1: np.ndarray, *, margin: float = 0.0, include_woods: bool = True
    ) -> tuple[float, str] | None:
        """The first obstacle the segment ``p0 -> p1`` touches, inflated by ``margin``.

        Returns ``(fraction along the segment in [0, 1], id)`` or ``None`` when it is clear.
        A segment starting inside an (inflated) obstacle hits it at fraction 0.
        """
        p0 = np.asarray(p0, float)
        p1 = np.asarray(p1, float)
        d = p1 - p0
        length = float(np.hypot(*d))
        if length == 0.0:
            ids, c = self.nearest(p0[None], include_woods=include_woods)
            return (0.0, ids[0]) if c[0] < margin and ids[0] is not None else None
        hit = self.cast_ray(p0, d, max_range=length, margin=margin, include_woods=include_woods)
        if hit.id is None:
            return None
        return hit.distance / length, hit.id

    def segment_collides(self, p0: np.ndarray, p1: np.ndarray, *, margin: float = 0.0) -> bool:
        """True when the segment touches any obstacle or the woods (inflated by ``margin``)."""
        return self.segment_hit(p0, p1, margin=margin) is not None

    def cast_ray(
        self,
        origin: np.ndarray,
        direction: np.ndarray,
        *,
        max_range: float = np.inf,
        margin: float = 0.0,
        include_woods: bool = True,
    ) -> RayHit:
        """Cast a 2-D ray; the first footprint circle (radius + ``margin``) or wood edge it meets.

        A ray starting inside a circle hits it at distance 0. The wood edge is hit where the ray
        crosses the polyline (``margin`` is not applied to the edge). Solids (walls, boxes, ...)
        are hit on their footprint inflated by ``margin``.
        """
        o = np.asarray(origin, float)
        u = np.asarray(direction, float)
        if o.shape != (2,) or u.shape != (2,) or not (np.isfinite(o).all()
                                                      and np.isfinite(u).all()):
            raise ValueError(f"cast_ray: origin and direction must be two finite numbers each, "
                             f"got {origin!r}, {direction!r}")
        norm = float(np.hypot(*u))
        if norm == 0.0:
            raise ValueError("cast_ray: direction must be non-zero")
        u = u / norm
        best, best_id = float(max_range), None
        if len(self.radii):
            rel = self.centres - o
            proj = rel @ u
            r = self.radii + margin
            perp2 = np.einsum("kd,kd->k", rel, rel) - proj**2
            disc = r**2 - perp2
            ok = disc >= 0
            sq = np.sqrt(np.where(ok, disc, 0.0))
            t_in = proj - sq
            t_out = proj + sq
            t = np.where(t_in >= 0, t_in, np.where(t_out >= 0, 0.0, np.inf))
            t = np.where(ok, t, np.inf)
            k = int(np.argmin(t))
            if t[k] <= best:
                best, best_id = float(t[k]), self.ids[k]
        if len(self.solids):
            ts, ws = self.solids.cast(o[None], u[None], margin=margin)
            if ws[0] >= 0 and ts[0] <= best:
                best, best_id = float(ts[0]), self.solids.ids[ws[0]]
        if include_woods and self.wood_edge is not None:
            a, b = self._seg_a, self._seg_b
            e = b - a
            denom = u[0] * e[:, 1] - u[1] * e[:, 0]
            w = a - o
            with np.errstate(divide="ignore", invalid="ignore"):
                t = (w[:, 0] * e[:, 1] - w[:, 1] * e[:, 0]) / denom
                s = (w[:, 0] * u[1] - w[:, 1] * u[0]) / denom
            valid = (np.abs(denom) > 1e-12) & (t >= 0) & (s >= 0) & (s <= 1)
            tw = float(np.min(t[valid])) if np.any(valid) else np.inf
            if self.in_woods(o[None])[0]:
                tw = 0.0  # starting inside the woods is a hit at once
            if tw < best or (tw == 0.0 and best_id is None):
                best, best_id = tw, WOODS
        if best_id is None:
            return RayHit(np.inf, None, None)
        pt = o + best * u
        return RayHit(best, best_id, (float(pt[0]), float(pt[1])))


    def cast_rays(
        self,
        origin: np.ndarray,
        directions: np.ndarray,
        *,
        max_range: float = np.inf,
        margin: float = 0.0,
        include_woods: bool = True,
    ) -> tuple[np.ndarray, list[str | None]]:
        """Cast a fan of 2-D rays from ``origin`` ``(2,)`` (or one origin per ray, ``(n, 2)``)
        along ``directions`` ``(n, 2)`` (any non-zero length): the distance (m) to the first
        obstacle surface along each ray (landmark and scenery circles, solids, the wood edge;
        inflated by ``margin`` except the wood edge) and its id, ``inf`` and ``None`` where
        nothing is met within ``max_range``. Vectorised; agrees with :meth:`cast_ray`."""
        u = np.atleast_2d(np.asarray(directions, float))
        if u.ndim != 2 or u.shape[1] != 2 or not (np.isfinite(u).all()
                                                  and np.isfinite(origin).all()):
            raise ValueError("cast_rays: origin and directions must be finite (x, y) pairs")
        norm = np.hypot(u[:, 0], u[:, 1])
        if np.any(norm == 0.0):
            raise ValueError("cast_rays: directions must be non-zero")
        u = u / norm[:, None]
        o = np.broadcast_to(np.asarray(origin, float), u.shape)
        n = len(u)
        best = np.full(n, float(max_range))
        ids: list[str | None] = [None] * n
        candidates: list[tuple[np.ndarray, list[str | None]]] = []
        if len(self.radii):
            t = _ray_circles(o, u, self.centres, self.radii + margin)
            k = np.argmin(t, axis=1)
            candidates.append((t[np.arange(n), k], [self.ids[i] for i in k]))
        if len(self.solids):
            ts, ws = self.solids.cast(o, u, margin=margin)
            candidates.append((ts, [self.solids.ids[w] if w >= 0 else None for w in ws]))
        if include_woods and self.wood_edge is not None:
            t, ok = _ray_segments(o, u, self._seg_a, self._seg_b)
            tw = np.where(ok, t, np.inf).min(axis=1)
            tw = np.where(self.in_woods(o), 0.0, tw)
            candidates.append((tw, [WOODS] * n))
        for t, who in candidates:
            closer = t <= best
            best = np.where(closer, t, best)
            ids = [w if c and np.isfinite(tt) else i
                   for c, tt, w, i in zip(closer, t, who, ids, strict=True)]
        best = np.where([i is None for i in ids], np.inf, best)
        return best, ids

    def distances_along_bearings(
        self,
        position: np.ndarray,
        heading: float,
        bearings: np.ndarray,
        *,
        max_range: float = np.inf,
        include_woods: bool = True,
    ) -> tuple[np.ndarray, list[str | None]]:
        """Truth distance (m) to the first obstacle surface seen from ``position`` at each
        bearing (rad from ``heading``, positive to the left: docs/math.md), and its id; ``inf``
        and ``None`` where nothing is met. The point hit at bearing ``η`` and distance ``d``
        lies ``a = d cos η`` ahead and ``c = d sin η`` to the left."""
        b = float(heading) + np.asarray(bearings, float).reshape(-1)
        return self.cast_rays(position, np.column_stack([np.cos(b), np.sin(b)]),
                              max_range=max_range, include_woods=include_woods)


def _inside_polygon(p: np.ndarray, polygon: np.ndarray) -> np.ndarray:
    """Even-odd test: which points ``p`` ``(n, 2)`` lie strictly inside ``polygon`` ``(k, 2)``."""
    a, b = polygon, np.roll(polygon, -1, axis=0)
    px, py = p[:, 0:1], p[:, 1:2]
    crosses = (a[None, :, 1] > py) != (b[None, :, 1] > py)
    with np.errstate(divide="ignore", invalid="ignore"):
        x_at = a[None, :, 0] + (py - a[None, :, 1]) * (b[None, :, 0] - a[None, :, 0]) / (
            b[None, :, 1] - a[None, :, 1]
        )
    return (np.count_nonzero(crosses & (px < x_at), axis=1) % 2) == 1
