"""Emergence times: a Poisson process of rate θ over a window, or times read from a file."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np

from contract.checks import check_number
from pathstats.emergence import check_span

#: The paper's rate (1/s) and window (s) of Sec. 3.2.
PAPER_RATE = 0.961
PAPER_WINDOW = (0.0, 200.0)


#: the most vehicles of a truth population (the paper's has 198)
MAX_VEHICLES = 20_000

def check_window(window: tuple[float, float], name: str = "window") -> tuple[float, float]:
    """``window`` as floats; raises ``ValueError`` naming it (``name``) when empty, not
    finite or longer than :data:`pathstats.emergence.MAX_SPAN_S`."""
    t0 = check_number(f"{name} start (s)", window[0])
    t1 = check_number(f"{name} end (s)", window[1])
    if t1 <= t0:
        raise ValueError(f"{name} [{t0:g}, {t1:g}] s is empty: the end must be after the start")
    check_span(t0, t1, f"{name} [{t0:g}, {t1:g}] s")
    return t0, t1


def check_expected_count(rate: float, window: tuple[float, float]) -> float:
    """The expected number of emergences, ``rate`` times the window's length; raises
    ``ValueError`` above :data:`MAX_VEHICLES`."""
    n = rate * (window[1] - window[0])
    if n > MAX_VEHICLES:
        raise ValueError(f"rate {rate:g} 1/s over the window [{window[0]:g}, {window[1]:g}] s "
                         f"is {n:.3g} vehicles expected, more than a population's "
                         f"{MAX_VEHICLES}: lower the rate or shorten the window")
    return n


def poisson_times(rate: float, window: tuple[float, float], rng: np.random.Generator
                  ) -> np.ndarray:
    """Sorted emergence times of a Poisson process of ``rate`` (1/s) on ``window`` (s): the
    count is Poisson(rate·T), the times uniform given the count."""
    check_number("rate (1/s)", rate, gt=0)
    t0, t1 = check_window(window)
    check_expected_count(rate, (t0, t1))
    n = int(rng.poisson(rate * (t1 - t0)))
    return np.sort(rng.uniform(t0, t1, n))


def read_times(path: str | Path) -> np.ndarray:
    """Emergence times (s) from a text file: one number per line, or a CSV whose first column
    (or column ``t``) holds them; blank lines and ``#`` comments are skipped. Errors name the
    file and the line."""
    path = Path(path)
    if path.is_dir():
        raise ValueError(f"{path}: is a folder, not an emergence-times file")
    if not path.is_file():
        raise FileNotFoundError(f"{path}: no such emergence-times file")
    times: list[float] = []
    col = 0
    first = True  # the first line that is not blank or a comment may be a header
    for line_no, raw in enumerate(path.read_text(encoding="utf-8").splitlines(), start=1):
        line = raw.split("#", 1)[0].strip()
        if not line:
            continue
        fields = [f.strip() for f in line.split(",")]
        header, first = first and not _is_number(fields[0]), False
        if header:
            if "t" in fields:
                col = fields.index("t")
            continue  # a header row
        try:
            v = float(fields[col])
        except (ValueError, IndexError):
            raise ValueError(f"{path}: line {line_no}: emergence time "
                             f"{fields[col] if col < len(fields) else '(none)'!r} is not a "
                             "number") from None
        if not math.isfinite(v):
            raise ValueError(f"{path}: line {line_no}: emergence time {v} is not finite")
        times.append(v)
    if not times:
        raise ValueError(f"{path}: no emergence times")
    if len(times) > MAX_VEHICLES:
        raise ValueError(f"{path}: {len(times)} emergence times, more than a population's "
                         f"{MAX_VEHICLES}")
    if min(times) == max(times):
        what = "one emergence time" if len(times) == 1 else f"{len(times)} emergence times, all"
        raise ValueError(f"{path}: {what} at {times[0]:g} s: need two distinct times at least "
                         "(the window runs from the first to the last)")
    check_span(min(times), max(times), f"{path}: emergence times")
    return np.sort(np.asarray(times, float))


def _is_number(s: str) -> bool:
    try:
        float(s)
    except ValueError:
        return False
    return True
