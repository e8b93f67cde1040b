"""The PyBullet scene of a world: ground, landmarks and woods scenery as static bodies.

:func:`build_scene` adds a :class:`~worlds.types.World` to a connected PyBullet client (DIRECT
mode; every call passes ``physicsClientId``) and returns a :class:`Scene` holding the body id
of each landmark; :meth:`Scene.remove` takes them out again.

Shapes:
- *collision*: the ground is a plane at ``z = 0``; every pole, vine, trunk, branch and bush is a
  vertical cylinder of the landmark's ``radius`` and ``height`` on its 2-D footprint, so ray casts
  and contact agree with :mod:`worlds.geometry` exactly. Bodies without links (the ground, and
  every landmark and scenery body but a tree with a foliage link) are built in maximal
  coordinates, as static Bullet rigid bodies, which the physics step does not update: a
  static multibody costs the step as much as a moving one (the default corridor's 0.064 ms
  per idle step falls to 0.042 ms, a flat ground alone 0.034 ms), and contact is the same;
- *visual*: procedural meshes (:mod:`worlds.meshes`) with seeded textures
  (:mod:`worlds.textures`): a capped pole, a hanging, slightly curved vine strand on an
  overhanging limb, tree trunks with limbs and a foliage crown (a separate link with its own
  texture), bare branches, bushes, and a textured ground grid.

Generated OBJ and PNG files are cached on disk by a hash of their parameters
(:func:`worlds.assets.default_cache_dir`), so only the first build of a world generates them.

PyBullet cannot unload textures or visual shapes. A :class:`~worlds.assets.SceneAssets`
remembers the ids it has created on one client and hands them out again, so rebuilding a world
many times on one client (pass the same ``assets`` to every :func:`build_scene`) adds no memory
after the first build. Without ``assets`` each build makes its own and its textures stay in the
client until the client disconnects.
"""

from __future__ import annotations

import functools
import logging
import math
from collections.abc import Callable, Mapping
from dataclasses import dataclass, field
from types import MappingProxyType, TracebackType

import numpy as np
import pybullet as p

from robots.culling import BoundingSphere
from robots.ground_render import GroundPlane
from worlds import meshes
from worlds.assets import SCENERY_TEXTURE_VARIANTS, TEXTURE_SIZE, SceneAssets
from worlds.solid_scene import add_solid
from worlds.textures import make_texture
from worlds.types import Landmark, World

log = logging.getLogger(__name__)


@dataclass
class Scene:
    """A world's bodies in one PyBullet client.

    Attributes:
        client_id: the PyBullet client.
        world: the world it was built from.
        ground_id: body id of the ground's collision plane (it has no visual shape).
        bodies: obstacle id (landmark, scenery or solid) -> body id.
        ground_tiles: body ids of the ground's visual tiles (no collision shapes).
        spheres: a bounding sphere of every visual shape, for view-frustum culling
            (:class:`robots.culling.FrustumCuller`).
        ground: what the tiles draw (plane, texture, extent, tile ids), for cameras that draw
            the ground in numpy (:class:`robots.ground_render.GroundPlane`).
    """

    client_id: int
    world: World
    ground_id: int
    bodies: Mapping[str, int]
    assets: SceneAssets = field(repr=False)
    ground_tiles: tuple[int, ...] = ()
    spheres: tuple[BoundingSphere, ...] = field(default=(), repr=False)
    ground: GroundPlane | None = field(default=None, repr=False)
    removed: bool = False

    @property
    def landmark_bodies(self) -> Mapping[str, int]:
        """Body id of each remembered landmark, by landmark id."""
        return MappingProxyType({lm.id: self.bodies[lm.id] for lm in self.world.landmarks})

    def body_ids(self) -> tuple[int, ...]:
        """Every body this scene added (ground first)."""
        return (self.ground_id, *self.ground_tiles, *self.bodies.values())

    def obstacle_of_body(self, body_id: int) -> str | None:
        """The obstacle id a body id belongs to (``None`` for the ground or foreign bodies)."""
        for oid, bid in self.bodies.items():
            if bid == body_id:
                return oid
        return None

    def remove(self) -> None:
        """Remove every body of the scene from the client (idempotent)."""
        if self.removed:
            return
        if p.isConnected(physicsClientId=self.client_id):
            for bid in self.body_ids():
                p.removeBody(bid, physicsClientId=self.client_id)
        self.removed = True

    def __enter__(self) -> Scene:
        return self

    def __exit__(
        self,
        exc_type: type[BaseException] | None,
        exc: BaseException | None,
        tb: TracebackType | None,
    ) -> None:
        self.remove()


def _mesh_params(lm: Landmark, viewer: tuple[float, float] | None = None
                 ) -> dict[str, object]:
    v = lm.visual
    params: dict[str, object] = {
        "kind": lm.kind, "r": round(lm.radius, 6), "h": round(lm.height, 6), "seed": v.seed,
        "tile": round(v.tile, 6), "branches": v.branches, "foliage": v.foliage,
        "crown": v.crown_base, "twigs": v.twigs, "sway": round(v.sway, 6),
        "limb": round(v.limb, 6), "remembered": lm.remembered,
    }  # fmt: skip
    if viewer is not None and lm.kind in ("tree", "bush"):
        params["viewer"] = [round(c, 6) for c in viewer]
        params["enclosed"] = "dropped"  # trees: trunk triangles inside the foliage left out
    return params


def landmark_viewer(world: World, lm: Landmark) -> tuple[float, float]:
    """Where the cameras see a landmark from, in its base frame: the point ``(x, y)`` of the
    segment from the start region's mean entry point to the goal line's midpoint that is
    nearest to the landmark (the foliage is stored nearest to it first, which only speeds up
    rendering: :func:`worlds.draw_order.nearest_first`)."""
    a = np.asarray(world.start.mean, float)
    g = world.goal.line
    b = (np.asarray(g[0], float) + np.asarray(g[1], float)) / 2.0
    at = np.asarray(lm.position, float)
    ab = b - a
    t = float(np.clip((at - a) @ ab / max(float(ab @ ab), 1e-12), 0.0, 1.0))
    off = a + t * ab - at
    return (float(off[0]), float(off[1]))


def landmark_meshes(lm: Landmark, viewer: tuple[float, float] | None = None
                    ) -> tuple[meshes.Mesh, meshes.Mesh | None]:
    """The visual meshes ``(solid, foliage or None)`` of a landmark, in its base frame. With a
    ``viewer`` (:func:`landmark_viewer`) the foliage of trees and bushes is stored nearest to
    it first and a tree's trunk and limbs lose the triangles its foliage encloses
    (:func:`worlds.draw_order.enclosed_faces`): the same images, rendered faster."""
    v = lm.visual
    rng = np.random.default_rng(v.seed)
    if lm.kind == "pole":
        return meshes.pole_mesh(lm.radius, lm.height, tile_m=v.tile), None
    if lm.kind == "vine":
        return (
            meshes.vine_mesh(
                lm.radius, lm.height, rng, sway=v.sway, limb_length=v.limb, tile_m=v.tile
            ),
            None,
        )
    if lm.kind == "tree":
        return meshes.tree_meshes(
            lm.radius,
            lm.height,
            rng,
            branches=v.branches,
            foliage=v.foliage,
            crown_base=v.crown_base,
            tile_m=v.tile,
            # TinyRenderer's cost grows with triangles: remembered trees get smooth trunks,
            # scenery (seen only as background) the coarsest shapes that still look like trees.
            foliage_subdivisions=1 if lm.remembered else 0,
            trunk_segments=16 if lm.remembered else 8,
            limb_segments=8 if lm.remembered else 5,
            viewer=viewer,
            drop_hidden=viewer is not None,
        )
    if lm.kind == "branch":
        return meshes.branch_mesh(lm.radius, lm.height, rng, twigs=v.twigs, tile_m=v.tile), None
    if lm.kind == "bush":
        return meshes.bush_mesh(lm.radius, lm.height, rng, tile_m=v.tile, viewer=viewer), None
    raise ValueError(f"landmark {lm.id!r}: no mesh for kind {lm.kind!r}")


def _add_obstacle(lm: Landmark, assets: SceneAssets,
                  world: World) -> tuple[int, list[BoundingSphere]]:
    cid = assets.client_id
    v = lm.visual
    if lm.remembered:
        bark_seed, foliage_seed = v.seed, v.seed + 1
    else:  # scenery shares a few texture variants
        base = (world.wood_edge.seed if world.wood_edge else 0) * 16
        variant = v.seed % SCENERY_TEXTURE_VARIANTS
        bark_seed, foliage_seed = base + variant, base + SCENERY_TEXTURE_VARIANTS + variant
    generated: dict[str, meshes.Mesh | None] = {}
    viewer = landmark_viewer(world, lm)

    def part(name: str) -> Callable[[], meshes.Mesh]:
        def build() -> meshes.Mesh:  # called only on a cache miss; generates both parts once
            if not generated:
                generated["solid"], generated["foliage"] = landmark_meshes(lm, viewer)
            mesh = generated[name]
            if mesh is None:
                raise ValueError(f"landmark {lm.id!r} ({lm.kind}) has no {name} mesh")
            return mesh

        return build

    params = _mesh_params(lm, viewer)
    solid_vis = assets.visual({**params, "part": "solid"}, part("solid"))
    collision = assets.cylinder(lm.radius, lm.height)
    has_foliage = lm.kind == "tree" and v.foliage > 0
    kwargs: dict[str, object] = {}
    if has_foliage:
        foliage_vis = assets.visual({**params, "part": "foliage"}, part("foliage"))
        kwargs = dict(
            linkMasses=[0.0],
            linkCollisionShapeIndices=[-1],
            linkVisualShapeIndices=[foliage_vis],
            linkPositions=[[0, 0, 0]],
            linkOrientations=[[0, 0, 0, 1]],
            linkInertialFramePositions=[[0, 0, 0]],
            linkInertialFrameOrientations=[[0, 0, 0, 1]],
            linkParentIndices=[0],
            linkJointTypes=[p.JOINT_FIXED],
            linkJointAxis=[[0, 0, 1]],
        )
    body = p.createMultiBody(
        baseMass=0.0,
        baseCollisionShapeIndex=collision,
        baseVisualShapeIndex=solid_vis,
        basePosition=[lm.position[0], lm.position[1], 0.0],
        useMaximalCoordinates=not has_foliage,
        physicsClientId=cid,
        **kwargs,
    )
    solid_kind = v.texture
    p.changeVisualShape(
        body, -1, textureUniqueId=assets.texture(solid_kind, bark_seed, v.colour),
        physicsClientId=cid,
    )  # fmt: skip
    if has_foliage:
        p.changeVisualShape(
            body, 0, textureUniqueId=assets.texture("foliage", foliage_seed, v.foliage_colour),
            physicsClientId=cid,
        )  # fmt: skip
    base = (lm.position[0], lm.position[1], 0.0)
    shapes = [solid_vis, foliage_vis] if has_foliage else [solid_vis]  # links -1 and 0
    spheres = [BoundingSphere.of_box(body, link, *assets.bounds(vis), base, assets.parts(vis))
               for link, vis in enumerate(shapes, -1)]
    return body, spheres


#: The ground's visual grid is cut into tiles of this many cells a side, so that the camera
#: renders only the tiles in its view (view-frustum culling).
GROUND_TILE_CELLS = 6


def _add_ground_plane(assets: SceneAssets) -> int:
    """The ground's collision plane at ``z = 0`` (drawn by the tiles, not by itself)."""
    cid = assets.client_id
    body = p.createMultiBody(baseMass=0.0, baseCollisionShapeIndex=assets.plane(),
                             baseVisualShapeIndex=-1, useMaximalCoordinates=True,
                             physicsClientId=cid)
    # PyBullet draws a body without a visual shape as its collision shape: hide the plane.
    p.changeVisualShape(body, -1, rgbaColor=[1, 1, 1, 0], physicsClientId=cid)
    return body


@functools.lru_cache(maxsize=8)
def _ground_texture(kind: str, seed: int, colour: tuple[float, float, float] | None
                    ) -> np.ndarray:
    """The ground texture the tiles load (read-only; the same array as their PNG file)."""
    tex = make_texture(kind, seed, TEXTURE_SIZE, colour)
    tex.flags.writeable = False
    return tex


#: How far (m at scale 1) the ground's grid reaches beyond the world's bounds.
GROUND_MARGIN_M = 15.0


def ground_extent(world: World) -> tuple[tuple[float, float], tuple[float, float]]:
    """The ``(x, y)`` ranges of the ground's grid: the bounds and :data:`GROUND_MARGIN_M`
    (scaled) around them."""
    b, margin = world.bounds, GROUND_MARGIN_M * world.scale
    return (b.x_min - margin, b.x_max + margin), (b.y_min - margin, b.y_max + margin)


def _add_ground_tiles(world: World, assets: SceneAssets
                      ) -> tuple[list[int], list[BoundingSphere], GroundPlane]:
    """The ground's look: visual-only tiles of one textured grid (the same triangles and
    texture coordinates as one mesh of the whole grid), and its :class:`GroundPlane`."""
    s = world.scale
    xr, yr = ground_extent(world)
    g = world.ground
    cid = assets.client_id
    texture = assets.texture(g.texture, g.seed, g.colour)
    xs, ys = meshes.ground_lines(xr, yr, 1.5 * s)
    k = GROUND_TILE_CELLS
    tiles: list[int] = []
    spheres: list[BoundingSphere] = []
    for i in range(0, len(xs) - 1, k):
        for j in range(0, len(ys) - 1, k):
            tx, ty = xs[i:i + k + 1], ys[j:j + k + 1]
            vis = assets.visual(
                {"ground": [round(x, 6) for x in (*xr, *yr)], "cell": 1.5 * s, "tile": g.tile,
                 "piece": [i, j, k]},
                lambda tx=tx, ty=ty: meshes.ground_cells(tx, ty, tile_m=g.tile),
            )
            tile = p.createMultiBody(baseMass=0.0, baseCollisionShapeIndex=-1,
                                     baseVisualShapeIndex=vis, useMaximalCoordinates=True,
                                     physicsClientId=cid)
            p.changeVisualShape(tile, -1, textureUniqueId=texture, physicsClientId=cid)
            tiles.append(tile)
            spheres.append(BoundingSphere.of_box(tile, -1, *assets.bounds(vis)))
    starts_x, starts_y = range(0, len(xs) - 1, k), range(0, len(ys) - 1, k)
    plane = GroundPlane(
        texture=_ground_texture(g.texture, g.seed, None if g.colour is None else tuple(g.colour)),
        tile_m=g.tile,
        x_edges=(*(float(xs[i]) for i in starts_x), float(xs[-1])),
        y_edges=(*(float(ys[j]) for j in starts_y), float(ys[-1])),
        tile_ids=np.array(tiles, np.int32).reshape(len(starts_x), len(starts_y)))
    return tiles, spheres, plane


def build_scene(
    world: World,
    client_id: int,
    *,
    assets: SceneAssets | None = None,
    scenery: bool = True,
) -> Scene:
    """Add ``world`` to the PyBullet client ``client_id`` and return its :class:`Scene`.

    Args:
        world: the world, at the scale to build.
        client_id: a connected PyBullet client (DIRECT mode is enough).
        assets: shapes and textures to reuse (see :class:`SceneAssets`); ``None`` makes new ones
            owned by the scene.
        scenery: also add the generated woods trees and bushes.

    Raises:
        ValueError: the client is not connected, or ``assets`` belong to another client.
    """
    if not p.isConnected(physicsClientId=client_id):
        raise ValueError(f"PyBullet client {client_id} is not connected")
    if assets is None:
        assets = SceneAssets(client_id)
    elif assets.client_id != client_id:
        raise ValueError(f"assets belong to PyBullet client {assets.client_id}, not {client_id}")
    added: list[int] = []
    spheres: list[BoundingSphere] = []
    try:
        ground = _add_ground_plane(assets)
        added.append(ground)
        bodies: dict[str, int] = {}
        items = list(world.landmarks) + (list(world.scenery) if scenery else [])
        for lm in items:
            bodies[lm.id], parts = _add_obstacle(lm, assets, world)
            added.append(bodies[lm.id])
            spheres += parts
        for solid in world.solids:  # boxes, walls, cylinders, spheres, meshes
            bodies[solid.id], sphere = add_solid(solid, assets, world.scale)
            added.append(bodies[solid.id])
            spheres.append(sphere)
        tiles, ground_spheres, plane = _add_ground_tiles(world, assets)
        added += tiles
    except BaseException:
        for bid in added:
            p.removeBody(bid, physicsClientId=client_id)
        raise
    log.debug("built world %s: %d bodies on client %d", world.name, len(added), client_id)
    return Scene(client_id, world, ground, MappingProxyType(bodies), assets,
                 ground_tiles=tuple(tiles), spheres=tuple(spheres + ground_spheres),
                 ground=plane)


def camera_matrices(
    eye: tuple[float, float, float],
    heading: float,
    *,
    width: int = 320,
    height: int = 240,
    fov_deg: float = 45.0,
    pitch: float = 0.0,
    near: float = 0.05,
    far: float = 100.0,
) -> tuple[list[float], list[float]]:
    """View and projection matrices of a pinhole camera at ``eye`` looking along ``heading``.

    ``heading`` (rad) is measured from +x counter-clockwise, ``pitch`` (rad) up from level;
    ``fov_deg`` is the vertical field of view (PyBullet's convention).
    """
    d = (math.cos(heading) * math.cos(pitch), math.sin(heading) * math.cos(pitch), math.sin(pitch))
    target = [eye[0] + d[0], eye[1] + d[1], eye[2] + d[2]]
    view = p.computeViewMatrix(list(eye), target, [0, 0, 1])
    proj = p.computeProjectionMatrixFOV(fov_deg, width / height, near, far)
    return view, proj


def view_clip(world: World, eye: tuple[float, float, float]) -> tuple[float, float]:
    """Near and far planes (m) for :func:`render_view` from ``eye`` in ``world``: the near
    plane at most a tenth of the eye height (and at most 0.05 m), so the nearest ground in
    view (at depth ``eye_z / tan(fov / 2)``, 2.4 eye heights at 45 deg) is never clipped
    however low the eye (a world at a small scale, a miniature world file); the far plane at
    least 100 m and beyond the ground's farthest corner."""
    (x0, x1), (y0, y1) = ground_extent(world)
    reach = max(math.hypot(x - eye[0], y - eye[1]) for x in (x0, x1) for y in (y0, y1))
    return min(0.05, eye[2] / 10.0), max(100.0, math.hypot(reach, eye[2]) * 1.01)


def render_view(
    client_id: int,
    eye: tuple[float, float, float],
    heading: float,
    *,
    width: int = 320,
    height: int = 240,
    fov_deg: float = 45.0,
    pitch: float = 0.0,
    near: float = 0.05,
    far: float = 100.0,
) -> tuple[np.ndarray, np.ndarray]:
    """Render with TinyRenderer: ``(rgb (H, W, 3) uint8, segmentation (H, W) int body ids)``.

    A test and documentation helper (the rover's camera lives in ``robots``); near and far
    planes 0.05 m and 100 m by default (:func:`view_clip` fits them to a world's eye height
    and ground).
    """
    view, proj = camera_matrices(
        eye, heading, width=width, height=height, fov_deg=fov_deg, pitch=pitch, near=near,
        far=far,
    )
    _, _, rgba, _, seg = p.getCameraImage(
        width,
        height,
        view,
        proj,
        renderer=p.ER_TINY_RENDERER,
        physicsClientId=client_id,
    )
    rgb = np.asarray(rgba, np.uint8).reshape(height, width, 4)[:, :, :3].copy()
    return rgb, np.asarray(seg, np.int64).reshape(height, width)
