"""The figures of :mod:`pathstats.figures` read back from their matplotlib artists: the drawn
1-std ellipses are those of the mean path's covariance (recovered from the drawn outline), the
rate curve counts the emergences in its windows, each correlation panel carries its own points,
line, labels and the paper's R, and ``save`` writes a whole PNG by replacing the old file."""

from __future__ import annotations

import math
import re
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
import pytest  # noqa: E402
from matplotlib.collections import EllipseCollection  # noqa: E402

from pathstats import figures  # noqa: E402
from pathstats.pairs import Correlation  # noqa: E402
from pathstats.paths import MeanPath  # noqa: E402
from pathstats.report import Analysis, analyse  # noqa: E402
from pathstats.tracks import Track  # noqa: E402

PNG_START, PNG_END = b"\x89PNG\r\n\x1a\n", b"IEND\xaeB`\x82"


@pytest.fixture
def axes():
    fig, ax = plt.subplots(figsize=(6, 6))
    yield ax
    plt.close(fig)


def _hand_mean_path() -> tuple[MeanPath, np.ndarray]:
    """Six steps along y = 1; step 2 has too few paths (no ellipse). Major semi-axis
    0.5 + 0.1 k at 10 k degrees, minor 0.2. Returns the path and each step's covariance."""
    k = np.arange(6)
    phi = np.radians(10.0 * k)
    major, minor = 0.5 + 0.1 * k, np.full(6, 0.2)
    vectors = np.stack([np.column_stack([np.cos(phi), np.sin(phi)]),
                        np.column_stack([-np.sin(phi), np.cos(phi)])], axis=2)
    count = np.array([25, 25, 3, 25, 25, 25])
    axes_ = np.column_stack([major, minor])
    axes_[2] = vectors[2] = np.nan
    mean = np.column_stack([2.0 * k, np.ones(6)])
    cov = np.array([v @ np.diag(a ** 2) @ v.T for v, a in zip(vectors, axes_, strict=True)])
    return MeanPath(s=2.0 * k, mean=mean, count=count, axes=axes_, vectors=vectors,
                    min_tracks=20), cov


def _drawn_ellipses(ax) -> tuple[np.ndarray, list[np.ndarray]]:
    """The centres and outlines (data coordinates) of the ellipses as drawn."""
    ax.figure.canvas.draw()
    (coll,) = [c for c in ax.collections if isinstance(c, EllipseCollection)]
    circle = np.array([curve(t) for curve, _ in coll.get_paths()[0].iter_bezier()
                       for t in np.linspace(0.0, 1.0, 5)])  # points on the drawn outline
    offsets = coll.get_offset_transform().transform(coll.get_offsets())
    outer = coll.get_transform().get_matrix()
    inverse = ax.transData.inverted()
    outlines = []
    for m, off in zip(coll.get_transforms(), offsets, strict=True):
        pts = (outer @ m @ np.column_stack([circle, np.ones(len(circle))]).T).T[:, :2] + off
        outlines.append(inverse.transform(pts))
    return inverse.transform(offsets), outlines


def test_the_drawn_ellipses_are_the_one_std_ellipses_of_each_steps_covariance(axes) -> None:
    """Every ``every``-th step with an ellipse gets one, centred on the mean, whose outline
    satisfies (p - m)ᵀ C⁻¹ (p - m) = 1 for that step's covariance C (in data units, at any
    aspect of the axes); the mean path is the line of the means."""
    mp, cov = _hand_mean_path()
    axes.set_xlim(-2, 12)
    axes.set_ylim(-3, 5)
    figures.draw_mean_path(axes, mp, every=2)
    (line,) = [ln for ln in axes.lines if ln.get_label() == "mean path"]
    np.testing.assert_allclose(line.get_xydata(), mp.mean)
    centres, outlines = _drawn_ellipses(axes)
    steps = [0, 3, 5]  # the steps with ellipses (0, 1, 3, 4, 5), every second one
    np.testing.assert_allclose(centres, mp.mean[steps], atol=1e-9)
    for k, outline in zip(steps, outlines, strict=True):
        d = outline - mp.mean[k]
        q = np.einsum("ni,ij,nj->n", d, np.linalg.inv(cov[k]), d)
        np.testing.assert_allclose(q, 1.0, rtol=2e-3, err_msg=f"step {k}")  # Bézier circle
    assert any("1-std ellipses" in ln.get_label() for ln in axes.lines)


def test_a_mean_path_without_ellipses_says_why(axes) -> None:
    """No step with enough paths: no ellipse is drawn and the mean path's message is."""
    mp, _ = _hand_mean_path()
    few = MeanPath(mp.s, mp.mean, np.full(6, 3), mp.axes, mp.vectors, 20,
                   message="ellipses skipped: at most 3 trajectories")
    figures.draw_mean_path(axes, few)
    assert not [c for c in axes.collections if isinstance(c, EllipseCollection)]
    assert [t.get_text() for t in axes.texts] == [few.message]


def test_draw_paths_draws_the_smoothed_tracks_or_the_analysed_points(axes) -> None:
    from types import SimpleNamespace

    paths = [SimpleNamespace(smoothed=np.array([[0.0, 1.0], [1.0, 2.0], [2.0, 2.5]]),
                             points=np.array([[0.5, 1.5], [1.5, 2.2]])),
             SimpleNamespace(smoothed=np.array([[0.0, -1.0], [3.0, -2.0]]),
                             points=np.array([[1.0, -1.3]]))]
    figures.draw_paths(axes, paths)
    drawn = [np.asarray(ln.get_xydata()) for ln in axes.lines if len(ln.get_xydata())]
    assert len(drawn) == 2
    for xy, p in zip(drawn, paths, strict=True):
        np.testing.assert_array_equal(xy, p.smoothed)
    assert "2 paths" in [ln.get_label() for ln in axes.lines]
    axes.cla()
    figures.draw_paths(axes, paths, smoothed=False)
    drawn = [np.asarray(ln.get_xydata()) for ln in axes.lines if len(ln.get_xydata())]
    for xy, p in zip(drawn, paths, strict=True):
        np.testing.assert_array_equal(xy, p.points)


def test_draw_rate_plots_theta_against_the_window_start_and_the_rate_flat(axes) -> None:
    starts, theta = np.array([0.0, 1.0, 2.0, 3.0]), np.array([0.8, 1.1, 0.9, 1.0])
    figures.draw_rate(axes, starts, theta, 20.0, rate=0.961)
    curve = [ln for ln in axes.lines if len(ln.get_xdata()) == 4]
    assert len(curve) == 1
    np.testing.assert_array_equal(curve[0].get_xydata(), np.column_stack([starts, theta]))
    flat = [ln for ln in axes.lines if ln is not curve[0]]
    assert len(flat) == 1 and list(flat[0].get_ydata()) == [0.961, 0.961]
    assert list(flat[0].get_xdata()) == [0, 1]  # across the whole axes
    assert "1/s" in axes.get_ylabel() and "t (s)" in axes.get_xlabel()


@pytest.mark.parametrize("r", [-0.71234, None])
def test_draw_correlation_draws_the_points_the_fitted_line_and_r(axes, r) -> None:
    """Hand-made: points (1, 2), (2, 4), (4, 5), (3, 3) with the line y = 1.5 x - 0.5 drawn
    from x = 1 to x = 4; the title reads R with its sign (or n/a), n = 4 and the paper's R."""
    x, y = np.array([1.0, 2.0, 4.0, 3.0]), np.array([2.0, 4.0, 5.0, 3.0])
    slope, intercept = (1.5, -0.5) if r is not None else (None, None)
    figures.draw_correlation(axes, Correlation("c", x, y, r, 0.1, slope, intercept),
                             "the x (m)", "the y (m)", paper_r=-0.5104)
    points = [ln for ln in axes.lines if ln.get_marker() == "o"]
    assert len(points) == 1
    np.testing.assert_array_equal(points[0].get_xydata(), np.column_stack([x, y]))
    fit = [ln for ln in axes.lines if ln is not points[0]]
    if r is None:
        assert fit == [] and axes.get_title().startswith("R = n/a, n = 4")
    else:
        np.testing.assert_allclose(fit[0].get_xydata(), [[1.0, 1.0], [4.0, 5.5]])
        assert axes.get_title().startswith("R = -0.712, n = 4")
    assert "paper -0.5104" in axes.get_title()
    assert (axes.get_xlabel(), axes.get_ylabel()) == ("the x (m)", "the y (m)")


def test_plain_axes_show_all_the_paths_at_equal_scale() -> None:
    from types import SimpleNamespace

    paths = [SimpleNamespace(smoothed=np.array([[-3.0, 0.5], [10.0, 2.0]])),
             SimpleNamespace(smoothed=np.array([[0.0, 4.0], [5.0, -1.0]]))]
    fig, ax = figures.plain_axes(paths)
    try:
        (x0, x1), (y0, y1) = ax.get_xlim(), ax.get_ylim()
        assert x0 < -3.0 and x1 > 10.0 and y0 < -1.0 and y1 > 4.0  # with a margin
        assert ax.get_aspect() == 1.0
        assert (ax.get_xlabel(), ax.get_ylabel()) == ("x (m)", "y (m)")
    finally:
        plt.close(fig)


def test_grid_is_a_row_of_n_axes() -> None:
    fig, axs = figures.grid(3)
    try:
        assert len(axs) == 3
        boxes = [ax.get_position() for ax in axs]
        assert len({round(b.y0, 6) for b in boxes}) == 1  # one row
        assert all(a.x1 <= b.x0 for a, b in zip(boxes, boxes[1:], strict=False))
    finally:
        plt.close(fig)


def test_save_writes_a_whole_png_and_closes_the_figure(tmp_path: Path) -> None:
    fig, ax = plt.subplots()
    ax.plot([0, 1], [0, 1])
    out = figures.save(fig, tmp_path / "f.png")
    assert out == tmp_path / "f.png"
    data = out.read_bytes()
    assert data[:8] == PNG_START and data[-8:] == PNG_END
    assert [p.name for p in tmp_path.iterdir()] == ["f.png"]
    assert not plt.fignum_exists(fig.number)


def test_save_replaces_the_previous_file_instead_of_rewriting_it(tmp_path: Path) -> None:
    """``save`` puts the new PNG in place by a rename: a reader that opened the previous file
    still reads all of it afterwards (a write into the file itself would truncate it under
    the reader)."""
    target = tmp_path / "f.png"
    target.write_bytes(b"previous figure")
    fig, ax = plt.subplots()
    ax.plot([0, 1], [1, 0])
    with open(target, "rb") as reader:
        figures.save(fig, target)
        assert reader.read() == b"previous figure"
    assert target.read_bytes()[:8] == PNG_START


# -- write_figures over a hand-built analysis --------------------------------------------------

RATE_HZ = 131.5


def _line(tid: str, t0: float, y: float, duration: float = 1.6) -> Track:
    t = t0 + np.arange(0.0, duration, 1.0 / RATE_HZ)
    return Track(tid, t, np.column_stack([-1.0 + 10.17 * (t - t0), np.full(len(t), y)]))


def _analysis() -> tuple[Analysis, list[float]]:
    """12 single vehicles, then 12 leader-follower pairs whose follower runs to the right the
    later it follows (a negative correlation); 10 more emergences of vehicles that never
    became a path (a population's crashed ones). Returns the analysis and every emergence."""
    tracks = [_line(f"s{i}", 7.0 * i, 1.0 + 0.05 * (i % 3)) for i in range(12)]
    for i in range(12):
        t0 = 200.0 + 9.0 * i
        tracks += [_line(f"l{i}", t0, 1.0), _line(f"f{i}", t0 + 0.1 + 0.03 * i, 1.7 - 0.04 * i)]
    an = analyse(tracks)
    extra = [3.0 + 30.0 * i for i in range(10)]
    times = sorted(an.emergence_times + extra)
    an.emergence_times = times
    an.emergence["window_s"] = [0.0, 320.0]
    return an, times


@pytest.fixture(scope="module")
def written(tmp_path_factory) -> tuple[Analysis, list[float], dict[str, plt.Figure], dict]:
    """``write_figures`` of :func:`_analysis` on plain axes with the rate 0.15 1/s and a 30 s
    rate window: the analysis, every emergence, each figure as saved, the files written."""
    an, times = _analysis()
    saved: dict[str, plt.Figure] = {}
    original = figures.save
    mp = pytest.MonkeyPatch()

    def spy(fig, out, **kw):
        saved[Path(out).stem] = fig
        return original(fig, out, **kw)

    mp.setattr(figures, "save", spy)
    try:
        files = figures.write_figures(tmp_path_factory.mktemp("fig"), an,
                                      lambda: figures.plain_axes(an.paths), rate=0.15,
                                      rate_window_s=30.0)
    finally:
        mp.undo()
    return an, times, saved, files


def test_write_figures_writes_its_five_pngs_whole(written) -> None:
    *_, files = written
    assert sorted(files) == ["correlations", "groups", "mean_path", "paths", "rate"]
    for name, path in files.items():
        assert path.name == f"{name}.png"
        data = path.read_bytes()
        assert data[:8] == PNG_START and data[-8:] == PNG_END


def test_the_mean_path_groups_and_paths_figures_draw_the_analysis(written) -> None:
    """mean_path.png: the mean of all paths; groups.png: G1's and G2's means labelled with
    their sizes (24 singles and leaders, 12 followers); paths.png: every smoothed path."""
    an, _, saved, _ = written
    (ax,) = saved["mean_path"].axes
    (mean,) = [ln for ln in ax.lines if ln.get_label() == "mean path"]
    np.testing.assert_allclose(mean.get_xydata(), an.mean.mean)
    assert f"of {len(an.paths)} paths" in ax.get_title()
    (ax,) = saved["groups"].axes
    by_label = {ln.get_label(): np.asarray(ln.get_xydata()) for ln in ax.lines}
    np.testing.assert_allclose(by_label["G1 (24)"], an.groups["G1"].mean)
    np.testing.assert_allclose(by_label["G2 (12)"], an.groups["G2"].mean)
    (ax,) = saved["paths"].axes
    drawn = [np.asarray(ln.get_xydata()) for ln in ax.lines if len(ln.get_xydata())]
    assert len(drawn) == len(an.paths) == 36
    for xy, p in zip(drawn, an.paths, strict=True):
        np.testing.assert_allclose(xy, p.smoothed)
    assert "36 paths" in [ln.get_label() for ln in ax.lines]


def test_the_rate_figure_counts_every_emergence_in_windows_inside_the_emergence_window(
        written) -> None:
    """θ̄(t) at each plotted start t is the number of all emergences (those that made no path
    included) in [t, t + T] over T, counted here; T is the 30 s asked for, the windows start
    at the emergence window's start and the last ends within a step of its end (320 s); the
    given rate is the flat line."""
    _, times, saved, _ = written
    (ax,) = saved["rate"].axes
    (curve,) = [ln for ln in ax.lines if len(ln.get_xdata()) > 2]
    T = float(re.search(r"T = ([0-9.]+) s", curve.get_label()).group(1))
    assert T == 30.0
    starts, theta = np.asarray(curve.get_xdata()), np.asarray(curve.get_ydata())
    t = np.asarray(times)
    counts = np.array([np.sum((t >= s) & (t <= s + T)) for s in starts])
    np.testing.assert_allclose(theta, counts / T)
    assert starts[0] == 0.0 and 320.0 - 1.0 < starts[-1] + T <= 320.0
    flat = [ln for ln in ax.lines if ln is not curve]
    assert [list(ln.get_ydata()) for ln in flat] == [[0.15, 0.15]]


_SEMANTICS = {"window": ("vehicles", "mean y"), "mean_y": ("initial distance", "mean y"),
              "route": ("initial distance", "route")}


def test_each_correlation_panel_shows_its_own_points_labels_and_the_papers_r(written) -> None:
    """Each of the three panels is one correlation of the analysis (found by its points): its
    axes say what the points are (the window count against mean y; the initial distance
    against the follower-leader difference of mean y, or of route), and its title its R (the
    pairs' mean-y correlation is negative) and the paper's R for the same correlation."""
    an, _, saved, _ = written
    axs = saved["correlations"].axes
    assert len(axs) == 3
    shown = set()
    for ax in axs:
        (pts,) = [ln for ln in ax.lines if ln.get_marker() == "o"]
        xy = np.asarray(pts.get_xydata())
        (key,) = [k for k, c in an.correlations.items()
                  if len(c.x) == len(xy) and np.allclose(xy, np.column_stack([c.x, c.y]))
                  and k not in shown]
        shown.add(key)
        c = an.correlations[key]
        x_word, y_word = _SEMANTICS[key]
        assert x_word in ax.get_xlabel() and y_word in ax.get_ylabel(), key
        r = "n/a" if c.r is None else f"{c.r:+.3f}"
        assert ax.get_title().startswith(f"R = {r}, n = {len(c.x)}"), key
        assert f"paper {figures.PAPER_R[key]:+.4f}" in ax.get_title(), key
    assert shown == set(_SEMANTICS)
    assert an.correlations["mean_y"].r < 0 and not math.isnan(an.correlations["window"].r)
