"""Robustness curves: for each swept key, the success rate (with its Wilson 95 % interval) and
the deviation from the truth path against the key's value, one line per combination of the
other swept keys. Numeric values go on a numeric axis, others (worlds, perceptions) evenly."""

from __future__ import annotations

import math
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import matplotlib

from contract.files import atomic_path

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402


def _numeric(values: Sequence[Any]) -> bool:
    return all(isinstance(v, int | float) and not isinstance(v, bool) for v in values)


def robustness_curve(summary: Sequence[dict[str, Any]], key: str, others: Sequence[str],
                     path: Path, threshold: float | None = 0.9) -> Path:
    """One PNG for ``key`` (see the module docstring); written atomically."""
    fig = robustness_figure(summary, key, others, threshold)
    try:
        with atomic_path(path) as tmp:
            fig.savefig(tmp, dpi=110)
    finally:
        plt.close(fig)
    return path


def robustness_figure(summary: Sequence[dict[str, Any]], key: str, others: Sequence[str],
                      threshold: float | None = 0.9) -> plt.Figure:
    """The figure of :func:`robustness_curve`: success rate with its interval on the upper
    axes, mean (circles) and max (squares, dashed) deviation on the lower, laid out."""
    lines: dict[tuple, list[dict[str, Any]]] = {}
    for s in summary:
        lines.setdefault(tuple(s[k] for k in others), []).append(s)
    xs_all = [s[key] for s in summary]
    numeric = _numeric(xs_all)
    categories = list(dict.fromkeys(map(str, xs_all)))
    fig, (ax1, ax2) = plt.subplots(2, 1, figsize=(6.4, 6.4), sharex=True)
    for combo, members in list(lines.items())[:10]:
        members = sorted(members, key=lambda s: s[key]) if numeric else members
        x = [s[key] if numeric else categories.index(str(s[key])) for s in members]
        rate = [s["success_rate"] for s in members]
        err = [[max(0.0, r - s["success_lo"]) if not math.isnan(r) else 0.0
                for r, s in zip(rate, members, strict=True)],
               [max(0.0, s["success_hi"] - r) if not math.isnan(r) else 0.0
                for r, s in zip(rate, members, strict=True)]]
        label = ", ".join(f"{k}={v}" for k, v in zip(others, combo, strict=True)) or None
        ax1.errorbar(x, rate, yerr=err, marker="o", capsize=4, label=label)
        dev = [math.nan if s["mean_dev_m"] is None else s["mean_dev_m"] for s in members]
        dmax = [math.nan if s["max_dev_m"] is None else s["max_dev_m"] for s in members]
        line = ax2.plot(x, dev, marker="o", label=(label + " mean") if label else "mean")[0]
        ax2.plot(x, dmax, marker="s", ls="--", color=line.get_color(),
                 label=(label + " max") if label else "max")
    if threshold is not None:
        ax1.axhline(threshold, color="grey", lw=0.8, ls=":")
    n = max((s["ok"] for s in summary), default=0)
    ax1.set_ylabel(f"success rate (Wilson 95 %, n≤{n})")
    ax1.set_ylim(-0.05, 1.05)
    ax2.set_ylabel("deviation from truth path (m)")
    ax2.set_xlabel(key)
    if not numeric:
        ax2.set_xticks(range(len(categories)), categories)
    for ax in (ax1, ax2):
        ax.grid(alpha=0.3)
        if ax.get_legend_handles_labels()[1]:
            ax.legend(fontsize=7)
    ax1.set_title(f"Robustness against {key}")
    fig.tight_layout()
    return fig


def robustness_curves(summary: Sequence[dict[str, Any]], keys: Sequence[str],
                      out: Path) -> list[Path]:
    """``out/robustness_<key>.png`` for each swept key with more than one value."""
    files = []
    varied = [k for k in keys if len({repr(s[k]) for s in summary}) > 1]
    for key in varied:
        others = [k for k in varied if k != key]  # one line per combination of these
        safe = "".join(c if c.isalnum() or c in "._-" else "_" for c in key)
        files.append(robustness_curve(summary, key, others, out / f"robustness_{safe}.png"))
    return files


def first_below(summary: Sequence[dict[str, Any]], key: str, level: float = 0.9) -> Any:
    """The smallest value of ``key`` whose success rate is below ``level`` (``None``: none)."""
    below = [s[key] for s in summary if not math.isnan(s["success_rate"])
             and s["success_rate"] < level]
    return min(below) if below else None
