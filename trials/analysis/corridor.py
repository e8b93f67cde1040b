"""Where a vehicle drove in a walled corridor: its distance from the corridor's centre line,
measured with the world's ray casts (``worlds.geometry.WorldGeometry.cast_rays``), no
knowledge of the wall layout needed.

At each position two rays leave along the normals of the corridor's axis (the start heading
for a straight section). When both meet something and their lengths sum to the corridor's
width ``W`` (within ``tol``), the offset from the centre line is ``(d_R - d_L) / 2`` (positive
left). Where an obstacle narrows the corridor (the sum is short), the longer ray is the one
that met a wall, and the offset is measured from that wall: ``W/2 - d_L`` or ``d_R - W/2``.
Where the sum is long (a corner, an opening) the position is not in the straight section.
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray


def centre_offsets(geometry: Any, positions: ArrayLike, axis_heading: float,
                   width: float | None = None, tol: float = 0.05
                   ) -> tuple[NDArray[np.float64], NDArray[np.bool_]]:
    """Offsets (m, positive left of the axis) of ``positions`` (N, 2) from the centre line of
    a corridor along ``axis_heading`` (rad), and which positions are in its straight section.

    ``width`` defaults to the width measured at the first position.
    """
    xy = np.asarray(positions, float).reshape(-1, 2)
    left = np.array([-math.sin(axis_heading), math.cos(axis_heading)])
    d_l = _cast(geometry, xy, left)
    d_r = _cast(geometry, xy, -left)
    total = d_l + d_r
    if width is None:
        width = float(total[0]) if len(total) and np.isfinite(total[0]) else math.nan
    finite = np.isfinite(total)
    balanced = finite & (np.abs(total - width) <= tol * width)
    narrowed = finite & (total < (1 - tol) * width)
    offset = np.where(balanced, (d_r - d_l) / 2, np.nan)
    from_left = width / 2 - d_l
    from_right = d_r - width / 2
    offset = np.where(narrowed, np.where(d_l >= d_r, from_left, from_right), offset)
    return np.where(np.isfinite(offset), offset, 0.0), balanced | narrowed


def _cast(geometry: Any, xy: NDArray[np.float64], direction: NDArray[np.float64]
          ) -> NDArray[np.float64]:
    if not len(xy):
        return np.empty(0)
    d, _ = geometry.cast_rays(xy, np.broadcast_to(direction, xy.shape))
    return np.asarray(d, float)
