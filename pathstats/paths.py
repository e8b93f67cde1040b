"""Smoothing, arc-length reparameterisation, the mean path and its ellipses (the paper's
Appendix A).

**Smoothing factor.** The paper smooths with "cubic spline smoothing with a smoothing factor
F = 0.85". That is the weight ``p`` of MATLAB's ``csaps``, which minimises

    p Σ_i (y_i - f(x_i))² + (1 - p) ∫ f''(x)² dx.

scipy's :func:`scipy.interpolate.make_smoothing_spline` minimises ``Σ_i (y_i - f(x_i))² +
λ ∫ f''(x)² dx``; dividing the first form by ``p`` gives ``λ = (1 - F) / F`` (0.176 for
F = 0.85). ``p`` is not scale-free: it depends on the unit of the independent variable. The
paper does not say which; loomlab smooths ``x(t)`` and ``y(t)`` with ``t`` counted in frames of
the 131.5 Hz cameras (the annotators' unit), :data:`FRAME_RATE_HZ`. The spline then acts like a
low-pass filter with cut-off ``(h/λ)^(1/4)`` rad per sample (``h = 1`` frame): 1.5 rad/frame,
about 31 Hz, which removes pixel jitter and keeps every manoeuvre of a 10 m/s flight. The same F
with ``t`` in seconds would cut off near 0.07 Hz and flatten the paths into near-straight lines
(docs/populations.md). Straight lines are never changed by the smoothing (``f'' = 0``).

**Paths.** Each smoothed path is cut to the analysed range ``x ∈ [x_min, x_max]`` (default
[0, 12] m, the paper's Sec. 3.3), reparameterised by arc length ``s`` from where it crosses
``x_min``, and sampled every ``step_m`` (0.1 m). A path that never reaches ``x_min`` and one that
starts past it (its first sample further past ``x_min`` than 1.5 times its first step, so it did
not cross ``x_min`` just before it was first seen; :func:`starts_past`) are left out of every
statistic and counted (:class:`Processed`): arc length from a first point at, say, ``x = 6`` m
would put that point at step 0 with the others' ``x = 0``. The mean path at step ``k`` is the
mean of the points of every path at least ``k·step_m`` long; the ellipse there is the 2×2 sample
covariance with its eigenvectors (axis directions) and the square roots of its eigenvalues (one-
standard-deviation semi-axes), computed only where at least ``min_tracks`` (20) paths contribute.
"""

from __future__ import annotations

import logging
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
from scipy.interpolate import make_smoothing_spline

from pathstats.tracks import Track, TrackError

log = logging.getLogger(__name__)

#: The paper's smoothing factor (csaps' ``p``).
SMOOTHING_F = 0.85
#: The independent variable of the smoothing is time in frames of this rate.
FRAME_RATE_HZ = 131.5
#: The paper's arc-length step (m) and minimum number of trajectories for an ellipse.
STEP_M = 0.1
MIN_TRACKS = 20
#: The analysed x range (m).
X_RANGE = (0.0, 12.0)
#: Points per sample interval used to integrate the arc length of a smoothed path.
_OVERSAMPLE = 4


def smoothing_lambda(f: float = SMOOTHING_F) -> float:
    """scipy's ``lam`` for csaps' smoothing factor ``f`` in (0, 1]: ``(1 - f) / f``."""
    if not 0.0 < f <= 1.0:
        raise ValueError(f"smoothing factor F must be in (0, 1], got {f!r}")
    return (1.0 - f) / f


def smooth(track: Track, f: float = SMOOTHING_F, rate_hz: float = FRAME_RATE_HZ,
           t_eval: np.ndarray | None = None) -> np.ndarray:
    """The smoothed positions (m, shape (len(t_eval), 2)) of ``track`` at ``t_eval`` (default:
    its own sample times). Tracks of fewer than 5 samples (too short for the spline) are
    linearly interpolated unsmoothed. ``f = 1`` interpolates."""
    t_eval = track.t if t_eval is None else np.asarray(t_eval, float)
    if len(track) < 5 or f == 1.0:
        return np.column_stack([np.interp(t_eval, track.t, track.xy[:, i]) for i in (0, 1)])
    u = (track.t - track.t[0]) * rate_hz
    spline = make_smoothing_spline(u, track.xy, lam=smoothing_lambda(f))
    return spline((t_eval - track.t[0]) * rate_hz)


#: A path starts past ``x_min`` when its first sample lies further beyond it than this many
#: sample intervals' travel (:func:`starts_past`).
START_SLACK_STEPS = 1.5


def starts_past(xy: np.ndarray, x_min: float, step: int = 1) -> bool:
    """Whether the path ``xy`` (its samples every ``step`` rows) starts past ``x_min``: its
    first sample lies further beyond ``x_min`` (in ``x``) than :data:`START_SLACK_STEPS` times
    the length of its first sample step. A path first seen up to one sample interval after it
    crossed ``x_min`` counts from its first point: a simulated vehicle's first sample is its
    pose up to one tick after it emerged on the entry line (up to 0.09 m past ``x = 0``, as
    long as its first step); the half interval more absorbs a change of speed or heading in
    that step and the smoothing."""
    x = xy[:, 0]
    if len(x) < 2 or x[0] <= x_min:
        return False
    first_step = float(np.hypot(*(xy[min(step, len(x) - 1)] - xy[0])))
    return bool(x[0] - x_min > START_SLACK_STEPS * first_step)


def clip_x(xy: np.ndarray, x_range: tuple[float, float] = X_RANGE) -> np.ndarray | None:
    """The part of a path from where it first reaches ``x_min`` to where it first reaches
    ``x_max`` after that (crossings interpolated), or ``None`` when it never reaches ``x_min``.
    A path that stops before ``x_max`` is kept to its end. A path that starts past ``x_min`` is
    cut from its first point (:func:`starts_past` tells; :func:`process` leaves it out)."""
    x0, x1 = x_range
    x = xy[:, 0]
    k0 = np.flatnonzero(x >= x0)
    if len(k0) == 0:
        return None
    i = int(k0[0])
    pts = []
    if i > 0:
        a, b = xy[i - 1], xy[i]
        pts.append(a + (x0 - a[0]) / (b[0] - a[0]) * (b - a))
    k1 = np.flatnonzero(x[i:] >= x1)
    j = i + int(k1[0]) if len(k1) else len(xy)
    body = xy[i:j]
    out = np.vstack([*pts, body]) if pts else body
    if j < len(xy) and j > 0:
        a, b = xy[j - 1], xy[j]
        end = a + (x1 - a[0]) / (b[0] - a[0]) * (b - a) if b[0] != a[0] else b
        out = np.vstack([out, end])
    return out if len(out) >= 2 else None


def resample_arc(xy: np.ndarray, step_m: float = STEP_M) -> tuple[np.ndarray, float]:
    """Points every ``step_m`` of arc length along the polyline ``xy`` (from its start), and
    its total length (m)."""
    seg = np.hypot(*np.diff(xy, axis=0).T)
    s = np.concatenate([[0.0], np.cumsum(seg)])
    length = float(s[-1])
    grid = np.arange(0.0, length + 1e-9, step_m)
    return np.column_stack([np.interp(grid, s, xy[:, i]) for i in (0, 1)]), length


@dataclass(frozen=True)
class Path2D:
    """One trajectory after smoothing and cutting to the analysed range.

    Attributes:
        id, emergence: the track's id and first time (s).
        t, smoothed: the sample times and smoothed positions of the whole track.
        points: arc-length samples every ``step_m`` inside the x range (k, 2).
        length_m: route length inside the x range (m).
        mean_y: mean ``y`` over the arc-length samples (m).
        complete: the path spans the whole x range (it reaches ``x_max``); only complete paths
            enter route-length comparisons.
    """

    id: str
    emergence: float
    t: np.ndarray
    smoothed: np.ndarray
    points: np.ndarray
    length_m: float
    mean_y: float
    complete: bool = True


def _dense_times(t: np.ndarray) -> np.ndarray:
    """``_OVERSAMPLE`` points per sample interval; every ``_OVERSAMPLE``-th is a sample time."""
    n = len(t)
    if n < 2:
        return t
    return np.interp(np.linspace(0, n - 1, (n - 1) * _OVERSAMPLE + 1), np.arange(n), t)


#: Why :func:`process_tracks` leaves a track out (the keys of :attr:`Processed.left_out`).
NEVER_REACHES = "never_reach_x_min"
STARTS_PAST = "start_past_x_min"
_WHY = {NEVER_REACHES: "never reaches the analysed x range",
        STARTS_PAST: "starts past the analysed x range's start (never crosses x_min)"}


@dataclass(frozen=True)
class Processed:
    """The paths of :func:`process_tracks`, and the ids of the tracks left out, by reason
    (:data:`NEVER_REACHES`, :data:`STARTS_PAST`; every key present)."""

    paths: list[Path2D]
    left_out: dict[str, list[str]]


def _finish(track: Track, dense: np.ndarray, x_range: tuple[float, float], step_m: float
            ) -> Path2D | str:
    """The path of ``track`` (``dense``: its smoothed positions, :data:`_OVERSAMPLE` per
    sample interval), or why it is left out."""
    clipped = clip_x(dense, x_range)
    if clipped is None:
        return NEVER_REACHES
    if starts_past(dense, x_range[0], _OVERSAMPLE):
        return STARTS_PAST
    points, length = resample_arc(clipped, step_m)
    complete = bool(clipped[-1, 0] >= x_range[1] - 1e-9)
    return Path2D(track.id, track.emergence, track.t, dense[::_OVERSAMPLE], points, length,
                  float(points[:, 1].mean()), complete)


def process(track: Track, *, f: float = SMOOTHING_F, rate_hz: float = FRAME_RATE_HZ,
            x_range: tuple[float, float] = X_RANGE, step_m: float = STEP_M) -> Path2D | None:
    """Smooth, cut and resample one track; ``None`` when it never enters the x range or starts
    past its start (:func:`starts_past`)."""
    p = _finish(track, smooth(track, f, rate_hz, _dense_times(track.t)), x_range, step_m)
    return None if isinstance(p, str) else p


def process_all(tracks: Sequence[Track], *, f: float = SMOOTHING_F,
                rate_hz: float = FRAME_RATE_HZ, x_range: tuple[float, float] = X_RANGE,
                step_m: float = STEP_M) -> list[Path2D]:
    """The paths of :func:`process_tracks` (without the tally of those left out)."""
    return process_tracks(tracks, f=f, rate_hz=rate_hz, x_range=x_range, step_m=step_m).paths


def process_tracks(tracks: Sequence[Track], *, f: float = SMOOTHING_F,
                   rate_hz: float = FRAME_RATE_HZ, x_range: tuple[float, float] = X_RANGE,
                   step_m: float = STEP_M) -> Processed:
    """:func:`process` every track, leaving out (with a log line each, and counted by reason)
    those that never reach ``x_min`` and those that start past it.

    Tracks sampled at the same times relative to their start (every simulated track of one
    length) share one smoothing problem: they are smoothed together in one spline call, which
    gives the same result as one call each."""
    groups: dict[tuple, list[int]] = {}
    for i, tr in enumerate(tracks):
        key = (len(tr), np.round((tr.t - tr.t[0]) * rate_hz, 6).tobytes())
        groups.setdefault(key, []).append(i)
    dense: list[np.ndarray | None] = [None] * len(tracks)
    for members in groups.values():
        first = tracks[members[0]]
        if len(members) == 1 or len(first) < 5 or f == 1.0:
            for i in members:
                dense[i] = smooth(tracks[i], f, rate_hz, _dense_times(tracks[i].t))
            continue
        u = (first.t - first.t[0]) * rate_hz
        ys = np.stack([tracks[i].xy for i in members], axis=1)  # (n, g, 2)
        spline = make_smoothing_spline(u, ys, lam=smoothing_lambda(f))
        out = spline((_dense_times(first.t) - first.t[0]) * rate_hz)  # (dense, g, 2)
        for j, i in enumerate(members):
            dense[i] = out[:, j, :]
    result: list[Path2D] = []
    left_out: dict[str, list[str]] = {NEVER_REACHES: [], STARTS_PAST: []}
    for tr, d in zip(tracks, dense, strict=True):
        p = _finish(tr, d, x_range, step_m)
        if isinstance(p, str):
            log.info("track %r %s: left out", tr.id, _WHY[p])
            left_out[p].append(tr.id)
        else:
            result.append(p)
    return Processed(result, left_out)


@dataclass(frozen=True)
class MeanPath:
    """The mean path and its one-standard-deviation ellipses.

    Attributes:
        s: arc length of each step (m), (K,).
        mean: mean point per step (K, 2).
        count: number of paths contributing per step (K,).
        axes: semi-axes (major, minor) in m per step (K, 2); NaN where ``count < min_tracks``.
        vectors: unit axis directions per step (K, 2, 2), ``vectors[k, :, 0]`` the major axis;
            NaN where there is no ellipse.
        message: why ellipses are missing ("" when there are some).
    """

    s: np.ndarray
    mean: np.ndarray
    count: np.ndarray
    axes: np.ndarray
    vectors: np.ndarray
    min_tracks: int
    message: str = ""

    @property
    def has_ellipses(self) -> np.ndarray:
        return self.count >= self.min_tracks

    def width_summary(self) -> dict:
        """Mean and median of the major and minor semi-axes over the steps with ellipses (m)."""
        ok = self.has_ellipses
        if not ok.any():
            return {"steps": 0, "major_mean_m": None, "minor_mean_m": None,
                    "major_median_m": None}
        return {"steps": int(ok.sum()), "major_mean_m": float(self.axes[ok, 0].mean()),
                "minor_mean_m": float(self.axes[ok, 1].mean()),
                "major_median_m": float(np.median(self.axes[ok, 0]))}


def mean_path(paths: Sequence[Path2D], *, step_m: float = STEP_M,
              min_tracks: int = MIN_TRACKS) -> MeanPath:
    """The mean path and ellipses of ``paths`` (see the module docstring)."""
    if not paths:
        raise TrackError("mean path: no trajectory reaches the analysed x range")
    k_max = max(len(p.points) for p in paths)
    stack = np.full((len(paths), k_max, 2), np.nan)
    for i, p in enumerate(paths):
        stack[i, :len(p.points)] = p.points
    count = np.sum(np.isfinite(stack[:, :, 0]), axis=0)
    mean = np.nanmean(stack, axis=0)
    axes = np.full((k_max, 2), np.nan)
    vectors = np.full((k_max, 2, 2), np.nan)
    ok = count >= max(min_tracks, 2)
    if ok.any():
        d = stack[:, ok] - mean[None, ok]
        d = np.where(np.isfinite(d), d, 0.0)
        cov = np.einsum("nki,nkj->kij", d, d) / (count[ok] - 1)[:, None, None]
        w, v = np.linalg.eigh(cov)  # ascending
        axes[ok] = np.sqrt(np.clip(w[:, ::-1], 0.0, None))
        vectors[ok] = v[:, :, ::-1]
    message = ""
    if not ok.any():
        most = int(count.max())
        message = (f"ellipses skipped: at most {most} "
                   f"{'trajectory' if most == 1 else 'trajectories'} at any step "
                   f"(need {min_tracks})")
        # reported once by whoever shows the result (MeanPath.message): a population's report
        # makes one mean path per group, and a warning each would repeat the same news
        log.info(message)
    return MeanPath(np.arange(k_max) * step_m, mean, count, axes, vectors, min_tracks, message)
