"""The text progress bar of the long commands (:class:`trials.cli.progress.ProgressBar`).

A fake clock stands in for ``time.monotonic``, so each test says exactly how long the run has
lasted; the expected lines follow the class docstring (silent until ``after_s``, a line per
10 % step off a terminal, an in-place redraw at most ``rate_hz`` times a second on one).
"""

from __future__ import annotations

import io
import types

import pytest

import trials.cli.progress as progress
from trials.cli.progress import ProgressBar


class Clock:
    """A ``time`` stand-in whose ``monotonic()`` returns :attr:`now`, set by the test."""

    def __init__(self) -> None:
        self.now = 100.0

    def monotonic(self) -> float:
        return self.now


class Terminal(io.StringIO):
    """A stream that says it is a terminal."""

    def isatty(self) -> bool:
        return True


@pytest.fixture
def clock(monkeypatch: pytest.MonkeyPatch) -> Clock:
    c = Clock()
    monkeypatch.setattr(progress, "time", types.SimpleNamespace(monotonic=c.monotonic))
    return c


def test_nothing_is_shown_before_the_run_has_lasted_after_s(clock: Clock) -> None:
    """Pins: silent before ``after_s`` seconds, drawing once exactly ``after_s`` have passed."""
    out = io.StringIO()
    bar = ProgressBar("loomlab run", stream=out, after_s=3.0)
    clock.now += 2.999
    bar(5.0, 10.0)
    assert out.getvalue() == ""
    clock.now += 0.001  # it has now lasted 3 s
    bar(5.0, 10.0)
    assert out.getvalue() == "loomlab run: 50% (3.0 s wall)\n"


def test_off_a_terminal_one_line_per_ten_percent_step(clock: Clock) -> None:
    """Pins: a line at each new 10 % step only (none repeated, none for a step not reached),
    with the percentage of the step and the wall time; no line end is added by close()."""
    out = io.StringIO()
    bar = ProgressBar("loomlab batch", stream=out, after_s=0.0)
    for done, wall in ((0.5, 1.0), (1.0, 2.0), (1.9, 3.0), (2.0, 4.0), (7.3, 5.5)):
        clock.now = 100.0 + wall
        bar(done, 10.0)
    bar.close()
    assert out.getvalue().splitlines() == ["loomlab batch: 0% (1.0 s wall)",
                                           "loomlab batch: 10% (2.0 s wall)",
                                           "loomlab batch: 20% (4.0 s wall)",
                                           "loomlab batch: 70% (5.5 s wall)"]
    assert out.getvalue().endswith(")\n")


def test_done_past_the_total_is_shown_as_complete(clock: Clock) -> None:
    """Pins: the fraction is clamped to [0, 1]: more than the total done reads 100 %."""
    out = io.StringIO()
    bar = ProgressBar("x", stream=out, after_s=0.0)
    bar(12.5, 10.0)
    bar(13.0, 10.0)
    assert out.getvalue() == "x: 100% (0.0 s wall)\n"


def test_a_zero_total_draws_nothing(clock: Clock) -> None:
    """Pins: ``total <= 0`` (nothing to do) draws nothing and does not fail."""
    out = Terminal()
    bar = ProgressBar("x", stream=out, after_s=0.0)
    bar(0.0, 0.0)
    bar(1.0, -1.0)
    bar.close()
    assert out.getvalue() == ""


def test_on_a_terminal_the_bar_is_redrawn_in_place_at_most_rate_hz(clock: Clock) -> None:
    """Pins: on a terminal each draw starts with a carriage return, redraws come at most
    ``rate_hz`` times a second (4 Hz: 0.25 s apart), the bar has ``width`` cells filled to the
    nearest cell, and close() ends the line."""
    out = Terminal()
    bar = ProgressBar("loomlab run", stream=out, after_s=0.0, rate_hz=4.0, width=10)
    clock.now += 1.0
    bar(2.5, 10.0)  # 25 %: 2.5 cells -> 2 (half to even)
    clock.now += 0.125  # too soon after the last draw
    bar(3.0, 10.0)
    clock.now += 0.125  # 0.25 s after the last draw
    bar(3.5, 10.0)  # 35 %: 3.5 cells -> 4 (nearest even)
    clock.now += 0.25
    bar(3.6, 10.0)  # 36 %: 3.6 cells -> 4, not 3
    bar.close()
    draws = out.getvalue().split("\r")[1:]
    assert [d.split("]")[0] for d in draws] == ["loomlab run [##--------",
                                                "loomlab run [####------",
                                                "loomlab run [####------"]
    assert draws[0].startswith("loomlab run [##--------]  25.0%")
    assert "   2.5/10 s sim" in draws[0] and "1.0 s wall" in draws[0]
    assert "1.2 s wall" in draws[1] and "1.5 s wall" in draws[2]
    assert out.getvalue().endswith("wall\n")
    assert out.getvalue().count("\n") == 1


def test_close_on_a_terminal_before_any_draw_writes_nothing(clock: Clock) -> None:
    """Pins: a bar that never drew (a short run) leaves the terminal untouched on close()."""
    out = Terminal()
    bar = ProgressBar("x", stream=out, after_s=5.0)
    bar(1.0, 2.0)
    bar.close()
    assert out.getvalue() == ""
