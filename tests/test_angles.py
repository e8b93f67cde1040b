"""The angle convention: wrap_angles is wrap_angle element by element, on every path."""

from __future__ import annotations

import math

import numpy as np
from hypothesis import given
from hypothesis import strategies as st
from hypothesis.extra.numpy import arrays

from contract.angles import wrap_angle, wrap_angles

ANY = st.floats(allow_nan=True, allow_infinity=False, width=64)
IN_RANGE = st.floats(min_value=-math.pi, max_value=math.pi, exclude_min=True)


def _reference(a: np.ndarray) -> np.ndarray:
    return np.array([wrap_angle(x) if math.isfinite(x) else math.nan for x in a.ravel()],
                    float).reshape(a.shape)


@given(arrays(np.float64, st.integers(0, 40), elements=ANY))
def test_wrap_angles_equals_wrap_angle_on_any_values(a):
    with np.errstate(invalid="ignore"):  # NaN stays NaN
        np.testing.assert_array_equal(wrap_angles(a), _reference(a))


@given(arrays(np.float64, st.integers(1, 40), elements=IN_RANGE))
def test_wrapped_angles_come_back_unchanged_and_as_a_new_array(a):
    out = wrap_angles(a)
    np.testing.assert_array_equal(out, a)
    assert out is not a  # never the caller's array


def test_the_edges_of_the_range():
    edges = np.array([-math.pi, math.pi, 3 * math.pi, -3 * math.pi, 1e-300, -0.0])
    np.testing.assert_array_equal(wrap_angles(edges), _reference(edges))
    assert wrap_angles(np.array([-math.pi]))[0] == math.pi
