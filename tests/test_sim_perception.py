"""The built-in perceivers (trials.sim.perception) against the closed-form landmark geometry:
``a`` ahead and ``c`` to the left in the body frame, ``bearing = atan2(c, a)``, ``tau = a / v``
(docs/math.md); which landmarks are dead-reckoned and from which pose; how percepts are stamped
and what speed and yaw rate they carry."""

from __future__ import annotations

import math
from types import SimpleNamespace

import numpy as np
import pytest

from contract.percept import LandmarkPercept, Percept
from contract.protocols import Observation, VehicleState
from trials.sim.perception import (
    BlindPerceiver,
    TruthPerceiver,
    VisionPerceiver,
    dead_reckon_unmeasured,
)
from vision.geometry import truth_leader_percept

REMEMBERED = {"a": (6.0, 0.5), "b": (9.0, 1.6), "c": (12.0, -1.4)}


def _hand(lm_xy, x: float, y: float, theta: float, v: float) -> tuple[float, float, float]:
    """(bearing, tau, lateral) of a landmark at ``lm_xy`` seen from pose (x, y, theta) at v."""
    dx, dy = lm_xy[0] - x, lm_xy[1] - y
    a = dx * math.cos(theta) + dy * math.sin(theta)
    c = -dx * math.sin(theta) + dy * math.cos(theta)
    return math.atan2(c, a), a / v, c


def _check(p: LandmarkPercept, lm_xy, pose) -> None:
    bearing, tau, lateral = _hand(lm_xy, *pose)
    assert p.bearing == pytest.approx(bearing, abs=1e-12)
    assert p.time_to_transit == pytest.approx(tau, rel=1e-12)
    assert p.lateral == pytest.approx(lateral, abs=1e-12)
    assert p.support == 0 and p.valid


def test_only_the_missing_and_invalid_landmarks_are_dead_reckoned() -> None:
    """A valid measured landmark stays as measured; an invalid one and one not measured get
    the closed-form percept from the odometry pose."""
    odo = SimpleNamespace(x=1.0, y=0.3, theta=0.2, v=0.8)
    seen = LandmarkPercept("a", 0.1, 3.0, 0.3, 0.4, support=12)
    bad = LandmarkPercept("b", 0.2, 2.0, 0.5, 0.4, valid=False, reason="gated", support=3)
    out = dead_reckon_unmeasured(Percept(t=2.0, speed=0.8, landmarks={"a": seen, "b": bad}),
                                 odo, REMEMBERED)
    assert out.landmarks["a"] == seen
    for lid in ("b", "c"):
        _check(out.landmarks[lid], REMEMBERED[lid], (odo.x, odo.y, odo.theta, odo.v))
    assert out.t == 2.0


class _Estimator:
    """Stands in for the loom estimator: measures nothing, and its corrected pose is not the
    odometry (as after the images corrected a drift)."""

    def __init__(self, pose: SimpleNamespace) -> None:
        self.pose_estimate = pose
        self.last = None

    def update(self, frame, odometry) -> Percept:
        return Percept(t=-1.0, speed=odometry.v, yaw_rate=odometry.omega)


def _vision(dead_reckon: bool = True) -> VisionPerceiver:
    from robots.camera_model import CameraIntrinsics, CameraMount

    intr = CameraIntrinsics(320, 240, 160.0, 160.0, 159.5, 119.5)
    lms = {k: (x, y, 0.1) for k, (x, y) in REMEMBERED.items()}
    perceiver = VisionPerceiver(intr, CameraMount.forward(), lms)
    perceiver.dead_reckon = dead_reckon
    perceiver.estimator = _Estimator(SimpleNamespace(x=1.5, y=-0.4, theta=-0.15, v=0.9))
    return perceiver


def test_vision_dead_reckons_from_the_corrected_pose_and_stamps_the_percept() -> None:
    """The unmeasured landmarks come from the estimator's corrected pose, not the raw odometry;
    the percept carries the given time (the odometry's when none is given)."""
    perceiver = _vision()
    odo = SimpleNamespace(t=3.0, x=1.0, y=0.0, theta=0.0, v=1.0, omega=0.05)
    pose = perceiver.estimator.pose_estimate
    out = perceiver(np.zeros((240, 320, 3), np.uint8), odo, t=7.5)
    assert out.t == 7.5
    for lid, xy in REMEMBERED.items():
        _check(out.landmarks[lid], xy, (pose.x, pose.y, pose.theta, pose.v))
    assert perceiver(np.zeros((240, 320, 3), np.uint8), odo).t == 3.0


def test_vision_without_dead_reckoning_keeps_the_measured_percept() -> None:
    perceiver = _vision(dead_reckon=False)
    odo = SimpleNamespace(t=3.0, x=1.0, y=0.0, theta=0.0, v=1.0, omega=0.05)
    out = perceiver(np.zeros((240, 320, 3), np.uint8), odo, t=7.5)
    assert out.t == 7.5 and out.landmarks == {}


def _state(x: float, y: float, theta: float, v: float, w: float) -> VehicleState:
    return VehicleState(np.array([x, y]), np.array([math.cos(theta), math.sin(theta)]), v, w)


def test_truth_percepts_carry_the_true_speed_yaw_rate_and_leader() -> None:
    """Landmarks in closed form from the true state; speed and yaw rate are the true ones; the
    leader percept accounts for the follower's own turning."""
    me, lead = _state(1.0, 0.2, 0.1, 0.7, 0.3), _state(3.0, 0.9, -0.2, 0.5, 0.0)
    obs = Observation(t=4.0, odometry=None, frame=None, me=me, leader=lead)
    p = TruthPerceiver(REMEMBERED).perceive(obs)
    assert (p.t, p.speed, p.yaw_rate) == (4.0, 0.7, 0.3)
    for lid, xy in REMEMBERED.items():
        _check(p.landmarks[lid], xy, (1.0, 0.2, 0.1, 0.7))
    want = truth_leader_percept(me.position, me.heading, me.speed, lead.position,
                                lead.heading, lead.speed, yaw_rate_f=me.yaw_rate)
    still = truth_leader_percept(me.position, me.heading, me.speed, lead.position,
                                 lead.heading, lead.speed)
    assert want != still  # the yaw rate matters here
    assert p.leader == want


def test_blind_percepts_are_the_odometrys_alone() -> None:
    """Every landmark from the odometry pose in closed form, the odometry's speed and yaw rate,
    no leader -- whatever the true state says."""
    odo = SimpleNamespace(t=4.0, x=2.0, y=-0.3, theta=0.25, v=0.6, omega=-0.2)
    obs = Observation(t=4.0, odometry=odo, frame=None, me=_state(0.0, 0.0, 0.0, 1.0, 0.0),
                      leader=_state(3.0, 0.0, 0.0, 1.0, 0.0))
    p = BlindPerceiver(REMEMBERED).perceive(obs)
    assert (p.t, p.speed, p.yaw_rate, p.leader) == (4.0, 0.6, -0.2, None)
    for lid, xy in REMEMBERED.items():
        _check(p.landmarks[lid], xy, (odo.x, odo.y, odo.theta, odo.v))
