"""Exact-arc unicycle (docs/math.md eqs. 1-2)."""

from __future__ import annotations

import math

import numpy as np
import pytest
from scipy.integrate import solve_ivp

from robots.kinematics import Unicycle, heading_from_angle, left_normal, step_arc


def test_full_circle_closes_to_1e_9_m() -> None:
    u, v, n = 0.7, 1.3, 997  # odd step count, nothing special about the numbers
    h = 2 * math.pi / (u * v) / n
    r, x = np.array([1.0, -2.0]), heading_from_angle(0.4)
    for _ in range(n):
        r, x = step_arc(r, x, v, u, h)
    assert np.linalg.norm(r - [1.0, -2.0]) < 1e-9
    assert np.linalg.norm(x - heading_from_angle(0.4)) < 1e-9


def test_arc_radius_and_centre() -> None:
    u = -0.25  # right turn, radius 4
    r, x = np.zeros(2), heading_from_angle(0.0)
    centre = r + left_normal(x) / u  # (0, -4)
    for _ in range(50):
        r, x = step_arc(r, x, 2.0, u, 0.1)
        assert abs(np.linalg.norm(r - centre) - 4.0) < 1e-12


def test_matches_the_ode_for_varying_commands() -> None:
    """A piecewise-constant command, integrated exactly, equals a tight ODE solution."""
    v, h = 1.5, 0.05
    rng = np.random.default_rng(0)
    u_seq = rng.uniform(-1.0, 1.0, 40)
    r, x = np.zeros(2), heading_from_angle(0.3)
    state = np.array([0.0, 0.0, math.cos(0.3), math.sin(0.3)])
    for u in u_seq:
        r, x = step_arc(r, x, v, u, h)

        def rhs(_t: float, s: np.ndarray, u: float = u) -> list[float]:
            return [v * s[2], v * s[3], -v * u * s[3], v * u * s[2]]  # x' = v u y, y = (-x2, x1)

        state = solve_ivp(rhs, (0, h), state, rtol=1e-12, atol=1e-13).y[:, -1]
    assert np.linalg.norm(r - state[:2]) < 1e-8
    assert np.linalg.norm(x - state[2:]) < 1e-8


def test_straight_line_is_exact_and_u_positive_turns_left() -> None:
    r, x = step_arc(np.zeros(2), heading_from_angle(0.0), 2.0, 0.0, 1.5)
    assert np.allclose(r, [3.0, 0.0], atol=0) and np.allclose(x, [1.0, 0.0], atol=0)
    r, _ = step_arc(np.zeros(2), heading_from_angle(0.0), 1.0, 0.5, 1.0)
    assert r[1] > 0  # left of travel is +y


def test_vectorised_equals_one_by_one() -> None:
    rng = np.random.default_rng(1)
    n = 64
    r = rng.normal(size=(n, 2))
    x = heading_from_angle(rng.uniform(-math.pi, math.pi, n))
    v, u = rng.uniform(0, 3, n), rng.uniform(-2, 2, n)
    rv, xv = step_arc(r, x, v, u, 0.1)
    for i in range(n):
        ri, xi = step_arc(r[i], x[i], v[i], u[i], 0.1)
        assert np.array_equal(ri, rv[i]) and np.array_equal(xi, xv[i])


def _max_unit_error(steps: int) -> float:
    rng = np.random.default_rng(2)
    veh = Unicycle(rng.normal(size=(8, 2)), rng.uniform(-3, 3, 8), rng.uniform(0.5, 10, 8))
    u = rng.uniform(-3, 3, 8)
    for _ in range(steps):
        veh.step(u, 1.0 / 240.0)
    return float(np.max(np.abs(np.linalg.norm(veh.heading, axis=1) - 1.0)))


@pytest.mark.parametrize("steps", [50_000, pytest.param(1_000_000, marks=pytest.mark.slow)])
def test_heading_stays_unit_after_many_steps(steps: int) -> None:
    # No renormalisation anywhere: the exact rotation keeps |x| = 1 to rounding, which grows
    # at most linearly with the steps (about 5e-17 per step measured): 1e-9 per million.
    assert _max_unit_error(steps) < 1e-9 * steps / 1_000_000


def test_bad_shapes_and_steps_are_rejected() -> None:
    with pytest.raises(ValueError, match="shape"):
        step_arc(np.zeros((3, 2)), np.zeros((2, 2)), 1.0, 0.0, 0.1)
    with pytest.raises(ValueError, match="step h"):
        step_arc(np.zeros(2), np.array([1.0, 0.0]), 1.0, 0.0, -0.1)
    with pytest.raises(ValueError, match="position"):
        Unicycle(np.zeros((2, 3)), 0.0, 1.0)


def test_a_zero_step_leaves_the_pose_as_it_is() -> None:
    """``h = 0`` is allowed (``h >= 0``) and moves nothing, at any speed and curvature; the
    result is a new array, not the input."""
    r = np.array([[1.0, -2.0], [0.5, 0.25]])
    x = heading_from_angle(np.array([0.3, -2.0]))
    new_r, new_x = step_arc(r, x, np.array([2.0, -1.0]), np.array([0.5, -3.0]), 0.0)
    np.testing.assert_array_equal(new_r, r)
    np.testing.assert_array_equal(new_x, x)
    assert new_r is not r and new_x is not x
