"""The switching supervisor on exact percepts, in a small synthetic corridor."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import pytest

from contract.percept import LandmarkPercept, Percept
from controllers.supervisor import Supervisor, SupervisorConfig
from robots.kinematics import heading_from_angle, step_arc
from trials.sim.perception import TruthPerception, VehicleState


@dataclass(frozen=True)
class P:
    law: str
    landmarks: tuple[str, ...]
    side: int


# Pole on the right of travel, tree features b, c, d on the left (the woods, +y).
LANDMARKS = {"pole": (9.0, -1.0), "b": (13.0, 3.5), "c": (19.0, 4.5), "d": (26.0, 4.0)}
PLAN = (P("u_c", ("pole",), -1), P("u_d", ("b", "c"), 1), P("u_d", ("c", "d"), 1))
LEADER_PLAN = (P("u_f", ("leader",), 0),) + PLAN[1:]
CONFIG = SupervisorConfig(circling_radius=2.0, distance_offset=2.0, intersubjective_distance=10.0,
                          following_gain=1.0, safety_radius=0.6, horizon_s=1.5)


def _run(sup: Supervisor, start: tuple[float, float, float], *, leader=None,
         duration: float = 30.0, dt: float = 0.02, speed: float = 1.0):
    truth = TruthPerception(LANDMARKS)
    r, x = np.array(start[:2], float), heading_from_angle(start[2])
    u = 0.0
    path, modes = [r.copy()], []
    for i in range(int(duration / dt)):
        t = i * dt
        me = VehicleState(r, x, speed, speed * u)
        lead = None
        if leader is not None:
            lr, lx = leader(t)
            lead = VehicleState(lr, lx, speed)
        u = sup(truth.percept(t, me, lead))
        modes.append(sup.active)
        r, x = step_arc(r, x, speed, u, dt)
        path.append(r.copy())
        if r[0] > 30.0:
            break
    return np.array(path), modes


def _clearance(path: np.ndarray) -> float:
    return min(float(np.min(np.linalg.norm(path - np.array(xy), axis=1)))
               for xy in LANDMARKS.values())


def test_default_plan_runs_in_order_and_switches_by_nearest_feature(caplog) -> None:
    sup = Supervisor(PLAN, LEADER_PLAN, CONFIG)
    with caplog.at_level("INFO", logger="controllers.supervisor"):
        path, modes = _run(sup, (0.0, 0.0, 0.0), duration=40.0)
    assert [s.to_primitive for s in sup.switches] == ["u_d[b,c]", "u_d[c,d]"]
    assert "pole passed and chord b,c" in sup.switches[0].reason
    assert "d closer than b" in sup.switches[1].reason
    assert len([r for r in caplog.records if "->" in r.getMessage()]) == 2
    # The pole is passed on the vehicle's right: y of the vehicle above the pole at x = 9.
    at_pole = path[np.argmin(np.abs(path[:, 0] - 9.0))]
    assert at_pole[1] > LANDMARKS["pole"][1]
    assert _clearance(path) > 1.0
    assert path[-1, 0] > 30.0


def test_leader_rule_following_then_environment() -> None:
    sup = Supervisor(PLAN, LEADER_PLAN, CONFIG)

    def leader(t: float):  # straight along y = 1, 4 m ahead
        return np.array([4.0 + t, 1.0]), heading_from_angle(0.0)

    path, modes = _run(sup, (0.0, -0.5, 0.4), leader=leader)
    assert modes[0] == "u_f[leader]"
    assert sup.switches[0].t == 0.0 and "leader ahead" in sup.switches[0].reason
    first = sup.switches[1]
    assert first.to_primitive == "u_d[b,c]"
    assert "b closer than leader" in first.reason or "collision course" in first.reason
    # Following aligned the follower with the leader before the switch.
    i_switch = next(i for i, m in enumerate(modes) if m != "u_f[leader]")
    assert i_switch > 100
    assert _clearance(path) > CONFIG.safety_radius


def test_leader_too_far_or_behind_is_ignored() -> None:
    sup = Supervisor(PLAN, LEADER_PLAN, CONFIG)

    def far(t: float):
        return np.array([15.0 + t, 0.0]), heading_from_angle(0.0)

    _, modes = _run(sup, (0.0, 0.0, 0.0), leader=far, duration=1.0)
    assert set(modes) == {"u_c[pole]"}

    def behind(t: float):  # 3 m behind: within the distance, but not ahead (r_x < 0)
        return np.array([-3.0 + t, 0.0]), heading_from_angle(0.0)

    assert 3.0 < CONFIG.intersubjective_distance
    sup = Supervisor(PLAN, LEADER_PLAN, CONFIG)
    _, modes = _run(sup, (0.0, 0.0, 0.0), leader=behind, duration=1.0)
    assert set(modes) == {"u_c[pole]"}


def test_collision_course_switches_to_environment_cues() -> None:
    sup = Supervisor(PLAN, LEADER_PLAN, CONFIG)
    ahead = LandmarkPercept("b", bearing=0.05, time_to_transit=1.0, loom=1.0, lateral=0.05)
    from contract.percept import LeaderPercept
    leader = LeaderPercept(alpha=0.0, r_x=3.0, r_y=0.0, virtual_loom=0.0, bearing=0.0)
    p0 = Percept(t=0.0, speed=1.0, landmarks={}, leader=leader)
    sup(p0)
    assert sup.active == "u_f[leader]"
    sup(Percept(t=0.1, speed=1.0, landmarks={"b": ahead}, leader=leader))
    assert sup.active == "u_d[b,c]" and "collision course with b" in sup.switches[-1].reason


def test_holds_last_command_through_a_dropout() -> None:
    sup = Supervisor(PLAN, (), CONFIG)
    lm = LandmarkPercept("pole", bearing=-0.5, time_to_transit=3.0, loom=1 / 3)
    u1 = sup(Percept(t=0.0, speed=1.0, landmarks={"pole": lm}))
    u2 = sup(Percept(t=0.1, speed=1.0, landmarks={}))
    assert u1 != 0.0 and u2 == u1


def test_bad_plans_are_rejected() -> None:
    with pytest.raises(ValueError, match="plan is empty"):
        Supervisor((), ())
    with pytest.raises(ValueError, match="leader_plan must start with u_f"):
        Supervisor(PLAN, PLAN)
    with pytest.raises(ValueError, match="u_f may only head"):
        Supervisor((P("u_f", ("leader",), 0),))
    with pytest.raises(ValueError, match="SupervisorConfig.safety_radius"):
        SupervisorConfig(safety_radius=-1.0)
    with pytest.raises(ValueError, match="SupervisorConfig.horizon_s"):
        SupervisorConfig(horizon_s=float("nan"))


@pytest.mark.parametrize(("target", "after"), [("next", "u_d[b,c]"), ("feature", "u_c[pole]")])
def test_the_collision_courses_target(target: str, after: str) -> None:
    """A follower whose leader flies straight at the pole (0.2 m off its line): on the
    collision course, "next" takes the leader plan's next primitive, "feature" the pole's own
    (the default plan's u_c[pole]), kept while the leader is still ahead, and the default
    plan after it; either way the follower passes the pole outside the safety radius."""
    sup = Supervisor(PLAN, LEADER_PLAN, SupervisorConfig(
        circling_radius=2.0, distance_offset=2.0, intersubjective_distance=10.0,
        following_gain=1.0, safety_radius=0.6, horizon_s=1.5, collision_target=target))

    def leader(t: float):  # straight along y = -0.8, 3 m ahead
        return np.array([3.0 + t, -0.8]), heading_from_angle(0.0)

    path, modes = _run(sup, (0.0, -0.8, 0.0), leader=leader, duration=25.0)
    hit = next(s for s in sup.switches if "collision course" in s.reason)
    assert (hit.from_primitive, hit.to_primitive) == ("u_f[leader]", after)
    assert "collision course with pole" in hit.reason
    later = [s.to_primitive for s in sup.switches if s.t > hit.t]
    assert "u_f[leader]" not in later  # the leader is ahead all along: no going back
    assert later[-1] == "u_d[c,d]"
    pole = np.array(LANDMARKS["pole"])
    assert np.linalg.norm(path - pole, axis=1).min() > CONFIG.safety_radius


def test_collision_target_must_be_known() -> None:
    with pytest.raises(ValueError, match="collision_target must be one of 'next', 'feature'"):
        SupervisorConfig(collision_target="pole")
