"""Pair analysis helpers and the Percept contract."""

from __future__ import annotations

import dataclasses
import math
import re

import numpy as np
import pytest

from contract.percept import LandmarkPercept, LeaderPercept, Percept, RegionTau
from controllers.laws import Following
from robots.odometry import Pose2D
from trials.analysis.pairs import simulate_pair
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


def test_constant_bearing_behind_wraps_around_pi() -> None:
    """A leader 3 m behind the follower, its bearing η swinging 0.005 rad either side of π
    (wrapped, half the samples near +π, half near -π): the circular mean φ is π, η stays
    within 0.005 rad of it (CB); β' reaches 0.01 rad/s (not MC) and |η| is near π (not CP)."""
    t = np.linspace(0.0, 10.0, 1001)
    beta = math.pi + 0.005 * np.sin(2.0 * t)
    follower = np.column_stack([t, np.zeros_like(t)])
    leader = follower + 3.0 * np.column_stack([np.cos(beta), np.sin(beta)])
    fit = classify_pursuit(t, follower, leader, np.tile([1.0, 0.0], (len(t), 1)))
    assert fit.manifold == "CB", fit.residuals
    assert abs(abs(fit.phi) - math.pi) < 1e-3
    assert fit.residuals["CB"] < 0.0051


def test_a_tail_chase_is_reported_as_motion_camouflage() -> None:
    """Straight behind a straight leader: η = 0 and β' = 0, both CP and MC; MC is checked
    first."""
    t = np.linspace(0.0, 5.0, 51)
    follower = np.column_stack([t, np.zeros_like(t)])
    fit = classify_pursuit(t, follower, follower + [3.0, 0.0])
    assert fit.manifold == "MC"
    assert fit.residuals["CP"] < fit.tolerances["CP"]


def test_a_leader_turning_on_a_schedule_follows_the_exact_arcs() -> None:
    """The leader goes straight for 1 s at 1 m/s, then turns at 0.5 1/m (radius 2 m): after 2 s
    it is at (1 + 2 sin 0.5, 2 (1 - cos 0.5)), heading 0.5 rad."""
    run = simulate_pair(Following(k=1.0), Pose2D(-2.0, 1.0, 0.0), Pose2D(0.0, 0.0, 0.0),
                        duration=2.0, dt=0.01,
                        leader_curvature=lambda t: 0.5 if t > 0.995 else 0.0)
    np.testing.assert_allclose(run.leader_position[100], [1.0, 0.0], atol=1e-9)
    np.testing.assert_allclose(run.leader_position[-1],
                               [1 + 2 * math.sin(0.5), 2 * (1 - math.cos(0.5))], atol=1e-9)
    np.testing.assert_allclose(run.leader_heading[-1], [math.cos(0.5), math.sin(0.5)],
                               atol=1e-9)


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


# Every float field of the percept types, with a valid value for each of the others; the
# contract (contract/percept.py) allows no NaN or infinity anywhere (``lateral`` may be None).
_VALID = {
    LandmarkPercept: {"id": "a", "bearing": 0.1, "time_to_transit": 2.0, "loom": 0.5,
                      "lateral": 1.0},
    LeaderPercept: {"alpha": 0.1, "r_x": 2.0, "r_y": 0.5, "virtual_loom": 0.3, "bearing": 0.2,
                    "bearing_rate": 0.01},
    RegionTau: {"name": "centre", "time_to_transit": 2.0},
    Percept: {"t": 0.0, "speed": 1.0, "yaw_rate": 0.1},
}
_FLOAT_FIELDS = [(cls, name) for cls, kw in _VALID.items() for name, value in kw.items()
                 if isinstance(value, float)]


def test_the_float_field_list_is_complete() -> None:
    """Every float-annotated dataclass field is in ``_VALID`` (a new field must be added)."""
    for cls in _VALID:
        floats = {f.name for f in dataclasses.fields(cls) if "float" in str(f.type)}
        assert floats == {name for c, name in _FLOAT_FIELDS if c is cls}, cls.__name__
        cls(**_VALID[cls])  # the valid values are accepted


@pytest.mark.parametrize("bad", [math.nan, math.inf, -math.inf, np.float64("nan")],
                         ids=["nan", "inf", "-inf", "np-nan"])
@pytest.mark.parametrize(("cls", "name"), _FLOAT_FIELDS,
                         ids=[f"{c.__name__}.{n}" for c, n in _FLOAT_FIELDS])
def test_percept_rejects_non_finite_fields(cls, name, bad) -> None:
    label = "region time_to_transit" if cls is RegionTau else name
    with pytest.raises(ValueError,
                       match=re.escape(f"Percept field {label!r} must be a finite number")):
        cls(**{**_VALID[cls], name: bad})


def test_percept_lateral_may_be_none_and_ids_must_match() -> None:
    assert LandmarkPercept("a", bearing=0.0, time_to_transit=2.0, loom=0.5).lateral is None
    lm = LandmarkPercept("a", bearing=0.1, time_to_transit=2.0, loom=0.5)
    with pytest.raises(ValueError, match="differs from its id"):
        Percept(t=0.0, speed=1.0, landmarks={"b": lm})
    region = RegionTau("left", 2.0)
    with pytest.raises(ValueError, match="differs from its name"):
        Percept(t=0.0, speed=1.0, regions={"centre": region})
    p = Percept(t=0.0, speed=1.0, landmarks={"a": lm})
    assert p.landmark("a") is lm and p.landmark("zz") is None
    with pytest.raises(TypeError):
        p.landmarks["c"] = lm  # read-only
