"""Emergence times against a Poisson process (the paper's Sec. 3.2).

- :func:`window_counts`: the number of emergences in each ``bin_s`` (1 s) bin of a window, and
  the empirical P(0), P(1), P(>= 2) with their standard errors;
- :func:`poisson_probabilities`: the same probabilities of a Poisson process of rate θ:
  ``e^-θ``, ``θ e^-θ`` and the rest (0.3825, 0.3676, 0.2499 for θ = 0.961 and 1 s);
- :func:`ks_poisson`: Kolmogorov-Smirnov tests (:func:`scipy.stats.kstest`) against a Poisson
  process. The primary one (``p``) is exact: given their number, the times of a homogeneous
  Poisson process are independent and uniform on the window, so the times are tested against the
  uniform distribution. The second (``p_gaps``) tests the inter-arrival times (the first from
  the window's start) against the exponential distribution of rate θ, so it also checks the
  rate; it is slightly conservative, because gaps that do not fit in the window are never seen
  (over 2,000 simulated windows of θ = 0.961 and 200 s it passes 94 % at the 5 % level, the
  uniform test 95 %). With no θ given the rate is estimated as ``n / T``;
- :func:`sampled_rate`: θ̄(t), the number in ``[t, t + T]`` over ``T`` (the paper's Fig. 3).

**Limits.** The counts and θ̄(t) are computed on grids over the window: at most
:data:`MAX_BINS` bins or samples (1,000,000), so a window of emergence times spans at most
:data:`MAX_SPAN_S` (10^6 s, 11.6 days, at the default 1 s bins); a longer one is refused by
:func:`check_span` (one line naming the input, the span and the limit; times in ns, as ROS
stamps are, exceed it at once) instead of exhausting memory.
"""

from __future__ import annotations

import math
from collections.abc import Sequence

import numpy as np
from scipy import stats

#: the most bins (window_counts) or samples (sampled_rate) of one window's grid
MAX_BINS = 1_000_000
#: the longest span (s) of emergence times or of a window: MAX_BINS bins of 1 s
MAX_SPAN_S = 1e6


def check_span(t0: float, t1: float, what: str = "window") -> None:
    """Raise ``ValueError`` naming ``what`` when ``[t0, t1]`` spans more than
    :data:`MAX_SPAN_S`."""
    if t1 - t0 > MAX_SPAN_S:
        raise ValueError(f"{what}: the span {t1 - t0:.10g} s ({t0:g} to {t1:g} s) is longer than "
                         f"the {MAX_SPAN_S:g} s limit of the emergence statistics ({MAX_BINS:,} "
                         f"bins of 1 s); times must be in seconds")


def _grid_size(span: float, step: float, what: str) -> None:
    """Refuse a grid of more than :data:`MAX_BINS` steps of ``step`` over ``span``."""
    n = span / step
    if not n <= MAX_BINS:
        raise ValueError(f"{what}: {span:g} s in steps of {step:g} s is {n:.3g} steps, more "
                         f"than the limit of {MAX_BINS:,}")


def _window(window: tuple[float, float]) -> tuple[float, float]:
    t0, t1 = float(window[0]), float(window[1])
    if not (math.isfinite(t0) and math.isfinite(t1)) or t1 <= t0:
        raise ValueError(f"window [{t0:g}, {t1:g}] s is empty: the end must be after the start")
    check_span(t0, t1)
    return t0, t1


def poisson_probabilities(rate: float, bin_s: float = 1.0) -> dict[str, float]:
    """P(0), P(1), P(>= 2) per bin of a Poisson process of ``rate`` (1/s)."""
    mu = rate * bin_s
    p0 = math.exp(-mu)
    p1 = mu * p0
    return {"P0": p0, "P1": p1, "P2+": 1.0 - p0 - p1}


def window_counts(times: Sequence[float], window: tuple[float, float],
                  bin_s: float = 1.0) -> dict:
    """Counts per bin of the window and the empirical probabilities with standard errors.

    The window holds ``floor((t1 - t0) / bin_s)`` whole bins ``[t0 + k bin_s, t0 + (k+1)
    bin_s)`` (a partial bin at its end is dropped); a time equal to ``t1`` counts in the last
    bin when that bin ends at ``t1``."""
    t0, t1 = _window(window)
    _grid_size(t1 - t0, bin_s, f"window [{t0:g}, {t1:g}] s")
    n_bins = int(math.floor((t1 - t0) / bin_s + 1e-9))
    if n_bins < 1:
        raise ValueError(f"window [{t0:g}, {t1:g}] s is shorter than one {bin_s:g} s bin")
    t = np.asarray(times, float)
    edges = t0 + bin_s * np.arange(n_bins + 1)
    # bins are [edge_k, edge_k+1); the last is closed only where it ends the window (a time on
    # its end is in the window), not where a partial bin past it is dropped
    k = np.searchsorted(edges, t, side="right") - 1
    if t1 - edges[-1] <= 1e-9 * bin_s:
        k[t == edges[-1]] = n_bins - 1
    counts = np.bincount(k[(k >= 0) & (k < n_bins)], minlength=n_bins)
    probs = {"P0": float(np.mean(counts == 0)), "P1": float(np.mean(counts == 1)),
             "P2+": float(np.mean(counts >= 2))}
    se = {k: math.sqrt(v * (1 - v) / n_bins) for k, v in probs.items()}
    return {"bins": n_bins, "probabilities": probs, "standard_errors": se}


def ks_poisson(times: Sequence[float], window: tuple[float, float],
               rate: float | None = None) -> dict:
    """The KS test of the emergences inside ``window`` against a Poisson process."""
    t0, t1 = _window(window)
    t = np.sort(np.asarray(times, float))
    t = t[(t >= t0) & (t <= t1)]
    if len(t) < 2:
        return {"n": int(len(t)), "rate": rate, "statistic": None, "p": None,
                "p_gaps": None, "estimated_rate": False}
    estimated = rate is None
    theta = len(t) / (t1 - t0) if rate is None else float(rate)
    gaps = np.diff(np.concatenate([[t0], t]))
    uniform = stats.kstest(t, "uniform", args=(t0, t1 - t0))
    expon = stats.kstest(gaps, "expon", args=(0.0, 1.0 / theta))
    return {"n": int(len(t)), "rate": theta, "statistic": float(uniform.statistic),
            "p": float(uniform.pvalue), "p_gaps": float(expon.pvalue),
            "estimated_rate": estimated}


def sampled_rate(times: Sequence[float], window_s: float = 120.0, step_s: float = 1.0,
                 span: tuple[float, float] | None = None) -> tuple[np.ndarray, np.ndarray]:
    """θ̄(t) = (number of times in ``[t, t + window_s]``) / ``window_s`` for ``t`` every
    ``step_s`` over ``span`` (default: from the first time to the last minus the window)."""
    t = np.sort(np.asarray(times, float))
    if len(t) == 0:
        return np.zeros(0), np.zeros(0)
    lo, hi = span if span is not None else (t[0], max(t[0], t[-1] - window_s))
    _grid_size(hi - lo, step_s, f"sampled rate over [{lo:g}, {hi:g}] s")
    starts = np.arange(lo, hi + 1e-9, step_s)
    counts = (np.searchsorted(t, starts + window_s, side="right")
              - np.searchsorted(t, starts, side="left"))
    return starts, counts / window_s
