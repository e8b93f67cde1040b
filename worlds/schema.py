"""The world-file parser: world-file text in, a validated :class:`~worlds.types.World` out.

A world file is TOML (format documented in docs/worlds.md). :func:`parse_world`
turns its text into a :class:`World`; every problem raises :class:`WorldFileError`, which names
the file, the key (``landmarks[2].radius``), the reason, and the line when one can be found.

All lengths in a world file are metres at *bat scale* (scale 1, the field of the paper). A
:class:`World` records the scale it is built at; :meth:`World.at_scale` returns the same world
with every length (positions, radii, heights, spreads, texture tiles, vehicle speed) multiplied,
so times-to-transit and loom are the same at every scale. Angles never scale.

Sign conventions (docs/math.md): ``x`` along the corridor (direction of travel), ``y`` toward the
woods (left of travel), ``z`` up. A landmark's ``side`` is the side of travel on which vehicles
pass it: ``+1`` left, ``-1`` right, ``0`` not given.
"""

from __future__ import annotations

import math
import re
import zlib
from collections.abc import Mapping
from dataclasses import replace
from pathlib import Path
from typing import Any

import numpy as np

try:
    import tomllib
except ModuleNotFoundError:  # pragma: no cover - Python 3.10
    import tomli as tomllib  # type: ignore[no-redef]

from worlds.tables import WorldFileError, _Context, _Table
from worlds.textures import TEXTURE_KINDS
from worlds.types import (
    LANDMARK_KINDS,
    LEADER,
    PLAN_LAWS,
    SIDES,
    Bounds,
    GoalLine,
    Ground,
    Landmark,
    Primitive,
    StartRegion,
    Vehicle,
    Visual,
    WoodEdge,
    World,
)
from worlds.woods import generate_scenery, scenery_count

#: Resource bounds of a world file, refused before any scenery is generated or mesh is built
#: (docs/worlds.md, "Limits"): the file's size in bytes, the nesting depth of its tables and
#: arrays, the number of landmarks, of wooded regions, of bodies (landmarks plus the scenery
#: the wooded regions ask for) and of parts of one landmark's mesh (tree limbs and foliage
#: clusters, branch twigs), and the range of the scale.
MAX_FILE_BYTES = 1_000_000
MAX_DEPTH = 16
MAX_LANDMARKS = 500
MAX_WOODED_REGIONS = 64
MAX_BODIES = 2_000
MAX_PARTS = 32
SCALE_RANGE = (1e-3, 1e3)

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


_PRIMITIVE_RE = re.compile(r"^\s*(u_[a-z])\s*\[\s*([^\]]*)\]\s*(?:@\s*([a-z]+))?\s*$")


def parse_plan(
    text: str, landmarks: Mapping[str, Landmark], *, what: str = "plan"
) -> tuple[Primitive, ...]:
    """Parse ``"u_c[pole] -> u_d[b,c] -> ..."`` into primitives.

    Each primitive is ``LAW[id, ...]`` with an optional ``@left`` / ``@right`` suffix that sets
    its side; without it the side comes from its landmarks' ``side`` (which must agree).
    ``->`` or ``→`` separate primitives. ``u_f`` takes the literal target ``leader``.

    Raises:
        ValueError: with a message naming the bad primitive (the loader adds file and key).
    """
    if not text.strip():
        raise ValueError(f"{what} is empty")
    out = []
    for n, part in enumerate(re.split(r"->|→", text), 1):
        m = _PRIMITIVE_RE.match(part)
        if not m:
            raise ValueError(f"primitive {n} {part.strip()!r} is not LAW[id, ...] (e.g. u_d[b, c])")
        law, args, side_word = m.group(1), m.group(2), m.group(3)
        ids = tuple(a.strip() for a in args.split(",") if a.strip())
        label = f"primitive {n} {law}[{','.join(ids)}]"
        if law not in PLAN_LAWS:
            raise ValueError(f"{label}: unknown law {law!r} (allowed: {', '.join(PLAN_LAWS)})")
        if len(ids) != PLAN_LAWS[law]:
            raise ValueError(f"{label}: {law} takes {PLAN_LAWS[law]} feature(s), got {len(ids)}")
        if side_word is not None and side_word not in SIDES:
            raise ValueError(f"{label}: side must be @left or @right, got @{side_word}")
        if law == "u_f":
            if ids != (LEADER,):
                raise ValueError(f"{label}: u_f's target must be the literal {LEADER!r}")
            out.append(Primitive(law, ids, 0))
            continue
        for i in ids:
            if i not in landmarks:
                known = ", ".join(landmarks)
                raise ValueError(f"{label} names missing landmark {i!r} (known: {known})")
        if side_word is not None:
            side = SIDES[side_word]
        else:
            sides = {landmarks[i].side for i in ids}
            if 0 in sides:
                raise ValueError(
                    f"{label}: side unknown; give the landmark a side or write {part.strip()}@left"
                )
            if len(sides) > 1:
                raise ValueError(f"{label}: its landmarks are on different sides; add @left/@right")
            side = sides.pop()
        out.append(Primitive(law, ids, side))
    return tuple(out)


# ---------------------------------------------------------------------------------------------
# The parser

_ID_RE = re.compile(r"^[A-Za-z0-9_-]+$")


def parse_world(text: str, path: str | Path = "<string>", scale: float | None = None) -> World:
    """Validate world-file TOML ``text`` and return its :class:`World`.

    The world is built at ``scale`` (``None``: the file's ``scale`` key, default 1), with its
    scenery generated along the wood edge (:func:`worlds.woods.generate_scenery`, at scale 1,
    then scaled). ``path`` names the file in error messages.

    Raises:
        WorldFileError: on any syntax or schema problem (file, key, reason, line).
    """
    ctx = _Context(path, text)
    if len(text) > MAX_FILE_BYTES:
        raise WorldFileError(ctx.path, "<file>", f"is {len(text)} characters long; a world "
                             f"file may have at most {MAX_FILE_BYTES}")
    try:
        data = tomllib.loads(text)
    except RecursionError:
        raise WorldFileError(ctx.path, "<syntax>", f"tables or arrays nested too deeply "
                             f"(at most {MAX_DEPTH} levels)") from None
    except tomllib.TOMLDecodeError as exc:
        msg = str(exc)
        m = re.search(r"\(at line (\d+), column (\d+)\)", msg)
        line = int(m.group(1)) if m else None
        key = "<syntax>"
        if line is not None:
            src = text.splitlines()[line - 1] if line <= len(text.splitlines()) else ""
            km = re.match(r"^\s*([A-Za-z0-9_\-.\"' \[\]]+?)\s*=", src)
            if km:
                key = km.group(1).strip()
        reason = re.sub(r"\s*\(at line \d+, column \d+\)", "", msg) + " (TOML syntax)"
        raise WorldFileError(ctx.path, key, reason, line) from None
    except ValueError as exc:  # e.g. an integer with more digits than Python converts
        raise WorldFileError(ctx.path, "<syntax>", f"unreadable value ({exc})") from None

    deep = _too_deep(data, MAX_DEPTH)
    if deep is not None:
        raise ctx.error(deep, f"tables or arrays nested more than {MAX_DEPTH} levels deep")
    top = _Table(ctx, data, ())
    name = top.string("name")
    if not re.match(r"^[a-z0-9][a-z0-9_-]*$", name):
        raise top.err("name", f"must be lower-case letters, digits, '-' or '_', got {name!r}")
    description = top.string("description", "")
    file_scale = top.number("scale", 1.0, positive=True)
    if not SCALE_RANGE[0] <= file_scale <= SCALE_RANGE[1]:
        raise top.err("scale", f"must be in [{SCALE_RANGE[0]:g}, {SCALE_RANGE[1]:g}], "
                               f"got {file_scale:g}")

    b = top.table("bounds", required=True)
    bx, by = b.interval("x"), b.interval("y")
    b.finish()
    bounds = Bounds(bx[0], bx[1], by[0], by[1])

    g = top.table("ground")
    ground = Ground(
        texture=g.string("texture", "ground", TEXTURE_KINDS),
        seed=g.integer("seed", 1, minimum=0),
        tile=g.number("tile", 2.0, positive=True),
        colour=_colour(g, "colour"),
    )
    g.finish()

    v = top.table("vehicle")
    vehicle = Vehicle(
        speed=v.number("speed", 10.17, positive=True),
        intersubjective_distance=v.number("intersubjective_distance", 10.0, positive=True),
    )
    v.finish()

    start = _parse_start(top.table("start", required=True), bounds)
    gl = top.table("goal", required=True)
    goal_line = gl.points("line", 2)
    if len(goal_line) != 2 or math.dist(*goal_line) <= 0:
        raise gl.err("line", "must be two distinct points [[x0, y0], [x1, y1]]")
    gl.finish()
    goal = GoalLine(goal_line)  # type: ignore[arg-type]

    wood_edge = None
    if "wood_edge" in data:
        wood_edge = _parse_wood_edge(top.table("wood_edge"))
    woods = _parse_woods(ctx, top.raw("woods", []))

    raw_lms = top.raw("landmarks")
    if not isinstance(raw_lms, list) or not raw_lms:
        raise top.err("landmarks", "must be a non-empty array of tables [[landmarks]]")
    if len(raw_lms) > MAX_LANDMARKS:
        raise top.err("landmarks", f"at most {MAX_LANDMARKS} landmarks, got {len(raw_lms)}")
    landmarks = _parse_landmarks(ctx, raw_lms, bounds)

    p = top.table("plan", required=True)
    lm_map = {lm.id: lm for lm in landmarks}
    plan = _plan(p, "default", lm_map)
    leader_plan = _plan(p, "leader", lm_map) if "leader" in p.data else ()
    p.finish()
    top.finish()

    world = World(
        name=name,
        description=description,
        source=None if str(path) == "<string>" else Path(path),
        scale=1.0,
        bounds=bounds,
        ground=ground,
        vehicle=vehicle,
        start=start,
        goal=goal,
        landmarks=landmarks,
        wood_edge=wood_edge,
        plan=plan,
        leader_plan=leader_plan,
        woods=woods,
    )

    bodies = len(landmarks) + scenery_count(world.wooded_regions)
    if bodies > MAX_BODIES:
        key = "woods" if woods else "wood_edge"
        raise top.err(key, f"the scenery asked for (tree_density and foliage_density times "
                           f"the edge lengths) makes about {bodies:.3g} bodies with the "
                           f"landmarks; at most {MAX_BODIES} are allowed")
    world = replace(world, scenery=generate_scenery(world.wooded_regions, landmarks, bounds))
    return world.at_scale(file_scale if scale is None else scale)


def _too_deep(data: Any, limit: int) -> tuple[str | int, ...] | None:
    """The key path of the first value nested more than ``limit`` tables/arrays deep (an
    iterative walk: no recursion on hostile input), else ``None``."""
    stack: list[tuple[Any, tuple[str | int, ...]]] = [(data, ())]
    while stack:
        value, key = stack.pop()
        if len(key) > limit:
            return key[:limit + 1]
        if isinstance(value, dict):
            stack.extend((v, key + (k,)) for k, v in value.items())
        elif isinstance(value, list):
            stack.extend((v, key + (i,)) for i, v in enumerate(value))
    return None


def _colour(t: _Table, name: str) -> tuple[float, float, float] | None:
    c = t.vector(name, 3, None)
    if c is not None and not all(0.0 <= x <= 1.0 for x in c):
        raise t.err(name, f"colour components must be in [0, 1], got {list(c)}")
    return c


def _plan(t: _Table, name: str, lm_map: Mapping[str, Landmark]) -> tuple[Primitive, ...]:
    text = t.string(name)
    try:
        return parse_plan(text, lm_map, what=f"plan.{name}")
    except ValueError as exc:
        raise t.err(name, str(exc)) from None


def _parse_start(t: _Table, bounds: Bounds) -> StartRegion:
    entry = t.points("entry", 2)
    if len(entry) != 2 or math.dist(*entry) <= 0:
        raise t.err("entry", "must be two distinct points [[x0, y0], [x1, y1]]")
    mid = tuple((a + b) / 2 for a, b in zip(*entry, strict=True))
    mean = t.vector("mean", 2, mid)
    p0, p1 = np.asarray(entry[0]), np.asarray(entry[1])
    d = (p1 - p0) / np.linalg.norm(p1 - p0)
    rel = np.asarray(mean) - p0
    along = float(rel @ d)
    off = float(abs(rel[0] * d[1] - rel[1] * d[0]))
    if off > 0.01 or along < -0.01 or along > float(np.linalg.norm(p1 - p0)) + 0.01:
        raise t.err("mean", f"must lie on the entry line segment, {off:.3g} m off it")
    if not bounds.contains(mean):
        raise t.err("mean", "is outside the world's bounds")
    start = StartRegion(
        entry=entry,  # type: ignore[arg-type]
        mean=mean,
        position_std=t.number("position_std", 0.5, nonnegative=True),
        heading=math.radians(t.number("heading_deg", 0.0)),
        heading_std=math.radians(t.number("heading_std_deg", 5.0, nonnegative=True)),
        eye_height=t.number("eye_height", 1.5, positive=True),
    )
    t.finish()
    return start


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
