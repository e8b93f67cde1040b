"""Single-point forms of :class:`worlds.geometry.WorldGeometry`'s clearance and woods queries.

A trial asks these for one pose several times per control tick; NumPy's per-call overhead on
arrays of one point is most of their cost. These loops in plain floats do the same arithmetic
in the same order as the array forms (``np.linalg.norm`` is ``sqrt(dx*dx + dy*dy)``, the
segment parameter is clipped to [0, 1], ties go to the first index), so they return the same
bits; ``tests/test_geometry_queries.py`` checks it against the array forms.
"""

from __future__ import annotations

import math
from collections.abc import Sequence


def nearest_circle(px: float, py: float, circles: Sequence[tuple[float, float, float]]
                   ) -> tuple[int, float]:
    """Index and signed surface distance ``|p - c| - r`` of the nearest circle ``(cx, cy, r)``
    (the first of equals; ``(-1, inf)`` without circles)."""
    best_k, best = -1, math.inf
    for k, (cx, cy, r) in enumerate(circles):
        dx, dy = px - cx, py - cy
        d = math.sqrt(dx * dx + dy * dy) - r
        if d < best or best_k < 0:
            best_k, best = k, d
    return best_k, best


def segments_distance(px: float, py: float,
                      segments: Sequence[tuple[float, float, float, float, float]]) -> float:
    """Distance from ``(px, py)`` to the nearest segment ``(ax, ay, abx, aby, |ab|²)``
    (``inf`` without segments)."""
    best = math.inf
    for ax, ay, abx, aby, ab2 in segments:
        t = ((px - ax) * abx + (py - ay) * aby) / ab2
        t = min(max(t, 0.0), 1.0)
        dx, dy = px - (ax + t * abx), py - (ay + t * aby)
        d = math.sqrt(dx * dx + dy * dy)
        best = min(best, d)
    return best
