"""``trials.sim.task.in_view`` on hand-placed landmarks: the τ window and a turned camera.

A landmark 2 s ahead at 1 m/s (2 m ahead) and 2 m to the left is 45 degrees left of the body
axis. With a 30 degree half field of view it is out of view ahead, in view of a camera turned
40 degrees left (5 degrees off its axis), and far out of view of one turned 40 degrees right.
"""

from __future__ import annotations

import math

from contract.percept import LandmarkPercept
from trials.sim.task import in_view

HALF = math.radians(30.0)


def _left(tau: float = 2.0) -> LandmarkPercept:
    return LandmarkPercept("b", bearing=math.atan2(2.0, 2.0), time_to_transit=tau,
                           loom=1.0 / tau, lateral=2.0)


def test_a_turned_camera_sees_to_the_side_it_is_turned() -> None:
    assert not in_view(_left(), 1.0, HALF)
    assert in_view(_left(), 1.0, HALF, camera_yaw=math.radians(40.0))
    assert not in_view(_left(), 1.0, HALF, camera_yaw=math.radians(-40.0))


def test_a_camera_offset_changes_the_bearing_it_sees() -> None:
    """From a camera 1 m left of the body centre the landmark is atan(1/2) = 26.6 degrees
    left: inside the 30 degree half field of view."""
    assert in_view(_left(), 1.0, HALF, camera_offset=(0.0, 1.0))
    assert not in_view(_left(), 1.0, HALF, camera_offset=(0.0, -1.0))


def test_only_landmarks_in_the_tau_window_are_in_view() -> None:
    ahead = LandmarkPercept("c", bearing=0.0, time_to_transit=1.0, loom=1.0, lateral=0.0)
    assert in_view(ahead, 1.0, HALF)
    for tau in (0.2, 6.0, -1.0):
        assert not in_view(LandmarkPercept("c", 0.0, tau, 1.0 / tau, 0.0), 1.0, HALF)
