"""Kinematic leader-follower simulation with ground-truth percepts.

A leader flies with a given curvature (straight by default); a follower steers with any
:class:`~controllers.laws.SteeringLaw` fed by the exact :class:`~contract.percept.Percept`
of the leader (``vision.geometry.truth_leader_percept``). Both move on exact arcs
(``robots.kinematics.step_arc``). Used by the demo, the pursuit-law tests and the analysis.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from contract.percept import Percept
from controllers.laws import SteeringLaw
from robots.kinematics import heading_from_angle, step_arc
from robots.odometry import Pose2D
from vision.geometry import truth_landmark_percepts, truth_leader_percept


@dataclass(frozen=True)
class PairTrajectory:
    """Sampled trajectories of a leader-follower pair (``T`` samples, including the start)."""

    t: NDArray[np.float64]
    leader_position: NDArray[np.float64]
    leader_heading: NDArray[np.float64]
    follower_position: NDArray[np.float64]
    follower_heading: NDArray[np.float64]
    follower_curvature: NDArray[np.float64]


def _time_grid(duration: float, dt: float) -> NDArray[np.float64]:
    if not (dt > 0 and duration > 0):
        raise ValueError(f"dt and duration must be > 0, got dt={dt!r}, duration={duration!r}")
    return np.arange(int(round(duration / dt)) + 1) * dt


def _closed_loop(law: SteeringLaw, start: Pose2D, speed: float, t: NDArray[np.float64],
                 percept_at: Callable[[int, np.ndarray, np.ndarray, float], Percept]
                 ) -> tuple[NDArray[np.float64], NDArray[np.float64], NDArray[np.float64]]:
    """Positions, headings and curvatures of a vehicle steering with ``law`` at ``speed``;
    ``percept_at(i, r, x, yaw_rate)`` gives the percept at sample ``i``. The command is held over
    each step (the last sample repeats the last command)."""
    n = t.size - 1
    r, x, u_out = np.empty((n + 1, 2)), np.empty((n + 1, 2)), np.zeros(n + 1)
    r[0], x[0] = (start.x, start.y), heading_from_angle(start.theta)
    u_prev = 0.0
    for i in range(n):
        u = law(percept_at(i, r[i], x[i], speed * u_prev))
        u_out[i] = u
        r[i + 1], x[i + 1] = step_arc(r[i], x[i], speed, u, t[i + 1] - t[i])
        u_prev = u
    u_out[n] = u_out[n - 1] if n else 0.0
    return r, x, u_out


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
    t = _time_grid(duration, dt)
    if follower_speed < 0 or leader_speed < 0:
        raise ValueError("speeds must be >= 0")
    curvature = leader_curvature if callable(leader_curvature) else (lambda _t: leader_curvature)
    rl, xl = np.empty((t.size, 2)), np.empty((t.size, 2))
    rl[0], xl[0] = (leader.x, leader.y), heading_from_angle(leader.theta)
    for i in range(t.size - 1):  # the leader does not react to the follower
        rl[i + 1], xl[i + 1] = step_arc(rl[i], xl[i], leader_speed, float(curvature(t[i])), dt)

    def percept_at(i: int, r: np.ndarray, x: np.ndarray, yaw_rate: float) -> Percept:
        lead = truth_leader_percept(r, x, follower_speed, rl[i], xl[i], leader_speed,
                                    yaw_rate_f=yaw_rate)
        return Percept(t=float(t[i]), speed=follower_speed, yaw_rate=yaw_rate, leader=lead)

    rf, xf, uf = _closed_loop(law, follower, follower_speed, t, percept_at)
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
    bearing, time-to-transit, loom and lateral distance (``truth_landmark_percepts``)."""
    t = _time_grid(duration, dt)
    if not speed > 0:
        raise ValueError(f"speed must be > 0, got {speed!r}")
    ids = list(landmarks)
    xy = np.array([landmarks[k] for k in ids], float).reshape(-1, 2)

    def percept_at(i: int, r: np.ndarray, x: np.ndarray, yaw_rate: float) -> Percept:
        lms = truth_landmark_percepts(ids, r, x, speed, xy)
        return Percept(t=float(t[i]), speed=speed, yaw_rate=yaw_rate, landmarks=lms)

    r, x, u = _closed_loop(law, start, speed, t, percept_at)
    return Trajectory(t, r, x, u)
