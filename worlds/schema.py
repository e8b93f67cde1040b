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
from collections.abc import Mapping
from dataclasses import replace
from pathlib import Path
from typing import Any

import numpy as np

try:
    import tomllib
except ModuleNotFoundError:  # pragma: no cover - Python 3.10
    import tomli as tomllib  # type: ignore[no-redef]

from worlds.features import _colour, _parse_landmarks, _parse_wood_edge, _parse_woods
from worlds.solid_parse import parse_solids
from worlds.tables import (
    MAX_BODIES,
    MAX_DEPTH,
    MAX_FILE_BYTES,
    MAX_LANDMARKS,
    SCALE_RANGE,
    WorldFileError,
    _Context,
    _Table,
)
from worlds.textures import TEXTURE_KINDS
from worlds.types import (
    LEADER,
    PLAN_CONTROLLERS,
    PLAN_LAWS,
    SIDES,
    Bounds,
    GoalLine,
    Ground,
    Landmark,
    Primitive,
    StartRegion,
    Vehicle,
    World,
)
from worlds.woods import generate_scenery, scenery_count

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



def parse_world(text: str, path: str | Path = "<string>", scale: float | None = None,
                files_dir: str | Path | None = None) -> World:
    """Validate world-file TOML ``text`` and return its :class:`World`.

    The world is built at ``scale`` (``None``: the file's ``scale`` key, default 1), with its
    scenery generated along the wood edge (:func:`worlds.woods.generate_scenery`, at scale 1,
    then scaled). ``path`` names the file in error messages; the mesh and image files it names
    are looked up in ``files_dir`` (default: ``path``'s folder, the working folder when ``path``
    is a ``<label>``).

    Raises:
        WorldFileError: on any syntax or schema problem (file, key, reason, line).
    """
    ctx = _Context(path, text, files_dir)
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
    if not re.match(r"^[A-Za-z0-9][A-Za-z0-9_-]*$", name):
        raise top.err("name", f"must be letters, digits, '-' or '_', got {name!r}")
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

    p = top.table("plan", required=True)
    controller = p.string("controller", "supervisor", PLAN_CONTROLLERS)
    supervised = controller == "supervisor"  # tau balancing needs no plan and no landmarks
    raw_lms = top.raw("landmarks") if supervised else top.raw("landmarks", [])
    if not isinstance(raw_lms, list) or (supervised and not raw_lms):
        raise top.err("landmarks", "must be a non-empty array of tables [[landmarks]]")
    if len(raw_lms) > MAX_LANDMARKS:
        raise top.err("landmarks", f"at most {MAX_LANDMARKS} landmarks, got {len(raw_lms)}")
    landmarks = _parse_landmarks(ctx, raw_lms, bounds)
    solids = parse_solids(ctx, top.raw("obstacles", []), bounds, landmarks)
    _check_start_clear(top, start, solids)

    lm_map = {lm.id: lm for lm in landmarks}
    plan = _plan(p, "default", lm_map) if supervised or "default" in p.data else ()
    leader_plan = _plan(p, "leader", lm_map) if "leader" in p.data else ()
    p.finish(optional=("default", "leader"))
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
        solids=solids,
        controller=controller,
    )

    bodies = len(landmarks) + len(solids) + scenery_count(world.wooded_regions)
    if bodies > MAX_BODIES:
        key = "woods" if woods else "wood_edge"
        raise top.err(key, f"the scenery asked for (tree_density and foliage_density times "
                           f"the edge lengths) makes about {bodies:.3g} bodies with the "
                           f"landmarks; at most {MAX_BODIES} are allowed")
    world = replace(world, scenery=generate_scenery(world.wooded_regions, landmarks, bounds))
    return world.at_scale(file_scale if scale is None else scale)


def _check_start_clear(top: _Table, start: StartRegion, solids: tuple) -> None:
    """The mean entry point must not lie inside a solid obstacle."""
    if not solids:
        return
    from worlds.solid_geometry import SolidGeometry

    geo = SolidGeometry(solids)
    who, clear = geo.nearest(np.asarray([start.mean]))
    if clear[0] <= 0:
        raise top.err("start", f"the mean entry point lies inside obstacle {geo.ids[who[0]]!r}",
                      "mean")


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
    length = float(np.linalg.norm(p1 - p0))
    along = float(rel @ d)
    # the distance to the segment (to its nearer end beyond either end), not to its line
    off = float(np.linalg.norm(rel - min(max(along, 0.0), length) * d))
    if off > 0.01:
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
