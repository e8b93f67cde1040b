"""A small text progress bar on stderr for long runs (no dependency)."""

from __future__ import annotations

import sys
import time
from typing import TextIO


class ProgressBar:
    """``bar(done, total)`` redraws a one-line bar, once the run has lasted ``after_s`` seconds.

    On a terminal the line is redrawn in place at most ``rate_hz`` times a second; elsewhere
    (CI logs) a line is written at every 10% step. :meth:`close` ends the line.
    """

    def __init__(self, label: str, *, stream: TextIO | None = None, after_s: float = 2.0,
                 rate_hz: float = 5.0, width: int = 30) -> None:
        self.label = label
        self.stream = stream if stream is not None else sys.stderr
        self.after_s = after_s
        self.period = 1.0 / rate_hz
        self.width = width
        self._t0 = time.monotonic()
        self._last = 0.0
        self._decile = -1
        self._shown = False
        self._tty = bool(getattr(self.stream, "isatty", lambda: False)())

    def __call__(self, done: float, total: float) -> None:
        now = time.monotonic()
        if now - self._t0 < self.after_s or total <= 0:
            return
        frac = min(1.0, max(0.0, done / total))
        if self._tty:
            if now - self._last < self.period:
                return
            self._last = now
            filled = int(round(frac * self.width))
            bar = "#" * filled + "-" * (self.width - filled)
            self.stream.write(f"\r{self.label} [{bar}] {100 * frac:5.1f}%  "
                              f"{done:6.1f}/{total:.0f} s sim, {now - self._t0:5.1f} s wall")
        else:
            decile = int(frac * 10)
            if decile <= self._decile:
                return
            self._decile = decile
            self.stream.write(f"{self.label}: {10 * decile}% ({now - self._t0:.1f} s wall)\n")
        self.stream.flush()
        self._shown = True

    def close(self) -> None:
        """End the bar's line (if one was drawn)."""
        if self._shown and self._tty:
            self.stream.write("\n")
            self.stream.flush()
