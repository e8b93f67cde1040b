"""Wheel odometry shared by the physics rover and the kinematic rover.

An :class:`WheelOdometry` integrator takes the wheel angle increments of each physics step (the
wheel encoders), turns them into the body speed ``v`` and turn rate ``ω``, optionally adds
Gaussian noise and a bias to both (:class:`OdometryNoise`, seeded), and integrates the pose along
the exact arc of docs/math.md eqs. 1-2 (:func:`advance_pose`, which calls
:func:`robots.kinematics.step_arc`). Poses are world-frame ``(x, y, θ)`` in m and rad, ``θ`` from
world ``x`` counter-clockwise, wrapped to (-π, π].
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from contract.angles import wrap_angle
from contract.checks import check_number
from robots.kinematics import arc_offsets


class OdometryError(ValueError):
    """An odometry parameter or input is invalid; the message names it and the reason."""


@dataclass(frozen=True)
class Pose2D:
    """A planar pose: position ``(x, y)`` in m and heading ``theta`` in rad."""

    x: float
    y: float
    theta: float

    def __post_init__(self) -> None:
        for name in ("x", "y", "theta"):
            value = getattr(self, name)
            if type(value) is not float or not math.isfinite(value):  # else already checked
                value = check_number(f"pose {name}", value, error=OdometryError)
                object.__setattr__(self, name, value)

    @property
    def position(self) -> np.ndarray:
        """``(x, y)`` as an array."""
        return np.array([self.x, self.y])

    @property
    def heading(self) -> np.ndarray:
        """Unit heading vector ``x_f``."""
        return np.array([math.cos(self.theta), math.sin(self.theta)])


@dataclass(frozen=True)
class Odometry:
    """One odometry reading.

    Attributes:
        t: time in s.
        v: measured speed (m/s) over the last step.
        omega: measured turn rate (rad/s) over the last step.
        x, y, theta: integrated pose (m, m, rad).
    """

    t: float
    v: float
    omega: float
    x: float
    y: float
    theta: float

    @property
    def pose(self) -> Pose2D:
        """The integrated pose."""
        return Pose2D(self.x, self.y, self.theta)


@dataclass(frozen=True)
class OdometryNoise:
    """Gaussian noise, scale error and bias on the measured ``v`` and ``ω`` (off by default).

    Each update draws fresh white noise: ``v_meas = (1 + v_scale) v + v_bias + v_std N(0,1)``
    and ``ω_meas = ω + omega_bias + omega_std N(0,1)``. The standard deviations are per update
    (per physics step for the physics rover). ``v_scale`` is a wheel-radius error (a rover
    whose odometry over-reports its distance by 5 % has ``v_scale = 0.05``).

    Attributes:
        v_std: m/s.  omega_std: rad/s.  v_bias: m/s.  omega_bias: rad/s.
        v_scale: relative speed scale error (dimensionless, > -1).
        seed: seed of the generator used when the caller passes none.
    """

    v_std: float = 0.0
    omega_std: float = 0.0
    v_bias: float = 0.0
    omega_bias: float = 0.0
    seed: int = 0
    v_scale: float = 0.0

    def __post_init__(self) -> None:
        for name in ("v_std", "omega_std", "v_bias", "omega_bias", "v_scale"):
            value = check_number(f"odometry noise {name}", getattr(self, name),
                                 error=OdometryError, ge=0 if name.endswith("_std") else None)
            object.__setattr__(self, name, value)
        if not self.v_scale > -1.0:
            raise OdometryError(f"odometry noise v_scale must be > -1, got {self.v_scale!r}")
        if isinstance(self.seed, bool) or not isinstance(self.seed, (int, np.integer)):
            raise OdometryError(f"odometry noise seed must be an integer, got {self.seed!r}")

    @property
    def enabled(self) -> bool:
        return any((self.v_std, self.omega_std, self.v_bias, self.omega_bias, self.v_scale))


@dataclass(frozen=True)
class OdometryNoiseModel:
    """The distributions from which each trial draws its rover's :class:`OdometryNoise`.

    Wheel odometry on hardware drifts: an unequal wheel radius or a soft tyre gives a constant
    yaw-rate bias, a wrong wheel radius a speed scale error, and the encoders' quantisation and
    the floor give white noise on both. Per trial, with the trial's generator:

    - ``|omega_bias|`` uniform in ``[omega_bias_min, omega_bias_max]`` rad/s, its sign
      ``omega_bias_sign`` (``+1``, ``-1``, or ``0`` for either with probability 1/2);
    - ``v_scale`` uniform in ``[-v_scale_max, v_scale_max]``;
    - white noise ``v_std`` (m/s) and ``omega_std`` (rad/s) per physics step.

    Wheel slip under physics comes on top: the odometry integrates the wheel encoders, not the
    body's motion. :meth:`none` is perfect odometry.
    """

    omega_bias_min: float = 0.03
    omega_bias_max: float = 0.06
    omega_bias_sign: int = 0
    v_scale_max: float = 0.05
    v_std: float = 0.02
    omega_std: float = 0.05

    def __post_init__(self) -> None:
        for name in ("omega_bias_min", "omega_bias_max", "v_scale_max", "v_std", "omega_std"):
            check_number(f"odometry noise {name}", getattr(self, name), error=OdometryError,
                         ge=0)
        if self.omega_bias_min > self.omega_bias_max:
            raise OdometryError(f"odometry noise omega_bias_min ({self.omega_bias_min!r}) must "
                                f"not exceed omega_bias_max ({self.omega_bias_max!r})")
        if not self.v_scale_max < 1.0:
            raise OdometryError(f"odometry noise v_scale_max must be < 1, "
                                f"got {self.v_scale_max!r}")
        if self.omega_bias_sign not in (-1, 0, 1):
            raise OdometryError(f"odometry noise omega_bias_sign must be -1, 0 or 1, "
                                f"got {self.omega_bias_sign!r}")

    @classmethod
    def none(cls) -> OdometryNoiseModel:
        """Perfect odometry."""
        return cls(0.0, 0.0, 1, 0.0, 0.0, 0.0)

    @classmethod
    def parse(cls, text: str) -> OdometryNoiseModel:
        """``"none"``, ``"default"`` or ``"key=value,..."`` over the default's fields, e.g.
        ``"omega_bias_min=0.03,omega_bias_max=0.03,omega_bias_sign=1"``."""
        text = text.strip()
        if text == "none":
            return cls.none()
        if text in ("", "default"):
            return cls()
        values: dict[str, float | int] = {}
        names = {f: type(getattr(cls(), f)) for f in cls.__dataclass_fields__}
        for item in text.split(","):
            key, sep, raw = item.partition("=")
            key = key.strip()
            if not sep or key not in names:
                raise OdometryError(f"odometry noise {item.strip()!r}: expected KEY=VALUE with "
                                    f"KEY one of {', '.join(names)}")
            try:
                values[key] = int(raw) if names[key] is int else float(raw)
            except ValueError as exc:
                raise OdometryError(f"odometry noise {key}: {raw.strip()!r} is not a "
                                    f"number") from exc
        return cls(**values)

    @property
    def enabled(self) -> bool:
        return any((self.omega_bias_max, self.v_scale_max, self.v_std, self.omega_std))

    def draw(self, rng: np.random.Generator, seed: int = 0) -> OdometryNoise:
        """One trial's :class:`OdometryNoise` (``seed`` seeds its white noise)."""
        magnitude = float(rng.uniform(self.omega_bias_min, self.omega_bias_max))
        sign = self.omega_bias_sign or (1 if rng.random() < 0.5 else -1)
        scale = float(rng.uniform(-self.v_scale_max, self.v_scale_max))
        return OdometryNoise(v_std=self.v_std, omega_std=self.omega_std,
                             omega_bias=sign * magnitude, v_scale=scale, seed=seed)


def advance_pose(pose: Pose2D, ds: float, dtheta: float) -> Pose2D:
    """Pose after travelling an arc of length ``ds`` (m) while turning by ``dtheta`` (rad).

    The arc is :func:`robots.kinematics.step_arc` with ``v = ds``, ``u = dtheta / ds`` over one
    unit of time; a turn on the spot (``|ds| < 1e-15`` m) only rotates the heading.
    """
    return Pose2D(*_advance_xy(pose.x, pose.y, pose.theta, ds, dtheta))


def _advance_xy(x: float, y: float, theta: float, ds: float, dtheta: float
                ) -> tuple[float, float, float]:
    """:func:`advance_pose` in plain floats."""
    if abs(ds) < 1e-15:
        return x, y, wrap_angle(theta + dtheta)
    along, across = arc_offsets(ds, dtheta)  # step_arc's arc, in scalars
    c, s = math.cos(theta), math.sin(theta)
    # Heading from the accumulated angle (exact), position from the arc.
    return x + along * c - across * s, y + along * s + across * c, wrap_angle(theta + dtheta)


class WheelOdometry:
    """Dead reckoning from wheel encoders.

    Args:
        wheel_radius: m.  track_width: m (distance between the wheel contact points).
        pose: initial pose (the odometry frame coincides with the world at start when this is the
            true start pose).
        t: initial time in s.
        noise: optional :class:`OdometryNoise`.
        rng: generator for the noise; by default ``default_rng(noise.seed)``.
    """

    def __init__(
        self,
        wheel_radius: float,
        track_width: float,
        pose: Pose2D | None = None,
        t: float = 0.0,
        noise: OdometryNoise | None = None,
        rng: np.random.Generator | None = None,
    ) -> None:
        if not (wheel_radius > 0.0 and track_width > 0.0):
            raise OdometryError(
                f"wheel_radius and track_width must be > 0, got {wheel_radius!r}, {track_width!r}"
            )
        self.wheel_radius = float(wheel_radius)
        self.track_width = float(track_width)
        self.noise = noise if noise is not None else OdometryNoise()
        self._noisy = self.noise.enabled
        self.rng = rng if rng is not None else np.random.default_rng(self.noise.seed)
        start = pose if pose is not None else Pose2D(0.0, 0.0, 0.0)
        self._xyt = (start.x, start.y, start.theta)  # the integrated pose, in plain floats
        self._t = float(t)
        self._v = 0.0
        self._omega = 0.0

    def reset(self, pose: Pose2D, t: float = 0.0) -> None:
        """Restart integration at ``pose`` and time ``t``."""
        self._xyt, self._t, self._v, self._omega = (pose.x, pose.y, pose.theta), float(t), 0.0, 0.0

    def update(self, d_left: float, d_right: float, dt: float) -> Odometry:
        """Integrate one step: wheel angle increments (rad) over ``dt`` s."""
        self.update_many(d_left, d_right, dt, 1)
        return self.reading

    def update_many(self, d_left: float, d_right: float, dt: float, n: int) -> None:
        """Integrate ``n`` equal steps (the same increments each), exactly as ``n`` calls of
        :meth:`update`: the same noise draws (drawn at once), the same arithmetic."""
        if not dt > 0.0:
            raise OdometryError(f"odometry step dt must be > 0, got {dt!r}")
        if not (math.isfinite(d_left) and math.isfinite(d_right)):
            raise OdometryError(f"wheel increments must be finite, got {d_left!r}, {d_right!r}")
        r, b = self.wheel_radius, self.track_width
        v0 = 0.5 * r * (d_right + d_left) / dt
        omega0 = r * (d_right - d_left) / (b * dt)
        noise = self.noise
        if self._noisy:
            v0 = (1.0 + noise.v_scale) * v0 + noise.v_bias
            omega0 += noise.omega_bias
        draws = (self.rng.standard_normal(2 * n).tolist()
                 if self._noisy and (noise.v_std > 0.0 or noise.omega_std > 0.0) else None)
        x, y, theta, t = *self._xyt, self._t
        v, omega = v0, omega0
        for i in range(n):
            if draws is not None:
                v = v0 + noise.v_std * draws[2 * i]
                omega = omega0 + noise.omega_std * draws[2 * i + 1]
            x, y, theta = _advance_xy(x, y, theta, v * dt, omega * dt)
            t += dt
        self._xyt, self._t, self._v, self._omega = (x, y, theta), t, v, omega

    @property
    def reading(self) -> Odometry:
        """The current reading."""
        return Odometry(self._t, self._v, self._omega, *self._xyt)
