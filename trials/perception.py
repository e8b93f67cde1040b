"""Perception providers behind the one :class:`~controllers.percept.Percept` interface.

:class:`TruthPerception` computes percepts from the 2-D geometry (what an ideal sensor would
report); the vision provider computes them from camera frames. Controllers cannot tell them
apart.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass, replace
from typing import Any

import numpy as np
from numpy.typing import ArrayLike

from controllers.percept import LeaderPercept, Percept
from vision.geometry import truth_landmark_percepts, truth_leader_percept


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
        self._ids = list(self.landmarks)
        self._xy = np.array([self.landmarks[k] for k in self._ids], float).reshape(-1, 2)

    def leader_percept(self, me: VehicleState, leader: VehicleState) -> LeaderPercept:
        """The exact leader percept of ``leader`` seen from ``me``."""
        return truth_leader_percept(me.position, me.heading, me.speed, leader.position,
                                    leader.heading, leader.speed, yaw_rate_f=me.yaw_rate)

    def percept(self, t: float, me: VehicleState, leader: VehicleState | None = None) -> Percept:
        """The percept of vehicle ``me`` at time ``t`` (with the given leader, if any)."""
        lms = truth_landmark_percepts(self._ids, me.position, me.heading, me.speed, self._xy)
        lp = None if leader is None else self.leader_percept(me, leader)
        return Percept(t=t, speed=me.speed, yaw_rate=me.yaw_rate, landmarks=lms, leader=lp)


def dead_reckon_unmeasured(measured: Percept, odometry: Any,
                           remembered: Mapping[str, ArrayLike]) -> Percept:
    """``measured`` with every remembered landmark (id -> world (x, y)) that the images did not
    measure (missing or invalid: out of view, occluded, too few tracks, gated) replaced by its
    percept dead-reckoned from the remembered position and a pose (``odometry.x, .y, .theta,
    .v``): the estimator's :attr:`~vision.estimator.LoomEstimator.pose_estimate` (the odometry
    as the images corrected it) for vision, the raw odometry for the blind ablation. Those
    have ``support = 0``. The vision perception of trials and of replays both go through
    here."""
    lms = dict(measured.landmarks)
    missing = [lid for lid in remembered if (seen := lms.get(lid)) is None or not seen.valid]
    if missing:
        xy = np.array([np.asarray(remembered[lid], float)[:2] for lid in missing])
        heading = (math.cos(odometry.theta), math.sin(odometry.theta))
        predicted = truth_landmark_percepts(missing, (odometry.x, odometry.y), heading,
                                            odometry.v, xy)
        lms.update({lid: replace(lm, support=0) for lid, lm in predicted.items()})
    return replace(measured, landmarks=lms)
