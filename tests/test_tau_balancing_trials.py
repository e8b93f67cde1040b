"""Tau balancing in the wall worlds, in closed loop: the rover on its camera's region
time-to-transit (vision) against the same trials with the images withheld (blind), the
truth bands, and the bat-strategy plan in a world with walls.

The fast tests run one short trial each; the 10-seed acceptance runs are slow
(``bench/regions.py`` prints the same figures)."""

from __future__ import annotations

import math

import numpy as np
import pytest

from trials.analysis.corridor import centre_offsets
from trials.sim.trial import Trial, TrialConfig
from worlds.geometry import WorldGeometry


def _run(world: str, seed: int, perception: str, **kw):
    return Trial(TrialConfig(world=world, seed=seed, perception=perception,
                             render_frames=False, **kw)).run()


def _centre_distance(result) -> float:
    world = Trial(TrialConfig(world=result.config.world)).world
    geometry = WorldGeometry(world)
    xy = np.array([p[:2] for p in result.logs["follower"].pose])
    off, straight = centre_offsets(geometry, xy, world.start.heading)
    return float(np.mean(np.abs(off[straight])))


class _Corridor:
    """Walls at y = ±0.75 m along x; a box filling y >= 0.25 m over 3 <= x <= 4 m and one
    filling y <= -0.25 m over 5 <= x <= 6 m; no left wall past x = 8 m (an opening). Rays
    along ±y, cast exactly."""

    def cast_rays(self, xy, dirs):
        d = []
        for (x, y), (_, dy) in zip(xy, dirs, strict=True):
            if dy > 0:
                d.append(math.inf if x > 8 else (0.25 if 3 <= x <= 4 else 0.75) - y)
            else:
                d.append(y + (0.25 if 5 <= x <= 6 else 0.75))
        return np.array(d), None


def test_centre_offsets_in_a_corridor_narrowed_on_either_side() -> None:
    """Width 1.5 m (measured at the first point). Balanced: the offset is y (positive left of
    the axis). Narrowed by a box on the left: the right ray meets the wall, the offset is
    d_R - 0.75 = y; by one on the right: 0.75 - d_L = y. In the opening: not straight."""
    xy = [[0.0, 0.1], [2.0, -0.3], [3.5, -0.2], [5.5, 0.1], [9.0, 0.0]]
    off, straight = centre_offsets(_Corridor(), xy, 0.0)
    np.testing.assert_allclose(off, [0.1, -0.3, -0.2, 0.1, 0.0], atol=1e-12)
    assert straight.tolist() == [True, True, True, True, False]


def test_truth_bands_steer_the_rover_down_the_straight_corridor() -> None:
    r = _run("wall-corridor", 0, "truth")
    assert r.outcome == "goal", (r.outcome, r.collided_with)
    assert r.percepts[-1].regions and r.metrics["min_clearance_m"] > 0.1  # past the box
    assert _centre_distance(r) <= 0.15


def test_blind_rover_has_no_bands_and_does_not_get_through_the_l_turn() -> None:
    r = _run("wall-corridor-L", 0, "blind")
    assert r.percepts and all(not p.regions for p in r.percepts)
    assert r.outcome != "goal"


@pytest.mark.slow
@pytest.mark.parametrize("world", ["wall-corridor", "wall-corridor-L"])
def test_vision_tau_balancing_reaches_the_goal_in_10_of_10_seeds(world: str) -> None:
    outcomes, dists = [], []
    for seed in range(10):
        r = _run(world, seed, "vision")
        outcomes.append((r.outcome, r.collided_with))
        dists.append(_centre_distance(r))
    assert outcomes == [("goal", None)] * 10, outcomes
    assert max(dists) <= 0.15, dists


@pytest.mark.slow
@pytest.mark.parametrize("world", ["wall-corridor", "wall-corridor-L"])
def test_with_the_images_withheld_the_same_trials_fail(world: str) -> None:
    # The ablation of the 10-of-10 vision test above: no image, no region τ, the rover holds
    # its entry heading (measured: 3 of 10 reach the goal in the straight corridor, where a
    # near-axial entry misses the box, none in the L).
    successes = sum(_run(world, seed, "blind").outcome == "goal" for seed in range(10))
    assert successes <= 5


def test_the_bat_strategy_plan_still_runs_in_a_world_with_walls(tmp_path) -> None:
    """The default corridor with a wall added along its open side (away from every path):
    the supervisor runs the world's landmark plan as before, switch for switch."""
    from worlds.loader import world_path

    text = world_path("bamberger-corridor").read_text()
    walled = tmp_path / "walled.toml"
    walled.write_text(text.replace('name = "bamberger-corridor"', 'name = "walled"') + """
[[obstacles]]
id = "wall-open-side"
kind = "wall"
points = [[-2.0, -4.5], [17.0, -4.5]]
thickness = 0.2
height = 2.0
texture = { kind = "binary", seed = 5 }
""")
    plain = _run("bamberger-corridor", 0, "truth")
    with_wall = _run(str(walled), 0, "truth")
    assert with_wall.outcome == plain.outcome == "goal"
    assert [s.to_primitive for s in with_wall.switches] == [
        s.to_primitive for s in plain.switches]
    assert with_wall.switches[0].to_primitive.startswith("u_")


@pytest.mark.slow
def test_the_rover_completes_the_imported_straight_sdf_corridor(tmp_path) -> None:
    """The straight Gazebo corridor of tests/test_sdf_import.py (seven pairs of 3 m wall
    boxes), imported with ``worlds.sdf.import_sdf``: its plan is tau balancing, and the rover
    on vision drives it to the goal."""
    from test_sdf_import import straight

    from worlds.sdf import import_sdf

    sdf = tmp_path / "straight.world"
    sdf.write_text(straight()[0])
    out = tmp_path / "straight.toml"
    out.write_text(import_sdf(sdf, out=out).text)
    r = _run(str(out), 0, "vision")
    assert (r.outcome, r.collided_with) == ("goal", None)
    assert _centre_distance(r) <= 0.15


def test_supervisor_settings_that_no_vehicle_uses_are_refused(tmp_path, capsys) -> None:
    """``--set supervisor.*`` where every vehicle drives tau balancing was accepted and
    ignored; it is refused in one line before any output. With the supervisor, or a plug-in
    controller (which may read them from its context), the settings stand."""
    from pathlib import Path

    from controllers.supervisor import SupervisorConfig
    from trials.cli.main import main
    from trials.sim.trial import TrialConfigError

    sup = SupervisorConfig(safety_radius=0.4)
    for kw in ({"world": "wall-corridor"}, {"controller": "tau-balancing"}):
        with pytest.raises(TrialConfigError, match="no vehicle runs the switching supervisor"):
            Trial(TrialConfig(supervisor=sup, **kw))
    Trial(TrialConfig(supervisor=sup))  # the default corridor's plan is the supervisor's
    plugin = Path(__file__).parent / "data" / "batch_faults.py"
    Trial(TrialConfig(world="wall-corridor", supervisor=sup, controller=f"{plugin}:raises"))
    Trial(TrialConfig(world="wall-corridor"))  # no settings given: nothing to refuse
    out = tmp_path / "run"
    with pytest.raises(SystemExit) as exc:
        main(["run", "--world", "wall-corridor", "--set", "supervisor.safety_radius=0.4",
              "--no-video", "--out", str(out)])
    err = capsys.readouterr().err.strip()
    assert exc.value.code == 1 and len(err.splitlines()) == 1
    assert err.endswith("(each drives tau-balancing in world 'wall-corridor'), so they would "
                        "be ignored")
    assert not out.exists()
