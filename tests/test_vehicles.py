"""Vehicles as plug-ins: a user's controller and perceiver steer a trial (from Python and from
the command line), and three vehicles each follow the one ahead of them on vision."""

from __future__ import annotations

import json
import math
from pathlib import Path

import numpy as np
import pytest

from contract.percept import Percept
from trials.cli.main import main
from trials.sim.perception import TruthPerceiver
from trials.sim.trial import Trial, TrialConfig, TrialConfigError, TrialResult, VehicleConfig
from trials.sim.vehicle import VehicleContext

# A user's controller module, as docs/trials.md shows it (15 lines).
CONSTANT_CURVATURE = '''
"""Drive a circle of radius 1/U, whatever the percepts say."""
U = 0.4  # curvature, 1/m


class ConstantCurvature:
    active = "constant"

    def __call__(self, percept):
        return U


def make(ctx):
    return ConstantCurvature()
'''


def path_curvature(pose: np.ndarray, skip: int = 15) -> float:
    """Mean curvature of a driven path from its own geometry: total heading change over arc
    length (after ``skip`` ticks of the wheels' acceleration ramp)."""
    xy = pose[skip:, :2]
    seg = np.diff(xy, axis=0)
    heading = np.unwrap(np.arctan2(seg[:, 1], seg[:, 0]))
    length = float(np.sum(np.linalg.norm(seg, axis=1)))
    return float(heading[-1] - heading[0]) / length


def total_turn(xy: np.ndarray, skip: int = 15) -> float:
    """Total absolute heading change (rad) along a path."""
    seg = np.diff(xy[skip:, :2], axis=0)
    return float(np.sum(np.abs(np.diff(np.unwrap(np.arctan2(seg[:, 1], seg[:, 0]))))))


def test_a_custom_controller_steers_from_the_command_line(tmp_path: Path,
                                                          monkeypatch: pytest.MonkeyPatch,
                                                          capsys: pytest.CaptureFixture[str]
                                                          ) -> None:
    (tmp_path / "my_controller.py").write_text(CONSTANT_CURVATURE)
    monkeypatch.chdir(tmp_path)  # MODULE:FACTORY finds my_controller.py in the working dir
    out = tmp_path / "run"
    code = main(["run", "--perception", "truth", "--controller", "my_controller:make",
                 "--duration", "4", "--no-video", "--odometry-noise", "none", "--out",
                 str(out), "--no-entry-noise"])
    assert code == 0
    results = json.loads((out / "results.json").read_text())
    pose = np.asarray(results["trajectory"]["follower"]["pose"])
    assert path_curvature(pose) == pytest.approx(0.4, rel=0.08)
    assert set(results["trajectory"]["follower"]["mode"]) == {"constant"}
    assert results["config"]["controller"] == "my_controller:make"


def test_a_custom_controller_steers_from_python() -> None:
    def make(ctx: VehicleContext):
        assert ctx.name == "follower" and ctx.world.name == "bamberger-corridor"
        return lambda percept: -0.3

    result = Trial(TrialConfig(perception="truth", controller=make, timeout_s=4.0,
                               entry_noise=False)).run()
    assert path_curvature(result.path()) == pytest.approx(-0.3, rel=0.08)
    assert set(result.logs["follower"].mode) == {"custom"}


def test_a_custom_perceiver_decides_what_the_supervisor_sees() -> None:
    """A perceiver that forgets every landmark: the supervisor holds its first command and the
    rover drives straight past the pole it circles with the exact percepts."""
    class Forgetful:
        uses_camera = False

        def __init__(self, ctx: VehicleContext) -> None:
            self.truth = TruthPerceiver(ctx.remembered)
            self.calls = 0

        def perceive(self, observation) -> Percept:
            self.calls += 1
            exact = self.truth.perceive(observation)
            return Percept(t=exact.t, speed=exact.speed, yaw_rate=exact.yaw_rate)

    config = dict(timeout_s=6.0, entry_noise=False)
    forgetful = Trial(TrialConfig(perception=Forgetful, **config)).run()
    truth = Trial(TrialConfig(perception="truth", **config)).run()
    assert all(not p.landmarks for p in forgetful.percepts)
    turned = {name: total_turn(r.path()) for name, r in (("forgetful", forgetful),
                                                          ("truth", truth))}
    assert turned["forgetful"] < 0.1 * turned["truth"] and turned["truth"] > 0.15, turned


def test_bad_plugins_are_one_clear_error(tmp_path: Path, monkeypatch: pytest.MonkeyPatch,
                                         capsys: pytest.CaptureFixture[str]) -> None:
    monkeypatch.chdir(tmp_path)
    (tmp_path / "notcallable.py").write_text("make = 3\n")
    (tmp_path / "returns_none.py").write_text("def make(ctx):\n    return lambda p: None\n")
    (tmp_path / "raises.py").write_text("def make(ctx):\n    return lambda p: 1 / 0\n"
                                        "def broken(ctx):\n    raise KeyError('gain')\n")
    cases = {"nosuchmodule:make": "no module named 'nosuchmodule'",
             "notcallable:make": "'make' is not callable",
             "notcallable:other": "has no attribute 'other'",
             "nocolon": "a MODULE:FACTORY spec or a factory, got 'nocolon'",
             "returns_none:make": "controller output (curvature, 1/m) must be a finite number, "
                                  "got None",
             "raises:make": "controller raises:make raised ZeroDivisionError: division by zero",
             "raises:broken": "controller raises:broken factory raised KeyError: 'gain'"}
    for spec, reason in cases.items():
        with pytest.raises(SystemExit) as exc:
            main(["run", "--perception", "truth", "--controller", spec, "--duration", "0.5",
                  "--no-video", "--out", str(tmp_path / "out")])
        code = exc.value.code
        err = capsys.readouterr().err.strip()
        assert code == 1 and err.count("\n") == 0 and reason in err, (spec, err)


# A user's plug-ins that break the protocols where they enter the trial (docs/trials.md,
# "Vehicles"): each is one error line naming the vehicle and the plug-in, not a loomlab bug.
BAD_PLUGINS = '''
class Perceiver:
    uses_camera = False

    def __init__(self, result=None, exc=None):
        self.result, self.exc = result, exc

    def perceive(self, observation):
        if self.exc is not None:
            raise self.exc
        return self.result


class Controller:
    def __init__(self, switches=(), exc=None):
        self.switches, self.exc = switches, exc

    def __call__(self, percept):
        if self.exc is not None:
            raise self.exc
        return 0.0


class BadMode(Controller):
    @property
    def active(self):
        raise RuntimeError("no mode yet")


class Switch:
    t, from_primitive, to_primitive, reason = 0.0, "a", "b", 7


def dict_percept(ctx):
    return Perceiver(result={"t": 0.0})


def perceiver_attribute_error(ctx):
    return Perceiver(exc=AttributeError("'Frame' object has no attribute 'rgba'"))


def dict_switches(ctx):
    return Controller(switches=[{"t": 0.0, "to": "u_c"}])


def string_switches(ctx):
    return Controller(switches="u_c -> u_d")


def reason_not_text(ctx):
    return Controller(switches=[Switch()])


def mode_raises(ctx):
    return BadMode()


def mode_not_text(ctx):
    c = Controller()
    c.active = {"mode": 1}
    return c


def controller_attribute_error(ctx):
    return Controller(exc=AttributeError("'Percept' object has no attribute 'tau'"))
'''


@pytest.mark.parametrize("option, factory, words", [
    ("--perceiver", "dict_percept", ["perceive() returned dict", "not a contract.percept.Percept"]),
    ("--perceiver", "perceiver_attribute_error",
     ["raised AttributeError: 'Frame' object has no attribute 'rgba'"]),
    ("--controller", "dict_switches", ["switches[0] (dict", "has no attribute 't'"]),
    ("--controller", "string_switches",
     ["'switches' must be a sequence of switch events, got str 'u_c -> u_d'"]),
    ("--controller", "reason_not_text", ["switches[0]", ".reason must be a string, got 7"]),
    ("--controller", "mode_raises", ["reading its 'active' raised RuntimeError: no mode yet"]),
    ("--controller", "mode_not_text", ["mode label 'active' must be a string, got dict"]),
    ("--controller", "controller_attribute_error",
     ["raised AttributeError: 'Percept' object has no attribute 'tau'"]),
])
def test_a_plugin_that_breaks_its_protocol_is_named_in_one_line(
        tmp_path: Path, monkeypatch: pytest.MonkeyPatch, capsys: pytest.CaptureFixture[str],
        option: str, factory: str, words: list[str]) -> None:
    monkeypatch.chdir(tmp_path)
    (tmp_path / "bad_plugins.py").write_text(BAD_PLUGINS)
    kind = "perception" if option == "--perceiver" else "controller"
    with pytest.raises(SystemExit) as exc:
        main(["run", "--perception", "truth", option, f"bad_plugins:{factory}", "--duration",
              "0.5", "--no-video", "--out", str(tmp_path / "out")])
    err = capsys.readouterr().err.strip()
    assert exc.value.code == 1 and err.count("\n") == 0, err
    assert "internal error" not in err, err
    assert err.startswith(f"loomlab run: error: vehicle 'follower' {kind} "
                          f"bad_plugins:{factory}"), err
    for w in words:
        assert w in err, err


def test_vehicle_lists_are_checked() -> None:
    with pytest.raises(TrialConfigError, match="unique"):
        TrialConfig(vehicles=(VehicleConfig("a"), VehicleConfig("a")))
    with pytest.raises(TrialConfigError, match="follows 'ghost'"):
        TrialConfig(vehicles=(VehicleConfig("a", follows="ghost"),))
    with pytest.raises(TrialConfigError, match="perception"):
        VehicleConfig("a", perception="sonar")
    with pytest.raises(TrialConfigError, match="outside the world's bounds"):
        Trial(TrialConfig(vehicles=(VehicleConfig("a", "truth", behind_m=50.0),))).run()


THREE = (VehicleConfig("f2", "vision", follows="f1", behind_m=2.8),
         VehicleConfig("f1", "vision", follows="leader", behind_m=1.4),
         VehicleConfig("leader", "truth"))


def _follows_the_one_ahead(result: TrialResult, name: str, ahead: str, other: str) -> None:
    """``name``'s leader percepts measure ``ahead`` (its range matches the true range to
    ``ahead``, not to ``other``), and its supervisor follows."""
    me, front, far = (np.asarray(result.logs[n].pose) for n in (name, ahead, other))
    ticks = [(i, p.leader) for i, p in enumerate(result.vehicle_percepts[name])
             if p.leader is not None and p.leader.valid]
    assert len(ticks) >= 0.7 * len(me)
    def true_rx(target: np.ndarray, i: int) -> float:
        d = target[i, :2] - me[i, :2]
        return float(d @ (math.cos(me[i, 2]), math.sin(me[i, 2])))
    err_ahead = np.median([abs(lp.r_x - true_rx(front, i)) for i, lp in ticks])
    err_other = np.median([abs(lp.r_x - true_rx(far, i)) for i, lp in ticks])
    assert err_ahead < 0.1 < 1.0 < err_other, (name, err_ahead, err_other)
    modes = result.logs[name].mode[10:]
    assert sum(m == "u_f[leader]" for m in modes) >= 0.9 * len(modes)


def test_three_vehicles_each_follow_the_vehicle_ahead_on_vision() -> None:
    result = Trial(TrialConfig(seed=0, vehicles=THREE, timeout_s=6.0)).run()
    assert result.outcome == "timeout" and result.subject == "f2"
    _follows_the_one_ahead(result, "f1", "leader", "f2")
    _follows_the_one_ahead(result, "f2", "f1", "leader")
    assert result.vehicle_metrics["f1"]["outcome"] == "timeout"


@pytest.mark.slow
def test_three_vehicles_on_vision_reach_the_goal() -> None:
    result = Trial(TrialConfig(seed=0, vehicles=THREE)).run()
    assert result.outcome == "goal", result.collided_with
    assert all(m["success"] for m in result.vehicle_metrics.values())
