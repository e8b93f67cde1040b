"""Differential drive: unicycle commands ``(v, u)`` <-> wheel angular velocities, with limits.

Pure numpy. With wheel radius ``r`` and track width ``b`` (distance between the wheels' contact
points), a command of speed ``v`` (m/s) and curvature ``u`` (1/m, positive turns left) has turn
rate ``ω = v u`` and wheel angular velocities (rad/s, positive rolls forward)

    ω_left  = (v - ω b / 2) / r,     ω_right = (v + ω b / 2) / r,

and back: ``v = r (ω_right + ω_left) / 2``, ``ω = r (ω_right - ω_left) / b``.

Limits (:class:`DriveLimits`):
- *wheel speed*: when a wheel would exceed ``max_wheel_speed_rad_s`` both wheel speeds are scaled
  by the same factor, which keeps the commanded curvature ``u`` exactly and lowers the speed
  (the path is kept, the pace is not). The :class:`SaturationReport` says so.
- *wheel acceleration*: :class:`WheelRamp` moves the wheel targets toward the command by at most
  ``max_wheel_accel_rad_s2 * dt`` per wheel per physics step (both wheels by the same fraction of
  their remaining change, so a ramp from rest keeps the curvature too).
- ``motor_torque_nm`` is the maximum torque of each wheel motor; the physics rover uses it.
"""

from __future__ import annotations

import logging
import math
from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike, NDArray

from contract.checks import check_number

FloatArray = NDArray[np.float64]


class DriveError(ValueError):
    """A drive parameter or command is invalid; the message names it and the reason."""


def _check_positive(name: str, value: float) -> float:
    return check_number(name, value, error=DriveError, gt=0)


@dataclass(frozen=True)
class DriveLimits:
    """Wheel limits.

    Attributes:
        max_wheel_speed_rad_s: largest wheel angular speed magnitude (rad/s).
        max_wheel_accel_rad_s2: largest change of wheel angular velocity per second (rad/s^2);
            ``math.inf`` disables the ramp.
        motor_torque_nm: maximum torque of each wheel motor (N m), used under physics.
    """

    max_wheel_speed_rad_s: float = 30.0
    max_wheel_accel_rad_s2: float = 60.0
    motor_torque_nm: float = 3.0

    def __post_init__(self) -> None:
        _check_positive("max_wheel_speed_rad_s", self.max_wheel_speed_rad_s)
        if not (float(self.max_wheel_accel_rad_s2) > 0.0):
            raise DriveError(
                f"max_wheel_accel_rad_s2 must be > 0 (inf disables it), got "
                f"{self.max_wheel_accel_rad_s2!r}"
            )
        _check_positive("motor_torque_nm", self.motor_torque_nm)


@dataclass(frozen=True)
class SaturationReport:
    """What became of a ``(v, u)`` command.

    Attributes:
        v_requested, u_requested: the command as given.
        v, u: what the wheels are set to achieve in steady state (``u == u_requested``; ``v`` is
            lower when the speed limit bites).
        wheel_requested: (left, right) wheel angular velocities the command asked for (rad/s).
        wheel_target: (left, right) after the speed limit (rad/s).
        speed_saturated: True when a wheel would have exceeded the speed limit.
        scale: the factor applied to both wheels (1 when not saturated).
    """

    v_requested: float
    u_requested: float
    v: float
    u: float
    wheel_requested: tuple[float, float]
    wheel_target: tuple[float, float]
    speed_saturated: bool
    scale: float

    @property
    def saturated(self) -> bool:
        """Alias of ``speed_saturated``."""
        return self.speed_saturated


@dataclass(frozen=True)
class DifferentialDrive:
    """The ``(v, u)`` <-> wheel-speed mapping of one rover (``wheel_radius`` and ``track_width``
    in m, usually taken from :class:`robots.urdf.RoverSpec`)."""

    wheel_radius: float
    track_width: float
    limits: DriveLimits = DriveLimits()

    def __post_init__(self) -> None:
        _check_positive("wheel_radius", self.wheel_radius)
        _check_positive("track_width", self.track_width)
        if not isinstance(self.limits, DriveLimits):
            raise DriveError(f"limits must be DriveLimits, got {self.limits!r}")

    @property
    def top_speed(self) -> float:
        """The fastest the rover drives (m/s): straight ahead, both wheels at
        ``max_wheel_speed_rad_s`` (``wheel_radius * max_wheel_speed_rad_s``); any turn is
        slower, as the outer wheel reaches the limit first."""
        return self.wheel_radius * self.limits.max_wheel_speed_rad_s

    def wheel_speeds(self, v: ArrayLike, u: ArrayLike) -> tuple[FloatArray, FloatArray]:
        """Unlimited (left, right) wheel angular velocities (rad/s) for speed ``v`` and curvature
        ``u``; vectorised over arrays of equal shape."""
        v = np.asarray(v, dtype=float)
        omega = v * np.asarray(u, dtype=float)
        half = 0.5 * self.track_width * omega
        return (v - half) / self.wheel_radius, (v + half) / self.wheel_radius

    def body_twist(self, left: ArrayLike, right: ArrayLike) -> tuple[FloatArray, FloatArray]:
        """Speed ``v`` (m/s) and turn rate ``ω`` (rad/s) of wheel angular velocities (rad/s)."""
        wl = np.asarray(left, dtype=float)
        wr = np.asarray(right, dtype=float)
        return (
            0.5 * self.wheel_radius * (wr + wl),
            self.wheel_radius * (wr - wl) / self.track_width,
        )

    def command(self, v: float, u: float) -> SaturationReport:
        """Map one command to wheel targets under the speed limit (curvature kept)."""
        try:
            v, u = float(v), float(u)
        except (TypeError, ValueError) as exc:
            raise DriveError(f"command (v, u) must be numbers, got ({v!r}, {u!r})") from exc
        if not (math.isfinite(v) and math.isfinite(u)):
            raise DriveError(f"command (v, u) must be finite, got v={v!r}, u={u!r}")
        wl, wr = (float(w) for w in self.wheel_speeds(v, u))
        return self.saturate(wl, wr, v, u)

    def saturate(self, wl: float, wr: float, v: float, u: float) -> SaturationReport:
        """Wheel speeds ``(wl, wr)`` (rad/s) requested for body speed ``v`` and curvature
        ``u``, both scaled by one factor under the wheel-speed limit (curvature kept)."""
        peak = max(abs(wl), abs(wr))
        limit = self.limits.max_wheel_speed_rad_s
        scale = 1.0 if peak <= limit else limit / peak
        return SaturationReport(
            v_requested=v,
            u_requested=u,
            v=v * scale,
            u=u,
            wheel_requested=(wl, wr),
            wheel_target=(wl * scale, wr * scale),
            speed_saturated=scale < 1.0,
            scale=scale,
        )


class WheelRamp:
    """Wheel-velocity setpoints that approach the target under the acceleration limit.

    Each :meth:`advance` moves the (left, right) setpoint toward the target by at most
    ``max_wheel_accel_rad_s2 * dt`` on the wheel with the larger remaining change; the other
    wheel moves by the same fraction of its own remaining change.
    """

    def __init__(self, limits: DriveLimits, initial: tuple[float, float] = (0.0, 0.0)) -> None:
        self.limits = limits
        # (left, right) in plain floats: this runs on every physics step.
        self._setpoint = (float(initial[0]), float(initial[1]))
        self._target = self._setpoint
        self.limited = False

    @property
    def setpoint(self) -> np.ndarray:
        """The (left, right) setpoint in rad/s."""
        return np.array(self._setpoint)

    @property
    def target(self) -> np.ndarray:
        """The (left, right) target in rad/s."""
        return np.array(self._target)

    def set_target(self, left: float, right: float) -> None:
        """New (left, right) target in rad/s."""
        self._target = (float(left), float(right))

    @property
    def moving(self) -> bool:
        """True while the setpoints have not reached the target (the next step changes them)."""
        return self._setpoint != self._target

    def advance(self, dt: float) -> tuple[float, float]:
        """Setpoint after one step of ``dt`` s; sets :attr:`limited` when the ramp held it back."""
        if not dt > 0.0:
            raise DriveError(f"dt must be > 0, got {dt!r}")
        (sl, sr), (tl, tr) = self._setpoint, self._target
        dl, dr = tl - sl, tr - sr
        peak = max(abs(dl), abs(dr))
        step = self.limits.max_wheel_accel_rad_s2 * dt
        if peak <= step:
            self._setpoint = self._target
            self.limited = False
        else:
            f = step / peak
            self._setpoint = (sl + dl * f, sr + dr * f)
            self.limited = True
        return self._setpoint


class DriveCommands:
    """The command side shared by the physics and the kinematic rover.

    A rover using it sets ``self.drive`` (:class:`DifferentialDrive`), ``self._ramp``
    (:class:`WheelRamp`) and calls :meth:`command` once in its constructor.
    """

    drive: DifferentialDrive
    _ramp: WheelRamp
    last_report: SaturationReport

    def command(self, v: float, u: float) -> SaturationReport:
        """Set speed ``v`` (m/s) and curvature ``u`` (1/m); returns the saturation report.

        The command holds until the next call. A saturated command is logged at debug level.
        """
        report = self.drive.command(v, u)
        self._ramp.set_target(*report.wheel_target)
        if report.speed_saturated:
            logging.getLogger(type(self).__module__).debug(
                "%s: command (%.3f, %.3f) saturated, scale %.3f", type(self).__name__, v, u,
                report.scale)
        self.last_report = report
        return report

    def command_wheels(self, left: float, right: float) -> SaturationReport:
        """Set the (left, right) wheel angular velocities (rad/s) directly, both scaled by the
        same factor under the speed limit. The report's ``v_requested`` and ``u_requested``
        are the body speed and curvature of the request (``u = 0`` when ``v = 0``)."""
        try:
            wl, wr = float(left), float(right)
        except (TypeError, ValueError) as exc:
            raise DriveError(f"wheel speeds must be numbers, got ({left!r}, {right!r})") from exc
        if not (math.isfinite(wl) and math.isfinite(wr)):
            raise DriveError(f"wheel speeds must be finite, got ({left!r}, {right!r})")
        v, omega = (float(x) for x in self.drive.body_twist(wl, wr))
        u = omega / v if abs(v) > 1e-12 else 0.0
        report = self.drive.saturate(wl, wr, v, u)
        self._ramp.set_target(*report.wheel_target)
        self.last_report = report
        return report

    @property
    def accel_limited(self) -> bool:
        """True when the last step's wheel setpoints were held back by the ramp."""
        return self._ramp.limited

    @property
    def wheel_setpoints(self) -> tuple[float, float]:
        """Current (left, right) wheel velocity setpoints in rad/s."""
        return self._ramp._setpoint
