"""Limits of a user's settings and plug-ins, each refused at its boundary in one line.

- a rover speed above what the wheels can drive (``TrialConfig.speed``: run, batch, gym);
"""

from __future__ import annotations

import math
import re

import pytest

from robots.drive import DriveLimits
from robots.kinematic_rover import KinematicRover
from robots.urdf import RoverSpec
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
