"""Planar unicycle kinematics in the Frenet frame (docs/math.md, the paper's eqs. 1-2).

    r' = v x,   x' = v u y,   y' = -v u x

``x`` is the unit heading, ``y`` is ``x`` rotated by +90 degrees (the vehicle's left), ``v``
the speed (m/s) and ``u`` the path curvature (1/m, positive turns left). For a step ``h``
with constant
``(v, u)`` the exact solution is an arc of radius ``1/u`` (a straight segment when ``u = 0``);
:func:`step_arc` integrates with that arc, so heading vectors stay unit length and a full circle
closes to rounding error. Everything is vectorised over N vehicles: no Python loop per vehicle.
"""

from __future__ import annotations

import math

import numpy as np
from numpy.typing import ArrayLike, NDArray

FloatArray = NDArray[np.float64]


def left_normal(heading: ArrayLike) -> FloatArray:
    """``y = x`` rotated by +90 degrees, for headings of shape (..., 2)."""
    x = np.asarray(heading, dtype=float)
    return np.stack((-x[..., 1], x[..., 0]), axis=-1)


def heading_from_angle(theta: ArrayLike) -> FloatArray:
    """Unit heading vectors ``(cos θ, sin θ)`` of shape (..., 2)."""
    theta = np.asarray(theta, dtype=float)
    return np.stack((np.cos(theta), np.sin(theta)), axis=-1)


def angle_of(heading: ArrayLike) -> FloatArray | float:
    """World angle ``θ`` in (-π, π] of heading vectors of shape (..., 2)."""
    x = np.asarray(heading, dtype=float)
    out = np.arctan2(x[..., 1], x[..., 0])
    return float(out) if out.ndim == 0 else out


def step_arc(
    position: ArrayLike, heading: ArrayLike, v: ArrayLike, u: ArrayLike, h: float
) -> tuple[FloatArray, FloatArray]:
    """Advance unicycles by one step of ``h`` seconds along the exact arc.

    Args:
        position: (N, 2) or (2,) positions ``r`` in m.
        heading: (N, 2) or (2,) unit headings ``x``.
        v: speeds in m/s, scalar or (N,).
        u: curvatures in 1/m, scalar or (N,).
        h: step in s (>= 0).

    Returns:
        ``(position, heading)`` after the step, new arrays of the input shapes.
    """
    r = np.asarray(position, dtype=float)
    x = np.asarray(heading, dtype=float)
    if r.shape[-1:] != (2,) or x.shape != r.shape:
        raise ValueError(f"position and heading must both have shape (N, 2) or (2,), got "
                         f"{r.shape} and {x.shape}")
    if not h >= 0.0:
        raise ValueError(f"step h must be >= 0, got {h!r}")
    s = np.asarray(v, dtype=float) * h  # arc length
    dtheta = np.asarray(u, dtype=float) * s  # turning angle
    # Offsets along x and y of an arc: sin(dθ)/u and (1 - cos dθ)/u, written with sinc so that
    # u -> 0 is exact (np.sinc(z) = sin(πz)/(πz)).
    along = s * np.sinc(dtheta / np.pi)
    half = 0.5 * dtheta
    across = s * np.sin(half) * np.sinc(half / np.pi)
    c, sn = np.cos(dtheta), np.sin(dtheta)
    y = left_normal(x)
    along = np.asarray(along)[..., None]
    across = np.asarray(across)[..., None]
    new_r = r + along * x + across * y
    new_x = np.asarray(c)[..., None] * x + np.asarray(sn)[..., None] * y
    return new_r, new_x


def arc_offsets(ds: float, dtheta: float) -> tuple[float, float]:
    """The scalar form of :func:`step_arc`'s offsets, for one vehicle in plain floats (tens of
    times faster than the array form for a single pose): an arc of length ``ds`` (m) turning
    by ``dtheta`` (rad) ends ``along = ds sin(dθ)/dθ`` ahead and ``across = ds (1 - cos dθ)/dθ``
    to the left of its start, in the start's heading frame (exact as ``dθ -> 0``)."""
    half = 0.5 * dtheta
    sinc_full = math.sin(dtheta) / dtheta if dtheta != 0.0 else 1.0
    sinc_half = math.sin(half) / half if half != 0.0 else 1.0
    return ds * sinc_full, ds * math.sin(half) * sinc_half


class Unicycle:
    """State of N planar unicycles, stepped with :func:`step_arc`.

    ``position`` is (N, 2), ``heading`` (N, 2) unit vectors, ``speed`` (N,). One vehicle is N = 1.
    """

    def __init__(self, position: ArrayLike, heading_angle: ArrayLike, speed: ArrayLike) -> None:
        self.position = np.atleast_2d(np.asarray(position, dtype=float)).copy()
        n = self.position.shape[0]
        if self.position.shape != (n, 2):
            raise ValueError(f"position must have shape (N, 2), got {self.position.shape}")
        theta = np.broadcast_to(np.asarray(heading_angle, dtype=float), (n,))
        self.heading = heading_from_angle(theta)
        self.speed = np.broadcast_to(np.asarray(speed, dtype=float), (n,)).copy()
        if not np.all(np.isfinite(self.position)) or not np.all(np.isfinite(self.speed)):
            raise ValueError("position and speed must be finite")
        self.t = 0.0

    @property
    def n(self) -> int:
        """Number of vehicles."""
        return self.position.shape[0]

    @property
    def normal(self) -> FloatArray:
        """Left normals ``y`` (N, 2)."""
        return left_normal(self.heading)

    @property
    def theta(self) -> FloatArray:
        """Heading angles (N,) in (-π, π]."""
        return np.arctan2(self.heading[:, 1], self.heading[:, 0])

    def step(self, u: ArrayLike, h: float) -> None:
        """Advance every vehicle by ``h`` s at curvature ``u`` (scalar or (N,))."""
        self.position, self.heading = step_arc(self.position, self.heading, self.speed, u, h)
        self.t += h
