"""Trial figures drawn over the corridor map: `loomlab run --leader`'s follower.png (the world's
bounds, its landmarks, not a 1 m strip at equal aspect) and `loomlab gap`'s gap.png (a legend
that covers nothing drawn, an axis label that fits the world)."""

from __future__ import annotations

import numpy as np
import pytest

from trials.analysis import figures
from trials.sim.trial import LEADER, Trial, TrialConfig
from worlds.geometry import WorldGeometry


def test_follower_figure_is_the_corridor_map_with_both_paths(tmp_path, monkeypatch):
    result = Trial(TrialConfig(perception="truth", leader=True, timeout_s=2.0,
                               entry_noise=False)).run()
    seen = {}
    original = figures.save_figure

    def spy(fig, out, **kw):
        ax = fig.axes[0]
        seen["ylim"], seen["xlim"] = ax.get_ylim(), ax.get_xlim()
        seen["labels"] = {t.get_text() for t in ax.texts}
        seen["lines"] = [np.asarray(line.get_xydata()) for line in ax.get_lines()]
        return original(fig, out, **kw)

    monkeypatch.setattr(figures, "save_figure", spy)
    png = figures.plot_pair_on_map(result, tmp_path / "follower.png")
    assert png.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    b = result.world.bounds
    assert seen["ylim"] == (b.y_min, b.y_max) and seen["xlim"] == (b.x_min, b.x_max)
    assert {"pole", "vine", "b"} <= seen["labels"]  # the landmarks of the map
    leader = np.asarray(result.logs[LEADER].pose)[:, :2]
    assert any(len(xy) == len(leader) and np.allclose(xy, leader) for xy in seen["lines"])
    follower = np.asarray(result.logs["follower"].pose)[:, :2]
    n = min(len(leader), len(follower))
    joins = [xy for xy in seen["lines"] if len(xy) == 2 and any(
        np.allclose(xy, [leader[i], follower[i]]) for i in range(n))]
    assert len(joins) >= 3  # lines joining simultaneous positions (every 0.5 s of 2 s)


def _drawn_points(ax, polylines, step_m=0.05):
    """Display coordinates of points every ``step_m`` along each polyline (data coordinates)."""
    out = []
    for line in polylines:
        xy = np.asarray(line, float)
        for a, b in zip(xy[:-1], xy[1:], strict=True):
            n = max(2, int(np.hypot(*(b - a)) / step_m) + 1)
            out.append(a + np.linspace(0.0, 1.0, n)[:, None] * (b - a))
    return ax.transData.transform(np.vstack(out)) if out else np.empty((0, 2))


def _gap_figure(world, monkeypatch, tmp_path):
    """plot_arms of a short truth-and-blind gap report in ``world``: the results and, as the
    figure is saved, its legend's box, the figure's box, the y label and the axes."""
    from trials.analysis.gap import gap_report

    _, results = gap_report(TrialConfig(world=world, seed=0, timeout_s=3.0),
                            arms=("truth", "blind"))
    seen = {}
    original = figures.save_figure

    def spy(fig, out, **kw):
        fig.tight_layout()
        fig.canvas.draw()
        ax = fig.axes[0]
        seen.update(legend=ax.get_legend().get_window_extent().frozen(),
                    figure=fig.bbox.frozen(),
                    ylabel=ax.get_ylabel(), axes=ax.get_window_extent().frozen())
        seen["walls"] = _drawn_points(ax, [np.vstack([p, p[:1]]) for fp in
                                           WorldGeometry(results["truth"].world).solid_footprints
                                           for p in fp.polygons])
        seen["paths"] = _drawn_points(ax, [r.path() for r in results.values()])
        world = results["truth"].world
        seen["marks"] = ax.transData.transform(np.reshape([lm.position for lm in world.landmarks],
                                                          (-1, 2)))
        seen["goal"] = _drawn_points(ax, [world.goal.line])
        return original(fig, out, **kw)

    monkeypatch.setattr(figures, "save_figure", spy)
    figures.plot_arms(results, tmp_path / "gap.png")
    return results, seen


def _inside(box, pts):
    x, y = pts[:, 0], pts[:, 1]
    return (x >= box.x0) & (x <= box.x1) & (y >= box.y0) & (y <= box.y1)


def test_gap_figure_of_a_wall_corridor_keeps_its_legend_off_the_walls_and_paths(
        tmp_path, monkeypatch):
    """The walls run the whole corridor, so no corner of the axes is free: the legend goes
    below them, whole inside the figure; the y axis says what a world without woods has."""
    _, seen = _gap_figure("wall-corridor", monkeypatch, tmp_path)
    legend = seen["legend"]
    assert not _inside(legend, seen["walls"]).any()
    assert not _inside(legend, seen["paths"]).any()
    assert not _inside(legend, seen["goal"]).any()
    assert legend.x0 >= 0 and legend.y0 >= 0 and legend.x1 <= seen["figure"].x1
    assert legend.y1 <= seen["figure"].y1
    assert "woods" not in seen["ylabel"] and "left of travel" in seen["ylabel"]


def test_gap_figure_of_the_default_corridor_keeps_the_woods_label_and_a_free_legend(
        tmp_path, monkeypatch):
    _, seen = _gap_figure("bamberger-corridor", monkeypatch, tmp_path)
    legend = seen["legend"]
    assert seen["ylabel"] == "y (m), toward the woods"
    assert seen["axes"].contains(*legend.p0) and seen["axes"].contains(*legend.p1)  # inside
    assert not _inside(legend, seen["paths"]).any()
    assert len(seen["marks"]) and not _inside(legend, seen["marks"]).any()  # the landmarks
    assert not _inside(legend, seen["goal"]).any()  # the goal line spans the map: not under it


@pytest.mark.parametrize("name", ["bamberger-corridor", "bamberger-corridor-mirrored",
                                  "bamberger-corridor-both-sides", "test-corridor",
                                  "wall-corridor"])
def test_map_y_label_names_the_woods_only_where_they_lie_toward_plus_y(name):
    """The label follows where the woods are (WorldGeometry.in_woods probed 2 m either side of
    the corridor's wood edges, not the regions' side fields)."""
    from worlds.loader import load_world
    from worlds.mapplot import y_label

    world = load_world(name)
    geometry = WorldGeometry(world)
    above = below = False
    for region in world.wooded_regions:
        pts = np.asarray(region.points, float)
        mid = pts[len(pts) // 2]
        probe = np.array([[mid[0], mid[1] + 2.0], [mid[0], mid[1] - 2.0]])
        hit = geometry.in_woods(probe)
        above, below = above or bool(hit[0]), below or bool(hit[1])
    label = y_label(world)
    if above and not below:
        assert label == "y (m), toward the woods"
    elif below and not above:
        assert label == "y (m), left of travel (woods on the right)"
    else:
        assert label == "y (m), left of travel" and "woods" not in label
