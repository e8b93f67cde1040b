"""Top-down map of a world in the style of the paper's Fig. 1.

Landmarks that are obstacles in the corridor (pole, vine) are drawn as circles, wood-edge
features (trees, branches) as triangles, the wood edge as a dotted line with the wooded area
shaded, scenery as small grey discs, solid obstacles (walls, boxes, cylinders, spheres, meshes) as
their dark grey footprints; the start region (entry line, mean and one-standard-
deviation spread) and the goal line are marked, and the default plan is labelled in order
(``1 u_c[pole]``, ``2 u_d[b,c]``, ...), each ``u_d`` with its chord. The ``y`` axis is "toward
the woods" in a world with woods and "left of travel" in one without (walls only).

:func:`place_legend` puts a figure's legend where it covers nothing drawn: inside the axes
when a corner or side is free, else below the axes.
"""

from __future__ import annotations

from pathlib import Path

import matplotlib
import numpy as np

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
from matplotlib.legend import Legend  # noqa: E402
from matplotlib.patches import Circle, Polygon  # noqa: E402
from matplotlib.path import Path as MplPath  # noqa: E402
from matplotlib.transforms import offset_copy  # noqa: E402

from contract.files import atomic_path  # noqa: E402
from worlds.geometry import WorldGeometry  # noqa: E402
from worlds.types import World  # noqa: E402

_CIRCLE_KINDS = ("pole", "vine")

#: Where :func:`place_legend` tries a legend inside the axes, in order.
LEGEND_INSIDE = ("lower right", "upper right", "lower left", "upper left", "center right",
                 "center left", "lower center", "upper center")


def y_label(world: World) -> str:
    """The ``y`` axis label (``worlds.types``: ``x`` along the corridor, ``y`` to its left):
    toward the woods where every wooded region is an edge with its woods on the left, else
    left of travel, saying where the woods are when they are all on the right."""
    sides = {-2 if r.closed else r.side for r in world.wooded_regions}
    if sides == {1}:
        return "y (m), toward the woods"
    if sides == {-1}:
        return "y (m), left of travel (woods on the right)"
    return "y (m), left of travel"


def legend_covers(ax: plt.Axes, legend: Legend, pad_px: float = 2.0) -> list[str]:
    """What ``legend`` covers in ``ax``: the labels (or ``_kind`` names) of the lines, patches
    and texts drawn there whose shapes meet the legend's box (grown by ``pad_px``)."""
    renderer = ax.figure.canvas.get_renderer()
    box = legend.get_window_extent(renderer).padded(pad_px)
    out = []
    for line in ax.lines:
        pts = line.get_transform().transform(np.asarray(line.get_xydata(), float))
        pts = pts[np.isfinite(pts).all(axis=1)]
        if not len(pts):
            continue
        hit = bool(box.padded(line.get_markersize() / 2).contains(pts[:, 0], pts[:, 1]).any()
                   if line.get_marker() not in (None, "None", "", " ") else False)
        if not hit and len(pts) > 1 and line.get_linestyle() not in ("None", "", " "):
            hit = MplPath(pts).intersects_bbox(box, filled=False)
        if hit:
            out.append(line.get_label())
    for patch in ax.patches:
        path = patch.get_transform().transform_path(patch.get_path())
        if path.intersects_bbox(box, filled=patch.get_fill()):
            out.append(patch.get_label() or type(patch).__name__)
    for text in ax.texts:
        if text.get_text() and text.get_window_extent(renderer).overlaps(box):
            out.append(text.get_text())
    return out


def place_legend(ax: plt.Axes, **kwargs: object) -> Legend:
    """The legend of ``ax`` (``kwargs`` as for ``Axes.legend``) where it covers nothing drawn
    (:func:`legend_covers`): at the first of :data:`LEGEND_INSIDE` that is free, with the
    figure laid out as :func:`save_figure` lays it out; else centred below the axes, under
    the ``x`` axis's label, in as many columns as fit the figure's width."""
    fig = ax.figure
    if ax.get_legend() is not None:
        ax.get_legend().remove()
    _lay_out(fig)
    for loc in LEGEND_INSIDE:
        legend = ax.legend(loc=loc, **kwargs)
        if not legend_covers(ax, legend):
            return legend
        legend.remove()
    ax.set_anchor("N")  # the axes at the top of their box, the room below for the legend
    _lay_out(fig)
    renderer = fig.canvas.get_renderer()
    below_px = ax.get_window_extent(renderer).y0 - ax.xaxis.get_tightbbox(renderer).y0 + 4.0
    anchor = offset_copy(ax.transAxes, fig=fig, y=-below_px * 72.0 / fig.dpi, units="points")
    ncol = min(3, max(len(ax.get_legend_handles_labels()[0]), 1))
    while True:
        legend = ax.legend(loc="upper center", bbox_to_anchor=(0.5, 0.0),
                           bbox_transform=anchor, ncol=ncol, **kwargs)
        if ncol == 1 or legend.get_window_extent(renderer).width <= fig.bbox.width:
            break
        legend.remove()
        ncol -= 1
    for _ in range(4):  # a taller figure until the legend is inside it (aspect-equal axes)
        short_px = 6.0 - legend.get_window_extent(renderer).y0
        if short_px <= 0.5:
            break
        fig.set_figheight(fig.get_figheight() + short_px / fig.dpi)
        _lay_out(fig)
    return legend


def _lay_out(fig: plt.Figure) -> None:
    """Lay ``fig`` out as :func:`save_figure` does, with the axes' aspect applied."""
    fig.tight_layout()
    fig.draw_without_rendering()


def map_figure(world: World, *, fig_w: float = 9.0) -> tuple[plt.Figure, plt.Axes]:
    """A figure and axes sized to the world's bounds, with :func:`draw_world` already drawn."""
    b = world.bounds
    width_m, height_m = b.x_max - b.x_min, b.y_max - b.y_min
    fig, ax = plt.subplots(figsize=(fig_w, max(3.0, fig_w * height_m / width_m * 0.95)))
    draw_world(ax, world)
    return fig, ax


def draw_map(world: World, out: str | Path, *, dpi: int = 130) -> Path:
    """Draw ``world`` top-down and write it as PNG to ``out`` (parent directories created)."""
    fig, ax = map_figure(world)
    return save_figure(fig, out, dpi=dpi)


def save_figure(fig: plt.Figure, out: str | Path, *, dpi: int = 130) -> Path:
    """Write ``fig`` as PNG to ``out`` atomically (parent directories created) and close it."""
    out = Path(out)
    fig.tight_layout()
    with atomic_path(out) as tmp:
        fig.savefig(tmp, dpi=dpi, format="png", bbox_inches="tight", pad_inches=0.08)
    plt.close(fig)
    return out


def draw_world(ax: plt.Axes, world: World) -> None:
    """Draw ``world`` top-down into ``ax``: woods, scenery, landmarks, start, goal and plan."""
    geo = WorldGeometry(world)
    b = world.bounds
    s = world.scale
    ax.set_xlim(b.x_min, b.x_max)
    ax.set_ylim(b.y_min, b.y_max)
    ax.set_aspect("equal")
    ax.set_xlabel("x (m), direction of travel")
    ax.set_ylabel(y_label(world))
    ax.set_title(f"{world.name} (scale {world.scale:g})")

    for k, (polygon, edge) in enumerate(zip(geo.woods_polygons, geo.wood_edges, strict=True)):
        ax.add_patch(Polygon(polygon, closed=True, color="#d8ead0", zorder=0))
        ax.plot(*edge.T, ":", color="#2f6b2f", lw=2.0, label="wood edge" if k == 0 else None,
                zorder=2)
    for lm in world.scenery:
        ax.add_patch(Circle(lm.position, lm.radius, color="#9a9a9a", alpha=0.6, lw=0, zorder=1))
    for k, fp in enumerate(geo.solid_footprints):  # walls, boxes, cylinders, spheres, meshes
        for poly in fp.polygons:
            ax.add_patch(Polygon(poly, closed=True, fc="#5a5a66", ec="k", lw=0.6, zorder=3,
                                 label="obstacles" if k == 0 and poly is fp.polygons[0]
                                 else None))
        if fp.kind != "wall":
            cx, cy = np.vstack(fp.polygons).mean(axis=0)
            ax.annotate(fp.id, (cx, cy), xytext=(6, 6), textcoords="offset points",
                        fontsize=8, zorder=5)

    for lm in world.landmarks:
        x, y = lm.position
        if lm.kind in _CIRCLE_KINDS:
            ax.add_patch(Circle(lm.position, lm.radius, color="k", zorder=4))
            ax.plot(x, y, "o", ms=11, mfc="none", mec="k", mew=1.5, zorder=4)
        else:
            ax.plot(x, y, "^", ms=10, color="#7a4a1a", zorder=4)
        ax.annotate(lm.id, (x, y), xytext=(6, 6), textcoords="offset points", fontsize=10,
                    fontweight="bold", zorder=5)  # fmt: skip

    st = world.start
    (ex0, ey0), (ex1, ey1) = st.entry
    ax.plot([ex0, ex1], [ey0, ey1], "-", color="tab:blue", lw=3, alpha=0.7, label="entry line")
    d = st.direction
    lo = (st.mean[0] - st.position_std * d[0], st.mean[1] - st.position_std * d[1])
    hi = (st.mean[0] + st.position_std * d[0], st.mean[1] + st.position_std * d[1])
    ax.plot([lo[0], hi[0]], [lo[1], hi[1]], "-", color="tab:blue", lw=7, alpha=0.35,
            label="entry mean ± 1 std")  # fmt: skip
    ax.plot(*st.mean, "o", color="tab:blue", zorder=5)
    ax.annotate("", xy=(st.mean[0] + 1.5 * s, st.mean[1]), xytext=st.mean,
                arrowprops={"arrowstyle": "->", "color": "tab:blue", "lw": 1.5})  # fmt: skip
    (gx0, gy0), (gx1, gy1) = world.goal.line
    ax.plot([gx0, gx1], [gy0, gy1], "--", color="tab:red", lw=1.5, label="goal line")

    for n, prim in enumerate(world.plan, 1):
        pts = [world.landmark(i).position for i in prim.landmarks if i != "leader"]
        if not pts:
            continue
        if len(pts) == 2:
            ax.plot([pts[0][0], pts[1][0]], [pts[0][1], pts[1][1]], "-", color="tab:purple",
                    lw=1.0, alpha=0.7, zorder=3)  # fmt: skip
        cx = sum(p[0] for p in pts) / len(pts)
        cy = sum(p[1] for p in pts) / len(pts)
        # Below features on the left, above features on the right (the side travel passes
        # them on); successive labels alternate between two distances so they do not overlap.
        offset_pt = (24 + 14 * ((n + 1) % 2)) * (-1 if prim.side >= 0 else 1)
        ax.annotate(
            f"{n} {prim}", (cx, cy), xytext=(0, offset_pt), textcoords="offset points",
            color="tab:purple", fontsize=8.5, ha="center", va="center", zorder=6,
            bbox={"boxstyle": "round,pad=0.2", "fc": "white", "ec": "tab:purple", "alpha": 0.85},
        )  # fmt: skip
    ax.legend(loc="upper left", bbox_to_anchor=(1.01, 1.0), fontsize=8, framealpha=0.9)
    ax.grid(True, alpha=0.25)
