"""What ``loomlab stats PATHS.csv`` prints and writes, against its own ``stats.json``.

The tracks are the hand-worked set of :func:`tests.test_pathstats._lines_and_late_starters`
(22 lines crossing the analysed range, 8 more first seen past x = 0, emerging at 0, 3, ...,
63 s and 100, 103, ..., 121 s): each printed line must say what stats.json holds, and
``--no-figures`` must write stats.json alone. The ``--window`` check is pinned on its own
(it holds the emergence times from T0 to T1, both included).
"""

from __future__ import annotations

import json
from pathlib import Path

import pytest

from pathstats.tracks import write_tracks
from tests.cli_helpers import fail
from tests.test_pathstats import _lines_and_late_starters
from trials.cli.main import main
from trials.cli.stats import _check_window_holds


@pytest.fixture(scope="module")
def paths_csv(tmp_path_factory: pytest.TempPathFactory) -> Path:
    tracks, _, _ = _lines_and_late_starters()
    return write_tracks(tmp_path_factory.mktemp("stats") / "late.csv", tracks)


def _fmt(r: float | None) -> str:
    return "n/a" if r is None else f"{r:+.3f}"


def test_the_printed_summary_is_stats_json(paths_csv: Path, tmp_path: Path, capsys) -> None:
    """Pins: each printed line is the stats.json value it names, and --no-figures writes
    stats.json alone and says so."""
    out = tmp_path / "o"
    capsys.readouterr()
    assert main(["stats", str(paths_csv), "--no-figures", "--out", str(out)]) == 0
    lines = capsys.readouterr().out.splitlines()
    assert [p.name for p in out.iterdir()] == ["stats.json"]
    s = json.loads((out / "stats.json").read_text())
    classes = ", ".join(f"{k} {v}" for k, v in s["classes"].items())
    assert s["trajectories"] == 22 and s["left_out"]["start_past_x_min"] == 8
    assert lines[0] == (f"30 trajectories in {paths_csv}, 22 reach the analysed x range (8 "
                        f"start past x = 0 m and are left out); pairs {s['pairs']}, classes "
                        f"{classes}")
    mp = s["mean_path"]
    assert mp["message"] is None or mp["message"] == ""
    assert lines[1] == (f"ellipses at {mp['steps']} steps, mean major semi-axis "
                        f"{mp['major_mean_m']:.3f} m")
    g = s["groups"]["G2_minus_G1_mean_y_m"]
    assert lines[2] == "G2 - G1 mean y: " + ("n/a" if g is None else f"{g:+.3f} m")
    r = {k: _fmt(v["r"]) for k, v in s["correlations"].items()}
    assert lines[3] == f"R: window {r['window']}, mean y {r['mean_y']}, route {r['route']}"
    assert lines[4] == f"wrote {out}/stats.json"
    assert len(lines) == 5


def test_a_rate_of_zero_is_refused_before_any_output(paths_csv: Path, tmp_path: Path,
                                                      capsys) -> None:
    """Pins: ``--rate`` must be above 0 (a Poisson rate), refused in one line before --out is
    made."""
    out = tmp_path / "o"
    fail(capsys, ["stats", str(paths_csv), "--rate", "0", "--no-figures", "--out", str(out)],
         "--rate", "> 0")
    assert not out.exists()


@pytest.mark.parametrize("window", [(63.0, 70.0), (61.0, 63.0), (63.0, 63.5)])
def test_a_window_holds_the_emergences_at_its_ends(window: tuple[float, float]) -> None:
    """Pins: an emergence exactly at T0 or T1 lies inside the window (no error)."""
    _check_window_holds(window, [0.0, 3.0, 60.0, 63.0, 100.0], "p.csv")


@pytest.mark.parametrize("window", [(63.5, 70.0), (101.0, 102.0)])
def test_a_window_between_the_emergences_is_refused(window: tuple[float, float]) -> None:
    """Pins: a window holding no emergence time is refused, naming the span of the times."""
    with pytest.raises(ValueError, match=r"holds none of the 5 emergence times of p\.csv "
                                         r"\(0 to 100 s\)"):
        _check_window_holds(window, [0.0, 3.0, 60.0, 63.0, 100.0], "p.csv")


def test_a_window_start_far_before_the_first_emergence_is_warned(caplog) -> None:
    """Pins the warning of an empty start, by hand: 10 emergences at 100..109 s in the window
    [0, 110] s give the rate 10 / 110 s (the 20 emergences after the window do not count);
    its empty start of 100 s has probability exp(-100 / 11) = 1.1e-4 < 1e-3. The empty end
    (1 s, 0.91) is not warned of."""
    times = [100.0 + k for k in range(10)] + [150.0 + k for k in range(20)]
    with caplog.at_level("WARNING", logger="trials.cli.stats"):
        _check_window_holds((0.0, 110.0), times, "p.csv")
    [msg] = [r.getMessage() for r in caplog.records]
    assert msg.startswith("--window [0, 110] s: its start holds no emergence for 100 s, which "
                          "a Poisson process at the window's rate 0.09091/s leaves with "
                          "probability 1.1e-04")


def test_an_empty_start_likelier_than_1e_3_is_not_warned(caplog) -> None:
    """Pins the docstring's bound, by hand: emergences at 60, 65, ..., 105 s in [0, 110] s
    (rate 10 / 110 s) leave the empty start of 60 s with probability exp(-60 / 11) = 4.3e-3,
    not below 1e-3: no warning."""
    with caplog.at_level("WARNING", logger="trials.cli.stats"):
        _check_window_holds((0.0, 110.0), [60.0 + 5 * k for k in range(10)], "p.csv")
    assert not caplog.records
