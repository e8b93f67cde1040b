"""The wood-edge collision rule (``CorridorTask.woods_contact``) on a stand-in geometry: a
rover touches the woods when its footprint circle reaches the edge, i.e. its centre is closer
to the edge than its footprint radius (or it stands in the woods)."""

from __future__ import annotations

from types import SimpleNamespace

import numpy as np
import pytest

from trials.sim.task import CorridorTask
from worlds.loader import load_world

R = 0.2  # the footprint radius of the stand-in rover (m)


class _Edge:
    """A geometry whose wood edge is ``distance`` m from every point."""

    wood_edge = object()

    def __init__(self, distance: float, inside: bool = False) -> None:
        self.distance, self.inside = distance, inside

    def in_woods(self, xy):
        return np.array([self.inside])

    def distance_to_wood_edge(self, xy):
        return np.array([self.distance])


def _rover():
    pose = SimpleNamespace(position=np.array([1.0, 2.0]))
    return SimpleNamespace(true_pose=lambda: pose, spec=SimpleNamespace(footprint_radius=R))


@pytest.mark.parametrize(("distance", "inside", "touches"),
                         [(0.6 * R, False, True), (0.99 * R, False, True),
                          (1.01 * R, False, False), (5.0, True, True)])
def test_the_footprint_touches_the_woods_within_its_radius(distance, inside, touches) -> None:
    task = CorridorTask(load_world("bamberger-corridor"), geometry=_Edge(distance, inside))
    assert task.woods_contact(_rover()) is touches


def test_an_obstacle_body_is_named_before_the_woods() -> None:
    """Two vehicles: the first touches the woods, the second a tree body. The documented
    order is bodies first (for every vehicle), then the wood edge."""
    task = CorridorTask(load_world("bamberger-corridor"), geometry=_Edge(0.5 * R))
    first, second = SimpleNamespace(rover=_rover()), SimpleNamespace(rover=_rover())
    sim = SimpleNamespace(contact=lambda rover: "tree_3" if rover is second.rover else None)
    assert task.collision(sim, [first, second]) == "tree_3"
    clear = SimpleNamespace(contact=lambda rover: None)
    assert task.collision(clear, [first, second]) == "woods"
    far = CorridorTask(load_world("bamberger-corridor"), geometry=_Edge(2.0 * R))
    assert far.collision(clear, [first, second]) is None
