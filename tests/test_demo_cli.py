"""What ``loomlab demo`` checks, prints and writes, against hand-built trajectories.

``trials.analysis.demo.simulate_pair`` is replaced by a stand-in that records what it is asked
for and returns three samples of a pair written out below, so each printed line is worked by
hand from the last sample (``α``, ``λ = (1 - cos α) v / r_x`` and ``r`` in the follower's frame,
docs/math.md); the figure is drawn for real. The real integration is run by
tests/test_cli.py and tests/test_user_bounds.py.
"""

from __future__ import annotations

import math
import os
from pathlib import Path

import numpy as np
import pytest
from PIL import Image

from tests.cli_helpers import fail
from trials.analysis import demo
from trials.analysis.pairs import PairTrajectory
from trials.cli.main import main

PNG = b"\x89PNG\r\n\x1a\n"


def _unit(deg: float) -> list[float]:
    return [math.cos(math.radians(deg)), math.sin(math.radians(deg))]


def _pair(follower_end: tuple[float, float], follower_deg: float) -> PairTrajectory:
    """A leader along +x ending at (10, 0); the follower's last sample at ``follower_end``,
    heading ``follower_deg`` (its two earlier samples are elsewhere, heading along +x)."""
    fx, fy = follower_end
    return PairTrajectory(
        t=np.array([0.0, 0.01, 0.02]),
        leader_position=np.array([[8.0, 0.0], [9.0, 0.0], [10.0, 0.0]]),
        leader_heading=np.array([[1.0, 0.0]] * 3),
        follower_position=np.array([[fx - 2.0, fy - 1.0], [fx - 1.0, fy - 0.5], [fx, fy]]),
        follower_heading=np.array([[1.0, 0.0], [1.0, 0.0], _unit(follower_deg)]),
        follower_curvature=np.zeros(3))


#: the follower 4 m behind and 3 m to the right of the leader, turned 60 deg left of it:
#: r = (4, 3); in the follower's frame r_x = 4 cos 60 + 3 sin 60 = 4.598 m,
#: r_y = -4 sin 60 + 3 cos 60 = -1.964 m; alpha = +60 deg; lambda = 0.5 v / 4.598 m
BEHIND = _pair((6.0, -3.0), 60.0)

#: the follower 2 m ahead of the leader, turned 30 deg left: r = (-2, 0), r_x = -2 cos 30 =
#: -1.732 m (the leader is behind: lambda is the formula's value, flagged invalid),
#: r_y = 2 sin 30 = 1.000 m, lambda = (1 - cos 30) / -1.732 m = -0.07735 1/s at 1 m/s
AHEAD = _pair((12.0, 0.0), 30.0)


class Stand:
    """The stand-in's trajectory (:data:`BEHIND` unless a test sets another) and the
    keyword arguments of each call, with the law's gain as ``k``."""

    def __init__(self) -> None:
        self.trajectory, self.calls = BEHIND, []

    def __call__(self, law, follower, leader, **kwargs) -> PairTrajectory:
        self.calls.append({"k": law.k, "follower": follower, "leader": leader, **kwargs})
        return self.trajectory


@pytest.fixture
def pair(monkeypatch: pytest.MonkeyPatch) -> Stand:
    stand = Stand()
    monkeypatch.setattr(demo, "simulate_pair", stand)
    return stand


def _demo(capsys: pytest.CaptureFixture[str], *argv: str) -> list[str]:
    """``loomlab demo ARGV``; must succeed; returns the printed lines."""
    capsys.readouterr()
    assert main(["demo", *argv]) == 0
    return capsys.readouterr().out.splitlines()


def test_the_printed_lines_are_those_of_the_last_sample(tmp_path: Path, capsys, pair) -> None:
    """:data:`BEHIND` at 2 m/s: lambda = 0.5 x 2 / 4.598 = 0.2175 1/s."""
    out = tmp_path / "o"
    assert _demo(capsys, "--speed", "2", "--out", str(out)) == [
        "final alpha  = +60.0000 deg",
        "final lambda = +2.175e-01 1/s",
        "final r_x    = 4.598 m, r_y = -1.964 m",
        f"wrote {out}/following.png",
    ]
    png = out / "following.png"
    assert png.read_bytes()[:8] == PNG
    with Image.open(png) as image:
        assert image.width > image.height > 100  # the paths side by side, as Fig. 8
    assert [p.name for p in out.iterdir()] == ["following.png"]


def test_a_leader_behind_prints_its_lambda_flagged_invalid(tmp_path: Path, capsys, pair) -> None:
    pair.trajectory = AHEAD
    assert _demo(capsys, "--out", str(tmp_path))[:3] == [
        "final alpha  = +30.0000 deg",
        "final lambda = -7.735e-02 1/s (invalid)",
        "final r_x    = -1.732 m, r_y = 1.000 m",
    ]


def test_the_options_reach_the_integration(tmp_path: Path, capsys, pair) -> None:
    """Leader and follower at the common ``--speed``, for ``--duration`` in the fixed 0.01 s
    steps (docs/cli.md), the follower behind and beside the leader with another heading."""
    _demo(capsys, "--k", "2.5", "--duration", "7", "--speed", "3", "--out", str(tmp_path))
    [call] = pair.calls
    assert (call["k"], call["follower_speed"], call["leader_speed"]) == (2.5, 3.0, 3.0)
    assert (call["duration"], call["dt"]) == (7.0, 0.01)
    f, lead = call["follower"], call["leader"]
    assert f.x < lead.x and f.y != lead.y and f.theta != lead.theta


def test_the_defaults_are_those_of_the_help(tmp_path: Path, monkeypatch, capsys, pair) -> None:
    """``--k`` 0.6 1/m, ``--duration`` 14 s, ``--out out/demo`` (the options' help); 1 m/s, the
    speed at which the refused gain's bound is 100 1/m (docs/math.md)."""
    monkeypatch.chdir(tmp_path)
    assert _demo(capsys)[-1] == f"wrote {Path('out', 'demo', 'following.png')}"
    [call] = pair.calls
    assert (call["k"], call["duration"], call["follower_speed"]) == (0.6, 14.0, 1.0)
    assert (tmp_path / "out" / "demo" / "following.png").read_bytes()[:8] == PNG


@pytest.mark.parametrize("argv", [["--duration", "1"], ["--duration", "3600"],
                                  ["--speed", "100", "--k", "1"]])
def test_the_ends_of_the_documented_ranges_are_accepted(tmp_path: Path, capsys, pair,
                                                       argv: list[str]) -> None:
    """docs/cli.md: ``--duration`` in [1, 3600] s, ``--speed`` in (0, 100] m/s (at 100 m/s the
    largest gain is 1 / (100 x 0.01) = 1 1/m)."""
    _demo(capsys, *argv, "--out", str(tmp_path))
    assert len(pair.calls) == 1


@pytest.mark.parametrize(("argv", "words"), [
    (["--duration", "0.999"], ("--duration must be in [1, 3600] s, got 0.999",)),
    (["--duration", "3600.5"], ("--duration must be in [1, 3600] s, got 3600.5",)),
    (["--duration", "inf"], ("--duration must be in [1, 3600] s, got inf",)),
    (["--speed", "0"], ("--speed must be in (0, 100] m/s, got 0",)),
    (["--speed", "-1"], ("--speed must be in (0, 100] m/s, got -1",)),
    (["--speed", "100.5"], ("--speed must be in (0, 100] m/s, got 100.5",)),
    (["--speed", "nan"], ("--speed must be in (0, 100] m/s, got nan",)),
    (["--k", "0"], ("--k", "> 0")),
])
def test_a_value_out_of_range_is_one_line_and_nothing_runs(tmp_path: Path, capsys, pair,
                                                           argv: list[str], words) -> None:
    out = tmp_path / "o"
    fail(capsys, ["demo", *argv, "--out", str(out)], *words)
    assert pair.calls == [] and not out.exists()


def test_an_output_folder_that_is_a_file_is_refused_before_it_simulates(tmp_path: Path,
                                                                        capsys, pair) -> None:
    out = tmp_path / "taken"
    out.write_text("not a folder")
    fail(capsys, ["demo", "--out", str(out)], "--out", str(out))
    assert pair.calls == [] and out.read_text() == "not a folder"


def test_the_figure_replaces_an_old_one_whole(tmp_path: Path, capsys, pair) -> None:
    """The PNG is written under another name and renamed into place: an old ``following.png``
    (here also linked as ``kept.png``) is replaced, not overwritten where it lies."""
    old = tmp_path / "following.png"
    old.write_bytes(b"old figure")
    os.link(old, tmp_path / "kept.png")
    _demo(capsys, "--out", str(tmp_path))
    assert (tmp_path / "kept.png").read_bytes() == b"old figure"
    assert old.read_bytes()[:8] == PNG
    assert sorted(p.name for p in tmp_path.iterdir()) == ["following.png", "kept.png"]
