"""Limits of a user's settings and plug-ins, each refused at its boundary in one line.

- a rover speed above what the wheels can drive (``TrialConfig.speed``: run, batch, gym);
- a ``demo --k`` gain the demo's fixed-step integration cannot follow;
"""

from __future__ import annotations

import math
import re

import pytest

from controllers.laws import Following
from robots.drive import DriveLimits
from robots.kinematic_rover import KinematicRover
from robots.odometry import Pose2D
from robots.urdf import RoverSpec
from trials.analysis.pairs import simulate_pair
from trials.cli.main import main
from trials.gym.settings import EnvSettingsError, env_settings
from trials.sim.config import TrialConfig, top_speed
from trials.sim.vehicle import TrialConfigError

#: the rovers' top speed from the spec: straight ahead, both wheels at their speed limit
TOP = RoverSpec().wheel_radius * DriveLimits().max_wheel_speed_rad_s


def fail(capsys: pytest.CaptureFixture, argv: list[str], *words: str) -> str:
    """Run the command; it must exit 1 with exactly one line on stderr naming ``words``."""
    capsys.readouterr()
    with pytest.raises(SystemExit) as info:
        main(argv)
    err = capsys.readouterr().err
    assert info.value.code == 1, err
    lines = [ln for ln in err.splitlines()
             if not ln.startswith("WARNING") and not re.match(r"loomlab \w+: \d+% ", ln)]
    assert len(lines) == 1, err
    assert "Traceback" not in err and "internal error" not in err, err
    for w in words:
        assert w in lines[0], lines[0]
    return lines[0]


# -- speed ----------------------------------------------------------------------------------


def test_the_top_speed_is_what_the_wheels_drive_straight_ahead() -> None:
    assert top_speed() == TOP == 1.5
    rover = KinematicRover()
    assert not rover.command(TOP, 0.0).speed_saturated
    assert rover.command(math.nextafter(TOP, math.inf), 0.0).speed_saturated


@pytest.mark.parametrize("speed", [math.nextafter(TOP, math.inf), 2.0, 1e9])
def test_a_speed_above_the_top_speed_is_refused(speed: float) -> None:
    with pytest.raises(TrialConfigError, match="top speed 1.5 m/s") as info:
        TrialConfig(speed=speed)
    assert f"speed {speed:g} m/s" in str(info.value)
    with pytest.raises(EnvSettingsError, match="top speed"):
        env_settings(speed=speed, perception="truth", dynamics="kinematic")


def test_the_top_speed_itself_is_accepted() -> None:
    assert TrialConfig(speed=TOP).speed == TOP
    assert env_settings(speed=TOP, perception="truth", dynamics="kinematic")[1].speed == TOP


def test_run_and_batch_refuse_a_speed_above_the_top_speed(tmp_path, capsys) -> None:
    fail(capsys, ["run", "--perception", "truth", "--duration", "3", "--speed", "5",
                  "--no-video", "--out", str(tmp_path / "r")], "speed 5 m/s", "1.5 m/s")
    fail(capsys, ["batch", "--seeds", "0:1", "--set", "perception=truth", "--set",
                  "speed=1,2", "--out", str(tmp_path / "b")], "speed 2 m/s", "1.5 m/s")
    assert not (tmp_path / "b" / "trials").exists()


# -- demo --k -------------------------------------------------------------------------------

DEMO_DT_S = 0.01  # the demo's integration step (docs/cli.md)


def _demo(tmp_path, capsys, *args: str) -> float:
    capsys.readouterr()
    assert main(["demo", "--out", str(tmp_path), *args]) == 0
    out = capsys.readouterr().out
    return float(re.search(r"final alpha\s+=\s+(\S+) deg", out).group(1))


@pytest.mark.parametrize("speed", [1.0, 3.0, 0.7])
def test_demo_gain_at_the_bound_converges_and_above_it_is_refused(tmp_path, capsys,
                                                                  speed: float) -> None:
    """The bound k v dt <= 1 from the step's heading update alpha <- alpha - k v dt sin alpha."""
    top = 1.0 / (speed * DEMO_DT_S)
    assert abs(_demo(tmp_path, capsys, "--k", repr(top), "--speed", repr(speed))) < 0.1
    line = fail(capsys, ["demo", "--out", str(tmp_path), "--k", repr(top * 1.001), "--speed",
                         repr(speed)], "--k", f"{top:.10g} 1/m", f"{speed:g} m/s")
    assert "diverges" in line
    fail(capsys, ["demo", "--out", str(tmp_path), "--k", "1000"], "--k 1000", "100 1/m")


def test_the_fixed_step_diverges_beyond_twice_the_bound() -> None:
    """What the bound guards against: at k v dt = 2.5 the relative heading grows from 45 deg
    instead of vanishing (``loomlab demo --k 1000`` printed 'final alpha = +109.9195 deg')."""
    def final_alpha(k: float) -> float:
        run = simulate_pair(Following(k=k), Pose2D(-3.0, 2.5, math.radians(-45.0)),
                            Pose2D(0.0, 0.0, 0.0), follower_speed=1.0, leader_speed=1.0,
                            duration=14.0, dt=DEMO_DT_S)
        h = run.follower_heading[-1]
        return abs(math.degrees(math.atan2(h[1], h[0])))

    assert final_alpha(100.0) < 0.1 and final_alpha(250.0) > 10.0
