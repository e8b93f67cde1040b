"""The world's data types: immutable dataclasses of a loaded world, and the world format's
vocabulary (landmark kinds, plan laws, sides).

:func:`worlds.schema.parse_world` builds these from a world file; everything else (geometry,
scene, woods, viewer) reads them. All lengths are metres at the world's ``scale``;
:meth:`World.at_scale` rescales a world (docs/math.md, "Frames and signs"). Sign conventions:
``x`` along the corridor (direction of travel), ``y`` toward the woods (left of travel), ``z``
up; a landmark's ``side`` is the side of travel on which vehicles pass it: ``+1`` left, ``-1``
right, ``0`` not given.
"""

from __future__ import annotations

from collections.abc import Iterator, Mapping
from dataclasses import dataclass, field, replace
from pathlib import Path

import numpy as np

from contract.checks import check_number
from worlds.solids import Solid

#: Landmark kinds. ``pole`` and ``vine`` are obstacles in the corridor (circles in Fig. 1);
#: ``tree`` and ``branch`` are visual features of the wooded area (triangles in Fig. 1).
LANDMARK_KINDS = ("pole", "vine", "tree", "branch", "bush")
#: Steering laws a plan may name, with the number of features each takes.
PLAN_LAWS = {"u_c": 1, "u_d": 2, "u_f": 1}
#: The literal target of ``u_f``.
LEADER = "leader"
SIDES = {"left": 1, "right": -1}
#: Controllers a world's ``[plan] controller`` may name: ``supervisor`` (the default: the
#: switching supervisor runs ``plan.default``) or ``tau-balancing`` (needs no plan or landmarks).
PLAN_CONTROLLERS = ("supervisor", "tau-balancing")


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

    @property
    def length(self) -> float:
        """Length of the entry segment (m)."""
        return float(np.linalg.norm(np.subtract(self.entry[1], self.entry[0])))

    @property
    def mean_along(self) -> float:
        """Arc length (m) of the mean entry point along the entry line from ``entry[0]``."""
        return float(np.dot(np.subtract(self.mean, self.entry[0]), self.direction))

    def sample(self, rng: np.random.Generator, n: int,
               span: tuple[float, float] | None = None) -> tuple[np.ndarray, np.ndarray]:
        """``n`` entry positions ``(n, 2)`` and headings ``(n,)`` from the Gaussian model.

        Positions are ``entry[0] + s * direction`` with ``s ~ N(mean_along, position_std)``,
        clipped to ``span`` (arc lengths ``(lo, hi)`` along the entry line from ``entry[0]``;
        default the whole segment, ``(0, length)``). A caller passes the clear part of the
        segment (:meth:`worlds.geometry.WorldGeometry.entry_span`) so that no vehicle starts
        touching the woods or an obstacle; a draw inside ``span`` is never moved, and the draws
        taken from ``rng`` are the same whatever ``span`` is. Headings are
        ``N(heading, heading_std)``.
        """
        p0 = np.asarray(self.entry[0])
        lo, hi = (0.0, self.length) if span is None else span
        if not lo <= hi:  # also NaN
            raise ValueError(f"sample: span must be (lo, hi) with lo <= hi, got {span!r}")
        s = np.clip(self.mean_along + rng.normal(0.0, self.position_std, n), lo, hi)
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
    """One wooded region: an edge polyline with the woods on one side of it, or a polygon.

    An *edge* region (``closed=False``) is a polyline with strictly increasing ``x``; its woods
    are the region beyond the edge on the side of travel ``side``: ``+1`` (left, the default)
    is ``y > edge(x)``, ``-1`` (right) is ``y < edge(x)``, within the edge's ``x`` range. A
    *polygon* region (``closed=True``) is the inside of the closed polygon ``points``.

    Attributes:
        points: polyline (or polygon) vertices ``(x, y)``.
        tree_density: scenery trees per metre of edge, placed in a band ``depth`` deep.
        foliage_density: undergrowth clusters (bushes) per metre of edge, at the edge.
        depth: depth (m) of the band behind the edge that holds scenery trees.
        seed: seed of the scenery layout.
        tree_radius, tree_height: ranges ``(low, high)`` of scenery trunk radius and height.
        side: edge regions: side of travel the woods are on, +1 left (``+y``), -1 right.
        closed: ``True`` for a polygon region.
    """

    points: tuple[Point, ...]
    tree_density: float = 0.5
    foliage_density: float = 0.5
    depth: float = 4.0
    seed: int = 0
    tree_radius: tuple[float, float] = (0.12, 0.3)
    tree_height: tuple[float, float] = (6.0, 11.0)
    side: int = 1
    closed: bool = False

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
        wood_edge: the file's ``[wood_edge]`` region, or ``None``.
        plan: the default plan (no leader), e.g. ``u_c[pole] -> u_d[b,c] -> ...``.
        leader_plan: the plan of a vehicle that has a leader (may be empty).
        scenery: trees and bushes generated along the wood edges (``remembered=False``);
            obstacles in the 2-D geometry and bodies in the scene like landmarks.
        woods: the file's further wooded regions (``[[woods]]``), in file order.
        solids: the file's solid obstacles (``[[obstacles]]``: boxes, walls, cylinders,
            spheres, meshes; :mod:`worlds.solids`), in file order.
        controller: the ``[plan] controller`` (one of :data:`PLAN_CONTROLLERS`).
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
    woods: tuple[WoodEdge, ...] = field(default=())
    solids: tuple[Solid, ...] = field(default=())
    controller: str = "supervisor"

    @property
    def wooded_regions(self) -> tuple[WoodEdge, ...]:
        """Every wooded region: ``wood_edge`` (when given), then ``woods``."""
        return ((self.wood_edge,) if self.wood_edge is not None else ()) + self.woods

    def no_supervisor_plan(self) -> str | None:
        """Why the supervisor cannot fly this world (its ``[plan]`` has no primitives), or
        None when it can."""
        if self.plan:
            return None
        why = f"world {self.name!r} has no [plan] primitives for the supervisor"
        if self.controller != "supervisor":
            why += f" (its plan steers with {self.controller})"
        return why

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
        check_number("scale", scale, gt=0)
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
            woods=tuple(w.scaled(s) for w in self.woods),
            solids=tuple(o.scaled(s) for o in self.solids),
        )


# ---------------------------------------------------------------------------------------------
# Plans
