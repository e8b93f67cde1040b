"""Voting over binned loom values (the paper's Fig. 12c).

Raw per-track loom is noisy (it even goes negative), so a region or a landmark is given the loom
most of its tracks agree on: the values are binned into a histogram of ``bin_width`` over
``[loom_min, loom_max)``, the winning bin is the one with the most votes in it and its two
neighbours (so a cluster split by a bin edge is not penalised), and the estimate is the median of
the values in those three bins. The support is how many tracks fell into them.

Robust fallback: with fewer than ``min_support`` votes in the winning bins, the median of all
values is used instead if at least ``min_support_fallback`` values lie within
``fallback_spread`` of it (``fallback=True``); otherwise the vote is invalid.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any, NamedTuple

import numpy as np
from numpy.typing import ArrayLike, NDArray

from vision.errors import VisionConfigError


@dataclass(frozen=True)
class VotingConfig:
    """Histogram voting settings (see the module docstring).

    Attributes:
        bin_width: bin width in 1/s.
        loom_min, loom_max: histogram range in 1/s; values outside do not vote.
        min_support: fewest votes in the winning bins for a regular vote.
        min_support_fallback: fewest values near the median for the fallback.
        fallback_spread: half-width (1/s) around the median counted by the fallback.
    """

    bin_width: float = 0.1
    loom_min: float = -2.0
    loom_max: float = 6.0
    min_support: int = 3
    min_support_fallback: int = 2
    fallback_spread: float = 0.2

    def __post_init__(self) -> None:
        if not self.bin_width > 0.0:
            raise VisionConfigError(f"bin_width must be > 0, got {self.bin_width!r}")
        if not self.loom_max > self.loom_min:
            raise VisionConfigError(
                f"loom_max ({self.loom_max}) must exceed loom_min ({self.loom_min})")
        if self.min_support < 1 or self.min_support_fallback < 1:
            raise VisionConfigError("min_support and min_support_fallback must be >= 1")
        if not self.fallback_spread > 0.0:
            raise VisionConfigError(f"fallback_spread must be > 0, got {self.fallback_spread!r}")

    @property
    def n_bins(self) -> int:
        return math.ceil((self.loom_max - self.loom_min) / self.bin_width)

    @property
    def edges(self) -> NDArray[np.float64]:
        """Bin edges (n_bins + 1,) in 1/s."""
        return self.loom_min + self.bin_width * np.arange(self.n_bins + 1)


class Vote(NamedTuple):
    """Outcome of one vote.

    Attributes:
        loom: the voted loom (1/s); 0 when invalid.
        support: tracks that support it.
        valid: whether a value was found.
        fallback: True when the robust fallback produced it.
        winner: index of the winning bin (-1 when none).
        counts: (n_bins,) votes per bin.
        members: (N,) bool, the values that support the result.
    """

    loom: float
    support: int
    valid: bool
    fallback: bool
    winner: int
    counts: NDArray[np.int64]
    members: NDArray[np.bool_]


def fast_median(x: NDArray[np.float64]) -> float:
    """Median of a non-empty 1-D array (``np.median`` without its overhead on small arrays)."""
    xs = np.sort(x)
    n = len(xs)
    return float(0.5 * (xs[(n - 1) // 2] + xs[n // 2]))


def _median_of(values: list[float]) -> float:
    """:func:`fast_median` of a non-empty list of floats without NaN, with the same result (a
    zero in the middle goes through numpy: the order of ``-0.0`` and ``0.0`` is its sort's)."""
    xs = sorted(values)
    n = len(xs)
    lo, hi = xs[(n - 1) // 2], xs[n // 2]
    if lo == 0.0 or hi == 0.0:
        return fast_median(np.array(values))
    return 0.5 * (lo + hi)


def _bins(lam: NDArray[np.float64], c: VotingConfig, nb: int
          ) -> tuple[NDArray[np.int64], NDArray[np.bool_]]:
    """Each value's bin (``-10`` outside the histogram) and whether it is inside (of ``nb``
    bins)."""
    finite = np.isfinite(lam)
    all_finite = np.count_nonzero(finite) == len(lam)
    idx = np.floor(((lam if all_finite else np.where(finite, lam, c.loom_min - 1.0))
                    - c.loom_min) / c.bin_width)
    inside = (idx >= 0) & (idx < nb)
    if not all_finite:
        inside &= finite
    return np.where(inside, idx, -10).astype(np.int64), inside


def _winners(counts: NDArray[np.int64], total: int | None = None) -> NDArray[np.int64]:
    """Winning bin per row of ``counts`` (..., n_bins): most votes in the bin and its two
    neighbours; ties go to the larger own count, then to the lower loom. ``total``:
    ``counts.sum()``, when the caller knows it."""
    window = counts.copy()
    window[..., 1:] += counts[..., :-1]
    window[..., :-1] += counts[..., 1:]
    # own counts only break ties of the window sums
    big = (int(counts.sum()) if total is None else total) + 1
    return np.argmax(window * big + counts, axis=-1)


#: Up to this many values :func:`vote_loom` bins and counts them in floats (a landmark's
#: votes, a handful of tracks each, cost fewer Python steps than numpy calls).
FEW_VALUES = 32


def vote_loom(values: ArrayLike, config: VotingConfig | None = None) -> Vote:
    """Vote over per-track loom ``values`` (1/s); non-finite values are ignored."""
    c = config if config is not None else VotingConfig()
    lam = np.asarray(values, dtype=np.float64).ravel()
    nb = c.n_bins
    return (_vote_few if len(lam) <= FEW_VALUES else _vote_many)(lam, c, nb)


def _vote_many(lam: NDArray[np.float64], c: VotingConfig, nb: int) -> Vote:
    """:func:`vote_loom` of a 1-D float array in numpy (``nb`` bins)."""
    members = np.zeros(len(lam), bool)
    idx, inside = _bins(lam, c, nb)
    voted = idx[inside]
    counts = np.bincount(voted, minlength=nb)[:nb]
    if not len(voted):
        return Vote(0.0, 0, False, False, -1, counts, members)
    winner = int(_winners(counts, len(voted)))
    sel = inside & (np.abs(idx - winner) <= 1)
    support = int(np.count_nonzero(sel))
    if support >= c.min_support:
        return Vote(fast_median(lam[sel]), support, True, False, winner, counts, sel)
    med = fast_median(lam[inside])
    near = inside & (np.abs(lam - med) <= c.fallback_spread)
    n_near = int(np.count_nonzero(near))
    if n_near >= c.min_support_fallback:
        return Vote(fast_median(lam[near]), n_near, True, True, winner, counts, near)
    return Vote(0.0, 0, False, True, winner, counts, members)


def _vote_few(lam: NDArray[np.float64], c: VotingConfig, nb: int) -> Vote:
    """:func:`vote_loom` of a few values, with the same result, in floats and ints: a value is
    inside the histogram when ``q = (λ - loom_min) / bin_width`` lies in ``[0, nb)`` (exactly
    when ``floor(q)`` does), the winner as :func:`_winners` picks it, the medians as
    :func:`fast_median` gives them."""
    n = len(lam)
    vals = lam.tolist()
    lo, bw = c.loom_min, c.bin_width
    pos: list[int] = []  # the values inside the histogram, and their bins
    bins: list[int] = []
    for i, x in enumerate(vals):
        q = (x - lo) / bw
        if 0.0 <= q < nb:  # (False for NaN; infinite values give infinite q)
            pos.append(i)
            bins.append(math.floor(q))
    if not pos:
        return Vote(0.0, 0, False, False, -1, np.zeros(nb, np.int64), np.zeros(n, bool))
    counts = np.bincount(bins, minlength=nb)
    tally: dict[int, int] = {}
    for k in bins:
        tally[k] = tally.get(k, 0) + 1
    # The window sum first, the own count breaks ties, then the lowest bin; only bins next to
    # a voted one can win (the others score 0). Bins -1 and nb are never voted.
    big = len(pos) + 1
    winner, best = -1, -1
    for j in sorted({j for k in tally for j in (k - 1, k, k + 1) if 0 <= j < nb}):
        own = tally.get(j, 0)
        score = (tally.get(j - 1, 0) + own + tally.get(j + 1, 0)) * big + own
        if score > best:
            winner, best = j, score
    sel = [i for i, k in zip(pos, bins, strict=True) if -1 <= k - winner <= 1]
    if len(sel) >= c.min_support:
        return Vote(_median_of([vals[i] for i in sel]), len(sel), True, False, winner, counts,
                    _mask(n, sel))
    med = _median_of([vals[i] for i in pos])
    near = [i for i in pos if abs(vals[i] - med) <= c.fallback_spread]
    if len(near) >= c.min_support_fallback:
        return Vote(_median_of([vals[i] for i in near]), len(near), True, True, winner, counts,
                    _mask(n, near))
    return Vote(0.0, 0, False, True, winner, counts, np.zeros(n, bool))


def _mask(n: int, rows: list[int]) -> NDArray[np.bool_]:
    """A boolean array of ``n`` entries, True at ``rows``."""
    out = np.zeros(n, bool)
    out[rows] = True
    return out


def vote_regions(columns: ArrayLike, values: ArrayLike, width: int, n_regions: int,
                 config: VotingConfig | None = None) -> list[Vote]:
    """One :func:`vote_loom` per vertical image strip: ``n_regions`` strips of equal width over
    an image ``width`` px wide; ``columns`` are the tracks' ``u`` coordinates. Strips without a
    regular winner fall back as in :func:`vote_loom`."""
    if n_regions < 1:
        raise VisionConfigError(f"n_regions must be >= 1, got {n_regions!r}")
    c = config if config is not None else VotingConfig()
    u = np.asarray(columns, dtype=np.float64).ravel()
    lam = np.asarray(values, dtype=np.float64).ravel()
    region = np.clip((u * n_regions / width).astype(np.int64), 0, n_regions - 1)
    nb = c.n_bins
    idx, inside = _bins(lam, c, nb)
    counts = np.bincount(region[inside] * nb + idx[inside],
                         minlength=n_regions * nb).reshape(n_regions, nb)
    winners = _winners(counts)
    out = []
    for k in range(n_regions):
        mine = region == k
        if not (inside & mine).any():
            out.append(Vote(0.0, 0, False, False, -1, counts[k], np.zeros(0, bool)))
            continue
        sel = inside & mine & (np.abs(idx - winners[k]) <= 1)
        support = int(sel.sum())
        if support >= c.min_support:
            out.append(Vote(fast_median(lam[sel]), support, True, False, int(winners[k]), counts[k],
                            sel[mine]))
        else:
            v = vote_loom(lam[mine], c)
            out.append(v._replace(counts=counts[k]))
    return out


class LazyVote:
    """:func:`vote_loom` of the given arguments, computed on first use (:attr:`vote`)."""

    def __init__(self, *args: Any) -> None:
        self._args = args
        self._vote: Vote | None = None

    @property
    def vote(self) -> Vote:
        """The vote."""
        if self._vote is None:
            self._vote = vote_loom(*self._args)
        return self._vote


class LazyRegionVotes(Sequence):
    """:func:`vote_regions` of the given arguments, computed on first use: a sequence of
    :class:`Vote` (the strips' votes feed only overlays and logs, not the percept)."""

    def __init__(self, *args: Any) -> None:
        self._args = args
        self._votes: list[Vote] | None = None

    def _get(self) -> list[Vote]:
        if self._votes is None:
            self._votes = vote_regions(*self._args)
        return self._votes

    def __getitem__(self, k: Any) -> Any:
        return self._get()[k]

    def __len__(self) -> int:
        return len(self._get())
