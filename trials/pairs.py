"""Kinematic leader-follower simulation with ground-truth percepts.

A leader flies with a given curvature (straight by default); a follower steers with any
:class:`~controllers.laws.SteeringLaw` fed by the exact :class:`~controllers.percept.Percept`
of the leader (``vision.geometry.truth_leader_percept``). Both move on exact arcs
(``robots.kinematics.step_arc``). Used by the demo, the pursuit-law tests and the analysis.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from controllers.laws import SteeringLaw
from controllers.percept import Percept
from robots.kinematics import heading_from_angle, step_arc
from robots.odometry import Pose2D
from vision.geometry import truth_landmark_percept, truth_leader_percept


@dataclass(frozen=True)
class PairTrajectory:
    """Sampled trajectories of a leader-follower pair (``T`` samples, including the start)."""

    t: NDArray[np.float64]
    leader_position: NDArray[np.float64]
    leader_heading: NDArray[np.float64]
    follower_position: NDArray[np.float64]
    follower_heading: NDArray[np.float64]
    follower_curvature: NDArray[np.float64]


def simulate_pair(
    law: SteeringLaw,
    follower: Pose2D,
    leader: Pose2D,
    *,
    follower_speed: float = 1.0,
    leader_speed: float = 1.0,
    duration: float = 20.0,
    dt: float = 0.01,
    leader_curvature: float | Callable[[float], float] = 0.0,
) -> PairTrajectory:
    """Simulate ``duration`` s with step ``dt``; the follower's command is held over each step.

    ``leader_curvature`` is a constant (1/m) or a function of time.
    """
    if not (dt > 0 and duration > 0):
        raise ValueError(f"dt and duration must be > 0, got dt={dt!r}, duration={duration!r}")
    if follower_speed < 0 or leader_speed < 0:
        raise ValueError("speeds must be >= 0")
    n = int(round(duration / dt))
    t = np.arange(n + 1) * dt
    rl = np.empty((n + 1, 2))
    xl = np.empty((n + 1, 2))
    rf = np.empty((n + 1, 2))
    xf = np.empty((n + 1, 2))
    uf = np.zeros(n + 1)
    rl[0], xl[0] = (leader.x, leader.y), heading_from_angle(leader.theta)
    rf[0], xf[0] = (follower.x, follower.y), heading_from_angle(follower.theta)
    curvature = leader_curvature if callable(leader_curvature) else (lambda _t: leader_curvature)
    u_prev = 0.0
    for i in range(n):
        ul = float(curvature(t[i]))
        leader_percept = truth_leader_percept(rf[i], xf[i], follower_speed, rl[i], xl[i],
                                              leader_speed, yaw_rate_f=follower_speed * u_prev)
        percept = Percept(t=float(t[i]), speed=follower_speed,
                          yaw_rate=follower_speed * u_prev, leader=leader_percept)
        u = law(percept)
        uf[i] = u
        rf[i + 1], xf[i + 1] = step_arc(rf[i], xf[i], follower_speed, u, dt)
        rl[i + 1], xl[i + 1] = step_arc(rl[i], xl[i], leader_speed, ul, dt)
        u_prev = u
    uf[n] = uf[n - 1] if n else 0.0
    return PairTrajectory(t, rl, xl, rf, xf, uf)


@dataclass(frozen=True)
class Trajectory:
    """Sampled trajectory of one vehicle (``T`` samples, including the start)."""

    t: NDArray[np.float64]
    position: NDArray[np.float64]
    heading: NDArray[np.float64]
    curvature: NDArray[np.float64]


def simulate_landmark_law(
    law: SteeringLaw,
    start: Pose2D,
    landmarks: dict[str, tuple[float, float]],
    *,
    speed: float = 1.0,
    duration: float = 30.0,
    dt: float = 0.01,
) -> Trajectory:
    """One vehicle steering with ``law`` on exact percepts of static ``landmarks`` (id -> x, y):
    bearing, time-to-transit, loom and lateral distance (``truth_landmark_percept``)."""
    if not (dt > 0 and duration > 0 and speed > 0):
        raise ValueError(f"dt, duration and speed must be > 0, got {dt!r}, {duration!r}, {speed!r}")
    n = int(round(duration / dt))
    t = np.arange(n + 1) * dt
    r = np.empty((n + 1, 2))
    x = np.empty((n + 1, 2))
    u_out = np.zeros(n + 1)
    r[0], x[0] = (start.x, start.y), heading_from_angle(start.theta)
    u_prev = 0.0
    for i in range(n):
        lms = {k: truth_landmark_percept(k, r[i], x[i], speed, xy) for k, xy in landmarks.items()}
        u = law(Percept(t=float(t[i]), speed=speed, yaw_rate=speed * u_prev, landmarks=lms))
        u_out[i] = u
        r[i + 1], x[i + 1] = step_arc(r[i], x[i], speed, u, dt)
        u_prev = u
    u_out[n] = u_out[n - 1] if n else 0.0
    return Trajectory(t, r, x, u_out)
