"""Pair analysis as in the paper's Fig. 7, and pursuit-manifold classification.

For a follower and a leader sampled at the same times, the baseline is ``r = r_l - r_f``.
:func:`baseline_analysis` gives the baseline direction ``β`` (world angle of ``r/|r|``), the
angle between the follower's heading and the baseline (``η``, the leader's body bearing) and
the line-of-sight rate ``β'``. :func:`classify_pursuit` says which pursuit manifold of
docs/math.md (Wei, Justh and Krishnaprasad 2009) the pair stays near:

- ``"MC"`` motion camouflage: the baseline direction is constant (``|β'|`` small);
- ``"CP"`` classical pursuit: the heading is aligned with the baseline (``|η|`` small);
- ``"CB"`` constant bearing: ``η`` is constant at some ``φ`` (its spread is small);
- ``"none"``: none of them.

The manifolds are checked in that order and the first that holds is reported (against a
straight leader, an MC course also has a constant ``η``, and a tail chase is both CP and MC);
every residual is returned so the decision can be inspected.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike, NDArray

from contract.angles import wrap_angles


@dataclass(frozen=True)
class BaselineAnalysis:
    """Fig. 7 quantities over time (all arrays of shape (T,))."""

    t: NDArray[np.float64]
    baseline_angle: NDArray[np.float64]  # β, unwrapped (rad)
    heading_baseline_angle: NDArray[np.float64]  # η in (-π, π] (rad)
    los_rate: NDArray[np.float64]  # β' (rad/s)
    distance: NDArray[np.float64]  # |r| (m)


@dataclass(frozen=True)
class PursuitFit:
    """Result of :func:`classify_pursuit`.

    ``residuals``: ``"CP"`` the given percentile of ``|η|`` (rad); ``"CB"`` that of
    ``|η - φ|`` (rad) with ``φ`` the circular mean of ``η``; ``"MC"`` that of ``|β'|`` (rad/s).
    """

    manifold: str
    residuals: dict[str, float]
    phi: float
    tolerances: dict[str, float]


def _headings_from_path(t: NDArray, xy: NDArray) -> NDArray:
    vel = np.gradient(xy, t, axis=0)
    speed = np.linalg.norm(vel, axis=1, keepdims=True)
    if np.any(speed < 1e-12):
        raise ValueError("follower path has samples with zero speed: pass follower_heading")
    return vel / speed


def _check(t: ArrayLike, follower_xy: ArrayLike, leader_xy: ArrayLike
           ) -> tuple[NDArray, NDArray, NDArray]:
    t = np.asarray(t, float)
    rf = np.asarray(follower_xy, float)
    rl = np.asarray(leader_xy, float)
    if t.ndim != 1 or t.size < 3:
        raise ValueError(f"t must be 1-D with at least 3 samples, got shape {t.shape}")
    for name, a in (("follower_xy", rf), ("leader_xy", rl)):
        if a.shape != (t.size, 2):
            raise ValueError(f"{name} must have shape ({t.size}, 2), got {a.shape}")
        if not np.all(np.isfinite(a)):
            raise ValueError(f"{name} has non-finite values")
    if np.any(np.diff(t) <= 0):
        raise ValueError("t must be strictly increasing")
    return t, rf, rl


def baseline_analysis(t: ArrayLike, follower_xy: ArrayLike, leader_xy: ArrayLike,
                      follower_heading: ArrayLike | None = None) -> BaselineAnalysis:
    """Baseline direction, heading-baseline angle and line-of-sight rate over time.

    ``follower_heading`` (T, 2) unit vectors; estimated from the path when omitted.
    """
    t, rf, rl = _check(t, follower_xy, leader_xy)
    xf = (_headings_from_path(t, rf) if follower_heading is None
          else np.asarray(follower_heading, float))
    r = rl - rf
    dist = np.linalg.norm(r, axis=1)
    if np.any(dist < 1e-12):
        raise ValueError("leader and follower coincide at some sample: the baseline is undefined")
    beta = np.unwrap(np.arctan2(r[:, 1], r[:, 0]))
    theta_f = np.arctan2(xf[:, 1], xf[:, 0])
    eta = wrap_angles(beta - theta_f)
    return BaselineAnalysis(t, beta, eta, np.gradient(beta, t), dist)


def classify_pursuit(t: ArrayLike, follower_xy: ArrayLike, leader_xy: ArrayLike,
                     follower_heading: ArrayLike | None = None, *,
                     angle_tol_rad: float = math.radians(1.0), rate_tol_rad_s: float = 1e-3,
                     percentile: float = 95.0) -> PursuitFit:
    """Which pursuit manifold the pair stays near over the given samples (module docstring).

    A manifold holds when its residual is below its tolerance (``angle_tol_rad`` for CP and
    CB, ``rate_tol_rad_s`` for MC). Pass only the samples to judge (after settling, say).
    """
    if not 0 < percentile <= 100:
        raise ValueError(f"percentile must be in (0, 100], got {percentile!r}")
    b = baseline_analysis(t, follower_xy, leader_xy, follower_heading)
    eta = b.heading_baseline_angle
    phi = float(np.angle(np.mean(np.exp(1j * eta))))
    residuals = {
        "MC": float(np.percentile(np.abs(b.los_rate), percentile)),
        "CP": float(np.percentile(np.abs(eta), percentile)),
        "CB": float(np.percentile(np.abs(wrap_angles(eta - phi)), percentile)),
    }
    tolerances = {"MC": rate_tol_rad_s, "CP": angle_tol_rad, "CB": angle_tol_rad}
    manifold = next((m for m in ("MC", "CP", "CB") if residuals[m] < tolerances[m]), "none")
    return PursuitFit(manifold, residuals, phi, tolerances)
