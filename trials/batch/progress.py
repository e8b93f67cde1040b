"""A one-line progress bar of a batch on stderr: done and failed counts and the ETA."""

from __future__ import annotations

import sys
import time
from typing import TextIO


def _duration(seconds: float) -> str:
    s = int(round(seconds))
    return f"{s // 3600}h{s % 3600 // 60:02d}m" if s >= 3600 else f"{s // 60}m{s % 60:02d}s"


class BatchProgress:
    """``bar(done, failed, total, skipped)``: redrawn in place on a terminal; elsewhere (logs,
    CI) one line per finished trial. The ETA extrapolates this run's mean time per trial."""

    def __init__(self, label: str = "loomlab batch", stream: TextIO | None = None,
                 width: int = 24, *, unit: str = "done", failures: bool = True) -> None:
        """``unit`` follows the counts (``3/10 done``); ``failures=False`` leaves out the
        failed count (a run whose steps do not fail one by one)."""
        self.label, self.width, self.skipped = label, width, 0
        self.unit, self.failures = unit, failures
        self.stream = stream if stream is not None else sys.stderr
        self._tty = bool(getattr(self.stream, "isatty", lambda: False)())
        self._t0 = time.monotonic()
        self._shown = False

    def line(self, done: int, failed: int, total: int) -> str:
        """The text of the bar."""
        elapsed = time.monotonic() - self._t0
        frac = done / total if total else 1.0
        filled = int(round(frac * self.width))
        eta = _duration(elapsed / done * (total - done)) if done else "?"
        skip = f", {self.skipped} skipped" if self.skipped else ""
        fail = f", {failed} failed" if self.failures else ""
        return (f"{self.label} [{'#' * filled}{'-' * (self.width - filled)}] {done}/{total} "
                f"{self.unit}{fail}{skip}, {_duration(elapsed)} elapsed, ETA {eta}")

    def __call__(self, done: int, failed: int, total: int, skipped: int = 0) -> None:
        self.skipped = skipped
        text = self.line(done, failed, total)
        if self._tty:
            self.stream.write("\r" + text + "  ")
        elif done:
            self.stream.write(text + "\n")
        self.stream.flush()
        self._shown = True

    def close(self) -> None:
        """End the bar's line."""
        if self._shown and self._tty:
            self.stream.write("\n")
            self.stream.flush()
