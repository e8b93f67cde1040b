"""2-D queries against solid footprints: signed clearance and ray casting. Plain numpy.

Every footprint is a convex polygon (boxes, wall segments, mesh hulls) or a circle (cylinders,
spheres), so

- the signed distance of a point to a polygon is ``+`` its distance to the nearest edge outside
  and ``-`` that distance inside (inside: on the inner side of every edge);
- a ray meets the polygon inflated by a margin ``m`` (its Minkowski sum with a disc of radius
  ``m``) first on one of its edges shifted outward by ``m`` or on a circle of radius ``m`` around
  one of its vertices: the boundary of a convex polygon's inflation is made of exactly these.

:class:`worlds.geometry.WorldGeometry` merges these queries with the landmarks and the woods.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

from worlds.solids import Footprint2D, Solid, footprint


class SolidGeometry:
    """Footprints of ``solids`` and vectorised queries on them (see the module docstring)."""

    def __init__(self, solids: Sequence[Solid]):
        self.footprints: tuple[Footprint2D, ...] = tuple(footprint(s) for s in solids)
        self.ids: tuple[str, ...] = tuple(f.id for f in self.footprints)
        a_list, b_list, owner, starts = [], [], [], []
        c_list, r_list, c_owner = [], [], []
        for k, fp in enumerate(self.footprints):
            if fp.circle is not None:
                c_list.append(fp.circle[0])
                r_list.append(fp.circle[1])
                c_owner.append(k)
                continue
            for poly in fp.polygons:
                starts.append(len(a_list))
                a_list.extend(poly)
                b_list.extend(np.roll(poly, -1, axis=0))
                owner.extend([k] * len(poly))
        self._a = np.asarray(a_list, float).reshape(-1, 2)
        self._b = np.asarray(b_list, float).reshape(-1, 2)
        self._edge_owner = np.asarray(owner, int)
        self._poly_starts = np.asarray(starts, int)
        self._poly_owner = self._edge_owner[self._poly_starts] if starts else np.zeros(0, int)
        e = self._b - self._a
        length = np.hypot(e[:, 0], e[:, 1])
        self._u = e / np.maximum(length, 1e-300)[:, None]
        self._n = np.column_stack([self._u[:, 1], -self._u[:, 0]])  # outward (CCW polygons)
        self._centres = np.asarray(c_list, float).reshape(-1, 2)
        self._radii = np.asarray(r_list, float)
        self._circle_owner = np.asarray(c_owner, int)

    def __len__(self) -> int:
        return len(self.footprints)

    # -- clearance -------------------------------------------------------------------------

    def nearest(self, points: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """``(index of the nearest solid, signed clearance)`` per point; index -1 and
        clearance ``inf`` when there are no solids."""
        p = np.atleast_2d(np.asarray(points, float))
        n = len(p)
        best = np.full(n, np.inf)
        who = np.full(n, -1, int)
        if len(self._a):
            ap = p[:, None, :] - self._a[None]
            t = np.clip(np.einsum("nkd,kd->nk", ap, self._u), 0.0,
                        np.hypot(*(self._b - self._a).T)[None])
            closest = self._a[None] + t[..., None] * self._u[None]
            dist = np.linalg.norm(p[:, None, :] - closest, axis=2)
            side = np.einsum("nkd,kd->nk", ap, self._n)  # > 0: outside that edge's line
            d_poly = np.minimum.reduceat(dist, self._poly_starts, axis=1)
            outside = np.maximum.reduceat(side, self._poly_starts, axis=1) > 0
            signed = np.where(outside, d_poly, -d_poly)
            k = np.argmin(signed, axis=1)
            best = signed[np.arange(n), k]
            who = self._poly_owner[k]
        if len(self._radii):
            d = np.linalg.norm(p[:, None, :] - self._centres[None], axis=2) - self._radii[None]
            k = np.argmin(d, axis=1)
            dc = d[np.arange(n), k]
            closer = dc < best
            best = np.where(closer, dc, best)
            who = np.where(closer, self._circle_owner[k], who)
        return who, best

    # -- rays ------------------------------------------------------------------------------

    def cast(self, origins: np.ndarray, directions: np.ndarray, *, margin: float = 0.0
             ) -> tuple[np.ndarray, np.ndarray]:
        """Distance along each ray to the first solid (inflated by ``margin``) and its index.

        ``origins`` ``(n, 2)`` or ``(2,)``, ``directions`` ``(n, 2)`` unit vectors. A ray
        starting inside a solid (within ``margin``) hits it at 0. Rays that meet nothing get
        ``inf`` and index -1.
        """
        u = np.atleast_2d(np.asarray(directions, float))
        o = np.broadcast_to(np.asarray(origins, float), u.shape)
        n = len(u)
        best = np.full(n, np.inf)
        who = np.full(n, -1, int)
        if len(self) == 0:
            return best, who
        if len(self._a):
            a = self._a + margin * self._n
            b = self._b + margin * self._n
            t, s_ok = _ray_segments(o, u, a, b)
            t = np.where(s_ok, t, np.inf)
            k = np.argmin(t, axis=1)
            tk = t[np.arange(n), k]
            closer = tk < best
            best, who = np.where(closer, tk, best), np.where(closer, self._edge_owner[k], who)
            if margin > 0:
                tv = _ray_circles(o, u, self._a, np.full(len(self._a), margin))
                k = np.argmin(tv, axis=1)
                tk = tv[np.arange(n), k]
                closer = tk < best
                best, who = np.where(closer, tk, best), np.where(closer, self._edge_owner[k], who)
        if len(self._radii):
            tc = _ray_circles(o, u, self._centres, self._radii + margin)
            k = np.argmin(tc, axis=1)
            tk = tc[np.arange(n), k]
            closer = tk < best
            best, who = np.where(closer, tk, best), np.where(closer, self._circle_owner[k], who)
        inside_who, clear = self.nearest(o)
        inside = clear < margin
        best = np.where(inside, 0.0, best)
        who = np.where(inside, inside_who, who)
        return best, who


def _ray_segments(o: np.ndarray, u: np.ndarray, a: np.ndarray, b: np.ndarray
                  ) -> tuple[np.ndarray, np.ndarray]:
    """Ray parameter ``t`` ``(n, k)`` where ray ``o + t u`` crosses segment ``a -> b``, and
    whether it does (``t >= 0`` and within the segment)."""
    e = b - a
    denom = u[:, None, 0] * e[None, :, 1] - u[:, None, 1] * e[None, :, 0]
    w = a[None] - o[:, None, :]
    with np.errstate(divide="ignore", invalid="ignore"):
        t = (w[..., 0] * e[None, :, 1] - w[..., 1] * e[None, :, 0]) / denom
        s = (w[..., 0] * u[:, None, 1] - w[..., 1] * u[:, None, 0]) / denom
    ok = (np.abs(denom) > 1e-15) & (t >= 0) & (s >= 0) & (s <= 1)
    return t, ok


def _ray_circles(o: np.ndarray, u: np.ndarray, centres: np.ndarray, radii: np.ndarray
                 ) -> np.ndarray:
    """Entry distance ``(n, k)`` of each ray into each circle (``inf`` when it misses or the
    circle is behind; 0 when the origin is inside)."""
    rel = centres[None] - o[:, None, :]
    proj = np.einsum("nkd,nd->nk", rel, u)
    perp2 = np.einsum("nkd,nkd->nk", rel, rel) - proj**2
    disc = radii[None] ** 2 - perp2
    ok = disc >= 0
    sq = np.sqrt(np.where(ok, disc, 0.0))
    t_in, t_out = proj - sq, proj + sq
    t = np.where(t_in >= 0, t_in, np.where(t_out >= 0, 0.0, np.inf))
    return np.where(ok, t, np.inf)
