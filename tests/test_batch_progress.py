"""The batch progress bar (trials.batch.progress): durations, the ETA recomputed by hand, what
is written to a terminal and to a log, and the optional failed count."""

from __future__ import annotations

import io

from trials.batch.progress import BatchProgress, _duration


class _Terminal(io.StringIO):
    def isatty(self) -> bool:
        return True


def test_durations_read_as_minutes_and_seconds_or_hours_and_minutes() -> None:
    """Hand-worked: 125 s = 2m05s, 59.6 s rounds to 1m00s, 3725 s = 1h02m, 7200 s = 2h00m."""
    assert _duration(125) == "2m05s"
    assert _duration(59.6) == "1m00s"
    assert _duration(3725) == "1h02m"
    assert _duration(7200) == "2h00m"


def test_the_eta_is_this_runs_mean_time_per_trial_times_the_trials_left() -> None:
    """30 s for 3 of 12 trials: 10 s each, 9 left, ETA 1m30s."""
    bar = BatchProgress(stream=io.StringIO())
    bar._t0 -= 30.0
    line = bar.line(3, 0, 12)
    assert "3/12 done" in line and "ETA 1m30s" in line


def test_a_log_gets_one_line_per_finished_trial_and_nothing_before() -> None:
    """Not a terminal: the call before any trial finished writes nothing, then each call one
    line; closing adds nothing."""
    log = io.StringIO()
    bar = BatchProgress(stream=log)
    bar(0, 0, 3)
    assert log.getvalue() == ""
    bar(1, 0, 3)
    bar(2, 1, 3)
    bar.close()
    lines = log.getvalue().splitlines()
    assert len(lines) == 2 and log.getvalue().endswith("\n")
    assert "1/3 done" in lines[0] and "2/3 done, 1 failed" in lines[1]


def test_a_terminal_gets_one_line_redrawn_in_place() -> None:
    """A terminal: every call redraws the line from its start (no new line), the empty bar at
    0 included; closing ends the line once."""
    term = _Terminal()
    bar = BatchProgress(stream=term)
    for done in range(3):
        bar(done, 0, 2)
    assert "\n" not in term.getvalue()
    assert term.getvalue().count("\r") == 3
    assert term.getvalue().split("\r")[-1].strip().startswith("loomlab batch [")
    bar.close()
    assert term.getvalue().count("\n") == 1 and term.getvalue().endswith("\n")


def test_without_failures_the_count_is_left_out_and_the_unit_follows_the_counts() -> None:
    bar = BatchProgress(stream=io.StringIO(), unit="steps", failures=False)
    line = bar.line(2, 1, 4)
    assert "2/4 steps" in line and "failed" not in line


def test_a_run_with_nothing_to_do_shows_a_full_bar() -> None:
    """No trial to run (all finished before): the bar is full, not empty."""
    bar = BatchProgress(stream=io.StringIO(), width=10)
    assert "[##########]" in bar.line(0, 0, 0)
    assert "[#####-----]" in bar.line(5, 0, 10)
