"""The pose filter and the visual compass (vision.localization), against independent references:
flow from projected 3-D points for the compass, a simulated drive with biased odometry for the
filter."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from test_vision_synthetic import Intr

from contract.percept import LandmarkPercept
from vision.errors import VisionConfigError
from vision.estimator import LoomEstimator
from vision.geometry import rotational_flow_forward, rotational_flow_forward_vertical
from vision.landmarks import LandmarkVote
from vision.localization import PoseFilter, PoseFilterConfig, compass_residual

F_PX = 160.0


def _project(points_body: np.ndarray) -> np.ndarray:
    """Forward camera at the body origin: s = f c / a, q = f h / a."""
    a, c, h = points_body.T
    return np.column_stack([F_PX * c / a, F_PX * h / a])


def _body_points_after(points_world: np.ndarray, v: float, omega: float, t: float) -> np.ndarray:
    """Static world points in the body frame of a vehicle that started at the origin heading +x
    and moved at speed v turning at omega for t seconds (exact arc)."""
    th = omega * t
    if abs(omega) > 1e-12:
        x, y = v / omega * math.sin(th), v / omega * (1.0 - math.cos(th))
    else:
        x, y = v * t, 0.0
    d = points_world[:, :2] - (x, y)
    a = d[:, 0] * math.cos(th) + d[:, 1] * math.sin(th)
    c = -d[:, 0] * math.sin(th) + d[:, 1] * math.cos(th)
    return np.column_stack([a, c, points_world[:, 2]])


@pytest.mark.parametrize("delta", [-0.04, -0.01, 0.0, 0.02, 0.05])
def test_compass_recovers_the_yaw_rate_left_after_derotation(delta: float) -> None:
    """Image motion by central differences of projected static points (not the compass's own
    formula); derotated with a yaw rate off by delta; the compass reads delta back."""
    rng = np.random.default_rng(4)
    n = 300
    pts = np.column_stack([rng.uniform(2.0, 12.0, n), rng.uniform(-6.0, 6.0, n),
                           rng.choice([-0.15, 1.0, 2.5], n) + rng.uniform(-0.1, 0.1, n)])
    v, omega, h = 1.0, 0.25, 1e-4
    s0 = _project(_body_points_after(pts, v, omega, -h))
    s1 = _project(_body_points_after(pts, v, omega, h))
    s = _project(_body_points_after(pts, v, omega, 0.0))
    rate = (s1 - s0) / (2 * h)
    assumed = omega + delta  # the (wrong) yaw rate used for derotation
    s_dot = rate[:, 0] - rotational_flow_forward(s[:, 0], F_PX, assumed)
    q_dot = rate[:, 1] - rotational_flow_forward_vertical(s[:, 0], s[:, 1], F_PX, assumed)
    inside = (np.abs(s[:, 0]) < 160) & (np.abs(s[:, 1]) < 120)
    cross = s[:, 0] * q_dot - s[:, 1] * s_dot
    reading = compass_residual(s[:, 1], cross, F_PX, inside)
    assert reading.n >= 50
    assert reading.residual == pytest.approx(delta, abs=2e-4)


def test_compass_needs_enough_tracks_away_from_the_horizon() -> None:
    q = np.array([1.0, -2.0, 30.0, 40.0])
    reading = compass_residual(q, np.ones(4), F_PX, np.ones(4, bool))
    assert reading.n == 0  # two tracks with |q| >= 15 px are fewer than the 8 required


def _drive(bias: float, scale: float, seconds: float = 12.0, seed: int = 0, compass: bool = True,
           bearings: bool = True):
    """A vehicle weaving at 1 m/s past a row of landmarks on either side; the filter is fed
    odometry with a yaw-rate bias and a speed scale error, bearings of landmarks within 8 m and
    45 degrees of the true heading (noise 0.3 deg) and compass readings of b - b_hat
    (noise 0.002 rad/s). Returns per-frame true poses, odometry poses, filter states and
    heading standard deviations."""
    rng = np.random.default_rng(seed)
    dt, v = 1.0 / 30.0, 1.0
    marks = np.array([(x, side * 2.5) for x in np.arange(2.0, 20.0, 3.0) for side in (-1, 1)])
    true = np.array([0.0, 0.0, 0.0])
    odo = true.copy()
    filt = PoseFilter(tuple(true))
    out = []
    for k in range(int(seconds / dt)):
        u = 0.2 * math.sin(0.6 * k * dt)
        omega = v * u
        dth_true = omega * dt
        tm = true[2] + 0.5 * dth_true
        true = true + [v * dt * math.cos(tm), v * dt * math.sin(tm), dth_true]
        ds_odo, dth_odo = (1.0 + scale) * v * dt, (omega + bias) * dt
        om = odo[2] + 0.5 * dth_odo
        odo = odo + [ds_odo * math.cos(om), ds_odo * math.sin(om), dth_odo]
        filt.predict(ds_odo, dth_odo, dt)
        if compass:
            filt.update_compass(bias - filt.x[3] + 0.002 * rng.standard_normal(), 0.002, v)
        if bearings:
            for lx, ly in marks:
                d = np.array([lx, ly]) - true[:2]
                eta = math.remainder(math.atan2(d[1], d[0]) - true[2], 2 * math.pi)
                if np.hypot(*d) < 8.0 and abs(eta) < math.radians(45):
                    filt.update_bearing((lx, ly), (0.0, 0.0),
                                        eta + math.radians(0.3) * rng.standard_normal(),
                                        math.radians(0.3))
        out.append((true.copy(), odo.copy(), filt.x.copy(), math.sqrt(filt.P[2, 2])))
    return out


def test_the_images_hold_the_pose_while_the_odometry_drifts() -> None:
    run = _drive(bias=0.04, scale=0.05)
    true, odo, est, _ = run[-1]
    odo_heading_err = abs(math.degrees(odo[2] - true[2]))
    assert odo_heading_err > 25.0 and np.hypot(*(odo[:2] - true[:2])) > 1.5
    assert abs(math.degrees(est[2] - true[2])) < 1.0
    assert np.hypot(*(est[:2] - true[:2])) < 0.25
    assert est[3] == pytest.approx(0.04, abs=0.003)


def test_heading_error_stays_within_the_filters_own_uncertainty() -> None:
    errs = [(abs(math.remainder(e[2] - t[2], 2 * math.pi)), sd) for t, _, e, sd in
            _drive(bias=-0.05, scale=-0.04, seed=1)]
    inside = np.mean([err <= 3 * sd for err, sd in errs])
    assert inside >= 0.95


def test_without_images_the_filter_is_dead_reckoning_and_says_so() -> None:
    run = _drive(bias=0.04, scale=0.0, compass=False, bearings=False)
    sd = [r[3] for r in run]
    assert np.all(np.diff(sd) >= 0.0)  # uncertainty only grows without sightings
    true, odo, est, _ = run[-1]
    assert np.allclose(est[:3], odo, atol=1e-9)  # b stays 0: exactly the odometry


def test_an_outlier_bearing_is_gated_and_leaves_the_state_alone() -> None:
    filt = PoseFilter((0.0, 0.0, 0.0))
    x0 = filt.x.copy()
    assert not filt.update_bearing((5.0, 0.0), (0.0, 0.0), math.radians(30), math.radians(0.5))
    assert np.array_equal(filt.x, x0) and filt.rejected == 1
    assert filt.update_bearing((5.0, 0.0), (0.0, 0.0), math.radians(0.2), math.radians(0.5))


def test_the_association_window_grows_with_time_and_shrinks_after_a_sighting() -> None:
    filt = PoseFilter((0.0, 0.0, 0.0))
    lm = (6.0, 1.0)
    s0 = filt.bearing_std(lm, (0.2, 0.0))
    for _ in range(90):  # 3 s of dead reckoning at 1 m/s
        filt.predict(1.0 / 30.0, 0.0, 1.0 / 30.0)
    s1 = filt.bearing_std(lm, (0.2, 0.0))
    assert s1 > 3 * s0
    for _ in range(10):
        predicted = filt._bearing_jacobian(lm, (0.2, 0.0))[0]
        filt.update_bearing(lm, (0.2, 0.0), predicted, math.radians(0.3))
    assert filt.bearing_std(lm, (0.2, 0.0)) < 0.5 * s1


def test_tau_is_gated_and_updates_only_inside_its_range() -> None:
    filt = PoseFilter((0.0, 0.0, 0.0))
    x0 = filt.x.copy()
    assert not filt.update_tau((4.0, 0.5), 12.0, 1.0)  # a = 4 m at 1 m/s: 12 s is 3x off
    P0 = filt.P.copy()
    # 0.5 s off the 14 s predicted, well inside the gate, but beyond 5 s: gated only
    assert filt.update_tau((14.0, 0.5), 14.5, 1.0)
    assert filt.update_tau((4.0, 0.5), 4.3, 1.0, apply=False)
    assert np.array_equal(filt.x, x0) and np.array_equal(filt.P, P0)
    assert filt.update_tau((4.0, 0.5), 4.3, 1.0)  # 0.3 m farther than predicted
    assert filt.x[0] < x0[0]  # the vehicle is moved back along its heading


def test_bad_settings_raise_the_projects_error() -> None:
    with pytest.raises(VisionConfigError, match="gate_sigma must be a finite number > 0"):
        PoseFilterConfig(gate_sigma=0.0)
    with pytest.raises(VisionConfigError, match="bias_std0"):
        PoseFilterConfig(bias_std0=float("nan"))


@settings(max_examples=60, deadline=None)
@given(st.lists(st.tuples(st.floats(-0.2, 0.2), st.floats(-0.3, 0.3), st.floats(1e-3, 0.2),
                          st.floats(-10.0, 10.0), st.floats(-10.0, 10.0), st.floats(-3.2, 3.2)),
                min_size=1, max_size=40))
def test_covariance_stays_symmetric_positive_and_finite(steps) -> None:
    filt = PoseFilter((0.0, 0.0, 0.0))
    for ds, dth, dt, lx, ly, eta in steps:
        filt.predict(ds, dth, dt)
        filt.update_compass(0.001, 0.002, 1.0)
        if math.hypot(lx - filt.x[0], ly - filt.x[1]) > 0.3:
            filt.update_bearing((lx, ly), (0.2, 0.0), eta, 0.01)
        P = filt.P
        assert np.all(np.isfinite(P)) and np.all(np.isfinite(filt.x))
        assert np.allclose(P, P.T, atol=1e-12)
        assert np.linalg.eigvalsh(0.5 * (P + P.T)).min() > -1e-12
        assert -math.pi <= filt.x[2] <= math.pi


@pytest.mark.parametrize("radius, moves", [(0.05, False), (0.15, True)])
def test_a_thin_landmarks_bearing_is_gated_but_does_not_steer_the_heading(radius: float,
                                                                           moves: bool) -> None:
    """The estimator's landmark update (vision.estimator.LoomEstimator._correct): a landmark
    4 m ahead measured 0.03 rad left of where the pose predicts it. A trunk pulls the heading
    toward the measurement (the vehicle must be turned right of where the filter thought:
    θ falls); a landmark thinner than bearing_min_radius_m leaves the state as it was, and its
    percept stays valid (the measurement passed the gate)."""
    est = LoomEstimator(Intr(), "forward", landmarks={"lm": (4.0, 0.0, radius)})
    assert radius < est.config.pose.bearing_min_radius_m or moves
    filt = PoseFilter((0.0, 0.0, 0.0), est.config.pose)
    for _ in range(30):  # a second of driving: the pose is less certain than at the start
        filt.predict(1.0 / 30.0, 0.0, 1.0 / 30.0)
    offset = est.view.offset_m[:2]
    predicted, _ = filt._bearing_jacobian((4.0, 0.0), offset)
    half = math.asin(radius / 3.0)
    vote = LandmarkVote("lm", predicted, True, np.zeros(0, bool), None, predicted + 0.03,
                        half, math.radians(1.5))
    percept = LandmarkPercept("lm", predicted + 0.03, 3.0, 1 / 3.0, None, True, 12, "")
    before = filt.x.copy()
    out = est._correct(filt, {"lm": percept}, [vote], 1.0)
    assert out["lm"].valid
    if moves:
        assert filt.x[2] < before[2] - 1e-4
    else:
        np.testing.assert_array_equal(filt.x, before)


@pytest.mark.parametrize("fraction", [0.25, 0.5, 0.999, 1.001, 1.5])
@pytest.mark.parametrize("config", [PoseFilterConfig(),
                                    PoseFilterConfig(tau_rel_std=0.05, tau_abs_std_s=0.2,
                                                     position_std0_m=0.4, heading_std0_rad=0.1,
                                                     gate_sigma=2.0)],
                         ids=["default", "changed"])
def test_the_tau_gate_is_centred_on_the_prediction(config, fraction: float) -> None:
    """The τ noise is scaled by the predicted τ̂, so a τ too large by d is gated as one too
    small by d: a loom measured on the background behind a trunk (too small, τ too large)
    does not widen its own gate. The gate's half-width, from the config: gate_sigma times the
    standard deviation of τ̂ - τ, the measurement's (tau_rel_std τ̂ + tau_abs_std_s) and the
    start pose's through τ = a / v, a = (L - p)·(cos θ, sin θ): ∂τ/∂(x, y, θ) = (-cos θ,
    -sin θ, c) / v."""
    filt = PoseFilter((0.0, 0.0, 0.0), config)
    lm, v = (4.0, 0.5), 1.0  # a = 4 m ahead, c = 0.5 m left, at 1 m/s: τ̂ = 4 s
    tau_hat, c = 4.0 / v, 0.5
    pose_var = (config.position_std0_m ** 2 + (c * config.heading_std0_rad) ** 2) / v ** 2
    meas_std = config.tau_rel_std * tau_hat + config.tau_abs_std_s
    bound = config.gate_sigma * math.sqrt(pose_var + meas_std ** 2)  # 1.956 s by default
    d = fraction * bound
    high = filt.update_tau(lm, tau_hat + d, v, apply=False)
    low = filt.update_tau(lm, tau_hat - d, v, apply=False)
    assert high == low
    assert high == (fraction < 1.0)


def test_a_sighting_whose_tau_fails_the_gate_does_not_move_the_pose() -> None:
    """A trunk 4 m ahead whose tracks measured the woods behind it (τ 7 s where the pose
    predicts 4 s, and a bearing dragged 0.03 rad toward them): neither its τ nor its bearing
    updates the filter, and the percept is invalid. The same bearing with a τ that agrees
    moves the heading (the control)."""
    est = LoomEstimator(Intr(), "forward", landmarks={"lm": (4.0, 0.0, 0.25)})
    offset = est.view.offset_m[:2]

    def sighting(tau: float) -> tuple[np.ndarray, np.ndarray, LandmarkPercept]:
        filt = PoseFilter((0.0, 0.0, 0.0), est.config.pose)
        for _ in range(30):  # a second of driving: the pose is less certain than at the start
            filt.predict(1.0 / 30.0, 0.0, 1.0 / 30.0)
        predicted, _ = filt._bearing_jacobian((4.0, 0.0), offset)
        vote = LandmarkVote("lm", predicted, True, np.zeros(0, bool), None, predicted + 0.03,
                            math.asin(0.25 / 3.0), math.radians(1.5))
        percept = LandmarkPercept("lm", predicted + 0.03, tau, 1 / tau, None, True, 12, "")
        before = filt.x.copy()
        out = est._correct(filt, {"lm": percept}, [vote], 1.0)
        return before, filt.x.copy(), out["lm"]

    a = 4.0 - 1.0  # the pose predicts the trunk 3 m ahead after a second at 1 m/s
    before, after, p = sighting(2.0 * a + 1.0)
    np.testing.assert_array_equal(after, before)
    assert not p.valid and p.reason == "tau inconsistent with memory"
    before, after, p = sighting(a)
    assert p.valid and after[2] < before[2] - 1e-4


def test_dead_reckoning_covariance_is_the_closed_form_of_the_motion_model() -> None:
    """n steps of dt along +x at speed v with no turn reported: x_n = x_0 + n v dt (noise
    speed_noise² dt + distance_noise² v dt per step, the documented model), θ_n = θ_0 - b t
    and y_n = Σ v dt sin(θ_k - b dt / 2) ≈ y_0 - b v dt² n² / 2 (the step's midpoint heading),
    so with a negligible bias walk Cov(θ, b) / Var(b) = -t and Cov(y, b) / Var(b) = -v t² / 2
    exactly, and Var(x) grows by n times the per-step variance."""
    cfg = PoseFilterConfig(bias_walk=1e-12)
    filt = PoseFilter((0.0, 0.0, 0.0), cfg)
    n, dt, v = 30, 1.0 / 30.0, 1.5
    for _ in range(n):
        filt.predict(v * dt, 0.0, dt)
    t = n * dt
    P = filt.P
    assert P[2, 3] / P[3, 3] == pytest.approx(-t, rel=1e-9)
    assert P[1, 3] / P[3, 3] == pytest.approx(-v * t * t / 2, rel=1e-9)
    step_var = cfg.speed_noise ** 2 * dt + cfg.distance_noise ** 2 * v * dt
    assert P[0, 0] == pytest.approx(cfg.position_std0_m ** 2 + n * step_var, rel=1e-12)
    # backwards: the distance noise grows with |ds| as well
    back = PoseFilter((0.0, 0.0, 0.0), cfg)
    for _ in range(n):
        back.predict(-v * dt, 0.0, dt)
    assert back.P[0, 0] == pytest.approx(P[0, 0], rel=1e-12)


def test_a_bias_learnt_from_the_compass_corrects_the_heading_it_turned() -> None:
    """Standing still for a second, the odometry reports no turn; the compass then says the
    yaw-rate bias b is positive, i.e. the vehicle truly turned by -b t: the heading estimate
    must fall by t times the bias learnt (the correlation built while dead reckoning)."""
    filt = PoseFilter((0.0, 0.0, 0.0), PoseFilterConfig(bias_walk=1e-12))
    for _ in range(30):
        filt.predict(0.0, 0.0, 1.0 / 30.0)
    assert filt.update_compass(0.01, 0.002, 1.0)
    b, th = filt.x[3], filt.x[2]
    assert b > 0.0 and th == pytest.approx(-1.0 * b, rel=1e-6)


def test_a_scalar_update_shrinks_the_variance_as_the_kalman_formula_says() -> None:
    """The compass measures b directly (H = e_b): the posterior variance is P r / (P + r),
    with r the measurement's variance times correlation_frames (documented: each frame counts
    as 1 / correlation_frames of an independent measurement), and the standard deviation
    raised to compass_std_floor when smaller (0 here)."""
    for std, cfg in ((0.004, PoseFilterConfig()), (0.0, PoseFilterConfig()),
                     (0.004, PoseFilterConfig(correlation_frames=1.0, compass_std_floor=0.01))):
        filt = PoseFilter((0.0, 0.0, 0.0), cfg)
        p = filt.P[3, 3]
        assert filt.update_compass(0.0, std, 1.0)
        r = max(std, cfg.compass_std_floor) ** 2 * cfg.correlation_frames
        assert filt.P[3, 3] == pytest.approx(p * r / (p + r), rel=1e-12), (std, cfg)
        assert filt.P[0, 0] == cfg.position_std0_m ** 2  # nothing else was measured


def test_compass_reading_is_the_median_and_its_scaled_mad_over_tracks_off_the_horizon() -> None:
    """Nine tracks 20 px above the horizon with δ = -0.04 ... 0.04 rad/s (cross flow
    -δ q f): the median is 0, the MAD 0.02, the standard deviation 1.4826 · 0.02 / √9; two
    tracks nearer the horizon than min_abs_q_px, however wild, are left out."""
    delta = np.linspace(-0.04, 0.04, 9)
    q = np.concatenate([np.full(9, 20.0), [3.0, -4.0]])
    d_all = np.concatenate([delta, [5.0, 5.0]])
    cross = -d_all * q * F_PX
    reading = compass_residual(q, cross, F_PX, np.ones(11, bool), min_abs_q_px=15.0,
                               min_tracks=8)
    assert reading.n == 9
    assert reading.residual == pytest.approx(0.0, abs=1e-15)
    assert reading.std == pytest.approx(1.4826 * 0.02 / 3.0, rel=1e-12)


def _correct_once(xy: tuple[float, float], d_bearing: float, d_tau: float, support: int = 12,
                  radius: float = 0.25):
    """One landmark update of the estimator (LoomEstimator._correct) after a second of dead
    reckoning at 1 m/s: the landmark measured ``d_bearing`` (rad) left of and ``d_tau`` (s)
    later than the filter predicts it. Returns the percept after the update, and the filter
    state before and after."""
    est = LoomEstimator(Intr(), "forward", landmarks={"lm": (*xy, radius)})
    filt = PoseFilter((0.0, 0.0, 0.0), est.config.pose)
    for _ in range(30):
        filt.predict(1.0 / 30.0, 0.0, 1.0 / 30.0)
    offset = est.view.offset_m[:2]
    predicted, _ = filt._bearing_jacobian(xy, offset)
    a, _, ac, cc = filt.landmark_geometry(xy, offset)
    vote = LandmarkVote("lm", predicted, True, np.zeros(0, bool), None, predicted + d_bearing,
                        math.asin(radius / math.hypot(ac, cc)), math.radians(1.5))
    percept = LandmarkPercept("lm", predicted + d_bearing, a + d_tau, 1.0 / (a + d_tau), None,
                              True, support, "")
    before = filt.x.copy()
    out = est._correct(filt, {"lm": percept}, [vote], 1.0)
    return out["lm"], before, filt.x.copy(), est


def test_only_near_landmarks_well_inside_the_view_with_enough_support_update_the_pose() -> None:
    """The vehicle is at (1, 0) after a second. A trunk 3 m ahead seen 0.02 rad left of its
    prediction pulls the heading (the control); the same sighting 10.5 m ahead (beyond
    max_update_range_m, 8 m) or 0.02 rad inside the field of view's edge (within
    edge_margin_rad, 0.05) passes the gate but leaves the state alone. A τ 0.3 s late with
    the bearing exact moves the pose only with tau_min_support (8) tracks, not with 5."""
    _, before, after, est = _correct_once((4.0, 0.0), 0.02, 0.0)
    assert after[2] < before[2] - 1e-4  # the control: the heading moves
    pc = est.config.pose
    far = (1.0 + 0.2 + 10.5, 0.0)
    assert math.hypot(far[0] - 1.0, far[1]) > pc.max_update_range_m
    lo, hi = est.view.bearing_limits()
    e = hi - 0.02
    assert 0.02 < pc.edge_margin_rad
    edge = (1.0 + 0.2 + 3.0 * math.cos(e), 3.0 * math.sin(e))
    for xy in (far, edge):
        p, before, after, _ = _correct_once(xy, 0.02, 0.0)
        assert p.valid, xy
        np.testing.assert_array_equal(after, before)
    assert 5 < pc.tau_min_support <= 12
    p, before, after, _ = _correct_once((4.0, 0.0), 0.0, 0.3, support=5)
    assert p.valid
    np.testing.assert_array_equal(after, before)
    _, before, after, _ = _correct_once((4.0, 0.0), 0.0, 0.3, support=12)
    assert after[0] < before[0] - 1e-4  # τ later than predicted: the vehicle is further back
