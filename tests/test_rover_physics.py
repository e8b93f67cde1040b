"""The physics rover on flat ground (and in the test corridor when the worlds package is there)."""

from __future__ import annotations

import math
from collections.abc import Iterator

import numpy as np
import pybullet as pb
import pytest

from robots.drive import DriveLimits
from robots.odometry import OdometryNoise, Pose2D
from robots.rover import Rover, RoverError, add_flat_ground, step_rovers
from robots.urdf import RoverSpec


def _client() -> int:
    client = pb.connect(pb.DIRECT)
    pb.setGravity(0.0, 0.0, -9.81, physicsClientId=client)
    add_flat_ground(client)
    return client


@pytest.fixture()
def client() -> Iterator[int]:
    c = _client()
    yield c
    pb.disconnect(physicsClientId=c)


def fit_circle(points: np.ndarray) -> tuple[np.ndarray, float]:
    """Least-squares circle (centre, radius) through (N, 2) points."""
    a = np.c_[2 * points, np.ones(len(points))]
    sol = np.linalg.lstsq(a, (points**2).sum(1), rcond=None)[0]
    return sol[:2], float(math.sqrt(sol[2] + sol[:2] @ sol[:2]))


def drive_straight(rover: Rover, distance: float) -> tuple[float, float, float]:
    """Drive until the true distance from the start reaches ``distance``.

    Returns (odometry position error / distance, heading error in rad, lateral deviation in m).
    """
    start = rover.true_pose()
    rover.command(1.0, 0.0)
    while math.hypot(rover.true_pose().x - start.x, rover.true_pose().y - start.y) < distance:
        rover.step()
        assert rover.steps < 20_000, "rover did not cover the distance"
    true, odo = rover.true_pose(), rover.odometry
    travelled = math.hypot(true.x - start.x, true.y - start.y)
    pos_err = math.hypot(odo.x - true.x, odo.y - true.y) / travelled
    head_err = abs(math.remainder(odo.theta - true.theta, 2 * math.pi))
    dx, dy = true.x - start.x, true.y - start.y
    lateral = abs(-dx * math.sin(start.theta) + dy * math.cos(start.theta))
    return pos_err, head_err, lateral


def test_straight_5m_odometry_within_2_percent(client: int) -> None:
    rover = Rover(client, Pose2D(0.0, 0.0, 0.3))
    assert rover.dt == pytest.approx(1 / 240)
    pos_err, head_err, lateral = drive_straight(rover, 5.0)
    assert pos_err < 0.02
    assert head_err < 0.02
    assert lateral < 0.02 * 5.0
    v, _ = rover.true_twist()
    assert v == pytest.approx(1.0, rel=0.02)
    assert rover.odometry.v == pytest.approx(1.0, rel=0.02)
    # 1 m/s is 20 rad/s on 0.05 m wheels: it took about 5 s plus the ramp.
    assert 5.0 < rover.time < 5.5


@pytest.mark.parametrize(("v", "u"), [(0.5, 1.0), (1.0, 0.5), (0.8, -2.0)])
def test_constant_curvature_gives_circle_of_radius_one_over_u(
    client: int, v: float, u: float
) -> None:
    rover = Rover(client, Pose2D(1.0, -2.0, 0.0))
    rover.command(v, u)
    lap = 2 * math.pi / (v * abs(u))
    pts = []
    while rover.time < 1.0 + lap:
        rover.step()
        if rover.time > 1.0:
            pts.append(rover.true_pose().position)
    _, radius = fit_circle(np.array(pts))
    assert radius == pytest.approx(1.0 / abs(u), rel=0.03)
    # turns the way the sign of u says: heading rate has the sign of u
    assert math.copysign(1.0, rover.true_twist()[1]) == math.copysign(1.0, u)


def test_wheel_speed_and_acceleration_limits_hold(client: int) -> None:
    limits = DriveLimits(max_wheel_speed_rad_s=15.0, max_wheel_accel_rad_s2=40.0)
    rover = Rover(client, limits=limits)
    report = rover.command(3.0, 0.5)  # asks for 60 rad/s and more
    assert report.saturated and report.scale < 0.3
    measured, setpoints, limited = [], [], []
    for _ in range(480):
        rover.step()
        measured.append(rover.wheel_speeds())
        setpoints.append(rover.wheel_setpoints)
        limited.append(rover.accel_limited)
    m, s = np.array(measured), np.array(setpoints)
    assert np.max(np.abs(s)) <= 15.0 + 1e-9
    assert np.max(np.abs(m)) <= 15.0 * 1.01
    assert np.max(np.abs(np.diff(s, axis=0))) <= 40.0 / 240 + 1e-9
    assert any(limited[:10]) and not limited[-1]
    # the ramp to the peak wheel speed takes 15 / 40 s: the wheels are not there after 0.25 s
    assert np.max(np.abs(m[59])) < 0.75 * 15.0
    # the steady state keeps the commanded curvature
    v, omega = rover.true_twist()
    assert omega / v == pytest.approx(0.5, rel=0.03)


def test_two_rovers_in_one_client_and_leader_spec(client: int) -> None:
    follower = Rover(client, Pose2D(0.0, 0.0, 0.0))
    leader = Rover(client, Pose2D(2.0, 0.0, 0.0), spec=RoverSpec.leader())
    assert leader.body != follower.body
    colours = {tuple(round(c, 3) for c in vs[7])
               for vs in pb.getVisualShapeData(leader.body, physicsClientId=client)}
    assert (1.0, 0.3, 0.0, 1.0) in colours
    follower.command(1.0, 0.0)
    leader.command(0.5, 0.0)
    for _ in range(480):
        step_rovers([follower, leader])
    # distance = v T - v t_ramp / 2, with the ramp t_ramp = (v / r) / max_wheel_accel
    accel = follower.limits.max_wheel_accel_rad_s2
    for rover, v, x0 in ((follower, 1.0, 0.0), (leader, 0.5, 2.0)):
        t_ramp = v / rover.spec.wheel_radius / accel
        assert rover.true_pose().x - x0 == pytest.approx(v * 2.0 - v * t_ramp / 2, abs=0.01)
    assert follower.time == leader.time == pytest.approx(2.0)


def test_odometry_noise_drifts_but_truth_does_not(client: int) -> None:
    noisy = Rover(client, Pose2D(0.0, 1.0, 0.0),
                  odometry_noise=OdometryNoise(omega_bias=0.05, v_std=0.05, seed=3))
    noisy.command(1.0, 0.0)
    for _ in range(480):
        noisy.step()
    true, odo = noisy.true_pose(), noisy.odometry
    assert abs(true.theta) < 0.01
    assert odo.theta == pytest.approx(0.05 * 2.0, rel=0.05)  # bias integrates over 2 s


def test_determinism_two_fresh_clients() -> None:
    def run() -> np.ndarray:
        c = _client()
        try:
            noise = OdometryNoise(v_std=0.02, seed=9)
            rover = Rover(c, Pose2D(0.0, 0.0, 0.0), odometry_noise=noise)
            out = []
            for k in range(600):
                rover.command(0.8, math.sin(k / 100.0))
                rover.step()
                t, o = rover.true_pose(), rover.odometry
                out.append((t.x, t.y, t.theta, o.x, o.y, o.theta))
            return np.array(out)
        finally:
            pb.disconnect(physicsClientId=c)

    a, b = run(), run()
    assert np.array_equal(a, b)


def test_bad_arguments_raise(client: int) -> None:
    with pytest.raises(RoverError, match="client_id"):
        Rover(12345)
    with pytest.raises(RoverError, match="pose"):
        Rover(client, (0.0, 0.0, 0.0))  # type: ignore[arg-type]
    with pytest.raises(RoverError, match="limits"):
        Rover(client, limits={"max_wheel_speed_rad_s": 3.0})  # type: ignore[arg-type]


def test_drives_in_test_corridor_world() -> None:
    from worlds.loader import load_world
    from worlds.scene import build_scene

    world = load_world("test-corridor")
    c = pb.connect(pb.DIRECT)
    try:
        pb.setGravity(0.0, 0.0, -9.81, physicsClientId=c)
        build_scene(world, c, scenery=False)
        rover = Rover(c, Pose2D(0.0, 0.0, 0.0))
        pos_err, _, lateral = drive_straight(rover, 5.0)
        assert pos_err < 0.02
        assert lateral < 0.1
    finally:
        pb.disconnect(physicsClientId=c)
