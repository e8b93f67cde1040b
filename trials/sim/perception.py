"""The built-in perceivers (:class:`contract.protocols.Perceiver`), behind the one
:class:`~contract.percept.Percept` interface.

- :class:`TruthPerceiver` (``"truth"``): exact percepts from the 2-D geometry
  (:class:`TruthPerception`, what an ideal sensor would report);
- :class:`VisionPerceiver` (``"vision"``): percepts from camera frames (the loom estimator and
  dead reckoning from the pose the images corrected), the same for trials and for replays;
- :class:`BlindPerceiver` (``"blind"``): the ablation of vision, every landmark dead-reckoned
  from memory and the odometry, no image measured.

Controllers cannot tell them apart.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Mapping
from dataclasses import replace
from functools import partial
from typing import Any

import numpy as np
from numpy.typing import ArrayLike

from contract.percept import LeaderPercept, Percept
from contract.protocols import Observation, VehicleState
from robots.odometry import Odometry
from vision.geometry import truth_landmark_percepts, truth_leader_percept

__all__ = ["BlindPerceiver", "TruthPerception", "TruthPerceiver", "VehicleState",
           "VisionPerceiver", "dead_reckon_unmeasured"]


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
    here (:class:`VisionPerceiver` through its landmarks, :func:`_dead_reckoned`, stamping the
    percept in the same step)."""
    return replace(measured, landmarks=_dead_reckoned(measured, odometry, remembered))


def _dead_reckoned(measured: Percept, odometry: Any, remembered: Mapping[str, ArrayLike]
                   ) -> dict[str, Any]:
    """The landmarks of :func:`dead_reckon_unmeasured`'s percept."""
    lms = dict(measured.landmarks)
    missing = [lid for lid in remembered if (seen := lms.get(lid)) is None or not seen.valid]
    if missing:
        xy = np.array([np.asarray(remembered[lid], float)[:2] for lid in missing])
        heading = (math.cos(odometry.theta), math.sin(odometry.theta))
        predicted = truth_landmark_percepts(missing, (odometry.x, odometry.y), heading,
                                            odometry.v, xy)
        lms.update(predicted)  # truth percepts: support 0
    return lms


class VisionPerceiver:
    """Camera frames and odometry in, percepts out: the loom estimator, and every remembered
    landmark the images did not measure dead-reckoned from the estimator's corrected pose.

    Args:
        intrinsics, mount: the camera (``robots.camera.CameraIntrinsics`` and
            ``CameraMount``, or objects with their fields).
        landmarks: remembered landmarks ``id -> (x, y, radius)`` in world m.
        leader: the leader's appearance (``vision.leader.LeaderAppearance``), None for none.
        config: the estimator's settings (``None``: defaults).
        dead_reckon: fill in the unmeasured landmarks (``support = 0``), as trials do; False
            keeps the estimator's percepts as they are.
    """

    def __init__(self, intrinsics: Any, mount: Any,
                 landmarks: Mapping[str, tuple[float, float, float]] | None = None, *,
                 leader: Any = None, config: Any = None, dead_reckon: bool = True) -> None:
        from vision.estimator import LoomEstimator

        self.landmarks = dict(landmarks or {})
        self._remembered = {k: (v[0], v[1]) for k, v in self.landmarks.items()}
        self.estimator = LoomEstimator(intrinsics, mount, landmarks=self.landmarks or None,
                                       leader=leader, config=config)
        self.dead_reckon = dead_reckon

    uses_camera = True

    @classmethod
    def build(cls, intrinsics: Any, mount: Any,
              landmarks: Mapping[str, tuple[float, float, float]] | None = None,
              leader_spec: Any = None, config: Any = None) -> VisionPerceiver:
        """The vision perceiver of a camera, for trials and replays alike: the leader's
        appearance comes from its ``robots.urdf.RoverSpec`` (``None``: no leader)."""
        appearance = None
        if leader_spec is not None:
            from vision.leader import LeaderAppearance

            appearance = LeaderAppearance.from_rover_spec(leader_spec)
        return cls(intrinsics, mount, landmarks, leader=appearance, config=config)

    @property
    def last(self) -> Any:
        """The estimator's details of the last frame (``vision.estimator.VisionFrame``)."""
        return self.estimator.last

    def __call__(self, frame: Any, odometry: Odometry, t: float | None = None) -> Percept:
        """The percept of one frame (an image or ``robots.camera.Frame``) with its odometry
        reading; ``t`` (default: the odometry's) stamps it."""
        measured = self.estimator.update(frame, odometry)
        stamp = odometry.t if t is None else t
        if not self.dead_reckon:
            return replace(measured, t=stamp)
        pose = self.estimator.pose_estimate  # the odometry pose as the images corrected it
        # dead_reckon_unmeasured(measured, pose, ...) stamped, in one Percept
        return replace(measured, landmarks=_dead_reckoned(measured, pose, self._remembered),
                       t=stamp)

    def perceive(self, observation: Observation) -> Percept:
        """The :class:`~contract.protocols.Perceiver` form: the observation's frame and
        odometry, stamped with its time."""
        return self(observation.frame, observation.odometry, observation.t)

    def overlay(self, rgb: np.ndarray) -> np.ndarray:
        """The vision debug overlay of the last frame (:func:`vision.overlay.draw_overlay`)."""
        return self.overlay_later(rgb)()

    def overlay_later(self, rgb: np.ndarray) -> Callable[[], np.ndarray]:
        """The overlay of the last frame, to draw later: bound to that frame's result (each
        frame's result is a new object), so it may be drawn after the next frame."""
        from vision.overlay import draw_overlay

        return partial(draw_overlay, rgb, self.estimator.last, self.estimator.view)


class TruthPerceiver:
    """Exact percepts of the remembered landmarks (id -> (x, y) in m) and of the vehicle
    followed, from the observation's true states (the ideal sensor); with ``regions`` (a
    :class:`trials.sim.region_truth.RegionTruth`) also the exact region time-to-transit."""

    uses_camera = False

    def __init__(self, landmarks: Mapping[str, ArrayLike], regions: Any = None) -> None:
        self.truth = TruthPerception(landmarks)
        self.regions = regions

    def perceive(self, observation: Observation) -> Percept:
        percept = self.truth.percept(observation.t, observation.me, observation.leader)
        if self.regions is None:
            return percept
        me = observation.me
        return replace(percept, regions=self.regions.regions(me.position, me.heading, me.speed))


class BlindPerceiver:
    """Memory and odometry only: every remembered landmark (id -> (x, y) in m) dead-reckoned
    from the odometry pose, no image measured, no leader perceived (the ablation of vision)."""

    uses_camera = False

    def __init__(self, landmarks: Mapping[str, ArrayLike]) -> None:
        self.remembered = dict(landmarks)

    def perceive(self, observation: Observation) -> Percept:
        odo = observation.odometry
        empty = Percept(t=observation.t, speed=odo.v, yaw_rate=odo.omega)
        return dead_reckon_unmeasured(empty, odo, self.remembered)
