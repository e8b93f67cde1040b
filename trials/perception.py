"""Perception providers behind the one :class:`~controllers.percept.Percept` interface.

:class:`TruthPerception` computes percepts from the 2-D geometry (what an ideal sensor would
report); the vision provider computes them from camera frames. Controllers cannot tell them
apart.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike

from controllers.percept import LeaderPercept, Percept
from vision.geometry import truth_landmark_percept, truth_leader_percept


@dataclass(frozen=True)
class VehicleState:
    """True planar state of a vehicle: position (m), unit heading, speed (m/s), yaw rate."""

    position: np.ndarray
    heading: np.ndarray
    speed: float
    yaw_rate: float = 0.0


class TruthPerception:
    """Exact percepts of remembered landmarks (id -> (x, y) in m) and of a leader."""

    def __init__(self, landmarks: Mapping[str, ArrayLike]) -> None:
        self.landmarks = {k: np.asarray(v, float).reshape(2) for k, v in landmarks.items()}

    def leader_percept(self, me: VehicleState, leader: VehicleState) -> LeaderPercept:
        """The exact leader percept of ``leader`` seen from ``me``."""
        return truth_leader_percept(me.position, me.heading, me.speed, leader.position,
                                    leader.heading, leader.speed, yaw_rate_f=me.yaw_rate)

    def percept(self, t: float, me: VehicleState, leader: VehicleState | None = None) -> Percept:
        """The percept of vehicle ``me`` at time ``t`` (with the given leader, if any)."""
        lms = {k: truth_landmark_percept(k, me.position, me.heading, me.speed, xy)
               for k, xy in self.landmarks.items()}
        lp = None if leader is None else self.leader_percept(me, leader)
        return Percept(t=t, speed=me.speed, yaw_rate=me.yaw_rate, landmarks=lms, leader=lp)
