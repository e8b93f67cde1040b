"""A rover without physics: the same command and odometry interface as :class:`robots.rover.Rover`.

The wheels follow the same limits as under physics (:class:`robots.drive.DriveLimits`: the
speed limit keeps the curvature, the acceleration ramp runs per step) and then roll without
slip: the true pose moves along the exact arc of the achieved ``(v, u)``
(:func:`robots.kinematics.step_arc`), and the odometry integrates the same wheel increments, so
without odometry noise it matches the truth to rounding error. Fast (tens of microseconds per
step), for tests and populations.

Usage::

    from robots.kinematic_rover import KinematicRover
    from robots.odometry import Pose2D

    rover = KinematicRover(Pose2D(0.0, 0.0, 0.0), dt=1 / 240)
    rover.command(1.0, 0.5)
    for _ in range(240):
        rover.step()
    rover.odometry, rover.true_pose()
"""

from __future__ import annotations

import math

import numpy as np

from contract.angles import wrap_angle
from contract.checks import check_number
from robots.camera import Camera, Frame, RigidPose
from robots.drive import DriveCommands, DriveError, DriveLimits, SaturationReport, WheelRamp
from robots.kinematics import arc_offsets, heading_from_angle
from robots.odometry import Odometry, OdometryNoise, Pose2D, WheelOdometry
from robots.urdf import RoverSpec


class KinematicRover(DriveCommands):
    """A kinematic differential-drive rover.

    Args:
        pose: start pose.
        spec: wheel radius and track width come from here (default :class:`RoverSpec`).
        limits: wheel limits (``motor_torque_nm`` is unused without physics).
        odometry_noise: optional noise and bias on the odometry's ``v`` and ``ω``.
        rng: generator for the odometry noise (default ``default_rng(odometry_noise.seed)``).
        dt: step in s (default 1/240, the physics rover's default).
    """

    def __init__(
        self,
        pose: Pose2D | None = None,
        spec: RoverSpec | None = None,
        limits: DriveLimits | None = None,
        odometry_noise: OdometryNoise | None = None,
        rng: np.random.Generator | None = None,
        dt: float = 1.0 / 240.0,
    ) -> None:
        self.dt = check_number("dt", dt, error=DriveError, gt=0)
        self.spec = spec if spec is not None else RoverSpec()
        self.limits = limits if limits is not None else DriveLimits()
        self.drive = self.spec.drive(self.limits)
        start = pose if pose is not None else Pose2D(0.0, 0.0, 0.0)
        if not isinstance(start, Pose2D):
            raise DriveError(f"pose must be a robots.odometry.Pose2D, got {pose!r}")
        # The pose in plain floats (this steps 240 times a second per rover): position, unit
        # heading (cos, sin) and its angle.
        self._x, self._y = start.x, start.y
        self._hc, self._hs = (float(h) for h in heading_from_angle(start.theta))
        self._theta = start.theta
        self._ramp = WheelRamp(self.limits)
        self.odometry_integrator = WheelOdometry(
            self.spec.wheel_radius, self.spec.track_width, pose=start, t=0.0,
            noise=odometry_noise, rng=rng,
        )
        self.steps = 0
        self._v = 0.0
        self._omega = 0.0
        self.last_report: SaturationReport = self.command(0.0, 0.0)

    def wheel_speeds(self) -> tuple[float, float]:
        """(left, right) wheel angular velocities, rad/s (equal to the setpoints)."""
        return self.wheel_setpoints

    def step(self) -> Odometry:
        """Advance by ``dt``: ramp the wheels, move along the arc, update the odometry."""
        left, right = self._ramp.advance(self.dt)
        self._move(left, right, self.dt)
        self.steps += 1
        return self.odometry_integrator.update(left * self.dt, right * self.dt, self.dt)

    def advance(self, n: int) -> Odometry:
        """``n`` steps of ``dt`` at once, the same motion as ``n`` calls of :meth:`step` up
        to rounding: step by step while the wheel ramp still moves the setpoints, then the
        remaining steps at the reached (constant) wheel speeds as one exact arc. The odometry
        integrates those steps as one increment too, unless it draws white noise per update
        (then it takes each update, so that its noise is the same)."""
        n = int(n)
        while n > 0 and self._ramp.moving:
            self.step()
            n -= 1
        if n <= 0:
            return self.odometry
        left, right = self._ramp.advance(self.dt)  # reached: the setpoints stay
        span = n * self.dt
        self._move(left, right, span)
        self.steps += n
        odo = self.odometry_integrator
        if odo.noise.v_std > 0.0 or odo.noise.omega_std > 0.0:
            odo.update_many(left * self.dt, right * self.dt, self.dt, n)
            return odo.reading
        return odo.update(left * span, right * span, span)

    def _move(self, left: float, right: float, dt: float) -> None:
        """The true pose after ``dt`` s at wheel speeds (left, right) rad/s: the exact arc."""
        r, b = self.drive.wheel_radius, self.drive.track_width  # body_twist, in scalars
        v, omega = 0.5 * r * (right + left), r * (right - left) / b
        if abs(v) > 1e-12:  # the exact arc (robots.kinematics.step_arc, in scalars)
            along, across = arc_offsets(v * dt, omega * dt)
            c, s = self._hc, self._hs
            dc, ds = math.cos(omega * dt), math.sin(omega * dt)
            self._x += along * c - across * s
            self._y += along * s + across * c
            self._hc, self._hs = dc * c - ds * s, dc * s + ds * c
            self._theta = math.atan2(self._hs, self._hc)
        else:  # turning on the spot (or standing): no arc to follow
            self._theta = float(wrap_angle(self._theta + omega * dt))
            self._hc, self._hs = (float(h) for h in heading_from_angle(self._theta))
        self._v, self._omega = v, omega

    @property
    def time(self) -> float:
        """Time since the start, s."""
        return self.steps * self.dt

    @property
    def odometry(self) -> Odometry:
        """The latest odometry reading."""
        return self.odometry_integrator.reading

    def true_pose(self) -> Pose2D:
        """True planar pose."""
        return Pose2D(self._x, self._y, self._theta)

    def true_twist(self) -> tuple[float, float]:
        """True speed (m/s) and turn rate (rad/s) over the last step."""
        return self._v, self._omega

    def body_pose(self, z: float = 0.0) -> RigidPose:
        """Level 3-D pose of the body frame, at ground height ``z``."""
        p = self.true_pose()
        return RigidPose.from_planar(p.x, p.y, p.theta, z)

    def render(self, camera: Camera, client_id: int, z: float = 0.0) -> Frame:
        """Render ``camera`` as if mounted on this rover, in a PyBullet scene without its body."""
        return camera.render(client_id, self.body_pose(z), self.time)
