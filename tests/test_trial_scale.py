"""Trials at another world scale (docs/worlds.md, "Scale"): the rover's speed and the
strategy's gains scale with the world, so with exact percepts a trial at scale ``s`` is the
scale-1 trial shrunk or grown; a scale at which the rover does not fit is refused in one line."""

from __future__ import annotations

import math

import pytest

from trials.cli.main import main
from trials.sim.config import TrialConfig, default_supervisor_config
from trials.sim.trial import Trial, TrialConfigError, TrialResult, VehicleConfig
from worlds.loader import load_world


@pytest.fixture(scope="module")
def scale_1() -> TrialResult:
    """The scale-1 truth trial of seed 0 at 1 m/s, which the scaled trials are measured
    against."""
    return Trial(TrialConfig(perception="truth", seed=0)).run()


@pytest.mark.parametrize("scale, speed", [(0.5, 1.0), (2.0, 0.75)])
def test_truth_trials_at_another_scale_reach_the_goal_in_the_scale_1_time(
        scale_1: TrialResult, scale: float, speed: float) -> None:
    """A trial at scale ``s`` drives ``s`` times as far at ``s`` times the speed: it takes the
    scale-1 time at speed 1, and the scale-1 time / speed otherwise. At scale 2 the default
    speed would drive 2 m/s, above the wheels' 1.5 m/s, so that trial runs at 0.75 (1.5 m/s
    driven)."""
    result = Trial(TrialConfig(scale=scale, speed=speed, perception="truth", seed=0)).run()
    assert (result.outcome, result.collided_with) == ("goal", None)
    assert result.metrics["min_clearance_m"] > 0.4
    assert ([s.to_primitive for s in result.switches]
            == [s.to_primitive for s in scale_1.switches] == ["u_d[b,c]", "u_d[c,d]",
                                                              "u_d[d,e]"])
    assert scale_1.outcome == "goal"
    assert result.t_end == pytest.approx(scale_1.t_end / speed, rel=0.02)


def test_a_scale_that_drives_faster_than_the_wheels_can_is_refused() -> None:
    with pytest.raises(TrialConfigError, match=r"speed 1 m/s \(x scale 2: 2 m/s\) is above "
                                               r"the rovers' top speed 1.5 m/s"):
        TrialConfig(scale=2.0)
    assert TrialConfig(scale=2.0, speed=0.75).drive_speed == 1.5


def test_the_rover_drives_at_speed_times_scale_and_the_gains_scale() -> None:
    config = TrialConfig(scale=0.5, speed=0.8)
    assert config.drive_speed == pytest.approx(0.4)
    sup = default_supervisor_config(load_world(config.world, scale=0.5))
    assert sup.length_scale == 0.5 and sup.circling_radius == pytest.approx(0.75)


@pytest.mark.parametrize("scale", [0.05, 0.1, 0.2])
def test_a_scale_the_rover_does_not_fit_is_refused_before_any_physics(scale: float) -> None:
    with pytest.raises(TrialConfigError) as info:
        Trial(TrialConfig(scale=scale, perception="truth"))
    msg = str(info.value)
    assert "\n" not in msg
    assert msg.startswith(f"scale {scale:g}: the rover (0.39 m wide) does not fit world "
                          f"'bamberger-corridor': u_c[pole]'s circling radius")
    assert msg.endswith("the smallest scale it fits is 0.288")


def test_the_smallest_scale_is_accepted_and_the_wall_corridor_refused_below_its_own() -> None:
    Trial(TrialConfig(scale=0.288, perception="truth"))  # builds; no error
    with pytest.raises(TrialConfigError, match=r"the clearance of the entry .*'wall-"):
        Trial(TrialConfig(world="wall-corridor", scale=0.5, perception="truth"))


def test_loomlab_run_refuses_the_scale_in_one_line(tmp_path, capsys) -> None:
    with pytest.raises(SystemExit) as info:
        main(["run", "--scale", "0.05", "--perception", "truth", "--no-video", "--out",
              str(tmp_path / "run")])
    err = capsys.readouterr().err.strip().splitlines()
    assert info.value.code == 1
    assert err[-1].startswith("loomlab run: error: scale 0.05: the rover (0.39 m wide) does "
                              "not fit world 'bamberger-corridor'")
    assert not (tmp_path / "run" / "results.json").exists()


def _start_gap(result) -> float:
    """The leader's lead over the follower (m) at the trial's first tick, from the logged poses."""
    (fx, fy, _), (lx, ly, _) = (result.logs[n].pose[0] for n in ("follower", "leader"))
    return math.hypot(lx - fx, ly - fy)


def test_the_leaders_lead_scales_with_the_world() -> None:
    """``leader_ahead`` is given at scale 1 (as ``D``, 2.5 m, is): at scale 0.5 the leader
    starts half as far ahead, and the leader trial is the scale-1 one shrunk (it used to be
    refused: 2.5 m behind the entry lies outside the half-size world's bounds)."""
    gaps, results = {}, {}
    for scale in (1.0, 0.5):
        results[scale] = Trial(TrialConfig(scale=scale, leader=True, perception="truth",
                                           seed=0)).run()
        gaps[scale] = _start_gap(results[scale])
    assert gaps[1.0] == pytest.approx(TrialConfig().leader_ahead, abs=1e-3)
    assert gaps[0.5] == pytest.approx(0.5 * gaps[1.0], rel=1e-3)
    plans = {scale: [s.to_primitive for s in r.switches if s.vehicle == "follower"]
             for scale, r in results.items()}
    assert results[0.5].outcome == results[1.0].outcome == "goal"
    assert plans[0.5] == plans[1.0] == ["u_f[leader]", "u_d[b,c]", "u_d[c,d]", "u_d[d,e]"]
    assert results[0.5].t_end == pytest.approx(results[1.0].t_end, rel=0.02)


def test_a_vehicles_behind_m_is_given_at_scale_1() -> None:
    """Explicit vehicles follow the same rule as ``leader_ahead``; the refusal says both."""
    vehicles = (VehicleConfig("a", "truth", behind_m=2.0), VehicleConfig("b", "truth"))
    result = Trial(TrialConfig(scale=0.5, vehicles=vehicles, timeout_s=0.05)).run()
    (ax, _, _), (bx, _, _) = (result.logs[n].pose[0] for n in ("a", "b"))
    assert bx - ax == pytest.approx(1.0, abs=1e-3)
    with pytest.raises(TrialConfigError, match=r"starting 8 m \(x scale 0.5: 4 m\) behind"):
        Trial(TrialConfig(scale=0.5, vehicles=(VehicleConfig("a", "truth", behind_m=8.0),)
                          )).run()
