"""The one angle-wrapping convention: angles are wrapped to (-π, π] (docs/math.md, "Frames
and signs").

``math.remainder`` is exact (no rounding of small angles, unlike ``(a + π) % 2π - π``); the
one value it leaves at -π is moved to +π.
"""

from __future__ import annotations

import math

import numpy as np
from numpy.typing import ArrayLike, NDArray


def wrap_angle(angle: float) -> float:
    """``angle`` (rad) wrapped to (-π, π]."""
    out = math.remainder(float(angle), 2.0 * math.pi)
    return math.pi if out == -math.pi else out


def wrap_angles(angles: ArrayLike) -> NDArray[np.float64]:
    """Element-wise :func:`wrap_angle` of an array (rad), with the same result: shifting by one
    turn is exact for |a| <= 4π (Sterbenz), larger values go through :func:`wrap_angle`."""
    a = np.asarray(angles, dtype=float)
    # Already wrapped (NaN fails this); the reductions are a.min() and a.max() without their
    # Python wrappers.
    if (a.size and -np.pi < np.minimum.reduce(a, axis=None)
            and np.maximum.reduce(a, axis=None) <= np.pi):
        return a.copy() if a is angles else a
    out = np.where(a > np.pi, a - 2.0 * np.pi, np.where(a <= -np.pi, a + 2.0 * np.pi, a))
    out = np.where(out > np.pi, out - 2.0 * np.pi, np.where(out <= -np.pi, out + 2.0 * np.pi, out))
    far = ~(np.abs(a) <= 4.0 * np.pi)
    if np.any(far):
        out = np.where(far, np.vectorize(wrap_angle, otypes=[float])(a), out)
    return out
