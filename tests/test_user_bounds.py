"""Limits of a user's settings and plug-ins, each refused at its boundary in one line.

- a rover speed above what the wheels can drive (``TrialConfig.speed``: run, batch, gym);
- a ``demo --k`` gain the demo's fixed-step integration cannot follow;
- time spans whose windows or grids would exhaust memory or hang (``stats``, ``population``).
"""

from __future__ import annotations

import contextlib
import math
import re
import signal
import types

import numpy as np
import pytest
from cli_helpers import fail

from controllers.laws import Following
from pathstats.emergence import MAX_SPAN_S, sampled_rate, window_counts
from pathstats.pairs import correlate, window_correlation
from pathstats.report import analyse
from pathstats.tracks import MAX_TRACK_S, Track, TrackError, write_tracks
from robots.drive import DriveLimits
from robots.kinematic_rover import KinematicRover
from robots.odometry import Pose2D
from robots.urdf import RoverSpec
from trials.analysis.pairs import simulate_pair
from trials.cli.main import main
from trials.gym.settings import EnvSettingsError, env_settings
from trials.population.emergence import check_window
from trials.population.truth import PopulationConfig
from trials.sim.config import TrialConfig, top_speed
from trials.sim.vehicle import TrialConfigError

#: the rovers' top speed from the spec: straight ahead, both wheels at their speed limit
TOP = RoverSpec().wheel_radius * DriveLimits().max_wheel_speed_rad_s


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


def test_demo_prints_a_vanished_alpha_without_a_minus_sign(tmp_path, capsys) -> None:
    """At k = 3 the relative heading decays to about -1e-9 deg, which printed as '-0.0000'."""
    capsys.readouterr()
    assert main(["demo", "--out", str(tmp_path), "--k", "3"]) == 0
    assert "final alpha  = +0.0000 deg" in capsys.readouterr().out
    assert _demo(tmp_path, capsys) < -0.001  # the default's -0.0104 keeps its sign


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


# -- huge time spans ------------------------------------------------------------------------


@contextlib.contextmanager
def within(seconds: float):
    """Fail (instead of hanging) when the block takes longer than ``seconds``."""
    def expired(*_):
        raise TimeoutError(f"took longer than {seconds} s")
    old = signal.signal(signal.SIGALRM, expired)
    signal.setitimer(signal.ITIMER_REAL, seconds)
    try:
        yield
    finally:
        signal.setitimer(signal.ITIMER_REAL, 0)
        signal.signal(signal.SIGALRM, old)


def straight(tid: str, t0: float, y: float = 1.0, duration: float = 1.6, unit: float = 1.0
             ) -> Track:
    """A 10 m/s straight track across the analysed x range; ``unit`` scales its times (1e9:
    nanoseconds)."""
    t = np.arange(0.0, duration, 1 / 131.5)
    return Track(tid, (t0 + t) * unit, np.column_stack([-1.0 + 10.0 * t, np.full(t.size, y)]))


def test_stats_window_longer_than_the_limit(tmp_path, capsys) -> None:
    csv = write_tracks(tmp_path / "paths_ok.csv", [straight("a", 0.0), straight("b", 3.0)])
    with within(30):
        fail(capsys, ["stats", str(csv), "--window", "0", "1e12", "--no-figures", "--out",
                      str(tmp_path / "o")], "--window", "1e+12 s", f"{MAX_SPAN_S:g} s limit")


def test_stats_of_a_csv_in_nanoseconds(tmp_path, capsys) -> None:
    csv = write_tracks(tmp_path / "ros.csv", [straight("a", 1.0, unit=1e9),
                                              straight("b", 39.5, unit=1e9)])
    with within(30):
        fail(capsys, ["stats", str(csv), "--no-figures", "--out", str(tmp_path / "o")],
             "ros.csv", "track 'a'", f"{MAX_TRACK_S:g} s limit", "ns")


def test_stats_of_emergences_further_apart_than_the_limit(tmp_path, capsys) -> None:
    csv = write_tracks(tmp_path / "far.csv", [straight("a", 0.0), straight("b", 2e6)])
    with within(30):
        fail(capsys, ["stats", str(csv), "--no-figures", "--out", str(tmp_path / "o")],
             "far.csv", "emergence times", "2e+06 s", f"{MAX_SPAN_S:g} s limit", "--window")
        # a window picks part of them: the windows of correlation 1 follow the data
        capsys.readouterr()
        assert main(["stats", str(csv), "--window", "0", "100", "--no-figures", "--out",
                     str(tmp_path / "o")]) == 0


def test_population_times_further_apart_than_the_limit(tmp_path, capsys) -> None:
    times = tmp_path / "times.txt"
    times.write_text("0\n1e9\n")
    with within(30):
        fail(capsys, ["population", "--times", str(times), "--no-figures", "--out",
                      str(tmp_path / "o")], "times.txt", "1e+09 s", f"{MAX_SPAN_S:g} s limit")
    with pytest.raises(ValueError, match="limit"):
        PopulationConfig(times=(0.0, 1e9))
    fail(capsys, ["population", "--window", "0", "2e6", "--out", str(tmp_path / "o")],
         "--window", "2e+06 s")


def test_the_span_limit_itself_is_accepted() -> None:
    assert check_window((0.0, MAX_SPAN_S)) == (0.0, MAX_SPAN_S)
    assert window_counts([0.5], (0.0, MAX_SPAN_S))["bins"] == MAX_SPAN_S
    assert len(sampled_rate([0.5], 1.0, 1.0, span=(0.0, MAX_SPAN_S))[0]) == MAX_SPAN_S + 1
    with pytest.raises(ValueError, match="limit"):
        window_counts([0.5], (0.0, 10.0), bin_s=1e-6)  # 10 s of microsecond bins
    with pytest.raises(TrackError, match="limit"):
        analyse([straight("a", 0.0), straight("b", 0.0, duration=MAX_TRACK_S + 1)])


def _windows_by_stepping(em, my, window_s=40.0, step_s=10.0):
    """Correlation 1's windows as the paper steps them: every window from the first emergence."""
    xs, ys, start = [], [], em.min()
    while start + window_s <= em.max() + step_s:
        inside = (em >= start) & (em < start + window_s)
        if inside.any():
            xs.append(int(inside.sum()))
            ys.append(float(my[inside].mean()))
        start += step_s
    return correlate("window", xs, ys)


def test_window_correlation_visits_only_windows_with_data() -> None:
    rng = np.random.default_rng(3)
    for n in (1, 5, 60):
        em = np.concatenate([rng.integers(0, 300, n // 2).astype(float),
                             rng.uniform(0, 300, n - n // 2)])
        my = rng.normal(size=n)
        paths = [types.SimpleNamespace(emergence=e, mean_y=y) for e, y in zip(em, my,
                                                                             strict=True)]
        ours, stepped = window_correlation(paths), _windows_by_stepping(em, my)
        assert ours.x.tolist() == stepped.x.tolist() and ours.y.tolist() == stepped.y.tolist()
    far = [types.SimpleNamespace(emergence=e, mean_y=1.0) for e in (0.0, 1e9, 1e18)]
    with within(5):  # stepping 10 s from 0 to 1e18 would never end (1e18 + 10 == 1e18)
        counts = window_correlation(far).x.tolist()
    assert set(counts) == {1} and 3 <= len(counts) <= 3 * 6  # each in at most 6 windows
