"""Solid obstacles beyond round landmarks: boxes, walls, cylinders, spheres and meshes.

A world file's ``[[obstacles]]`` tables (docs/worlds.md, parsed by :mod:`worlds.solid_parse`)
become :class:`Solid` s in ``World.solids``. Each has a :class:`Texture` and a 2-D *footprint*
(:func:`footprint`): convex polygons (a box's rectangle, one rectangle per wall segment, a
mesh's convex hull) or a circle (cylinder, sphere). The footprint is what the 2-D ground truth
(:mod:`worlds.solid_geometry`, through :class:`worlds.geometry.WorldGeometry`) and the map use;
the PyBullet scene (:mod:`worlds.solid_scene`) builds collision shapes that match it.

Conventions: lengths in metres at the world's scale, ``yaw`` in radians counter-clockwise from
+x, ``z`` the height of the solid's bottom above the ground. A wall segment is a rectangle of
the wall's ``thickness`` centred on its polyline segment; at an interior corner each segment
runs on by half the thickness, so the corner is closed; the wall's two ends are flush with its
first and last points.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, replace
from pathlib import Path

import numpy as np

#: Solid kinds of the world format (``sphere`` comes from imported SDF worlds).
SOLID_KINDS = ("box", "wall", "cylinder", "sphere", "mesh")
#: Texture kind of an image file next to the world file (besides ``worlds.textures`` kinds).
IMAGE_TEXTURE = "image"

Point = tuple[float, float]


@dataclass(frozen=True)
class Texture:
    """How a solid looks: a procedural texture kind (``worlds.textures.TEXTURE_KINDS``, e.g.
    ``binary`` seeded black-and-white noise) or ``image`` (``image`` is then the file), repeated
    every ``tile`` metres; ``colour`` is the base RGB of procedural kinds."""

    kind: str = "binary"
    seed: int = 0
    tile: float = 1.0
    colour: tuple[float, float, float] | None = None
    image: Path | None = None

    def scaled(self, s: float) -> Texture:
        return replace(self, tile=self.tile * s)


@dataclass(frozen=True)
class Solid:
    """One solid obstacle (see the module docstring for the conventions).

    Attributes:
        id: unique among solids and landmarks (what ray hits and collisions report).
        kind: one of :data:`SOLID_KINDS`.
        texture: its :class:`Texture`.
        position: box centre, cylinder or sphere axis, mesh origin ``(x, y)``; unused by walls.
        yaw: box and mesh heading (rad).
        z: height of the bottom above the ground (box, cylinder, sphere; a mesh's origin).
        size: box ``(length along its yaw, width, height)``.
        points: wall polyline ``((x, y), ...)``.
        thickness, height: wall thickness; wall and cylinder height.
        radius: cylinder and sphere radius.
        mesh: mesh file (OBJ or STL); ``mesh_scale`` its per-axis scale; ``hull`` the convex
            hull of its vertices projected on the ground, in the mesh's own (scaled) frame;
            ``mesh_height`` its extent in z (scaled).
    """

    id: str
    kind: str
    texture: Texture
    position: Point = (0.0, 0.0)
    yaw: float = 0.0
    z: float = 0.0
    size: tuple[float, float, float] = (0.0, 0.0, 0.0)
    points: tuple[Point, ...] = ()
    thickness: float = 0.0
    height: float = 0.0
    radius: float = 0.0
    mesh: Path | None = None
    mesh_scale: tuple[float, float, float] = (1.0, 1.0, 1.0)
    hull: tuple[Point, ...] = ()
    mesh_height: float = 0.0

    @property
    def top(self) -> float:
        """Height of the solid's top above the ground."""
        if self.kind == "box":
            return self.z + self.size[2]
        if self.kind == "sphere":
            return self.z + 2.0 * self.radius
        if self.kind == "mesh":
            return self.z + self.mesh_height
        return self.z + self.height

    def scaled(self, s: float) -> Solid:
        return replace(
            self,
            texture=self.texture.scaled(s),
            position=(self.position[0] * s, self.position[1] * s),
            z=self.z * s,
            size=tuple(v * s for v in self.size),  # type: ignore[arg-type]
            points=tuple((x * s, y * s) for x, y in self.points),
            thickness=self.thickness * s,
            height=self.height * s,
            radius=self.radius * s,
            mesh_scale=tuple(v * s for v in self.mesh_scale),  # type: ignore[arg-type]
            hull=tuple((x * s, y * s) for x, y in self.hull),
            mesh_height=self.mesh_height * s,
        )


@dataclass(frozen=True)
class Footprint2D:
    """A solid's 2-D footprint: convex polygons (counter-clockwise ``(k, 2)`` arrays) or, for
    cylinders and spheres, a ``circle`` ``((x, y), radius)`` (``polygons`` then holds a
    64-gon drawn for it, not used by the geometry)."""

    id: str
    kind: str
    polygons: tuple[np.ndarray, ...]
    circle: tuple[Point, float] | None = None


def rectangle(centre: Point, length: float, width: float, yaw: float) -> np.ndarray:
    """The 4 corners (counter-clockwise) of a ``length`` x ``width`` rectangle at ``centre``,
    its length along ``yaw``."""
    u = np.array([math.cos(yaw), math.sin(yaw)])
    n = np.array([-u[1], u[0]])
    c = np.asarray(centre, float)
    hl, hw = length / 2.0, width / 2.0
    return np.array([c - hl * u - hw * n, c + hl * u - hw * n, c + hl * u + hw * n,
                     c - hl * u + hw * n])


def wall_segments(points: tuple[Point, ...], thickness: float
                  ) -> list[tuple[np.ndarray, float, float]]:
    """Each wall segment as ``(centre (2,), length, yaw)`` of its rectangle (interior corners
    closed by running on half the thickness, the ends flush with the first and last point)."""
    pts = np.asarray(points, float)
    out = []
    last = len(pts) - 2
    for i in range(len(pts) - 1):
        a, b = pts[i], pts[i + 1]
        d = b - a
        length = float(np.hypot(*d))
        u = d / length
        a = a - u * thickness / 2.0 if i > 0 else a
        b = b + u * thickness / 2.0 if i < last else b
        out.append(((a + b) / 2.0, float(np.hypot(*(b - a))), math.atan2(u[1], u[0])))
    return out


def _place(local: np.ndarray, position: Point, yaw: float) -> np.ndarray:
    c, s = math.cos(yaw), math.sin(yaw)
    rot = np.array([[c, -s], [s, c]])
    return local @ rot.T + np.asarray(position, float)


def footprint(solid: Solid) -> Footprint2D:
    """The 2-D footprint of ``solid`` (see :class:`Footprint2D`)."""
    if solid.kind == "box":
        polys: tuple[np.ndarray, ...] = (
            rectangle(solid.position, solid.size[0], solid.size[1], solid.yaw),)
    elif solid.kind == "wall":
        polys = tuple(rectangle(c, length, solid.thickness, yaw)
                      for c, length, yaw in wall_segments(solid.points, solid.thickness))
    elif solid.kind in ("cylinder", "sphere"):
        a = np.linspace(0.0, 2.0 * math.pi, 64, endpoint=False)
        ring = np.asarray(solid.position) + solid.radius * np.column_stack([np.cos(a),
                                                                             np.sin(a)])
        return Footprint2D(solid.id, solid.kind, (ring,), (solid.position, solid.radius))
    elif solid.kind == "mesh":
        polys = (_place(np.asarray(solid.hull, float), solid.position, solid.yaw),)
    else:
        raise ValueError(f"solid {solid.id!r}: unknown kind {solid.kind!r}")
    return Footprint2D(solid.id, solid.kind, polys)


def convex_hull_ccw(points: np.ndarray) -> np.ndarray:
    """The convex hull of 2-D ``points``, counter-clockwise (``scipy.spatial.ConvexHull``)."""
    from scipy.spatial import ConvexHull

    pts = np.asarray(points, float)
    hull = ConvexHull(pts)
    return pts[hull.vertices]  # scipy orders 2-D hull vertices counter-clockwise
