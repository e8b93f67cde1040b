"""contract/checks.py: check_number and check_int, the one set of parameter checks.

The reference for every bound is Python's own comparison (``operator``): a value equal to its
bound passes ``ge``/``le`` and fails ``gt``/``lt``, the next representable value beyond it fails
all four, and the next one inside passes all four.
"""

from __future__ import annotations

import math
import operator
import re
from fractions import Fraction

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st

from contract.checks import check_int, check_number

OPS = {"gt": operator.gt, "ge": operator.ge, "lt": operator.lt, "le": operator.le}
SYMBOL = {"gt": ">", "ge": ">=", "lt": "<", "le": "<="}
INWARD = {"gt": math.inf, "ge": math.inf, "lt": -math.inf, "le": -math.inf}  # the allowed side


class SettingsError(Exception):
    """A package's own error class (not a ValueError), as settings dataclasses pass it."""


def _refused(fn, value, **kw) -> str:
    with pytest.raises(SettingsError) as info:
        fn("knob", value, error=SettingsError, **kw)
    return str(info.value)


# --- each bound's own value, and its neighbours ------------------------------------------------

@pytest.mark.parametrize(("bound", "text"), [(2.5, "2.5"), (-0.75, "-0.75"), (0.0, "0"),
                                           (3, "3"), (1e-300, "1e-300")])
@pytest.mark.parametrize("kind", ["gt", "ge", "lt", "le"])
def test_check_number_at_and_around_each_bound(kind, bound, text) -> None:
    at = float(bound)
    if kind in ("ge", "le"):
        assert check_number("knob", at, **{kind: bound}) == at
    else:
        msg = _refused(check_number, at, **{kind: bound})
        assert msg == f"knob must be a finite number {SYMBOL[kind]} {text}, got {at!r}"
    inside = math.nextafter(at, INWARD[kind])
    outside = math.nextafter(at, -INWARD[kind])
    assert check_number("knob", inside, **{kind: bound}) == inside
    _refused(check_number, outside, **{kind: bound})


@pytest.mark.parametrize("bound", [0, 16, -3, 4096])
@pytest.mark.parametrize("kind", ["gt", "ge", "lt", "le"])
def test_check_int_at_and_around_each_bound(kind, bound) -> None:
    step = 1 if INWARD[kind] > 0 else -1
    if kind in ("ge", "le"):
        assert check_int("knob", bound, **{kind: bound}) == bound
    else:
        msg = _refused(check_int, bound, **{kind: bound})
        assert msg == f"knob must be an integer {SYMBOL[kind]} {bound}, got {bound!r}"
    assert check_int("knob", bound + step, **{kind: bound}) == bound + step
    _refused(check_int, bound - step, **{kind: bound})


def test_two_bounds_make_an_interval_and_both_are_named() -> None:
    kw = {"gt": -math.pi / 2, "lt": math.pi / 2}
    assert check_number("phi", 0.0, **kw) == 0.0
    for value in (-math.pi / 2, math.pi / 2, 2.0):
        assert (_refused(check_number, value, **kw)
                == f"knob must be a finite number > -1.5708 and < 1.5708, got {value!r}")
    assert check_int("width", 16, ge=16, le=4096) == 16
    assert check_int("width", 4096, ge=16, le=4096) == 4096
    assert (_refused(check_int, 4097, ge=16, le=4096)
            == "knob must be an integer >= 16 and <= 4096, got 4097")
    # an integer bound is written in full, not as 1e+07
    assert "<= 10000000," in _refused(check_int, 10**7 + 1, le=10**7)


finite = st.floats(allow_nan=False, allow_infinity=False)


@given(x=finite, bound=finite, kind=st.sampled_from(sorted(OPS)))
def test_check_number_agrees_with_the_comparison(x, bound, kind) -> None:
    if OPS[kind](x, bound):
        out = check_number("knob", x, **{kind: bound})
        assert type(out) is float and out == x
    else:
        _refused(check_number, x, **{kind: bound})


@given(x=st.integers(-10**6, 10**6), bound=st.integers(-10**6, 10**6),
       kind=st.sampled_from(sorted(OPS)))
def test_check_int_agrees_with_the_comparison(x, bound, kind) -> None:
    if OPS[kind](x, bound):
        assert check_int("knob", np.int64(x), **{kind: bound}) == x
        assert check_number("knob", x, **{kind: bound}) == float(x)
    else:
        _refused(check_int, x, **{kind: bound})
        _refused(check_number, x, **{kind: bound})


# --- what is not a number ----------------------------------------------------------------------

BOOLS = [True, False, np.True_, np.False_, np.bool_(True)]


@pytest.mark.parametrize("value", BOOLS, ids=repr)
def test_bools_are_refused_even_where_their_value_would_pass(value) -> None:
    for kw in ({}, {"ge": 0}, {"le": 1}):
        assert _refused(check_number, value, **kw).endswith(f"got {value!r}")
        assert _refused(check_int, value, **kw).endswith(f"got {value!r}")
    with pytest.raises(ValueError, match="^flag must be a finite number"):
        check_number("flag", value)  # ValueError by default


@pytest.mark.parametrize("value", [math.nan, math.inf, -math.inf, np.float64("nan"),
                                   np.float32("inf"), -np.float64("inf")], ids=repr)
def test_nan_and_infinities_are_refused_with_or_without_bounds(value) -> None:
    # -inf passes "le", +inf "ge" and nan no comparison: none of them may slip through
    for kw in ({}, {"ge": 0.0}, {"le": 0.0}, {"gt": -1.0, "lt": 1.0}):
        msg = _refused(check_number, value, **kw)
        assert msg.startswith("knob must be a finite number") and msg.endswith(repr(value))
        _refused(check_int, value, **kw)


@pytest.mark.parametrize("value", ["1.0", None, 1 + 0j, [1.0], b"1"], ids=repr)
def test_non_numbers_are_refused(value) -> None:
    assert _refused(check_number, value) == f"knob must be a finite number, got {value!r}"
    assert _refused(check_int, value) == f"knob must be an integer, got {value!r}"


@pytest.mark.parametrize("value", [3.0, np.float64(3.0), Fraction(3, 1), 2.5])
def test_check_int_refuses_non_integers_even_when_integral_valued(value) -> None:
    assert _refused(check_int, value) == f"knob must be an integer, got {value!r}"


@pytest.mark.parametrize("value", [np.float32(1.5), np.float64(-2.0), np.int8(3), 7,
                                   Fraction(1, 4)], ids=repr)
def test_check_number_returns_a_plain_float(value) -> None:
    out = check_number("knob", value)
    assert type(out) is float and out == float(value)


def test_check_int_returns_a_plain_int() -> None:
    for value in (np.int64(5), np.uint8(5), 5):
        out = check_int("knob", value, ge=0)
        assert type(out) is int and out == 5


def test_the_error_class_is_the_callers_and_the_message_names_the_field() -> None:
    with pytest.raises(SettingsError, match=re.escape(
            "odometry noise v_std must be a finite number >= 0, got -0.5")):
        check_number("odometry noise v_std", -0.5, error=SettingsError, ge=0)
    with pytest.raises(SettingsError, match=re.escape(
            "camera width must be an integer >= 16, got 8")):
        check_int("camera width", 8, error=SettingsError, ge=16)
    with pytest.raises(ValueError, match=re.escape("speed must be a finite number > 0")):
        check_number("speed", 0.0, gt=0)


def test_an_int_too_large_for_a_float_is_refused_with_the_callers_error() -> None:
    """``math.isfinite(10**400)`` raises OverflowError; the check refuses it as any other."""
    _refused(check_number, 10**400)
