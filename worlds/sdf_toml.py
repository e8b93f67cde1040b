"""The world file an SDF import writes (:mod:`worlds.sdf`): start and goal, bounds, and the
TOML text.

Default start and goal assume a corridor along +x (docs/worlds.md, "Importing Gazebo
worlds"): the entry line crosses the widest passage enclosed by obstacles on both sides 1 m
after the obstacles begin in x (its middle is the mean entry point, heading +x); the goal line
spans the widest enclosed passage 1 m before they end. Other layouts (an L-turn) give
``start`` and ``goal``.
"""

from __future__ import annotations

import json
import math

import numpy as np

from worlds.solid_geometry import SolidGeometry
from worlds.solids import Solid, footprint

#: Free room (m) kept between the entry line's ends and the obstacles (about a rover's
#: footprint radius), how far (m) inside the obstacles' x range the default start and goal
#: lie, and the padding (m) of the bounds around everything.
ENTRY_MARGIN_M = 0.25
INSET_M = 1.0
BOUNDS_PAD_M = 2.0

Start = dict[str, object]
Line = tuple[tuple[float, float], tuple[float, float]]


def _extent(solids: list[Solid] | tuple[Solid, ...]) -> np.ndarray:
    pts = np.vstack([np.vstack(footprint(s).polygons) for s in solids])
    return np.array([pts.min(axis=0), pts.max(axis=0)])


def _passage(geo: SolidGeometry, x: float, lo: float, hi: float) -> tuple[float, float] | None:
    """The widest free interval of y on the line ``x`` between obstacles on both sides."""
    ys = np.arange(lo - 0.01, hi + 0.01, 0.005)
    _, clear = geo.nearest(np.column_stack([np.full(len(ys), x), ys]))
    free = clear > 0
    best = None
    k = 0
    while k < len(ys):
        if free[k]:
            j = k
            while j + 1 < len(ys) and free[j + 1]:
                j += 1
            if k > 0 and j < len(ys) - 1:  # blocked below and above
                mid = np.array([x, (ys[k] + ys[j]) / 2])
                t, _ = geo.cast(np.vstack([mid, mid]), np.array([[0.0, -1.0], [0.0, 1.0]]))
                interval = (float(mid[1] - t[0]), float(mid[1] + t[1]))
                if best is None or interval[1] - interval[0] > best[1] - best[0]:
                    best = interval
            k = j + 1
        else:
            k += 1
    return best


def default_start_goal(solids: list[Solid] | tuple[Solid, ...],
                       start: tuple[float, float, float] | None,
                       goal: Line | None) -> tuple[Start, Line]:
    """The start (``entry``, ``mean``, spreads, ``heading_deg``) and goal line of an imported
    world (module docstring); ``ValueError`` when they cannot be derived."""
    geo = SolidGeometry(solids)
    (x_lo, y_lo), (x_hi, y_hi) = _extent(solids)
    if start is None:
        x = x_lo + INSET_M
        gap = _passage(geo, x, y_lo, y_hi)
        if gap is None:
            raise ValueError(f"no passage between obstacles at x = {x:g} m to start from; "
                             "give --start X,Y,HEADING_DEG")
        start = (x, (gap[0] + gap[1]) / 2, 0.0)
    x, y, heading_deg = (float(v) for v in start)
    h = math.radians(heading_deg)
    _, clear = geo.nearest(np.array([[x, y]]))
    if clear[0] <= 0:
        raise ValueError(f"the start ({x:g}, {y:g}) lies inside an obstacle")
    side = np.array([-math.sin(h), math.cos(h)])
    t, _ = geo.cast(np.vstack([[x, y], [x, y]]), np.vstack([side, -side]))
    room = float(min(t.min(), 1.0 + ENTRY_MARGIN_M))
    half = max(room - ENTRY_MARGIN_M, 0.05)
    entry = ((x - half * side[0], y - half * side[1]), (x + half * side[0], y + half * side[1]))
    st: Start = {"entry": entry, "mean": (x, y), "position_std": round(min(0.1, half / 2), 4),
                 "heading_deg": heading_deg, "heading_std_deg": 3.0}
    if goal is None:
        xg = x_hi - INSET_M
        gap = _passage(geo, xg, y_lo, y_hi)
        if gap is None:
            raise ValueError(f"no passage between obstacles at x = {xg:g} m for the goal; "
                             "give --goal X0,Y0,X1,Y1")
        goal = ((xg, gap[0]), (xg, gap[1]))
    return st, goal


def _f(v: float) -> str:
    text = format(round(float(v), 9), ".12g")
    return "0.0" if text in ("0", "-0") else (text if any(c in text for c in ".e") else
                                             text + ".0")


def _pt(p: tuple[float, float] | np.ndarray) -> str:
    return f"[{_f(p[0])}, {_f(p[1])}]"


def _texture(s: Solid) -> str:
    tex = s.texture
    parts = [f'kind = "{tex.kind}"', f"seed = {tex.seed}", f"tile = {_f(tex.tile)}"]
    if tex.colour is not None:
        parts.append("colour = [" + ", ".join(_f(c) for c in tex.colour) + "]")
    return "{ " + ", ".join(parts) + " }"


def _solid(s: Solid) -> list[str]:
    out = ["", "[[obstacles]]", f"id = {json.dumps(s.id)}", f'kind = "{s.kind}"']
    if s.kind == "box":
        out += [f"position = {_pt(s.position)}",
                "size = [" + ", ".join(_f(v) for v in s.size) + "]",
                f"yaw_deg = {_f(math.degrees(s.yaw))}", f"z = {_f(s.z)}"]
    elif s.kind == "cylinder":
        out += [f"position = {_pt(s.position)}", f"radius = {_f(s.radius)}",
                f"height = {_f(s.height)}", f"z = {_f(s.z)}"]
    elif s.kind == "sphere":
        out += [f"position = {_pt(s.position)}", f"radius = {_f(s.radius)}", f"z = {_f(s.z)}"]
    elif s.kind == "mesh":
        out += [f"file = {json.dumps(s.mesh.as_posix() if s.mesh else '')}",
                f"position = {_pt(s.position)}", f"yaw_deg = {_f(math.degrees(s.yaw))}",
                f"z = {_f(s.z)}", "scale = [" + ", ".join(_f(v) for v in s.mesh_scale) + "]"]
    out.append(f"texture = {_texture(s)}")
    return out


def world_toml(name: str, source: str, solids: list[Solid] | tuple[Solid, ...], start: Start,
               goal: Line, ground: str | None, skipped: list[str]) -> str:
    """The world file's text (bounds: everything plus :data:`BOUNDS_PAD_M`)."""
    pts = np.vstack([_extent(solids), np.asarray(start["entry"]), np.asarray(goal)])
    lo, hi = pts.min(axis=0) - BOUNDS_PAD_M, pts.max(axis=0) + BOUNDS_PAD_M
    lines = [f"# Imported from {source} by `loomlab world import`.",
             f"# Ground: {'from ' + ground if ground else 'the default (no ground plane)'}."]
    if skipped:
        lines.append("# Not converted:")
        lines += [f"#   - {s}" for s in skipped]
    lines += [
        "", f"name = {json.dumps(name)}",
        f"description = {json.dumps(f'imported from {source}: {len(solids)} obstacles')}",
        "scale = 1.0", "", "[bounds]", f"x = [{_f(lo[0])}, {_f(hi[0])}]",
        f"y = [{_f(lo[1])}, {_f(hi[1])}]", "", "[ground]", 'texture = "ground"', "seed = 1",
        "tile = 2.0", "", "[vehicle]", "speed = 1.0", "intersubjective_distance = 2.0", "",
        "[start]", f"entry = [{_pt(start['entry'][0])}, {_pt(start['entry'][1])}]",  # type: ignore[index]
        f"mean = {_pt(start['mean'])}",  # type: ignore[arg-type]
        f"position_std = {_f(start['position_std'])}",  # type: ignore[arg-type]
        f"heading_deg = {_f(start['heading_deg'])}",  # type: ignore[arg-type]
        f"heading_std_deg = {_f(start['heading_std_deg'])}",  # type: ignore[arg-type]
        "eye_height = 0.25", "", "[goal]", f"line = [{_pt(goal[0])}, {_pt(goal[1])}]",
    ]
    for s in solids:
        lines += _solid(s)
    lines += ["", "[plan]", 'controller = "tau-balancing"', ""]
    return "\n".join(lines)
