"""Pair analysis helpers and the Percept contract."""

from __future__ import annotations

import dataclasses
import math
import re

import numpy as np
import pytest

from contract.percept import LandmarkPercept, LeaderPercept, Percept, RegionTau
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
