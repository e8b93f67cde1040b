"""Leader-follower pairs, the classes C1-C4, the groups G1 / G2 and the three correlations of
the paper's Sec. 3.3.

**Pairs.** Two trajectories form a pair when, sampled at the cameras' rate (131.5 Hz), both are
in view at once and closer than ``max_distance_m`` (10 m) for more than ``min_frames`` (20)
frames. The one that emerged earlier is the leader. The initial distance is their separation at
the first frame both are in view.

**Classes.** C1: in no pair; C2: a leader and never a follower; C3: both; C4: a follower and
never a leader. Groups: G1 = {C1, C2} (the leader group), G2 = {C3, C4} (the follower group).

**Correlations** (Pearson's R, :func:`scipy.stats.pearsonr`):

1. ``window``: for windows of ``window_s`` (40 s) of emergence time, sliding by ``window_step_s``,
   the mean over the window's trajectories of their mean ``y`` against their number;
2. ``mean_y``: per pair, follower mean ``y`` minus leader mean ``y`` against the initial
   distance;
3. ``route``: per pair whose two paths both span the analysed x range, follower route length
   minus leader route length against the initial distance.
"""

from __future__ import annotations

import math
import warnings
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
from scipy import stats

from pathstats.paths import FRAME_RATE_HZ, Path2D

CLASSES = ("C1", "C2", "C3", "C4")
GROUPS = {"G1": ("C1", "C2"), "G2": ("C3", "C4")}


@dataclass(frozen=True)
class Pair:
    """A leader-follower pair (ids), the frames they shared and their initial distance (m)."""

    leader: str
    follower: str
    frames: int
    initial_distance_m: float


def _position_at(p: Path2D, t: np.ndarray) -> np.ndarray:
    return np.column_stack([np.interp(t, p.t, p.smoothed[:, i]) for i in (0, 1)])


def find_pairs(paths: Sequence[Path2D], *, rate_hz: float = FRAME_RATE_HZ,
               max_distance_m: float = 10.0, min_frames: int = 20) -> list[Pair]:
    """Every leader-follower pair among ``paths`` (see the module docstring)."""
    order = sorted(paths, key=lambda p: (p.emergence, p.id))
    pairs = []
    for i, lead in enumerate(order):
        for fol in order[i + 1:]:
            if fol.t[0] > lead.t[-1]:
                break  # sorted by emergence: no later one overlaps either
            t0, t1 = max(lead.t[0], fol.t[0]), min(lead.t[-1], fol.t[-1])
            grid = t0 + np.arange(int(math.floor((t1 - t0) * rate_hz + 1e-6)) + 1) / rate_hz
            if len(grid) <= min_frames:
                continue
            d = np.hypot(*(_position_at(lead, grid) - _position_at(fol, grid)).T)
            close = int(np.sum(d < max_distance_m))
            if close > min_frames:
                pairs.append(Pair(lead.id, fol.id, close, float(d[0])))
    return pairs


def classify(ids: Sequence[str], pairs: Sequence[Pair]) -> dict[str, str]:
    """The class C1-C4 of every id, from its roles in ``pairs``."""
    leaders = {p.leader for p in pairs}
    followers = {p.follower for p in pairs}
    out = {}
    for i in ids:
        lead, fol = i in leaders, i in followers
        out[i] = "C3" if lead and fol else "C2" if lead else "C4" if fol else "C1"
    return out


def group_of(cls: str) -> str:
    return next(g for g, members in GROUPS.items() if cls in members)


@dataclass(frozen=True)
class Correlation:
    """Pearson's R of ``y`` against ``x`` with its p-value, the least-squares line and the
    points. ``r`` is ``None`` with fewer than 3 points or a constant variable."""

    name: str
    x: np.ndarray
    y: np.ndarray
    r: float | None
    p: float | None
    slope: float | None
    intercept: float | None

    def to_dict(self) -> dict:
        return {"n": len(self.x), "r": self.r, "p": self.p, "slope": self.slope,
                "intercept": self.intercept}


def correlate(name: str, x: Sequence[float], y: Sequence[float]) -> Correlation:
    x, y = np.asarray(x, float), np.asarray(y, float)
    if len(x) < 3 or np.ptp(x) == 0 or np.ptp(y) == 0:
        return Correlation(name, x, y, None, None, None, None)
    with warnings.catch_warnings():  # a nearly constant input is reported by its R anyway
        warnings.simplefilter("ignore", stats.NearConstantInputWarning)
        res = stats.pearsonr(x, y)
    fit = stats.linregress(x, y)
    return Correlation(name, x, y, float(res.statistic), float(res.pvalue), float(fit.slope),
                       float(fit.intercept))


def window_correlation(paths: Sequence[Path2D], *, window_s: float = 40.0,
                       window_step_s: float = 10.0) -> Correlation:
    """Correlation 1: mean ``y`` of the trajectories emerging in a window against their number.

    The windows ``[s0 + j step, s0 + j step + window_s)`` start at the first emergence ``s0``
    and step while they start no later than the last emergence minus the window plus one
    step; only those that hold an emergence count, and only those are visited (at most
    ``ceil(window_s / step) + 2`` per emergence), so the work follows the data, not the span
    of time it covers.
    """
    em = np.array([p.emergence for p in paths], float)
    my = np.array([p.mean_y for p in paths], float)
    xs, ys = [], []
    if len(em):
        s0, last = float(em.min()), float(em.max())
        j_max = math.floor((last + window_step_s - window_s - s0) / window_step_s + 1e-9)
        if j_max >= 0:
            # the windows each emergence can fall in (one more either side for rounding)
            lo = np.floor((em - s0 - window_s) / window_step_s).astype(np.int64)
            hi = np.floor((em - s0) / window_step_s).astype(np.int64) + 1
            lo, hi = np.clip(lo, 0, j_max), np.clip(hi, 0, j_max)
            js = np.unique(np.concatenate([np.arange(a, b + 1) for a, b in zip(lo, hi,
                                                                              strict=True)]))
            for j in js.tolist():
                start = s0 + j * window_step_s
                inside = (em >= start) & (em < start + window_s)
                if inside.any():
                    xs.append(int(inside.sum()))
                    ys.append(float(my[inside].mean()))
    return correlate("window", xs, ys)


def pair_correlations(paths: Sequence[Path2D], pairs: Sequence[Pair]
                      ) -> tuple[Correlation, Correlation]:
    """Correlations 2 and 3: follower minus leader mean ``y``, and route length, against the
    initial distance."""
    by_id = {p.id: p for p in paths}
    d = [p.initial_distance_m for p in pairs]
    dy = [by_id[p.follower].mean_y - by_id[p.leader].mean_y for p in pairs]
    full = [p for p in pairs if by_id[p.follower].complete and by_id[p.leader].complete]
    dl = [by_id[p.follower].length_m - by_id[p.leader].length_m for p in full]
    return (correlate("mean_y", d, dy),
            correlate("route", [p.initial_distance_m for p in full], dl))
