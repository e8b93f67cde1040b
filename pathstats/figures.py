"""Paper-style figures of :mod:`pathstats` results, drawn into a caller's matplotlib axes (so a
caller can draw its map first: the population draws the corridor, ``loomlab stats`` plain axes).

- :func:`draw_mean_path`: the mean path with its one-standard-deviation ellipses (Figs. 1, 11);
- :func:`draw_paths`: every path (Fig. 10);
- :func:`draw_rate`: the sampled rate θ̄(t) (Fig. 3);
- :func:`draw_correlation`: a scatter with its fitted line and R (Fig. 5, Sec. 3.3);
- :func:`save`: write a figure atomically as PNG.
"""

from __future__ import annotations

import io
from collections.abc import Sequence
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
from matplotlib.collections import EllipseCollection  # noqa: E402

from contract.files import atomic_write_bytes  # noqa: E402
from pathstats.pairs import Correlation  # noqa: E402
from pathstats.paths import MeanPath, Path2D  # noqa: E402


def draw_mean_path(ax: plt.Axes, mp: MeanPath, *, colour: str = "tab:red",
                   ellipse_colour: str = "tab:blue", label: str = "mean path",
                   every: int = 2) -> None:
    """The mean path and, every ``every`` steps where there are ellipses, the ellipses."""
    ax.plot(*mp.mean.T, "-", color=colour, lw=2.0, label=label, zorder=8)
    ok = np.flatnonzero(mp.has_ellipses)[::every]
    if len(ok):
        angles = np.degrees(np.arctan2(mp.vectors[ok, 1, 0], mp.vectors[ok, 0, 0]))
        ax.add_collection(EllipseCollection(
            2 * mp.axes[ok, 0], 2 * mp.axes[ok, 1], angles, units="xy", offsets=mp.mean[ok],
            offset_transform=ax.transData, facecolors="none", edgecolors=ellipse_colour,
            linewidths=0.6, alpha=0.6, zorder=7))
        ax.plot([], [], "-", color=ellipse_colour, lw=0.8, label=f"{label}: 1-std ellipses")
    elif mp.message:
        ax.text(0.02, 0.02, mp.message, transform=ax.transAxes, fontsize=8, color="0.3")


def draw_paths(ax: plt.Axes, paths: Sequence[Path2D], *, colour: str = "tab:gray",
               smoothed: bool = True) -> None:
    """Every path (the smoothed whole track, or only its part in the analysed range)."""
    for p in paths:
        xy = p.smoothed if smoothed else p.points
        ax.plot(*xy.T, "-", color=colour, lw=0.6, alpha=0.55, zorder=6)
    ax.plot([], [], "-", color=colour, lw=0.8, label=f"{len(paths)} paths")


def draw_rate(ax: plt.Axes, starts: np.ndarray, theta: np.ndarray, window_s: float,
              rate: float | None = None) -> None:
    """θ̄(t) over windows ``[t, t + window_s]``, with the process's rate as a dashed line."""
    ax.plot(starts, theta, "-", color="tab:blue", label=rf"$\bar\theta(t)$, T = {window_s:g} s")
    if rate is not None:
        ax.axhline(rate, ls="--", color="tab:red", label=f"θ = {rate:g} 1/s")
    ax.set_xlabel("t (s), window start")
    ax.set_ylabel("sampled rate (1/s)")
    ax.legend(fontsize=8)
    ax.grid(True, alpha=0.3)


def draw_correlation(ax: plt.Axes, c: Correlation, xlabel: str, ylabel: str,
                     paper_r: float | None = None) -> None:
    """Scatter of ``c``'s points, its least-squares line and R (the paper's R in the title)."""
    ax.plot(c.x, c.y, "o", ms=3.5, alpha=0.7, color="tab:blue")
    if c.slope is not None and len(c.x):
        xs = np.array([np.min(c.x), np.max(c.x)])
        ax.plot(xs, c.intercept + c.slope * xs, "-", color="tab:red")
    r = "n/a" if c.r is None else f"{c.r:+.3f}"
    paper = "" if paper_r is None else f" (paper {paper_r:+.4f})"
    ax.set_title(f"R = {r}, n = {len(c.x)}{paper}", fontsize=9)
    ax.set_xlabel(xlabel)
    ax.set_ylabel(ylabel)
    ax.grid(True, alpha=0.3)


def plain_axes(paths: Sequence[Path2D]) -> tuple[plt.Figure, plt.Axes]:
    """A figure for paths with no map: equal aspect, limits from the data with a margin."""
    xy = np.vstack([p.smoothed for p in paths]) if paths else np.zeros((1, 2))
    lo, hi = xy.min(axis=0) - 1.0, xy.max(axis=0) + 1.0
    w = 9.0
    h = max(3.0, min(9.0, w * (hi[1] - lo[1]) / max(hi[0] - lo[0], 1e-9)))
    fig, ax = plt.subplots(figsize=(w, h))
    ax.set_xlim(lo[0], hi[0])
    ax.set_ylim(lo[1], hi[1])
    ax.set_aspect("equal")
    ax.set_xlabel("x (m)")
    ax.set_ylabel("y (m)")
    ax.grid(True, alpha=0.25)
    return fig, ax


def save(fig: plt.Figure, out: str | Path, dpi: int = 110) -> Path:
    """Write ``fig`` as PNG atomically and close it."""
    buf = io.BytesIO()
    fig.tight_layout()
    fig.savefig(buf, format="png", dpi=dpi)
    plt.close(fig)
    return atomic_write_bytes(out, buf.getvalue())


def grid(n: int, width: float = 12.0, height: float = 3.8) -> tuple[plt.Figure, list]:
    """A row of ``n`` axes."""
    fig, axes = plt.subplots(1, n, figsize=(width, height))
    return fig, list(np.atleast_1d(axes))



#: The paper's correlation coefficients (Sec. 3.3), shown next to the measured ones.
PAPER_R = {"window": 0.8894, "mean_y": -0.5104, "route": -0.4589}
_CORR_LABELS = {
    "window": ("vehicles emerging in the 40 s window", "mean y of the window (m)"),
    "mean_y": ("initial distance (m)", "follower - leader mean y (m)"),
    "route": ("initial distance (m)", "follower - leader route (m)"),
}


def write_figures(out_dir: str | Path, an, new_axes, *, rate: float | None = None,
                  rate_window_s: float = 60.0) -> dict[str, Path]:
    """The figures of an :class:`~pathstats.report.Analysis` into ``out_dir``:
    ``mean_path.png``, ``groups.png``, ``paths.png``, ``rate.png`` and ``correlations.png``.
    ``new_axes()`` returns a new ``(figure, axes)`` to draw paths on (a map, or
    :func:`plain_axes`)."""
    from pathstats.emergence import sampled_rate

    out = Path(out_dir)
    written = {}
    fig, ax = new_axes()
    draw_mean_path(ax, an.mean)
    ax.set_title(f"mean path and 1-std ellipses of {len(an.paths)} paths (where >= "
                 f"{an.mean.min_tracks})")
    ax.legend(loc="lower right", fontsize=8)
    written["mean_path"] = save(fig, out / "mean_path.png")

    fig, ax = new_axes()
    for g, colour, ell in (("G1", "tab:red", "tab:blue"), ("G2", "tab:green", "k")):
        mp = an.groups.get(g)
        if mp is not None:
            draw_mean_path(ax, mp, colour=colour, ellipse_colour=ell,
                           label=f"{g} ({len(an.group_paths(g))})", every=3)
    ax.set_title("leader group G1 = {C1, C2} against follower group G2 = {C3, C4}")
    ax.legend(loc="lower right", fontsize=8)
    written["groups"] = save(fig, out / "groups.png")

    fig, ax = new_axes()
    draw_paths(ax, an.paths)
    ax.set_title(f"{len(an.paths)} smoothed paths")
    ax.legend(loc="lower right", fontsize=8)
    written["paths"] = save(fig, out / "paths.png")

    fig, axes = grid(1, 8.0, 3.5)
    times = list(an.emergence_times) or [p.emergence for p in an.paths]  # every emergence
    w0, w1 = an.emergence.get("window_s", (min(times), max(times)))
    win = min(rate_window_s, max((w1 - w0) / 2, 1.0))
    starts, theta = sampled_rate(times, win, 1.0, span=(w0, max(w0, w1 - win)))
    draw_rate(axes[0], starts, theta, win, rate)
    written["rate"] = save(fig, out / "rate.png")

    fig, axes = grid(3, 13.0, 3.8)
    for axc, key in zip(axes, ("window", "mean_y", "route"), strict=True):
        draw_correlation(axc, an.correlations[key], *_CORR_LABELS[key], paper_r=PAPER_R[key])
    written["correlations"] = save(fig, out / "correlations.png")
    return written
