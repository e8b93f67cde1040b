"""The robustness curves of ``loomlab batch`` (``trials.batch.plots``) against hand-made summary
rows: each point is its row's success rate with the Wilson interval as its bar, the deviation
axes carry each row's mean and max deviation, one line per combination of the other swept
keys, categorical values sit over their own tick label; ``first_below`` by hand; the PNG is
written whole."""

from __future__ import annotations

import math
from pathlib import Path
from typing import Any

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
import pytest  # noqa: E402

from trials.batch import plots  # noqa: E402
from trials.batch.summary import wilson_interval  # noqa: E402


def _row(key: str, value: Any, wins: int, ok: int, trials: int, mean_dev: float | None,
         max_dev: float | None, **others: Any) -> dict[str, Any]:
    """A summary row as ``trials.batch.summary.summarize`` makes one."""
    lo, hi = wilson_interval(wins, ok)
    return {key: value, **others, "trials": trials, "ok": ok, "failed": trials - ok,
            "successes": wins, "success_rate": wins / ok if ok else math.nan,
            "success_lo": lo, "success_hi": hi, "mean_dev_m": mean_dev, "max_dev_m": max_dev}


#: two worlds by three pixel-noise levels (given out of order), one row with no deviation
KEY = "camera.pixel_std"
SUMMARY = [
    _row(KEY, 4.0, 3, 10, 12, 0.30, 0.90, world="w2"),
    _row(KEY, 0.0, 10, 10, 10, 0.05, 0.10, world="w2"),
    _row(KEY, 2.0, 7, 9, 10, None, None, world="w2"),
    _row(KEY, 2.0, 8, 10, 10, 0.12, 0.40, world="w1"),
    _row(KEY, 0.0, 9, 10, 10, 0.08, 0.20, world="w1"),
    _row(KEY, 4.0, 1, 8, 10, 0.50, 1.50, world="w1"),
]


@pytest.fixture
def figure():
    fig = plots.robustness_figure(SUMMARY, KEY, ["world"])
    yield fig
    plt.close(fig)


def _rows_of(world: str) -> list[dict[str, Any]]:
    return sorted((s for s in SUMMARY if s["world"] == world), key=lambda s: s[KEY])


def test_each_line_is_one_worlds_success_rates_with_the_wilson_bars(figure) -> None:
    """On the upper axes one errorbar line per world, labelled with it, at the swept values in
    increasing order; each point is the row's success rate and its bar spans exactly the
    row's Wilson interval."""
    ax1 = figure.axes[0]
    containers = ax1.containers
    labels = [c.get_label() for c in containers]
    assert sorted(labels) == ["world=w1", "world=w2"]
    for c in containers:
        rows = _rows_of(c.get_label().split("=")[1])
        data_line, _, (bars,) = c.lines
        xy = np.asarray(data_line.get_xydata())
        np.testing.assert_allclose(xy, [[s[KEY], s["success_rate"]] for s in rows])
        segments = np.asarray(bars.get_segments())
        np.testing.assert_allclose(segments, [[[s[KEY], s["success_lo"]],
                                               [s[KEY], s["success_hi"]]] for s in rows])


def test_the_deviation_axes_carry_each_rows_mean_and_max(figure) -> None:
    """On the lower axes, per world, a mean line and a max line at the row's values (a row
    without a deviation is a gap, not 0), against the same x as the success rates."""
    ax2 = figure.axes[1]
    lines = {line.get_label(): np.asarray(line.get_xydata()) for line in ax2.lines}
    for world in ("w1", "w2"):
        rows = _rows_of(world)
        x = [s[KEY] for s in rows]
        for stat, field in (("mean", "mean_dev_m"), ("max", "max_dev_m")):
            want = [math.nan if s[field] is None else s[field] for s in rows]
            np.testing.assert_allclose(lines[f"world={world} {stat}"], np.column_stack([x, want]))
    assert ax2.get_xlabel() == KEY


def test_the_threshold_line_and_the_interval_size_are_on_the_success_axes(figure) -> None:
    """The 0.9 threshold (the default) is a horizontal line on the success axes only, and the
    axis says the largest number of finished trials behind a rate (``ok``, not ``trials``)."""
    ax1, ax2 = figure.axes
    flat = [line for line in ax1.lines if np.ptp(line.get_ydata()) == 0
            and len(line.get_ydata()) == 2 and line.get_xdata()[0] == 0 and
            line.get_xdata()[1] == 1]
    assert [float(line.get_ydata()[0]) for line in flat] == [0.9]
    assert not any(len(line.get_ydata()) == 2 and line.get_ydata()[0] == 0.9 for line in ax2.lines)
    assert f"n≤{max(s['ok'] for s in SUMMARY)}" in ax1.get_ylabel()
    fig = plots.robustness_figure(SUMMARY, KEY, ["world"], threshold=None)
    try:
        assert not any(len(line.get_ydata()) == 2 and line.get_ydata()[0] == 0.9
                       for line in fig.axes[0].lines)
    finally:
        plt.close(fig)


def test_categorical_values_sit_over_their_own_tick_labels() -> None:
    """Perceptions seen in the order vision, truth, blind: every point of every line is drawn
    at the tick whose label is its value, also for a line that lacks some values."""
    summary = [_row("perception", "vision", 5, 10, 10, 0.2, 0.4, world="a"),
               _row("perception", "truth", 10, 10, 10, 0.0, 0.0, world="a"),
               _row("perception", "blind", 2, 10, 10, 1.0, 2.0, world="a"),
               _row("perception", "blind", 1, 10, 10, 1.1, 2.1, world="b")]
    fig = plots.robustness_figure(summary, "perception", ["world"])
    try:
        ax1, ax2 = fig.axes
        fig.canvas.draw()
        ticks = dict(zip(ax2.get_xticks(), (t.get_text() for t in ax2.get_xticklabels()),
                         strict=True))
        assert sorted(ticks.values()) == ["blind", "truth", "vision"]
        for c in ax1.containers:
            world = c.get_label().split("=")[1]
            rows = [s for s in summary if s["world"] == world]
            xy = np.asarray(c.lines[0].get_xydata())
            assert [ticks[x] for x in xy[:, 0]] == [s["perception"] for s in rows]
            np.testing.assert_allclose(xy[:, 1], [s["success_rate"] for s in rows])
    finally:
        plt.close(fig)


def test_robustness_curves_plot_the_varied_keys_against_the_other_varied_ones(
        tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    """A key with one value gets no file and splits no line; a key's characters other than
    letters, digits and ``._-`` become ``_`` in its file name."""
    summary = [{"a b/c": v, "fixed": 1, "other": o} for v in (0, 1) for o in ("x", "y")]
    calls = []
    monkeypatch.setattr(plots, "robustness_curve",
                        lambda summary, key, others, path: calls.append((key, others, path))
                        or path)
    files = plots.robustness_curves(summary, ["a b/c", "fixed", "other"], tmp_path)
    assert calls == [("a b/c", ["other"], tmp_path / "robustness_a_b_c.png"),
                     ("other", ["a b/c"], tmp_path / "robustness_other.png")]
    assert files == [c[2] for c in calls]


def test_robustness_curve_writes_a_whole_png_and_closes_its_figure(tmp_path: Path) -> None:
    """The file is a complete PNG under its own name (no temporary file left beside it) and
    the figure is closed."""
    before = set(plt.get_fignums())
    out = plots.robustness_curve(SUMMARY, KEY, ["world"], tmp_path / "r.png")
    assert out == tmp_path / "r.png"
    data = out.read_bytes()
    assert data[:8] == b"\x89PNG\r\n\x1a\n" and data[-8:] == b"IEND\xaeB`\x82"
    assert [p.name for p in tmp_path.iterdir()] == ["r.png"]
    assert set(plt.get_fignums()) == before


def test_first_below_is_the_smallest_value_under_the_level_by_hand() -> None:
    """Rates by value (out of order): 3 → 0.5, 0 → 1.0, 2 → 0.85, 1 → 0.9, 0.5 → no finished
    trial (NaN). At the default level (the 90 % the batch prints) the first below is 2 (0.9
    is not below 0.9; NaN is no rate); at 0.8 it is 3; at 0.4 none."""
    summary = [{"k": v, "success_rate": r} for v, r in
               ((3, 0.5), (0, 1.0), (2, 0.85), (1, 0.9), (0.5, math.nan))]
    assert plots.first_below(summary, "k") == 2
    assert plots.first_below(summary, "k", 0.8) == 3
    assert plots.first_below(summary, "k", 0.4) is None
