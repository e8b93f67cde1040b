"""Loom geometry: relative geometry of a pair, time-to-transit, loom, virtual loom, bearings and
the image relations of forward- and side-looking pinhole cameras (docs/math.md).

Plain numpy; every function accepts scalars or arrays (broadcast together) and returns values of
the broadcast shape. Nothing here returns NaN or raises on degenerate geometry: where a quantity
is unbounded or meaningless the function returns a documented finite value together with a
boolean ``valid`` flag.

Conventions (docs/math.md): body frame ``x_f`` ahead, ``y_f`` to the left; a static feature at body
coordinates ``(a, c)`` (``a`` ahead, ``c`` to the left); bearing ``η = atan2(c, a)``; ``α`` is the
relative heading of a leader with ``x_l · y_f = -sin α``.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from typing import NamedTuple

import numpy as np
from numpy.typing import ArrayLike, NDArray

from contract.percept import LandmarkPercept, LeaderPercept
from robots.kinematics import left_normal

FloatArray = NDArray[np.float64]

#: Largest magnitude reported for a time-to-transit (s) when it is unbounded (speed 0 or no
#: image motion). Always comes with ``valid=False``.
TAU_MAX = 1.0e6
#: Largest magnitude reported for a loom (1/s) when it is unbounded (transit now). Always comes
#: with ``valid=False``.
LOOM_MAX = 1.0e6
#: Below this |r_x| (m) the virtual loom is treated as unbounded.
RX_MIN = 1.0e-6


class Estimate(NamedTuple):
    """A value and whether it may be used."""

    value: FloatArray | float
    valid: NDArray[np.bool_] | bool


def _out(value: NDArray, valid: NDArray) -> Estimate:
    if np.ndim(value) == 0:
        return Estimate(float(value), bool(valid))
    return Estimate(value, valid)


def _safe_ratio(
    num: ArrayLike, den: ArrayLike, limit: float, den_min: float
) -> tuple[NDArray, NDArray]:
    """``num/den`` where ``|den| >= den_min``; elsewhere ``±limit`` (sign of num, + for 0)."""
    num, den = np.asarray(num, float), np.asarray(den, float)
    if num.shape != den.shape:
        num, den = np.broadcast_arrays(num, den)
    ok = np.abs(den) >= den_min
    if num.ndim and np.count_nonzero(ok) == ok.size:
        # Every denominator is usable (the common case of arrays): no placeholders to sign.
        ratio = np.minimum(np.maximum(num / den, -limit), limit)
    else:
        ratio = np.divide(num, den, out=np.zeros(num.shape), where=ok)
        sign = np.where(num * np.where(den == 0, 1.0, np.sign(den)) < 0, -1.0, 1.0)
        ratio = np.where(ok, np.minimum(np.maximum(ratio, -limit), limit), sign * limit)
    return ratio, ok & (np.abs(ratio) < limit)


def _ratio1(num: float, den: float, limit: float, den_min: float) -> tuple[float, bool]:
    """:func:`_safe_ratio` of two floats, with the same results, without arrays (the exact
    percepts of a few landmarks each control tick)."""
    if abs(den) >= den_min:
        ratio = min(max(num / den, -limit), limit)
        return ratio, abs(ratio) < limit
    sign = 1.0 if den == 0 else (math.copysign(1.0, den) if den == den else math.nan)
    return (-limit if num * sign < 0 else limit), False


# --- relative geometry --------------------------------------------------------------------------

class PairGeometry(NamedTuple):
    """Relative geometry of a leader seen by a follower (eq. 3)."""

    r_x: FloatArray | float
    r_y: FloatArray | float
    alpha: FloatArray | float


def body_coordinates(position: ArrayLike, heading: ArrayLike, point: ArrayLike
                     ) -> tuple[FloatArray | float, FloatArray | float]:
    """Body coordinates ``(a, c)`` of world ``point`` for a vehicle at ``position`` with unit
    ``heading``: ``a = (p - r)·x_f`` ahead, ``c = (p - r)·y_f`` to the left."""
    d = np.asarray(point, float) - np.asarray(position, float)
    x = np.asarray(heading, float)
    a = np.sum(d * x, axis=-1)
    c = np.sum(d * left_normal(x), axis=-1)
    return (float(a), float(c)) if np.ndim(a) == 0 else (a, c)


def pair_geometry(r_f: ArrayLike, x_f: ArrayLike, r_l: ArrayLike, x_l: ArrayLike) -> PairGeometry:
    """``r_x = r·x_f``, ``r_y = r·y_f`` with ``r = r_l - r_f``, and ``α`` (eq. 3, paper's sign:
    ``x_l·y_f = -sin α``, ``α`` in (-π, π])."""
    r_x, r_y = body_coordinates(r_f, x_f, r_l)
    xf, xl = np.asarray(x_f, float), np.asarray(x_l, float)
    cos_a = np.sum(xf * xl, axis=-1)
    sin_a = -np.sum(xl * left_normal(xf), axis=-1)
    alpha = np.arctan2(sin_a, cos_a)
    return PairGeometry(r_x, r_y, float(alpha) if np.ndim(alpha) == 0 else alpha)


def virtual_loom(r_x: ArrayLike, alpha: ArrayLike, v_f: ArrayLike) -> Estimate:
    """Virtual loom ``λ = (1 - cos α) v_f / r_x`` (definition 1, eq. 4), in 1/s.

    Degenerate cases:
      - ``|r_x| < RX_MIN`` (transiting): ``λ`` is unbounded; returns ``±LOOM_MAX`` (the sign of
        ``r_x``, + at 0; 0 when ``1 - cos α`` is 0), ``valid=False``.
      - ``|λ|`` would exceed ``LOOM_MAX``: clipped to ``±LOOM_MAX``, ``valid=False``.
      - ``r_x < 0`` (leader behind): the formula's (negative) value, ``valid=False``.
      - ``v_f = 0``: 0, valid (no loom without motion).
    """
    num = (1.0 - np.cos(np.asarray(alpha, float))) * np.asarray(v_f, float)
    lam, ok = _safe_ratio(num, r_x, LOOM_MAX, RX_MIN)
    lam = np.where(num == 0.0, 0.0, lam)
    return _out(lam, ok & (np.asarray(r_x, float) > 0.0))


def following_lyapunov(x_f: ArrayLike, x_l: ArrayLike) -> FloatArray | float:
    """``V = 1 - x_l·x_f``, the Lyapunov function of Theorem 2 (0 in parallel flight)."""
    v = 1.0 - np.sum(np.asarray(x_f, float) * np.asarray(x_l, float), axis=-1)
    return float(v) if np.ndim(v) == 0 else v


# --- static features ----------------------------------------------------------------------------

def bearing(a: ArrayLike, c: ArrayLike) -> FloatArray | float:
    """Bearing ``η = atan2(c, a)`` of a feature at body coordinates ``(a, c)``, in (-π, π]."""
    eta = np.arctan2(np.asarray(c, float), np.asarray(a, float))
    return float(eta) if np.ndim(eta) == 0 else eta


def time_to_transit(a: ArrayLike, v: ArrayLike) -> Estimate:
    """``τ = a / v`` in s: time until the feature crosses the line through the vehicle
    perpendicular to its heading. Negative when the feature is behind (``a < 0``; still valid).

    ``v = 0``: unbounded, returns ``±TAU_MAX`` (sign of ``a``), ``valid=False``.
    """
    tau, ok = _safe_ratio(a, v, TAU_MAX, 1e-12)
    return _out(tau, ok)


def loom(a: ArrayLike, v: ArrayLike) -> Estimate:
    """Loom ``λ = 1/τ = v / a`` in 1/s.

    ``a = 0`` (transit now): unbounded, returns ``±LOOM_MAX`` (sign of ``v``), ``valid=False``.
    ``v = 0``: 0, valid.
    """
    lam, ok = _safe_ratio(v, a, LOOM_MAX, 1e-12)
    return _out(lam, ok)


def loom_from_tau(tau: ArrayLike) -> Estimate:
    """``λ = 1/τ``; ``|τ| >= TAU_MAX`` gives 0 (valid), ``τ = 0`` gives ``LOOM_MAX`` (invalid)."""
    tau = np.asarray(tau, float)
    lam, ok = _safe_ratio(np.ones_like(tau), tau, LOOM_MAX, 1e-12)
    far = np.abs(tau) >= TAU_MAX
    return _out(np.where(far, 0.0, lam), ok | far)


# --- image relations ----------------------------------------------------------------------------
# The image offset s is in pixels, measured from the principal point along the image axis that
# carries the feature's horizontal position. Forward camera: s = f c / a, positive for a feature
# to the left (in OpenCV pixel coordinates, s = cx - u). Side camera (optical axis ±y_f):
# s = f a / c, positive for a feature ahead of the camera when it is on the left (c > 0).

def image_offset_forward(a: ArrayLike, c: ArrayLike, f: float) -> Estimate:
    """Forward camera: ``s = f c / a``. Valid only in front of the camera (``a > 0``);
    ``a <= 0`` returns ``±LOOM_MAX`` as a placeholder, ``valid=False``."""
    s, ok = _safe_ratio(f * np.asarray(c, float), a, LOOM_MAX, 1e-9)
    return _out(s, ok & (np.asarray(a, float) > 0))


def image_offset_side(a: ArrayLike, c: ArrayLike, f: float, side: int = 1) -> Estimate:
    """Side camera looking to ``side`` (+1 left, along +y_f; -1 right): ``s = f a / c``.
    Valid only for features on that side (``side·c > 0``)."""
    s, ok = _safe_ratio(f * np.asarray(a, float), c, LOOM_MAX, 1e-9)
    return _out(s, ok & (side * np.asarray(c, float) > 0))


def tau_from_image_forward(s: ArrayLike, s_dot: ArrayLike) -> Estimate:
    """Forward camera: ``τ = s / ṡ`` (``ṡ`` derotated). No image motion: ``±TAU_MAX``, invalid."""
    tau, ok = _safe_ratio(s, s_dot, TAU_MAX, 1e-12)
    return _out(tau, ok)


def tau_from_image_side(s: ArrayLike, s_dot: ArrayLike) -> Estimate:
    """Side camera: ``τ = -s / ṡ`` (``ṡ`` derotated). No image motion: ``±TAU_MAX``, invalid."""
    tau, ok = _safe_ratio(-np.asarray(s, float), s_dot, TAU_MAX, 1e-12)
    return _out(tau, ok)


def lateral_over_speed_side(s_dot: ArrayLike, f: float) -> Estimate:
    """Side camera: ``|c| / v = f / |ṡ|`` in s. No image motion: ``TAU_MAX``, invalid."""
    val, ok = _safe_ratio(np.full(np.shape(s_dot), float(f)), np.abs(np.asarray(s_dot, float)),
                          TAU_MAX, 1e-12)
    return _out(val, ok)


def rotational_flow_forward(s: ArrayLike, f: float, yaw_rate: ArrayLike) -> FloatArray | float:
    """Image motion ``ṡ`` (px/s) of a forward camera caused by the vehicle's own yaw rate ``ω``
    (rad/s, positive left): ``s = f tan η`` and ``η̇ = -ω`` give ``ṡ_rot = -(f + s²/f) ω``.
    Derotate with ``ṡ - ṡ_rot``."""
    s = np.asarray(s, float)
    out = -(f + s * s / f) * np.asarray(yaw_rate, float)
    return float(out) if np.ndim(out) == 0 else out


def rotational_flow_side(s: ArrayLike, f: float, yaw_rate: ArrayLike) -> FloatArray | float:
    """Image motion ``ṡ`` (px/s) of a side camera caused by the yaw rate ``ω``: ``s = f cot η``
    and ``η̇ = -ω`` give ``ṡ_rot = (f + s²/f) ω``, for either side. Derotate with ``ṡ - ṡ_rot``."""
    s = np.asarray(s, float)
    out = (f + s * s / f) * np.asarray(yaw_rate, float)
    return float(out) if np.ndim(out) == 0 else out


def side_camera_offset_eq5(r_x: ArrayLike, r_y: ArrayLike, f: float) -> Estimate:
    """The paper's eq. 5, ``d = f r_x / (r_y - f)``: the side camera's image offset with the
    image plane at distance ``f`` in front of the eye. ``r_y = f`` gives ``±LOOM_MAX``, invalid."""
    d, ok = _safe_ratio(f * np.asarray(r_x, float), np.asarray(r_y, float) - f, LOOM_MAX, 1e-12)
    return _out(d, ok)


# --- ground-truth percepts ----------------------------------------------------------------------

def truth_landmark_percept(landmark_id: str, position: ArrayLike, heading: ArrayLike,
                           speed: float, landmark_xy: ArrayLike) -> LandmarkPercept:
    """The exact percept of a static landmark for a vehicle at ``position`` with unit ``heading``
    moving at ``speed`` (what an ideal camera would report): bearing, ``τ``, ``λ`` and the
    lateral distance ``c``. Invalid (with a reason) when ``speed`` is 0."""
    a, c = body_coordinates(position, heading, landmark_xy)
    tau = time_to_transit(a, speed)
    lam = loom(a, speed)
    valid = bool(tau.valid)
    return LandmarkPercept(
        id=landmark_id, bearing=bearing(a, c), time_to_transit=float(tau.value),
        loom=float(lam.value), lateral=float(c), valid=valid,
        reason="" if valid else "speed is zero: time-to-transit unbounded",
    )


def truth_landmark_percepts(landmark_ids: Sequence[str], position: ArrayLike,
                            heading: ArrayLike, speed: float, landmark_xy: ArrayLike
                            ) -> dict[str, LandmarkPercept]:
    """:func:`truth_landmark_percept` for many landmarks at once (``landmark_xy`` (N, 2)),
    computed in one vectorised pass; returns ``id -> percept`` in the given order."""
    xy = np.asarray(landmark_xy, float).reshape(-1, 2)
    if len(landmark_ids) != len(xy):
        raise ValueError(f"{len(landmark_ids)} landmark ids for {len(xy)} positions")
    # body_coordinates, time_to_transit and loom in plain floats (the same operations, so the
    # same bits; tests/test_geometry.py checks it), the bearings by np.arctan2 as before.
    px, py = (float(q) for q in np.asarray(position, float).reshape(2))
    hx, hy = (float(q) for q in np.asarray(heading, float).reshape(2))
    v = float(speed)
    # (0.0 + ...: np.sum starts from +0.0, which decides the sign of an exact zero)
    ac = [(0.0 + (lx - px) * hx + (ly - py) * hy, 0.0 + (lx - px) * -hy + (ly - py) * hx)
          for lx, ly in xy.tolist()]
    eta = np.arctan2([q[1] for q in ac], [q[0] for q in ac]).tolist() if ac else []
    out = {}
    for lid, (a, c), bearing_ in zip(landmark_ids, ac, eta, strict=True):
        tau, valid = _ratio1(a, v, TAU_MAX, 1e-12)
        lam, _ = _ratio1(v, a, LOOM_MAX, 1e-12)
        out[lid] = LandmarkPercept(
            id=lid, bearing=bearing_, time_to_transit=tau, loom=lam, lateral=c, valid=valid,
            reason="" if valid else "speed is zero: time-to-transit unbounded")
    return out


def truth_leader_percept(r_f: ArrayLike, x_f: ArrayLike, v_f: float, r_l: ArrayLike,
                         x_l: ArrayLike, v_l: float, yaw_rate_f: float = 0.0) -> LeaderPercept:
    """The exact percept of a leader: ``α``, ``r_x``, ``r_y``, virtual loom, bearing and its
    body-frame rate (the line-of-sight rate ``β'`` minus the follower's yaw rate ``yaw_rate_f``).
    ``virtual_loom_valid`` is False when the leader is not ahead (``r_x <= 0``) or the loom is
    unbounded; the percept is invalid only when the two vehicles coincide."""
    g = pair_geometry(r_f, x_f, r_l, x_l)
    lam = virtual_loom(g.r_x, g.alpha, v_f)
    rng2 = g.r_x * g.r_x + g.r_y * g.r_y
    rel_v = v_l * np.asarray(x_l, float) - v_f * np.asarray(x_f, float)
    r = np.asarray(r_l, float) - np.asarray(r_f, float)
    valid = rng2 > 1e-18
    los_rate = float((r[0] * rel_v[1] - r[1] * rel_v[0]) / rng2) if valid else 0.0
    return LeaderPercept(
        alpha=float(g.alpha), r_x=float(g.r_x), r_y=float(g.r_y), virtual_loom=float(lam.value),
        bearing=bearing(g.r_x, g.r_y), bearing_rate=los_rate - yaw_rate_f,
        virtual_loom_valid=bool(lam.valid), valid=valid,
        reason="" if valid else "leader and follower coincide",
    )


# --- addition for the vision estimator (vision/loom.py) -----------------------------------------

def rotational_flow_forward_vertical(s: ArrayLike, q: ArrayLike, f: float,
                                     yaw_rate: ArrayLike) -> FloatArray | float:
    """Vertical image motion ``q̇`` (px/s) of a forward camera caused by the yaw rate ``ω``, for a
    feature at horizontal offset ``s = f c / a`` and vertical offset ``q = f h / a`` (positive
    up): ``ȧ = ω c`` gives ``q̇_rot = -(q s / f) ω``. Derotate with ``q̇ - q̇_rot``."""
    out = -(np.asarray(q, float) * np.asarray(s, float) / f) * np.asarray(yaw_rate, float)
    return float(out) if np.ndim(out) == 0 else out
