"""The world-file schema: immutable dataclasses and the one validating parser.

A world file is TOML (format documented in the README, section "Worlds"). :func:`parse_world`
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
from collections.abc import Iterator, Mapping
from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import Any

import numpy as np

try:
    import tomllib
except ModuleNotFoundError:  # pragma: no cover - Python 3.10
    import tomli as tomllib  # type: ignore[no-redef]

from worlds.textures import TEXTURE_KINDS

#: Landmark kinds. ``pole`` and ``vine`` are obstacles in the corridor (circles in Fig. 1);
#: ``tree`` and ``branch`` are visual features of the wooded area (triangles in Fig. 1).
LANDMARK_KINDS = ("pole", "vine", "tree", "branch", "bush")
#: Steering laws a plan may name, with the number of features each takes.
PLAN_LAWS = {"u_c": 1, "u_d": 2, "u_f": 1}
#: The literal target of ``u_f``.
LEADER = "leader"
SIDES = {"left": 1, "right": -1}

KeyPath = tuple[str | int, ...]


# ---------------------------------------------------------------------------------------------
# Errors


def format_key(key: KeyPath) -> str:
    """``("landmarks", 2, "radius")`` -> ``"landmarks[2].radius"``."""
    out = ""
    for part in key:
        if isinstance(part, int):
            out += f"[{part}]"
        else:
            out += ("." if out else "") + part
    return out or "<file>"


class WorldFileError(ValueError):
    """A world file that cannot be loaded.

    Attributes:
        path: the file (or ``"<string>"``).
        key: the dotted key, e.g. ``"landmarks[2].radius"`` (``"<file>"`` for the whole file).
        reason: what is wrong, in words.
        line: 1-based line of the key in the file, or ``None`` when it cannot be located.
    """

    def __init__(self, path: str | Path, key: str, reason: str, line: int | None = None):
        self.path = str(path)
        self.key = key
        self.reason = reason
        self.line = line
        where = f"{self.path}:{line}" if line else self.path
        super().__init__(f"{where}: {key}: {reason}")


def _strip_comment(line: str) -> str:
    """``line`` without a trailing ``# comment`` (``#`` inside quotes is kept)."""
    quote = None
    for i, ch in enumerate(line):
        if quote:
            if ch == quote:
                quote = None
        elif ch in "\"'":
            quote = ch
        elif ch == "#":
            return line[:i]
    return line


def _split_dotted(name: str) -> list[str]:
    return [p.strip().strip("\"'") for p in name.split(".")]


def locate_key(text: str, key: KeyPath) -> int | None:
    """The 1-based line in TOML ``text`` where ``key`` (or its nearest parent) is written.

    Tracks ``[table]`` and ``[[array]]`` headers (counting array elements) and ``key =`` lines.
    Returns the line of the key itself, else of the deepest parent found (for a key inside an
    inline table or a missing key, the line of its table), else ``None``.
    """
    target = tuple(key)
    array_count: dict[tuple[str, ...], int] = {}
    current: tuple[str | int, ...] = ()
    best: tuple[int, int] | None = None  # (depth matched, line)

    def resolve(names: list[str]) -> tuple[str | int, ...]:
        out: list[str | int] = []
        for i, n in enumerate(names):
            out.append(n)
            prefix = tuple(names[: i + 1])
            if i < len(names) - 1 and prefix in array_count:
                out.append(array_count[prefix])
        return tuple(out)

    def consider(path: tuple[str | int, ...], lineno: int) -> bool:
        nonlocal best
        n = len(path)
        if n and path == target[:n]:
            if n == len(target):
                return True
            if best is None or n > best[0]:
                best = (n, lineno)
        return False

    for lineno, raw in enumerate(text.splitlines(), 1):
        line = _strip_comment(raw).strip()
        if not line:
            continue
        m = re.match(r"^\[\[\s*(.+?)\s*\]\]$", line)
        if m:
            names = _split_dotted(m.group(1))
            name_t = tuple(names)
            array_count[name_t] = array_count.get(name_t, -1) + 1
            current = resolve(names[:-1] + [names[-1]]) + (array_count[name_t],)
            if consider(current, lineno):
                return lineno
            continue
        m = re.match(r"^\[\s*(.+?)\s*\]$", line)
        if m:
            current = resolve(_split_dotted(m.group(1)))
            if consider(current, lineno):
                return lineno
            continue
        m = re.match(r"^([A-Za-z0-9_\-.\"' ]+?)\s*=", line)
        if m and consider(current + tuple(_split_dotted(m.group(1))), lineno):
            return lineno
    return best[1] if best else None


class _Context:
    """The file being parsed: builds located :class:`WorldFileError` s."""

    def __init__(self, path: str | Path, text: str):
        self.path = str(path)
        self.text = text

    def error(self, key: KeyPath, reason: str) -> WorldFileError:
        return WorldFileError(self.path, format_key(key), reason, locate_key(self.text, key))


_MISSING = object()


class _Table:
    """One TOML table being read: typed getters, then :meth:`finish` rejects unknown keys."""

    def __init__(self, ctx: _Context, data: Any, key: KeyPath):
        if not isinstance(data, dict):
            raise ctx.error(key, f"must be a table, got {_type_name(data)}")
        self.ctx, self.data, self.key = ctx, data, key
        self.used: set[str] = set()

    def get(self, name: str, default: Any = _MISSING) -> tuple[bool, Any]:
        """``(present, value)``; a missing key gives ``(False, default)`` or raises if required."""
        self.used.add(name)
        if name in self.data:
            return True, self.data[name]
        if default is _MISSING:
            raise self.ctx.error(self.key + (name,), "required key is missing")
        return False, default

    def raw(self, name: str, default: Any = _MISSING) -> Any:
        return self.get(name, default)[1]

    def err(self, name: str | int, reason: str, *sub: str | int) -> WorldFileError:
        return self.ctx.error(self.key + (name, *sub), reason)

    def string(self, name: str, default: Any = _MISSING, choices: tuple[str, ...] = ()) -> Any:
        present, v = self.get(name, default)
        if not present:
            return v
        if not isinstance(v, str):
            raise self.err(name, f"must be a string, got {_type_name(v)}")
        if choices and v not in choices:
            raise self.err(name, f"must be one of {', '.join(choices)}; got {v!r}")
        return v

    def number(
        self,
        name: str,
        default: Any = _MISSING,
        *,
        positive: bool = False,
        nonnegative: bool = False,
        at_most: float | None = None,
    ) -> Any:
        present, v = self.get(name, default)
        if not present:
            return v
        x = _as_float(v)
        if x is None:
            raise self.err(name, f"must be a number, got {_type_name(v)}")
        if positive and not x > 0:
            raise self.err(name, f"must be > 0, got {x:g}")
        if nonnegative and x < 0:
            raise self.err(name, f"must be >= 0, got {x:g}")
        if at_most is not None and x > at_most:
            raise self.err(name, f"must be <= {at_most:g}, got {x:g}")
        return x

    def integer(self, name: str, default: Any = _MISSING, *, minimum: int | None = None) -> Any:
        present, v = self.get(name, default)
        if not present:
            return v
        if isinstance(v, bool) or not isinstance(v, int):
            raise self.err(name, f"must be an integer, got {_type_name(v)}")
        if minimum is not None and v < minimum:
            raise self.err(name, f"must be >= {minimum}, got {v}")
        return v

    def vector(self, name: str, n: int, default: Any = _MISSING) -> Any:
        present, v = self.get(name, default)
        if not present:
            return v
        return self._vector(v, n, (name,))

    def _vector(self, v: Any, n: int, sub: tuple[str | int, ...]) -> tuple[float, ...]:
        what = {2: "[x, y]", 3: "[r, g, b]"}.get(n, f"{n} numbers")
        if not isinstance(v, list) or len(v) != n:
            raise self.ctx.error(
                self.key + sub, f"must be an array {what}, got {_type_name(v)} {_short(v)}"
            )
        out = []
        for x in v:
            f = _as_float(x)
            if f is None:
                raise self.ctx.error(self.key + sub, f"must hold numbers, got {_type_name(x)}")
            out.append(f)
        return tuple(out)

    def points(self, name: str, minimum: int, default: Any = _MISSING) -> Any:
        present, v = self.get(name, default)
        if not present:
            return v
        if not isinstance(v, list) or len(v) < minimum:
            raise self.err(
                name, f"must be an array of at least {minimum} points [x, y], got {_short(v)}"
            )
        return tuple(self._vector(p, 2, (name, i)) for i, p in enumerate(v))

    def interval(self, name: str, default: Any = _MISSING, *, positive: bool = False) -> Any:
        if name not in self.data and default is not _MISSING:
            self.used.add(name)
            return default
        v = self.vector(name, 2)
        if not v[0] < v[1]:
            raise self.err(name, f"must be [low, high] with low < high, got {list(v)}")
        if positive and v[0] <= 0:
            raise self.err(name, f"must be positive, got {list(v)}")
        return v

    def table(self, name: str, required: bool = False) -> _Table:
        v = self.raw(name, _MISSING if required else {})
        return _Table(self.ctx, v, self.key + (name,))

    def finish(self) -> None:
        unknown = [k for k in self.data if k not in self.used]
        if unknown:
            allowed = ", ".join(sorted(self.used))
            raise self.err(unknown[0], f"unknown key (allowed here: {allowed})")


def _as_float(v: Any) -> float | None:
    if isinstance(v, bool) or not isinstance(v, int | float):
        return None
    f = float(v)
    return f if math.isfinite(f) else None


def _type_name(v: Any) -> str:
    return {
        bool: "a boolean", int: "an integer", float: "a float", str: "a string",
        list: "an array", dict: "a table",
    }.get(type(v), type(v).__name__)  # fmt: skip


def _short(v: Any) -> str:
    s = repr(v)
    return s if len(s) <= 40 else s[:37] + "..."


# ---------------------------------------------------------------------------------------------
# The dataclasses


Point = tuple[float, float]


def _sc(p: tuple[float, ...], s: float) -> tuple[float, ...]:
    return tuple(float(x) * s for x in p)


@dataclass(frozen=True)
class Bounds:
    """The rectangle of the world in metres: ``x`` along the corridor, ``y`` toward the woods."""

    x_min: float
    x_max: float
    y_min: float
    y_max: float

    def contains(self, point: Point, margin: float = 0.0) -> bool:
        x, y = point
        return (
            self.x_min - margin <= x <= self.x_max + margin
            and self.y_min - margin <= y <= self.y_max + margin
        )

    def scaled(self, s: float) -> Bounds:
        return Bounds(self.x_min * s, self.x_max * s, self.y_min * s, self.y_max * s)


@dataclass(frozen=True)
class Ground:
    """The ground plane ``z = 0``: texture kind, seed, colour, and metres per texture repeat."""

    texture: str = "ground"
    seed: int = 1
    tile: float = 2.0
    colour: tuple[float, float, float] | None = None

    def scaled(self, s: float) -> Ground:
        return replace(self, tile=self.tile * s)


@dataclass(frozen=True)
class Vehicle:
    """Nominal vehicle figures for this world.

    ``speed`` (m/s) is the bats' mean speed at scale 1 and scales with the world, so a
    vehicle at this speed sees the same times-to-transit at every scale.
    ``intersubjective_distance`` (m) is the range within which a vehicle ahead is a leader.
    """

    speed: float = 10.17
    intersubjective_distance: float = 10.0

    def scaled(self, s: float) -> Vehicle:
        return Vehicle(self.speed * s, self.intersubjective_distance * s)


@dataclass(frozen=True)
class StartRegion:
    """Where vehicles enter: an entry line with the Gaussian entry spread populations use.

    Attributes:
        entry: the entry line segment ``(p0, p1)``.
        mean: mean entry point (on the entry line).
        position_std: standard deviation (m) of the entry point along the entry line.
        heading: mean heading (rad, from +x, counter-clockwise).
        heading_std: standard deviation of the heading (rad).
        eye_height: default camera height (m) for views of this world (a bat's flight height
            at scale 1); a rover uses its own camera mount instead.
    """

    entry: tuple[Point, Point]
    mean: Point
    position_std: float
    heading: float
    heading_std: float
    eye_height: float

    @property
    def direction(self) -> np.ndarray:
        """Unit vector along the entry line, from ``entry[0]`` to ``entry[1]``."""
        d = np.subtract(self.entry[1], self.entry[0])
        return d / np.linalg.norm(d)

    def pose(self) -> tuple[float, float, float]:
        """The mean start pose ``(x, y, heading)``."""
        return (self.mean[0], self.mean[1], self.heading)

    def sample(self, rng: np.random.Generator, n: int) -> tuple[np.ndarray, np.ndarray]:
        """``n`` entry positions ``(n, 2)`` and headings ``(n,)`` from the Gaussian model.

        Positions are ``mean + s * direction`` with ``s ~ N(0, position_std)``, clipped to the
        entry segment; headings are ``N(heading, heading_std)``.
        """
        p0, p1 = np.asarray(self.entry[0]), np.asarray(self.entry[1])
        length = float(np.linalg.norm(p1 - p0))
        s0 = float(np.dot(np.subtract(self.mean, p0), self.direction))
        s = np.clip(s0 + rng.normal(0.0, self.position_std, n), 0.0, length)
        pos = p0[None, :] + s[:, None] * self.direction[None, :]
        head = rng.normal(self.heading, self.heading_std, n)
        return pos, head

    def scaled(self, s: float) -> StartRegion:
        return replace(
            self,
            entry=(_sc(self.entry[0], s), _sc(self.entry[1], s)),  # type: ignore[arg-type]
            mean=_sc(self.mean, s),  # type: ignore[arg-type]
            position_std=self.position_std * s,
            eye_height=self.eye_height * s,
        )


@dataclass(frozen=True)
class GoalLine:
    """The segment a vehicle crosses to finish."""

    line: tuple[Point, Point]

    def crossed(self, previous: Point, current: Point) -> bool:
        """True when the step ``previous -> current`` crosses the goal segment."""
        return _segments_intersect(previous, current, self.line[0], self.line[1])

    def scaled(self, s: float) -> GoalLine:
        return GoalLine((_sc(self.line[0], s), _sc(self.line[1], s)))  # type: ignore[arg-type]


def _segments_intersect(a: Point, b: Point, c: Point, d: Point) -> bool:
    def cross(o: Point, p: Point, q: Point) -> float:
        return (p[0] - o[0]) * (q[1] - o[1]) - (p[1] - o[1]) * (q[0] - o[0])

    d1, d2 = cross(c, d, a), cross(c, d, b)
    d3, d4 = cross(a, b, c), cross(a, b, d)
    return (d1 * d2 <= 0) and (d3 * d4 <= 0) and not (d1 == d2 == 0)


@dataclass(frozen=True)
class Visual:
    """How a landmark looks; none of it changes its footprint or collision shape.

    Attributes:
        seed: seed of the landmark's mesh and texture.
        texture: texture kind of the solid parts (bark, pole, vine, ...).
        colour: base RGB in [0, 1], or ``None`` for the texture kind's default.
        tile: metres per texture repeat.
        branches, foliage, crown_base: trees: number of limbs, number of foliage clusters,
            height (fraction of ``height``) below which the trunk keeps its base radius.
        foliage_colour: trees, bushes: base RGB of the foliage, or ``None``.
        twigs: branches: number of twigs.
        sway: vines: the largest offset (m) of the curved strand from its collision axis.
        limb: vines: length (m) of the overhanging limb the vine hangs from (toward +y).
    """

    seed: int
    texture: str
    colour: tuple[float, float, float] | None = None
    tile: float = 0.5
    branches: int = 6
    foliage: int = 8
    crown_base: float = 0.45
    foliage_colour: tuple[float, float, float] | None = None
    twigs: int = 4
    sway: float = 0.04
    limb: float = 1.5

    def scaled(self, s: float) -> Visual:
        return replace(self, tile=self.tile * s, sway=self.sway * s, limb=self.limb * s)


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


@dataclass(frozen=True)
class Landmark:
    """A static feature of the world.

    Attributes:
        id: unique name (``"pole"``, ``"b"``, ...), the name plans use.
        kind: one of ``LANDMARK_KINDS``.
        position: ``(x, y)`` of its axis on the ground, metres.
        radius: collision radius at the base (pole, trunk or vine strand), metres. The 2-D
            footprint is this circle; limbs and foliage above the crown base are not in it.
        height: metres.
        side: side of travel on which vehicles pass it: +1 left, -1 right, 0 not given.
        visual: how it looks (:class:`Visual`).
        remembered: True for the world file's landmarks (features a plan may use), False for
            scenery generated along the wood edge.
    """

    id: str
    kind: str
    position: Point
    radius: float
    height: float
    side: int
    visual: Visual
    remembered: bool = True

    def scaled(self, s: float) -> Landmark:
        return replace(
            self,
            position=_sc(self.position, s),  # type: ignore[arg-type]
            radius=self.radius * s,
            height=self.height * s,
            visual=self.visual.scaled(s),
        )


@dataclass(frozen=True)
class WoodEdge:
    """The edge of the wooded area, a polyline with strictly increasing ``x``; woods are on +y.

    Attributes:
        points: polyline vertices ``(x, y)``.
        tree_density: scenery trees per metre of edge, placed in a band ``depth`` deep.
        foliage_density: undergrowth clusters (bushes) per metre of edge, at the edge.
        depth: depth (m) of the band behind the edge that holds scenery trees.
        seed: seed of the scenery layout.
        tree_radius, tree_height: ranges ``(low, high)`` of scenery trunk radius and height.
    """

    points: tuple[Point, ...]
    tree_density: float = 0.5
    foliage_density: float = 0.5
    depth: float = 4.0
    seed: int = 0
    tree_radius: tuple[float, float] = (0.12, 0.3)
    tree_height: tuple[float, float] = (6.0, 11.0)

    def y_at(self, x: np.ndarray | float) -> np.ndarray:
        """The edge's ``y`` at ``x`` (held constant beyond the ends)."""
        pts = np.asarray(self.points)
        return np.interp(x, pts[:, 0], pts[:, 1])

    def scaled(self, s: float) -> WoodEdge:
        return replace(
            self,
            points=tuple(_sc(p, s) for p in self.points),  # type: ignore[misc]
            depth=self.depth * s,
            tree_density=self.tree_density / s,
            foliage_density=self.foliage_density / s,
            tree_radius=_sc(self.tree_radius, s),  # type: ignore[arg-type]
            tree_height=_sc(self.tree_height, s),  # type: ignore[arg-type]
        )


@dataclass(frozen=True)
class Primitive:
    """One motion primitive of a plan, e.g. ``u_c[pole]`` (circle the pole).

    Attributes:
        law: ``"u_c"`` (circling, one landmark), ``"u_d"`` (distance maintenance, two
            landmarks) or ``"u_f"`` (following; its target is the literal ``"leader"``).
        landmarks: ids of the features it uses, in order.
        side: side of travel the features are kept on: +1 left, -1 right; 0 for ``u_f``.
    """

    law: str
    landmarks: tuple[str, ...]
    side: int

    def __str__(self) -> str:
        return f"{self.law}[{','.join(self.landmarks)}]"


@dataclass(frozen=True)
class World:
    """Everything a trial needs to know about a world, at one scale.

    Attributes:
        name, description: from the file.
        source: the file it was loaded from (``None`` for text).
        scale: the scale the lengths are at (1 = bat scale, the world file's units).
        bounds, ground, vehicle, start, goal: see their classes.
        landmarks: the world file's landmarks, in file order.
        wood_edge: the wood edge, or ``None`` for a world without woods.
        plan: the default plan (no leader), e.g. ``u_c[pole] -> u_d[b,c] -> ...``.
        leader_plan: the plan of a vehicle that has a leader (may be empty).
        scenery: trees and bushes generated along the wood edge (``remembered=False``);
            obstacles in the 2-D geometry and bodies in the scene like landmarks.
    """

    name: str
    description: str
    source: Path | None
    scale: float
    bounds: Bounds
    ground: Ground
    vehicle: Vehicle
    start: StartRegion
    goal: GoalLine
    landmarks: tuple[Landmark, ...]
    wood_edge: WoodEdge | None
    plan: tuple[Primitive, ...]
    leader_plan: tuple[Primitive, ...] = ()
    scenery: tuple[Landmark, ...] = field(default=())

    def landmark(self, landmark_id: str) -> Landmark:
        """The landmark (or scenery item) with this id; ``KeyError`` naming the known ids."""
        for lm in self.obstacles():
            if lm.id == landmark_id:
                return lm
        known = ", ".join(lm.id for lm in self.landmarks)
        raise KeyError(f"world {self.name!r} has no landmark {landmark_id!r} (known: {known})")

    @property
    def landmarks_by_id(self) -> Mapping[str, Landmark]:
        return {lm.id: lm for lm in self.landmarks}

    def obstacles(self) -> Iterator[Landmark]:
        """Landmarks, then scenery."""
        yield from self.landmarks
        yield from self.scenery

    def at_scale(self, scale: float) -> World:
        """This world with every length multiplied so that it is at ``scale``."""
        if not (isinstance(scale, int | float) and math.isfinite(scale) and scale > 0):
            raise ValueError(f"scale must be a positive number, got {scale!r}")
        s = float(scale) / self.scale
        if s == 1.0:
            return self
        return replace(
            self,
            scale=float(scale),
            bounds=self.bounds.scaled(s),
            ground=self.ground.scaled(s),
            vehicle=self.vehicle.scaled(s),
            start=self.start.scaled(s),
            goal=self.goal.scaled(s),
            landmarks=tuple(lm.scaled(s) for lm in self.landmarks),
            wood_edge=None if self.wood_edge is None else self.wood_edge.scaled(s),
            scenery=tuple(lm.scaled(s) for lm in self.scenery),
        )


# ---------------------------------------------------------------------------------------------
# Plans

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
    try:
        data = tomllib.loads(text)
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

    top = _Table(ctx, data, ())
    name = top.string("name")
    if not re.match(r"^[a-z0-9][a-z0-9_-]*$", name):
        raise top.err("name", f"must be lower-case letters, digits, '-' or '_', got {name!r}")
    description = top.string("description", "")
    file_scale = top.number("scale", 1.0, positive=True)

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

    raw_lms = top.raw("landmarks")
    if not isinstance(raw_lms, list) or not raw_lms:
        raise top.err("landmarks", "must be a non-empty array of tables [[landmarks]]")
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
    )
    from worlds.woods import generate_scenery  # woods builds on this module's dataclasses

    world = replace(world, scenery=generate_scenery(wood_edge, landmarks, bounds))
    return world.at_scale(file_scale if scale is None else scale)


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
    pts = t.points("points", 2)
    xs = [p[0] for p in pts]
    for i in range(1, len(xs)):
        if not xs[i] > xs[i - 1]:
            raise t.err("points", f"x must increase strictly along the edge (point {i})", i)
    edge = WoodEdge(
        points=pts,
        tree_density=t.number("tree_density", 0.5, nonnegative=True, at_most=10.0),
        foliage_density=t.number("foliage_density", 0.5, nonnegative=True, at_most=10.0),
        depth=t.number("depth", 4.0, positive=True),
        seed=t.integer("seed", 0, minimum=0),
        tree_radius=t.interval("tree_radius", (0.12, 0.3), positive=True),
        tree_height=t.interval("tree_height", (6.0, 11.0), positive=True),
    )
    t.finish()
    return edge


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
            kw[key] = t.integer(key, default, minimum=0)
        elif key == "crown_base":
            kw[key] = t.number(key, default, positive=True, at_most=0.9)
        elif key == "foliage_colour":
            kw[key] = _colour(t, key)
        else:
            kw[key] = t.number(key, default, nonnegative=True)
    t.finish()
    return Visual(**kw)
