"""Pair analysis helpers and the Percept contract."""

from __future__ import annotations

import math

import numpy as np
import pytest

from contract.percept import LandmarkPercept, LeaderPercept, Percept
from trials.analysis.pursuit import baseline_analysis, classify_pursuit


def test_baseline_analysis_matches_closed_form() -> None:
    """Follower on the x axis at speed 1, leader 3 m ahead on a parallel line 4 m to the left."""
    t = np.linspace(0.0, 5.0, 51)
    follower = np.column_stack([t, np.zeros_like(t)])
    leader = np.column_stack([t + 3.0, np.full_like(t, 4.0)])
    b = baseline_analysis(t, follower, leader)
    assert np.allclose(b.baseline_angle, math.atan2(4, 3))
    assert np.allclose(b.heading_baseline_angle, math.atan2(4, 3))
    assert np.allclose(b.los_rate, 0.0, atol=1e-12) and np.allclose(b.distance, 5.0)
    fit = classify_pursuit(t, follower, leader)  # parallel flight: the baseline is constant
    assert fit.manifold == "MC" and fit.phi == pytest.approx(math.atan2(4, 3))


def test_analysis_rejects_bad_input() -> None:
    t = np.linspace(0, 1, 10)
    xy = np.column_stack([t, t])
    with pytest.raises(ValueError, match="leader_xy must have shape"):
        baseline_analysis(t, xy, xy[:5])
    with pytest.raises(ValueError, match="coincide"):
        baseline_analysis(t, xy, xy)
    with pytest.raises(ValueError, match="strictly increasing"):
        baseline_analysis(t[::-1], xy, xy + 1)
    bad = xy.copy()
    bad[3, 0] = np.nan
    with pytest.raises(ValueError, match="follower_xy has non-finite"):
        baseline_analysis(t, bad, xy + 1)


def test_percept_rejects_nan_and_mismatched_ids() -> None:
    with pytest.raises(ValueError, match="time_to_transit"):
        LandmarkPercept("a", bearing=0.0, time_to_transit=float("nan"), loom=0.0)
    with pytest.raises(ValueError, match="virtual_loom"):
        LeaderPercept(alpha=0.0, r_x=1.0, r_y=0.0, virtual_loom=float("inf"), bearing=0.0)
    lm = LandmarkPercept("a", bearing=0.1, time_to_transit=2.0, loom=0.5)
    with pytest.raises(ValueError, match="differs from its id"):
        Percept(t=0.0, speed=1.0, landmarks={"b": lm})
    p = Percept(t=0.0, speed=1.0, landmarks={"a": lm})
    assert p.landmark("a") is lm and p.landmark("zz") is None
    with pytest.raises(TypeError):
        p.landmarks["c"] = lm  # read-only
