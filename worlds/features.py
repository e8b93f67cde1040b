"""Parsing a world file's features: landmarks with their visuals, and the wooded regions (a
wood edge with the side of travel it lies on, or a closed polygon). :mod:`worlds.schema` calls
these for the world's tables."""

from __future__ import annotations

import math
import re
import zlib
from typing import Any

import numpy as np

from worlds.tables import MAX_PARTS, MAX_WOODED_REGIONS, _Context, _Table
from worlds.textures import TEXTURE_KINDS
from worlds.types import (
    LANDMARK_KINDS,
    LEADER,
    SIDES,
    Bounds,
    Landmark,
    Visual,
    WoodEdge,
)

_ID_RE = re.compile(r"^[A-Za-z0-9_-]+$")

# Visual keys allowed per kind (besides seed, texture, colour, tile) and their defaults.
_VISUAL_KEYS: dict[str, dict[str, Any]] = {
    "pole": {},
    "vine": {"sway": 0.04, "limb": 1.5},
    "tree": {"branches": 6, "foliage": 8, "crown_base": 0.45, "foliage_colour": None},
    "branch": {"twigs": 4},
    "bush": {"foliage_colour": None},
}
_DEFAULT_TEXTURE = {
    "pole": "pole",
    "vine": "vine",
    "tree": "bark",
    "branch": "bark",
    "bush": "foliage",
}
_DEFAULT_TILE = {"pole": 0.5, "vine": 0.3, "tree": 0.6, "branch": 0.5, "bush": 0.6}


def _colour(t: _Table, name: str) -> tuple[float, float, float] | None:
    c = t.vector(name, 3, None)
    if c is not None and not all(0.0 <= x <= 1.0 for x in c):
        raise t.err(name, f"colour components must be in [0, 1], got {list(c)}")
    return c



def _parse_wood_edge(t: _Table) -> WoodEdge:
    """``[wood_edge]``: an edge polyline, the woods on its ``side`` (default left, +y)."""
    pts = t.points("points", 2)
    _check_increasing_x(t, "points", pts)
    side = SIDES[t.string("side", "left", tuple(SIDES))]
    edge = _wood_scenery(t, pts, side=side, closed=False)
    t.finish()
    return edge


def _parse_woods(ctx: _Context, raw: Any) -> tuple[WoodEdge, ...]:
    """``[[woods]]``: further wooded regions, each ``edge`` + ``side`` or a ``polygon``."""
    if not isinstance(raw, list):
        raise ctx.error(("woods",), "must be an array of tables [[woods]]")
    if len(raw) > MAX_WOODED_REGIONS:
        raise ctx.error(("woods",), f"at most {MAX_WOODED_REGIONS} regions, got {len(raw)}")
    out = []
    for i, item in enumerate(raw):
        t = _Table(ctx, item, ("woods", i))
        if ("edge" in t.data) == ("polygon" in t.data):
            raise t.err("edge", "give exactly one of edge (with side) or polygon")
        if "edge" in t.data:
            pts = t.points("edge", 2)
            _check_increasing_x(t, "edge", pts)
            side = SIDES[t.string("side", choices=tuple(SIDES))]
            region = _wood_scenery(t, pts, side=side, closed=False)
        else:
            pts = t.points("polygon", 3)
            ring = np.vstack([pts, pts[:1]])
            area2 = float(np.sum(ring[:-1, 0] * ring[1:, 1] - ring[1:, 0] * ring[:-1, 1]))
            if not abs(area2) > 0:
                raise t.err("polygon", "must enclose an area (its points are collinear)")
            region = _wood_scenery(t, pts, side=1, closed=True)
        t.finish()
        out.append(region)
    return tuple(out)


def _check_increasing_x(t: _Table, name: str, pts: tuple[tuple[float, float], ...]) -> None:
    for i in range(1, len(pts)):
        if not pts[i][0] > pts[i - 1][0]:
            raise t.err(name, f"x must increase strictly along the edge (point {i})", i)


def _wood_scenery(t: _Table, pts: Any, *, side: int, closed: bool) -> WoodEdge:
    return WoodEdge(
        points=pts,
        tree_density=t.number("tree_density", 0.5, nonnegative=True, at_most=10.0),
        foliage_density=t.number("foliage_density", 0.5, nonnegative=True, at_most=10.0),
        depth=t.number("depth", 4.0, positive=True),
        seed=t.integer("seed", 0, minimum=0),
        tree_radius=t.interval("tree_radius", (0.12, 0.3), positive=True),
        tree_height=t.interval("tree_height", (6.0, 11.0), positive=True),
        side=side,
        closed=closed,
    )


def _parse_landmarks(ctx: _Context, raw: list[Any], bounds: Bounds) -> tuple[Landmark, ...]:
    out: list[Landmark] = []
    seen: dict[str, int] = {}
    for i, item in enumerate(raw):
        t = _Table(ctx, item, ("landmarks", i))
        lid = t.string("id")
        if not _ID_RE.match(lid):
            raise t.err("id", f"must be letters, digits, '_' or '-', got {lid!r}")
        if lid == LEADER:
            raise t.err("id", f"{LEADER!r} is reserved for u_f's target")
        if lid in seen:
            raise t.err("id", f"duplicate landmark id {lid!r} (also landmarks[{seen[lid]}])")
        seen[lid] = i
        kind = t.string("kind", choices=LANDMARK_KINDS)
        position = t.vector("position", 2)
        if not bounds.contains(position):
            raise t.err("position", f"{list(position)} is outside the world's bounds")
        radius = t.number("radius", positive=True, at_most=5.0)
        height = t.number("height", positive=True)
        side_word = t.string("side", None, tuple(SIDES))
        visual = _parse_visual(t.table("visual"), kind, lid)
        t.finish()
        lm = Landmark(
            lid,
            kind,
            position,
            radius,
            height,
            SIDES.get(side_word, 0),
            visual,  # type: ignore[arg-type]
        )
        for other_i, other in enumerate(out):
            gap = math.dist(lm.position, other.position) - lm.radius - other.radius
            if gap < 0:
                raise t.err(
                    "position",
                    f"landmark {lid!r} overlaps landmark {other.id!r} (landmarks[{other_i}]) "
                    f"by {-gap:.3g} m",
                )
        out.append(lm)
    return tuple(out)


def _parse_visual(t: _Table, kind: str, lid: str) -> Visual:
    extra = _VISUAL_KEYS[kind]
    kw: dict[str, Any] = {
        "seed": t.integer("seed", zlib.crc32(lid.encode()) & 0x7FFFFFFF, minimum=0),
        "texture": t.string("texture", _DEFAULT_TEXTURE[kind], TEXTURE_KINDS),
        "colour": _colour(t, "colour"),
        "tile": t.number("tile", _DEFAULT_TILE[kind], positive=True),
    }
    for key, default in extra.items():
        if key in ("branches", "foliage", "twigs"):
            kw[key] = t.integer(key, default, minimum=0, maximum=MAX_PARTS)
        elif key == "crown_base":
            kw[key] = t.number(key, default, positive=True, at_most=0.9)
        elif key == "foliage_colour":
            kw[key] = _colour(t, key)
        else:
            kw[key] = t.number(key, default, nonnegative=True)
    t.finish()
    return Visual(**kw)
