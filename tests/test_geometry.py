"""Loom geometry and image relations (docs/math.md)."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from robots.kinematics import heading_from_angle, step_arc
from vision import geometry as g


def test_pair_geometry_signs() -> None:
    # Follower at the origin heading +x; leader 3 m ahead, 1 m to the left, heading 30 deg left.
    pg = g.pair_geometry([0, 0], [1, 0], [3, 1], heading_from_angle(math.radians(30)))
    assert pg.r_x == pytest.approx(3.0) and pg.r_y == pytest.approx(1.0)
    # Paper's sign: x_l . y_f = -sin(alpha): a leader heading left has alpha < 0.
    assert pg.alpha == pytest.approx(-math.radians(30))


def test_virtual_loom_formula_and_degenerate_cases() -> None:
    alpha = math.radians(40)
    lam = g.virtual_loom(2.0, alpha, 1.5)
    assert lam.valid and lam.value == pytest.approx((1 - math.cos(alpha)) * 1.5 / 2.0)
    for r_x in (0.0, 1e-9, -1e-9):  # transiting: unbounded, flagged, finite
        est = g.virtual_loom(r_x, alpha, 1.0)
        assert not est.valid and math.isfinite(est.value) and abs(est.value) == g.LOOM_MAX
    behind = g.virtual_loom(-2.0, alpha, 1.0)
    assert not behind.valid and behind.value < 0
    still = g.virtual_loom(2.0, alpha, 0.0)
    assert still.valid and still.value == 0.0
    arr = g.virtual_loom(np.array([2.0, 0.0, -1.0]), alpha, 1.0)
    assert arr.valid.tolist() == [True, False, False] and np.all(np.isfinite(arr.value))


def test_time_to_transit_and_loom() -> None:
    tau = g.time_to_transit(6.0, 2.0)
    assert tau.valid and tau.value == 3.0
    assert g.loom(6.0, 2.0).value == pytest.approx(1 / 3)
    behind = g.time_to_transit(-4.0, 2.0)
    assert behind.valid and behind.value == -2.0
    stopped = g.time_to_transit(4.0, 0.0)
    assert not stopped.valid and stopped.value == g.TAU_MAX
    assert g.loom(4.0, 0.0).value == 0.0 and g.loom(4.0, 0.0).valid
    now = g.loom(0.0, 1.0)
    assert not now.valid and now.value == g.LOOM_MAX
    assert g.loom_from_tau(g.TAU_MAX).value == 0.0


def test_bearing_range() -> None:
    assert g.bearing(1.0, 1.0) == pytest.approx(math.pi / 4)
    assert g.bearing(-1.0, -1e-12) == pytest.approx(-math.pi)


def _offsets_along_straight_path(kind: str, f: float = 300.0, v: float = 1.2,
                                 yaw_rate: float = 0.0) -> tuple[np.ndarray, np.ndarray, float]:
    """Image offsets of a feature over a short path, and the true tau and c at the middle."""
    feature = np.array([8.0, 2.5])
    dt, n = 1e-4, 201
    u = yaw_rate / v
    r, x = np.zeros(2), heading_from_angle(0.0)
    s = []
    a_mid = c_mid = 0.0
    for i in range(n):
        a, c = g.body_coordinates(r, x, feature)
        off = g.image_offset_forward(a, c, f) if kind == "forward" else g.image_offset_side(a, c, f)
        assert off.valid
        s.append(off.value)
        if i == n // 2:
            a_mid, c_mid = a, c
        r, x = step_arc(r, x, v, u, dt)
    s = np.array(s)
    s_dot = (s[n // 2 + 1] - s[n // 2 - 1]) / (2 * dt)
    return s[n // 2], s_dot, (a_mid / v, c_mid / v)


def test_forward_camera_tau_is_s_over_s_dot() -> None:
    s, s_dot, (tau, _) = _offsets_along_straight_path("forward")
    est = g.tau_from_image_forward(s, s_dot)
    assert est.valid and est.value == pytest.approx(tau, rel=1e-6)


def test_side_camera_tau_and_lateral_distance() -> None:
    s, s_dot, (tau, c_over_v) = _offsets_along_straight_path("side")
    assert g.tau_from_image_side(s, s_dot).value == pytest.approx(tau, rel=1e-6)
    assert g.lateral_over_speed_side(s_dot, 300.0).value == pytest.approx(c_over_v, rel=1e-6)


@pytest.mark.parametrize("kind", ["forward", "side"])
def test_derotation_recovers_tau_while_turning(kind: str) -> None:
    f, v, w = 300.0, 1.2, 0.36  # u = 0.3 1/m
    s, s_dot, _ = _offsets_along_straight_path(kind, f=f, v=v, yaw_rate=w)
    flow = g.rotational_flow_forward if kind == "forward" else g.rotational_flow_side
    tau_fn = g.tau_from_image_forward if kind == "forward" else g.tau_from_image_side
    # Pure rotation: the measured image motion minus the predicted rotational flow is the
    # translational flow, whose tau is a/v at that instant.
    s_rot_only, s_dot_rot_only, _ = _offsets_along_straight_path(kind, f=f, v=1e-9,
                                                                 yaw_rate=w)
    assert s_dot_rot_only == pytest.approx(flow(s_rot_only, f, w), rel=1e-5)
    tau_derot = tau_fn(s, s_dot - flow(s, f, w)).value
    tau_raw = tau_fn(s, s_dot).value
    # tau at the middle of the turning path, from the exact geometry
    feature = np.array([8.0, 2.5])
    r, x = np.zeros(2), heading_from_angle(0.0)
    for _ in range(100):
        r, x = step_arc(r, x, v, w / v, 1e-4)
    a, _ = g.body_coordinates(r, x, feature)
    assert tau_derot == pytest.approx(a / v, rel=1e-4)
    assert abs(tau_raw - a / v) > 0.1 * (a / v)  # without derotation the estimate is badly off


def test_image_offsets_flag_features_behind_or_on_the_wrong_side() -> None:
    assert not g.image_offset_forward(-2.0, 1.0, 300.0).valid
    assert not g.image_offset_side(2.0, -1.0, 300.0, side=1).valid
    assert g.image_offset_side(2.0, -1.0, 300.0, side=-1).valid
    assert not g.tau_from_image_forward(5.0, 0.0).valid


def test_eq5_side_offset() -> None:
    d = g.side_camera_offset_eq5(3.0, 5.0, 1.0)
    assert d.valid and d.value == pytest.approx(3.0 / 4.0)
    assert not g.side_camera_offset_eq5(3.0, 1.0, 1.0).valid


def test_truth_percepts() -> None:
    lm = g.truth_landmark_percept("pole", [0, 0], [1, 0], 2.0, [6.0, -2.0])
    assert lm.time_to_transit == pytest.approx(3.0) and lm.lateral == pytest.approx(-2.0)
    assert lm.bearing == pytest.approx(math.atan2(-2, 6)) and lm.valid
    stopped = g.truth_landmark_percept("pole", [0, 0], [1, 0], 0.0, [6.0, -2.0])
    assert not stopped.valid and stopped.reason
    ld = g.truth_leader_percept([0, 0], [1, 0], 1.0, [-3, 0], [1, 0], 1.0)
    assert ld.valid and not ld.virtual_loom_valid and ld.r_x == pytest.approx(-3.0)


def test_vectorised_truth_percepts_equal_the_single_ones() -> None:
    rng = np.random.default_rng(4)
    xy = rng.uniform(-10, 10, (12, 2))
    ids = [f"l{i}" for i in range(12)]
    for speed in (1.3, 0.0):
        many = g.truth_landmark_percepts(ids, [0.5, -1.0], heading_from_angle(0.7), speed, xy)
        assert list(many) == ids
        for lid, p in zip(ids, xy, strict=True):
            assert many[lid] == g.truth_landmark_percept(lid, [0.5, -1.0],
                                                         heading_from_angle(0.7), speed, p)
    with pytest.raises(ValueError, match="2 landmark ids for 12 positions"):
        g.truth_landmark_percepts(ids[:2], [0, 0], [1, 0], 1.0, xy)


_coord = st.floats(-50.0, 50.0, allow_nan=False)


@settings(max_examples=300, deadline=None)
@given(x=_coord, y=_coord, theta=st.floats(-7.0, 7.0), lx=_coord, ly=_coord,
       speed=st.sampled_from([0.0, 1e-13, -1e-13, 2e-12]) | st.floats(-3.0, 3.0),
       on_vehicle=st.booleans())
def test_truth_landmark_percepts_equal_the_array_formulas_bit_for_bit(
        x, y, theta, lx, ly, speed, on_vehicle):
    """The many-landmark percept works in plain floats; it must give the same bits as the
    array formulas of one landmark (body_coordinates, time_to_transit, loom, bearing), also at
    zero and sub-threshold speeds and for a landmark at the vehicle (a = 0)."""
    if on_vehicle:
        lx, ly = x, y
    heading = heading_from_angle(theta)
    many = g.truth_landmark_percepts(["a", "b"], [x, y], heading, speed,
                                     [[lx, ly], [lx + 1.5, ly - 0.5]])
    for lid, p in (("a", (lx, ly)), ("b", (lx + 1.5, ly - 0.5))):
        one = g.truth_landmark_percept(lid, [x, y], heading, speed, p)
        assert many[lid] == one
        for f in ("bearing", "time_to_transit", "loom", "lateral"):  # also the sign of zero
            assert math.copysign(1.0, getattr(many[lid], f)) == math.copysign(1.0, getattr(one, f))
