"""A trial ends when every vehicle has done its plan (``trials.sim.task.plan_finish``), past the
goal line that closes the analysed range: the finish line, its place in every world, and the
outcomes of vehicles driven across the goal and finish lines (stub rovers, no physics)."""

from __future__ import annotations

import math
from types import SimpleNamespace

import pytest

from robots.odometry import Pose2D
from trials.sim.task import CorridorTask, plan_finish
from worlds.loader import load_world


def _furthest_plan_feature_x(world) -> float:
    ids = {i for p in (*world.plan, *world.leader_plan) for i in p.landmarks if i != "leader"}
    return max(world.landmark(i).position[0] for i in ids)


@pytest.mark.parametrize("name", ["bamberger-corridor", "bamberger-corridor-mirrored",
                                  "bamberger-corridor-both-sides"])
def test_the_finish_line_runs_through_the_last_plan_feature_parallel_to_the_goal(name) -> None:
    world = load_world(name)
    finish = plan_finish(world)
    assert finish is not None
    (gx0, gy0), (gx1, gy1) = world.goal.line
    (fx0, fy0), (fx1, fy1) = finish.line
    x_last = _furthest_plan_feature_x(world)
    assert x_last > gx0  # the goal line (x = 12 m) comes before the plan's last feature
    assert (fx0, fx1) == pytest.approx((x_last, x_last)) and (fy0, fy1) == (gy0, gy1)
    assert world.bounds.contains((x_last, 0.0))
    # At another scale the finish line scales with the world.
    half = plan_finish(load_world(name, scale=0.5))
    assert half is not None and half.line[0][0] == pytest.approx(x_last / 2)


@pytest.mark.parametrize("name", ["test-corridor", "open-field-pole"])
def test_no_finish_line_when_every_plan_feature_is_before_the_goal(name) -> None:
    world = load_world(name)
    assert _furthest_plan_feature_x(world) < world.goal.line[0][0]
    assert plan_finish(world) is None


class _Rover:
    spec = SimpleNamespace(footprint_radius=0.1)

    def __init__(self) -> None:
        self.pose = Pose2D(0.0, 0.0, 0.0)

    def true_pose(self) -> Pose2D:
        return self.pose


def _vehicle() -> SimpleNamespace:
    return SimpleNamespace(rover=_Rover(), arrived=False, finished=False, prev_xy=None)


def _drive(task: CorridorTask, vehicles, xs_per_vehicle):
    """Outcomes tick by tick, each vehicle moved along y = 0 to the given x."""
    sim = SimpleNamespace(contact=lambda rover: None)
    out = []
    for xs in zip(*xs_per_vehicle, strict=True):
        for v, x in zip(vehicles, xs, strict=True):
            v.rover.pose = Pose2D(float(x), v.rover.pose.y, 0.0)
        out.append(task.outcome(sim, vehicles)[0])
    return out


def test_the_trial_goes_on_past_the_goal_line_until_every_vehicle_has_finished() -> None:
    world = load_world("bamberger-corridor")
    task = CorridorTask(world)
    goal_x, finish_x = world.goal.line[0][0], task.finish.line[0][0]
    lead, follow = _vehicle(), _vehicle()
    xs_lead = [10.0, goal_x + 0.1, finish_x + 0.1, finish_x + 2.0, finish_x + 2.1]
    xs_follow = [8.0, 9.0, goal_x + 0.1, finish_x - 0.1, finish_x + 0.1]
    outcomes = _drive(task, [lead, follow], [xs_lead, xs_follow])
    assert outcomes == [None, None, None, None, "goal"]
    # The leader past the bounds (x_max 18 m) after it finished is not out of bounds.
    assert not world.bounds.contains((finish_x + 2.0, 0.0))
    assert lead.arrived and lead.finished and follow.finished


def test_leaving_the_bounds_between_the_goal_and_the_finish_ends_the_trial() -> None:
    world = load_world("bamberger-corridor")
    task = CorridorTask(world)
    goal_x = world.goal.line[0][0]
    v = _vehicle()
    sim = SimpleNamespace(contact=lambda rover: None)
    ys = [0.0, 0.0, world.bounds.y_min - 0.5]
    xs = [goal_x - 0.1, goal_x + 0.1, goal_x + 0.3]
    got = []
    for x, y in zip(xs, ys, strict=True):
        v.rover.pose = Pose2D(x, y, -math.pi / 2)
        got.append(task.outcome(sim, [v])[0])
    assert got == [None, None, "out_of_bounds"] and v.arrived and not v.finished
