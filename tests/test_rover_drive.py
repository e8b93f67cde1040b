"""Drive mapping, limits, odometry, the kinematic rover and the URDF spec (no physics)."""

from __future__ import annotations

import math
import xml.etree.ElementTree as ET

import numpy as np
import pytest

from robots.drive import DifferentialDrive, DriveError, DriveLimits, WheelRamp
from robots.kinematic_rover import KinematicRover
from robots.odometry import OdometryError, OdometryNoise, Pose2D, WheelOdometry, advance_pose
from robots.urdf import (
    LEADER_RGBA,
    RoverSpec,
    RoverSpecError,
    rover_urdf,
    shipped_urdf,
    urdf_path,
    write_urdf,
)

SPEC = RoverSpec()


# ------------------------------------------------------------------------- drive mapping


def test_wheel_speeds_roundtrip_and_formula() -> None:
    drive = SPEC.drive()
    rng = np.random.default_rng(1)
    v = rng.uniform(-1, 1, 50)
    u = rng.uniform(-3, 3, 50)
    wl, wr = drive.wheel_speeds(v, u)
    r, b = SPEC.wheel_radius, SPEC.track_width
    np.testing.assert_allclose(wl, (v - v * u * b / 2) / r)
    np.testing.assert_allclose(wr, (v + v * u * b / 2) / r)
    v2, om2 = drive.body_twist(wl, wr)
    np.testing.assert_allclose(v2, v, atol=1e-12)
    np.testing.assert_allclose(om2, v * u, atol=1e-12)


def test_left_turn_spins_right_wheel_faster() -> None:
    report = SPEC.drive().command(1.0, 2.0)
    left, right = report.wheel_target
    assert right > left > 0


def test_speed_limit_keeps_curvature_and_reports() -> None:
    limits = DriveLimits(max_wheel_speed_rad_s=10.0)
    drive = SPEC.drive(limits)
    ok = drive.command(0.3, 1.0)  # peak wheel (0.3 + 0.045) / 0.05 = 6.9 rad/s
    assert not ok.saturated and ok.scale == 1.0 and ok.v == 0.3
    rep = drive.command(2.0, 1.0)
    assert rep.speed_saturated
    assert max(abs(w) for w in rep.wheel_target) == pytest.approx(10.0, rel=1e-12)
    assert rep.u == 1.0
    v, omega = drive.body_twist(*rep.wheel_target)
    assert float(omega / v) == pytest.approx(1.0, rel=1e-12)  # curvature kept
    assert rep.v == pytest.approx(float(v), rel=1e-12) and rep.v < 2.0
    rev = drive.command(-3.0, -0.5)
    assert rev.saturated and max(abs(w) for w in rev.wheel_target) == pytest.approx(10.0)


@pytest.mark.parametrize(
    "kwargs",
    [
        {"max_wheel_speed_rad_s": 0.0},
        {"max_wheel_speed_rad_s": float("nan")},
        {"max_wheel_accel_rad_s2": -1.0},
        {"max_wheel_accel_rad_s2": 0.0},
        {"max_wheel_accel_rad_s2": float("nan")},
        {"motor_torque_nm": 0.0},
    ],
)
def test_bad_limits_raise(kwargs: dict) -> None:
    with pytest.raises(DriveError, match=next(iter(kwargs))):
        DriveLimits(**kwargs)


def test_bad_command_raises() -> None:
    drive = SPEC.drive()
    with pytest.raises(DriveError, match="finite"):
        drive.command(float("inf"), 0.0)
    with pytest.raises(DriveError, match="numbers"):
        drive.command("fast", 0.0)  # type: ignore[arg-type]
    with pytest.raises(DriveError, match="track_width"):
        DifferentialDrive(0.05, -0.3)


def test_ramp_limits_acceleration_and_keeps_ratio() -> None:
    limits = DriveLimits(max_wheel_accel_rad_s2=40.0)
    ramp = WheelRamp(limits)
    ramp.set_target(10.0, 20.0)
    dt = 1 / 240
    prev = np.zeros(2)
    steps = 0
    while True:
        cur = np.array(ramp.advance(dt))
        steps += 1
        assert np.max(np.abs(cur - prev)) <= 40.0 * dt + 1e-12
        if cur[0] > 0:
            assert cur[1] / cur[0] == pytest.approx(2.0, rel=1e-9)
        prev = cur
        if not ramp.limited:
            break
    assert tuple(prev) == (10.0, 20.0)
    assert steps == math.ceil(20.0 / (40.0 * dt))


# ------------------------------------------------------------------------- odometry


def test_odometry_integrates_circle_exactly() -> None:
    r, b = SPEC.wheel_radius, SPEC.track_width
    odo = WheelOdometry(r, b, pose=Pose2D(0.0, 0.0, 0.0))
    wl, wr = SPEC.drive().wheel_speeds(1.0, 0.5)  # radius 2 m
    dt = 0.01
    n = int(round(2 * math.pi / 0.5 / dt))  # one lap: 2 pi R / v = 4 pi s
    for _ in range(n):
        o = odo.update(float(wl) * dt, float(wr) * dt, dt)
    assert o.v == pytest.approx(1.0) and o.omega == pytest.approx(0.5)
    # n * dt = 12.57 s vs 4 pi = 12.566...: the end point is on the circle of radius 2 about (0, 2)
    assert math.hypot(o.x, o.y - 2.0) == pytest.approx(2.0, abs=1e-9)
    assert math.hypot(o.x, o.y) < 0.01


def test_turn_on_the_spot() -> None:
    pose = advance_pose(Pose2D(1.0, 2.0, 3.0), 0.0, 0.5)
    assert (pose.x, pose.y) == (1.0, 2.0)
    assert pose.theta == pytest.approx(math.remainder(3.5, 2 * math.pi))


def test_odometry_noise_bias_and_seed() -> None:
    def run(seed: int, d_left: float = 0.1, d_right: float = 0.1, **kw: float) -> np.ndarray:
        odo = WheelOdometry(0.05, 0.3, noise=OdometryNoise(seed=seed, **kw))
        out = [odo.update(d_left, d_right, 0.01) for _ in range(2000)]
        return np.array([[o.v, o.omega, o.x, o.y] for o in out])

    clean = run(0)
    assert np.allclose(clean[:, 0], 0.5) and np.allclose(clean[:, 1], 0.0)
    a = run(5, v_std=0.05, omega_std=0.02)
    b = run(5, v_std=0.05, omega_std=0.02)
    c = run(6, v_std=0.05, omega_std=0.02)
    assert np.array_equal(a, b)
    assert not np.array_equal(a, c)
    assert np.std(a[:, 0] - 0.5) == pytest.approx(0.05, rel=0.1)
    assert np.std(a[:, 1]) == pytest.approx(0.02, rel=0.1)
    # v and ω draw independent noise (measured corrcoef -0.012 over these 2000 updates;
    # sampling spread of an uncorrelated pair ~ 1/sqrt(2000) = 0.022)
    assert abs(np.corrcoef(a[:, 0] - 0.5, a[:, 1])[0, 1]) < 0.1
    biased = run(0, v_bias=0.1, omega_bias=0.01)
    assert np.allclose(biased[:, 0], 0.6) and np.allclose(biased[:, 1], 0.01)
    # scale and bias together, turning (OdometryNoise's docstring, docs/rover.md):
    # v_meas = (1 + v_scale) v + v_bias, ω_meas = ω + omega_bias (the scale is v's only)
    r, b, dt = 0.05, 0.3, 0.01
    v_true, omega_true = r * (0.1 + 0.2) / 2 / dt, r * (0.2 - 0.1) / b / dt  # 0.75, 1.667
    both = run(0, 0.1, 0.2, v_scale=0.05, v_bias=0.1, omega_bias=0.01)
    np.testing.assert_allclose(both[:, 0], 1.05 * v_true + 0.1, rtol=1e-12)
    np.testing.assert_allclose(both[:, 1], omega_true + 0.01, rtol=1e-12)
    # the pose integrates the measured twist: an arc of radius v_meas / ω_meas about (0, R)
    radius = both[0, 0] / both[0, 1]
    assert np.hypot(both[:, 2], both[:, 3] - radius) == pytest.approx(radius, rel=1e-9)
    with pytest.raises(OdometryError, match="v_std"):
        OdometryNoise(v_std=-1.0)


# ------------------------------------------------------------------------- kinematic rover


def test_kinematic_rover_circle_and_odometry() -> None:
    rover = KinematicRover(Pose2D(0.0, 0.0, 0.0))
    rover.command(0.5, 1.0)
    pts = []
    while rover.time < 1.0 + 2 * math.pi / 0.5:
        rover.step()
        if rover.time > 1.0:
            pts.append(rover.true_pose().position)
    p = np.array(pts)
    A = np.c_[2 * p, np.ones(len(p))]
    sol = np.linalg.lstsq(A, (p**2).sum(1), rcond=None)[0]
    radius = math.sqrt(sol[2] + sol[:2] @ sol[:2])
    assert radius == pytest.approx(1.0, rel=1e-6)
    o, t = rover.odometry, rover.true_pose()
    assert math.hypot(o.x - t.x, o.y - t.y) < 1e-9
    assert abs(math.remainder(o.theta - t.theta, 2 * math.pi)) < 1e-9


def test_kinematic_rover_limits_hold() -> None:
    limits = DriveLimits(max_wheel_speed_rad_s=12.0, max_wheel_accel_rad_s2=30.0)
    rover = KinematicRover(limits=limits)
    rep = rover.command(5.0, 0.3)
    assert rep.saturated
    speeds = []
    for _ in range(480):
        rover.step()
        speeds.append(rover.wheel_speeds())
    s = np.array(speeds)
    assert np.max(np.abs(s)) <= 12.0 + 1e-9
    assert np.max(np.abs(np.diff(s, axis=0))) <= 30.0 / 240 + 1e-9
    assert rover.true_twist()[0] == pytest.approx(rep.v, rel=1e-9)


def test_kinematic_rover_reverse_and_spot_turn_stay_finite() -> None:
    rover = KinematicRover()
    rover.command(0.5, 4.0)
    for _ in range(100):
        rover.step()
    rover.command(-0.5, -4.0)  # the ramp passes through v = 0 with a non-zero turn rate
    for _ in range(200):
        rover.step()
    p, o = rover.true_pose(), rover.odometry
    assert all(math.isfinite(x) for x in (p.x, p.y, p.theta, o.x, o.y, o.theta))
    assert math.hypot(o.x - p.x, o.y - p.y) < 1e-9


# ------------------------------------------------------------------------- URDF


def test_urdf_reads_spec_and_parses() -> None:
    spec = RoverSpec(wheel_radius=0.07, track_width=0.4)
    root = ET.fromstring(rover_urdf(spec))
    joints = {j.get("name"): j for j in root.iter("joint")}
    left = joints["left_wheel_joint"].find("origin").get("xyz").split()
    assert [float(c) for c in left] == [0.0, 0.2, 0.07]
    assert joints["left_wheel_joint"].find("axis").get("xyz") == "0 1 0"
    links = {link.get("name") for link in root.iter("link")}
    assert {"base_link", "left_wheel", "right_wheel", "front_caster", "camera_forward",
            "camera_left", "camera_right"} <= links
    assert "marker_panel" not in links
    masses = [float(m.get("value")) for m in root.iter("mass")]
    assert all(m > 0 for m in masses)
    assert spec.drive().wheel_radius == 0.07 and spec.drive().track_width == 0.4


def test_leader_has_distinct_colour_and_panel() -> None:
    root = ET.fromstring(rover_urdf(RoverSpec.leader()))
    assert "marker_panel" in {link.get("name") for link in root.iter("link")}
    colours = {tuple(float(c) for c in m.get("rgba").split()) for m in root.iter("color")}
    assert LEADER_RGBA in colours
    assert RoverSpec().chassis_rgba not in colours


def test_inertias_are_physical() -> None:
    root = ET.fromstring(rover_urdf())
    for inertia in root.iter("inertia"):
        ixx, iyy, izz = (float(inertia.get(k)) for k in ("ixx", "iyy", "izz"))
        assert min(ixx, iyy, izz) > 0
        assert ixx + iyy >= izz and iyy + izz >= ixx and ixx + izz >= iyy  # triangle inequality


def test_shipped_urdf_matches_generator(tmp_path) -> None:
    assert shipped_urdf(False).read_text() == rover_urdf(RoverSpec())
    assert shipped_urdf(True).read_text() == rover_urdf(RoverSpec.leader())
    assert urdf_path(RoverSpec()) == shipped_urdf(False)
    custom = RoverSpec(wheel_radius=0.06)
    path = write_urdf(custom, tmp_path)
    assert path.read_text() == rover_urdf(custom)
    assert write_urdf(custom, tmp_path) == path


@pytest.mark.parametrize(
    ("kwargs", "field"),
    [
        ({"wheel_radius": 0.0}, "wheel_radius"),
        ({"track_width": 0.2}, "track_width"),
        ({"chassis_mass": float("nan")}, "chassis_mass"),
        ({"chassis_rgba": (2.0, 0.0, 0.0, 1.0)}, "chassis_rgba"),
        ({"name": "bad name"}, "name"),
    ],
)
def test_bad_spec_raises(kwargs: dict, field: str) -> None:
    with pytest.raises(RoverSpecError, match=field):
        RoverSpec(**kwargs)


@pytest.mark.parametrize("noise", [None, OdometryNoise(v_std=0.02, omega_std=0.05),
                                   OdometryNoise(omega_bias=0.01, v_scale=0.03)])
def test_kinematic_rover_advance_is_the_steps_at_once(noise) -> None:
    """advance(n) moves the rover as n calls of step(): step by step while the ramp moves the
    wheels, then one exact arc; the odometry with white noise takes the same draws."""
    one = KinematicRover(Pose2D(0.3, -0.2, 0.4), odometry_noise=noise)
    many = KinematicRover(Pose2D(0.3, -0.2, 0.4), odometry_noise=noise)
    for k, (v, u) in enumerate([(0.5, 0.0), (0.5, 0.8), (0.2, -2.0), (0.0, 0.0), (0.6, 0.1)]):
        one.command(v, u)
        many.command(v, u)
        n = 8 + 5 * k
        for _ in range(n):
            one.step()
        many.advance(n)
        a, b = one.true_pose(), many.true_pose()
        assert (a.x, a.y) == pytest.approx((b.x, b.y), abs=1e-12)
        assert math.remainder(a.theta - b.theta, 2 * math.pi) == pytest.approx(0.0, abs=1e-12)
        oa, ob = one.odometry, many.odometry
        assert (oa.x, oa.y, oa.theta, oa.v, oa.omega, oa.t) == pytest.approx(
            (ob.x, ob.y, ob.theta, ob.v, ob.omega, ob.t), abs=1e-12)
        assert one.steps == many.steps and one.true_twist() == pytest.approx(many.true_twist())
    assert one.odometry_integrator.rng.random() == many.odometry_integrator.rng.random()


def test_odometry_update_many_is_n_updates_bit_for_bit() -> None:
    noise = OdometryNoise(v_std=0.02, omega_std=0.05, omega_bias=0.01, v_scale=0.03, seed=7)
    a = WheelOdometry(0.05, 0.3, Pose2D(1.0, 2.0, 3.0), noise=noise)
    b = WheelOdometry(0.05, 0.3, Pose2D(1.0, 2.0, 3.0), noise=noise)
    for _ in range(13):
        a.update(0.031, 0.029, 1 / 240)
    b.update_many(0.031, 0.029, 1 / 240, 13)
    assert a.reading == b.reading


def test_ramp_toward_a_reverse_target_limits_the_larger_decrease() -> None:
    """Slowing down and reversing is limited as much as speeding up: the peak of the remaining
    change is its magnitude (hand-computed setpoints, accel 60 rad/s^2 over 0.1 s = 6 rad/s)."""
    ramp = WheelRamp(DriveLimits(max_wheel_accel_rad_s2=60.0), initial=(10.0, 10.0))
    ramp.set_target(-10.0, 0.0)
    got = []
    for _ in range(4):
        got.append(ramp.advance(0.1))
        assert ramp.limited is (len(got) < 4)
    # left has 20 to go, right 10: left moves 6 per step, right half that
    np.testing.assert_allclose(got, [(4.0, 7.0), (-2.0, 4.0), (-8.0, 1.0), (-10.0, 0.0)],
                               atol=1e-12)


def test_ramp_that_reaches_its_target_in_exactly_one_step_is_not_limited() -> None:
    """A change of exactly ``max_wheel_accel_rad_s2 * dt`` is allowed in one step (60 * 0.5 =
    30 rad/s, exact in binary): the target is reached and the ramp did not hold it back."""
    ramp = WheelRamp(DriveLimits(max_wheel_accel_rad_s2=60.0))
    ramp.set_target(30.0, -15.0)
    assert ramp.advance(0.5) == (30.0, -15.0)
    assert ramp.limited is False and not ramp.moving


def test_wheel_command_in_reverse_reports_the_curvature_of_its_path() -> None:
    """Wheels (-10, -5) rad/s: backing up at v = r (wl + wr) / 2 = -0.375 m/s while turning
    left at ω = r (wr - wl) / b = 0.8333 rad/s, i.e. curvature ω / v = -2.2222 1/m (hand values
    for r = 0.05 m, b = 0.30 m); the forward mapping of that (v, u) gives the wheels back."""
    rover = KinematicRover(spec=SPEC)
    assert (SPEC.wheel_radius, SPEC.track_width) == (0.05, 0.30)
    report = rover.command_wheels(-10.0, -5.0)
    assert report.v_requested == pytest.approx(-0.375, abs=1e-12)
    assert report.u_requested == pytest.approx(-0.8333333333333334 / 0.375, abs=1e-9)
    wl, wr = rover.drive.wheel_speeds(report.v_requested, report.u_requested)
    assert (float(wl), float(wr)) == pytest.approx((-10.0, -5.0), abs=1e-9)


def test_footprint_radius_is_half_the_chassis_ground_diagonal() -> None:
    """A 0.30 x 0.40 m chassis (any height) has a 0.50 m diagonal on the ground (3-4-5): the
    footprint circle has radius 0.25 m, whatever the chassis height."""
    for height in (0.08, 0.5):
        spec = RoverSpec(chassis_size=(0.30, 0.40, height), track_width=0.50)
        assert spec.footprint_radius == pytest.approx(0.25, abs=1e-15)


def test_odometry_reset_restarts_the_pose_time_and_reading() -> None:
    """After driving, ``reset`` puts the odometry at the given pose and time with nothing
    measured yet (v = ω = 0), and integration continues from there."""
    odo = WheelOdometry(0.05, 0.3)
    odo.update(0.2, 0.1, 0.1)
    odo.reset(Pose2D(4.0, -1.0, 0.5), t=5.0)
    r = odo.reading
    assert (r.t, r.v, r.omega, r.x, r.y, r.theta) == (5.0, 0.0, 0.0, 4.0, -1.0, 0.5)
    r = odo.update(1.0, 1.0, 0.5)  # 0.05 m straight ahead along heading 0.5 rad, in 0.5 s
    assert (r.t, r.v, r.omega) == pytest.approx((5.5, 0.1, 0.0), abs=1e-12)
    assert (r.x, r.y, r.theta) == pytest.approx(
        (4.0 + 0.05 * math.cos(0.5), -1.0 + 0.05 * math.sin(0.5), 0.5), abs=1e-12)
