"""The tau-balancing controller (controllers.tau_balancing) on synthetic percepts: a unicycle
between two parallel walls whose bands' time-to-transit is ray-cast here, independently of the
vision and of the controller."""

from __future__ import annotations

import math
from types import SimpleNamespace

import numpy as np
import pytest
from scipy.stats import trim_mean

from contract.percept import REGION_NAMES, Percept, RegionTau
from controllers.tau_balancing import (
    BALANCING,
    HOLD,
    TURN_LEFT,
    TURN_RIGHT,
    TauBalancing,
    TauBalancingConfig,
)
from robots.kinematics import heading_from_angle, step_arc

F_PX, CX = 160.0, 159.5  # 320 px wide, 90° horizontal field of view
EDGES = (0.0, 3 / 12, 5 / 12, 7 / 12, 9 / 12, 1.0)


def band_taus(y: float, theta: float, v: float = 1.0, half_width: float = 0.75,
              end_x: float | None = None, x: float = 0.0) -> dict[str, float]:
    """The trimmed mean τ of wall points seen in each band, from a vehicle at (x, y, θ)."""
    out = {}
    for k, name in enumerate(REGION_NAMES):
        cols = np.linspace(EDGES[k] * 320, EDGES[k + 1] * 320, 40, endpoint=False)
        eta = np.arctan((CX - cols) / F_PX)
        d = np.stack([np.cos(theta + eta), np.sin(theta + eta)], axis=1)
        with np.errstate(divide="ignore", invalid="ignore"):
            t = np.where(d[:, 1] > 0, (half_width - y) / d[:, 1], (-half_width - y) / d[:, 1])
            if end_x is not None:
                t_end = np.where(d[:, 0] > 0, (end_x - x) / d[:, 0], np.inf)
                t = np.minimum(t, t_end)
        tau = np.clip(t * np.cos(eta) / v, 0.0, 30.0)
        out[name] = float(trim_mean(tau, 0.15))
    return out


def percept(t: float, taus: dict[str, float], invalid: tuple[str, ...] = ()) -> Percept:
    regions = {n: RegionTau(n, 0.0 if n in invalid else v, n not in invalid, 0 if n in invalid
                            else 20, "no features" if n in invalid else "")
               for n, v in taus.items()}
    return Percept(t=t, speed=1.0, regions=regions)


def drive(ctrl: TauBalancing, y0: float, th0: float, dist: float, v: float = 1.0,
          end_x: float | None = None, **kw) -> np.ndarray:
    pos, head = np.array([0.0, y0]), heading_from_angle(th0)
    path = []
    dt = 1 / 30
    for k in range(int(dist / v / dt)):
        th = math.atan2(head[1], head[0])
        u = ctrl(percept(k * dt, band_taus(pos[1], th, v, end_x=end_x, x=pos[0]), **kw))
        pos, head = step_arc(pos, head, v, u, dt)
        path.append((pos[0], pos[1], math.atan2(head[1], head[0])))
    return np.array(path)


def test_balancing_centres_the_vehicle_between_the_walls() -> None:
    path = drive(TauBalancing(), 0.4, 0.2, 12.0)
    assert np.abs(path[:, 1]).max() < 0.75 - 0.15  # never within 15 cm of a wall
    tail = path[-90:]
    assert np.abs(tail[:, 1]).max() < 0.05 and np.abs(tail[:, 2]).max() < 0.03


def test_a_nearer_left_wall_or_a_heading_toward_it_turns_right() -> None:
    ctrl = TauBalancing()
    assert ctrl(percept(0.0, band_taus(0.3, 0.0))) < 0  # nearer the left wall
    assert TauBalancing()(percept(0.0, band_taus(0.0, 0.2))) < 0  # heading toward it
    assert TauBalancing()(percept(0.0, band_taus(-0.3, -0.1))) > 0
    assert ctrl.active == BALANCING


def test_centre_tau_below_the_threshold_turns_toward_the_open_side_and_holds_it() -> None:
    cfg = TauBalancingConfig()
    ctrl = TauBalancing(cfg)
    near = {"extreme_left": 4.0, "left": 3.0, "centre": cfg.turn_tau_s - 0.5, "right": 2.0,
            "extreme_right": 1.0}
    for k in range(cfg.turn_ticks - 1):  # one noisy frame does not turn
        ctrl(percept(k * 0.03, near))
        assert ctrl.active == BALANCING
    u = ctrl(percept(0.09, near))
    assert ctrl.active == TURN_LEFT and u == cfg.turn_curvature
    # the ticks must be consecutive: near, near, one far frame, near does not turn
    broken = TauBalancing(cfg)
    for k, centre in enumerate([near["centre"]] * (cfg.turn_ticks - 1)
                               + [cfg.release_tau_s + 1.0, near["centre"]]):
        broken(percept(k * 0.03, dict(near, centre=centre)))
    assert broken.active == BALANCING and not broken.switches
    # the sides swap but the centre is still near: the turn keeps its side
    swapped = dict(near, extreme_left=1.0, left=2.0, right=3.0, extreme_right=4.0,
                   centre=cfg.release_tau_s - 0.1)
    ctrl(percept(0.1, swapped))
    assert ctrl.active == TURN_LEFT
    ctrl(percept(0.2, dict(swapped, centre=cfg.release_tau_s + 1)))
    assert ctrl.active == BALANCING
    assert [s.to_primitive for s in ctrl.switches] == [TURN_LEFT, BALANCING]
    # an invalid extreme band falls back on its middle band; a side with neither is open
    once = TauBalancingConfig(turn_ticks=1)
    right = TauBalancing(once)
    right(percept(0.0, dict(near, left=0.5), invalid=("extreme_left",)))
    assert right.active == TURN_RIGHT
    opened = TauBalancing(once)
    opened(percept(0.0, near, invalid=("extreme_right", "right")))
    assert opened.active == TURN_RIGHT


def test_a_turn_soon_after_another_keeps_its_side() -> None:
    """Close to a corner's walls the bands drop out and come back; a turn that ended a moment
    ago and starts again keeps its side, even when the other side's bands are lost (which on
    their own would count as open)."""
    cfg = TauBalancingConfig(turn_ticks=1)
    near = {"extreme_left": 4.0, "left": 3.0, "centre": cfg.turn_tau_s - 0.5, "right": 2.0,
            "extreme_right": 1.0}
    lost_right = ("right", "extreme_right")
    far = dict(near, centre=cfg.release_tau_s + 1.0)

    def corner(gap_s: float) -> str:
        ctrl = TauBalancing(cfg)
        ctrl(percept(0.0, near))  # left: the larger tau
        assert ctrl.active == TURN_LEFT
        ctrl(percept(0.03, near, invalid=("centre",)))  # nothing near ahead: the turn ends
        assert ctrl.active != TURN_LEFT
        ctrl(percept(gap_s, near, invalid=lost_right))  # gap_s after the turn's last tick
        return ctrl.active

    assert TauBalancing(cfg)(percept(0.0, near, invalid=lost_right)) < 0  # alone: right
    assert corner(cfg.turn_memory_s - 0.05) == TURN_LEFT
    assert corner(cfg.turn_memory_s) == TURN_LEFT  # "within" the memory: its end included
    assert corner(cfg.turn_memory_s + 0.05) == TURN_RIGHT
    # Balancing in between does not change that; the memory counts from the turn's last tick.
    ctrl = TauBalancing(cfg)
    ctrl(percept(0.0, near))
    ctrl(percept(0.5, near))
    ctrl(percept(0.6, far))
    assert ctrl.active == BALANCING
    ctrl(percept(0.5 + cfg.turn_memory_s - 0.05, near, invalid=lost_right))
    assert ctrl.active == TURN_LEFT
    with pytest.raises(ValueError, match="turn_memory_s"):
        TauBalancingConfig(turn_memory_s=-1.0)


def test_an_end_wall_ahead_with_an_open_side_is_turned_away_from() -> None:
    ctrl = TauBalancing(TauBalancingConfig(turn_ticks=1))
    taus = band_taus(0.0, 0.0, end_x=1.2)
    taus["extreme_left"] = 30.0  # the corridor opens to the left
    assert ctrl(percept(0.0, taus)) > 0 and ctrl.active == TURN_LEFT


def test_invalid_bands_use_the_valid_pair_then_hold_then_go_straight() -> None:
    cfg = TauBalancingConfig()
    taus = band_taus(0.3, 0.0)
    only_extreme = TauBalancing(cfg)
    u = only_extreme(percept(0.0, taus, invalid=("left",)))
    assert u == pytest.approx(cfg.k_e * (taus["extreme_left"] - taus["extreme_right"]))
    ctrl = TauBalancing(cfg)
    u0 = ctrl(percept(0.0, taus))
    none = tuple(REGION_NAMES)
    assert ctrl(percept(cfg.hold_s / 2, taus, invalid=none)) == u0 and ctrl.active == HOLD
    assert ctrl(percept(cfg.hold_s * 2, taus, invalid=none)) == 0.0
    assert TauBalancing(cfg)(Percept(t=0.0, speed=1.0)) == 0.0  # no regions at all


def test_config_checks_and_scaling() -> None:
    with pytest.raises(ValueError, match="release_tau_s"):
        TauBalancingConfig(turn_tau_s=3.0, release_tau_s=2.0)
    with pytest.raises(ValueError, match="k_m"):
        TauBalancingConfig(k_m=-1.0)
    half = TauBalancingConfig().at_scale(2.0)
    assert half.k_m == TauBalancingConfig().k_m / 2
    assert half.turn_tau_s == TauBalancingConfig().turn_tau_s  # times do not scale


def test_built_by_name_and_by_the_worlds_plan() -> None:
    from trials.sim.vehicle import VehicleConfig, build_controller

    world = SimpleNamespace(scale=1.0, controller="tau-balancing", plan=(), leader_plan=())
    ctx = SimpleNamespace(world=world, follows=None, supervisor_config=None, name="f")
    assert isinstance(build_controller("tau-balancing", ctx), TauBalancing)
    assert isinstance(build_controller("plan", ctx), TauBalancing)
    assert VehicleConfig("f").controller == "plan"
    VehicleConfig("f", controller="tau-balancing")  # a built-in name passes the check


def test_a_negative_band_tau_counts_as_zero() -> None:
    """τ of a band is clipped to [0, tau_cap_s] before balancing: a left band at -2 s (noise)
    against a right band at 1 s gives k_m (0 - 1), not k_m (-2 - 1)."""
    cfg = TauBalancingConfig()
    taus = {"extreme_left": 0.0, "left": -2.0, "centre": 6.0, "right": 1.0, "extreme_right": 0.0}
    u = TauBalancing(cfg)(percept(0.0, taus, invalid=("extreme_left", "extreme_right")))
    assert u == pytest.approx(-cfg.k_m, abs=1e-12)


def test_the_law_at_scale_s_steers_s_times_wider_corridors_alike() -> None:
    """A corridor twice as wide driven twice as fast shows the same band τ (tests' own ray
    cast), so the law at scale 2 must command half the curvature, for balancing on either
    pair alone, in a turn and when clipped; the paths are then the same, scaled by 2."""
    cfg = TauBalancingConfig(turn_ticks=1)
    narrow, wide = band_taus(0.3, 0.1), band_taus(0.6, 0.1, v=2.0, half_width=1.5)
    assert wide == pytest.approx(narrow, rel=1e-12)
    for invalid in ((), ("left", "right"), ("extreme_left", "extreme_right")):
        u1 = TauBalancing(cfg)(percept(0.0, narrow, invalid=invalid))
        u2 = TauBalancing(cfg.at_scale(2.0))(percept(0.0, wide, invalid=invalid))
        assert u1 != 0.0 and u2 == pytest.approx(u1 / 2, rel=1e-12), invalid
    near = dict(narrow, centre=cfg.turn_tau_s / 2)
    assert TauBalancing(cfg.at_scale(2.0))(percept(0.0, near)) == pytest.approx(
        TauBalancing(cfg)(percept(0.0, near)) / 2, rel=1e-12)
    tight = TauBalancingConfig(max_curvature=0.05)  # the balancing command is clipped
    u1 = TauBalancing(tight)(percept(0.0, narrow))
    assert abs(u1) == tight.max_curvature
    assert TauBalancing(tight.at_scale(2.0))(percept(0.0, narrow)) == pytest.approx(u1 / 2)
