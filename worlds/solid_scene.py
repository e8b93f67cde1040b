"""The PyBullet bodies of a world's solid obstacles (:mod:`worlds.solids`).

Each solid is one static body whose collision shape matches its 2-D footprint
(:func:`worlds.solids.footprint`): a box is a ``GEOM_BOX``; a wall one body holding a box per
segment (``createCollisionShapeArray``); a cylinder a ``GEOM_CYLINDER``; a sphere a
``GEOM_SPHERE``; a mesh a ``GEOM_MESH``, which PyBullet collides as its convex hull (the
footprint is that hull's shadow). Visuals are textured meshes (:class:`worlds.meshes.Mesh`,
texture coordinates in metres / ``texture.tile``, long faces cut into cells of at most
:data:`CELL_M` so TinyRenderer's texturing stays even), cached through the
:class:`~worlds.assets.SceneAssets` like the landmarks'. Every call passes the client id.
"""

from __future__ import annotations

import math
from collections.abc import Iterable

import numpy as np
import pybullet as p

from robots.culling import BoundingSphere
from worlds import meshes
from worlds.assets import SceneAssets
from worlds.solids import IMAGE_TEXTURE, Solid, wall_segments

#: Longest edge (m, at scale 1) of a visual mesh cell on a box face.
CELL_M = 1.0


def _yaw_quat(yaw: float) -> list[float]:
    return [0.0, 0.0, math.sin(yaw / 2.0), math.cos(yaw / 2.0)]


def _face(origin: np.ndarray, du: np.ndarray, dv: np.ndarray, normal: np.ndarray,
          tile: float, cell: float) -> meshes.Mesh:
    """A rectangle ``origin + s du + t dv`` (s, t in [0, 1]) cut into cells <= ``cell``."""
    nu = max(1, math.ceil(np.linalg.norm(du) / cell))
    nv = max(1, math.ceil(np.linalg.norm(dv) / cell))
    s, t = np.meshgrid(np.linspace(0, 1, nu + 1), np.linspace(0, 1, nv + 1), indexing="ij")
    verts = origin + s[..., None] * du + t[..., None] * dv
    uvs = np.stack([s * np.linalg.norm(du), t * np.linalg.norm(dv)], -1) / tile
    i, j = np.meshgrid(np.arange(nu), np.arange(nv), indexing="ij")
    a = i * (nv + 1) + j
    b, c, d = a + (nv + 1), a + 1, a + nv + 2
    if np.dot(np.cross(du, dv), normal) > 0:
        faces = np.concatenate([np.stack([a, b, d], -1).reshape(-1, 3),
                                np.stack([a, d, c], -1).reshape(-1, 3)])
    else:
        faces = np.concatenate([np.stack([a, d, b], -1).reshape(-1, 3),
                                np.stack([a, c, d], -1).reshape(-1, 3)])
    n = np.broadcast_to(normal, verts.reshape(-1, 3).shape).copy()
    return meshes.Mesh(verts.reshape(-1, 3), n, uvs.reshape(-1, 2), faces)


def box_mesh(size: Iterable[float], *, tile: float, cell: float = CELL_M) -> meshes.Mesh:
    """A box of ``size`` ``(x, y, z)`` centred on the origin in x and y, bottom at ``z = 0``."""
    sx, sy, sz = (float(v) for v in size)
    lo = np.array([-sx / 2, -sy / 2, 0.0])
    ex, ey, ez = np.array([sx, 0, 0.0]), np.array([0, sy, 0.0]), np.array([0, 0, sz])
    x, y, z = np.eye(3)
    return meshes.merge([
        _face(lo, ey, ez, -x, tile, cell), _face(lo + ex, ey, ez, x, tile, cell),
        _face(lo, ex, ez, -y, tile, cell), _face(lo + ey, ex, ez, y, tile, cell),
        _face(lo, ex, ey, -z, tile, cell), _face(lo + ez, ex, ey, z, tile, cell),
    ])


def _placed(mesh: meshes.Mesh, centre: np.ndarray, yaw: float) -> meshes.Mesh:
    c, s = math.cos(yaw), math.sin(yaw)
    rot = np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])
    return meshes.Mesh(mesh.vertices @ rot.T + np.array([centre[0], centre[1], 0.0]),
                       mesh.normals @ rot.T, mesh.uvs, mesh.faces)


def wall_mesh(solid: Solid, cell: float) -> meshes.Mesh:
    """The visual of a wall in world coordinates: one box per segment."""
    return meshes.merge([
        _placed(box_mesh((length, solid.thickness, solid.height), tile=solid.texture.tile,
                         cell=cell), centre, yaw)
        for centre, length, yaw in wall_segments(solid.points, solid.thickness)])


def file_mesh(solid: Solid) -> meshes.Mesh:
    """A mesh file's triangles, scaled, with flat normals and texture coordinates projected
    on the plane each face is most parallel to (metres / tile)."""
    import trimesh

    tm = trimesh.load(str(solid.mesh), force="mesh", process=False)
    v = np.asarray(tm.vertices, float) * np.asarray(solid.mesh_scale)
    f = np.asarray(tm.faces, np.int64)
    tri = v[f]  # (m, 3, 3)
    normal = np.cross(tri[:, 1] - tri[:, 0], tri[:, 2] - tri[:, 0])
    normal /= np.maximum(np.linalg.norm(normal, axis=1, keepdims=True), 1e-12)
    axis = np.argmax(np.abs(normal), axis=1)
    plane = np.array([[1, 2], [0, 2], [0, 1]])[axis]  # the two other coordinates
    uv = np.take_along_axis(tri, np.repeat(plane[:, None, :], 3, axis=1), axis=2)
    return meshes.Mesh(tri.reshape(-1, 3), np.repeat(normal, 3, axis=0),
                       uv.reshape(-1, 2) / solid.texture.tile,
                       np.arange(3 * len(f), dtype=np.int64).reshape(-1, 3))


def solid_mesh(solid: Solid, scale: float = 1.0) -> meshes.Mesh:
    """The visual mesh of ``solid`` in world coordinates (what the scene and the viewer
    draw)."""
    cell = CELL_M * scale
    tile = solid.texture.tile
    if solid.kind == "wall":
        return wall_mesh(solid, cell)
    if solid.kind == "box":
        local = box_mesh(solid.size, tile=tile, cell=cell)
    elif solid.kind == "cylinder":
        local = meshes.pole_mesh(solid.radius, solid.height, tile_m=tile)
    elif solid.kind == "sphere":
        r = solid.radius
        local = meshes.blob((0.0, 0.0, r), r, np.random.default_rng(0), subdivisions=2,
                            jitter=0.0, squash=1.0, tile_m=tile)
    else:
        local = file_mesh(solid)
    placed = _placed(local, np.asarray(solid.position), solid.yaw)
    return placed.transformed((0.0, 0.0, solid.z))


def _texture(assets: SceneAssets, solid: Solid) -> int:
    tex = solid.texture
    if tex.kind == IMAGE_TEXTURE:
        return assets.image_texture(tex.image)
    return assets.texture(tex.kind, tex.seed, tex.colour)


def add_solid(solid: Solid, assets: SceneAssets, scale: float) -> tuple[int, BoundingSphere]:
    """Add one solid as a static body; returns its body id and the bounding sphere of its
    visual (for view-frustum culling, :class:`robots.culling.FrustumCuller`)."""
    cid = assets.client_id
    cell = CELL_M * scale
    tile = round(solid.texture.tile, 6)
    pos = [solid.position[0], solid.position[1], solid.z]
    orn = _yaw_quat(solid.yaw)
    if solid.kind == "box":
        sx, sy, sz = solid.size
        vis = assets.visual({"solid": "box", "size": [round(v, 6) for v in solid.size],
                             "tile": tile, "cell": cell},
                            lambda: box_mesh(solid.size, tile=solid.texture.tile, cell=cell))
        col = assets.shape(("box", *solid.size), lambda: p.createCollisionShape(
            p.GEOM_BOX, halfExtents=[sx / 2, sy / 2, sz / 2],
            collisionFramePosition=[0, 0, sz / 2], physicsClientId=cid))
    elif solid.kind == "wall":
        segs = wall_segments(solid.points, solid.thickness)
        h, th = solid.height, solid.thickness
        vis = assets.visual({"solid": "wall", "points": [[round(c, 6) for c in q]
                                                          for q in solid.points],
                             "t": round(th, 6), "h": round(h, 6), "tile": tile, "cell": cell},
                            lambda: wall_mesh(solid, cell))
        col = assets.shape(("wall", solid.points, th, h), lambda: p.createCollisionShapeArray(
            shapeTypes=[p.GEOM_BOX] * len(segs),
            halfExtents=[[length / 2, th / 2, h / 2] for _, length, _ in segs],
            collisionFramePositions=[[c[0], c[1], h / 2] for c, _, _ in segs],
            collisionFrameOrientations=[_yaw_quat(yaw) for _, _, yaw in segs],
            physicsClientId=cid))
        pos, orn = [0.0, 0.0, 0.0], [0.0, 0.0, 0.0, 1.0]
    elif solid.kind == "cylinder":
        vis = assets.visual({"solid": "cylinder", "r": round(solid.radius, 6),
                             "h": round(solid.height, 6), "tile": tile},
                            lambda: meshes.pole_mesh(solid.radius, solid.height,
                                                     tile_m=solid.texture.tile))
        col = assets.cylinder(solid.radius, solid.height)
    elif solid.kind == "sphere":
        r = solid.radius
        vis = assets.visual({"solid": "sphere", "r": round(r, 6), "tile": tile},
                            lambda: meshes.blob((0.0, 0.0, r), r, np.random.default_rng(0),
                                                subdivisions=2, jitter=0.0, squash=1.0,
                                                tile_m=solid.texture.tile))
        col = assets.shape(("sphere", r), lambda: p.createCollisionShape(
            p.GEOM_SPHERE, radius=r, collisionFramePosition=[0, 0, r], physicsClientId=cid))
    elif solid.kind == "mesh":
        st = solid.mesh.stat()
        params = {"solid": "mesh", "file": str(solid.mesh), "mtime": st.st_mtime_ns,
                  "bytes": st.st_size, "scale": [round(v, 6) for v in solid.mesh_scale],
                  "tile": tile}
        vis = assets.visual(params, lambda: file_mesh(solid))
        obj = assets.visual_file(params)
        col = assets.shape(("mesh", obj), lambda: p.createCollisionShape(
            p.GEOM_MESH, fileName=str(obj), physicsClientId=cid))
    else:
        raise ValueError(f"solid {solid.id!r}: unknown kind {solid.kind!r}")
    body = p.createMultiBody(baseMass=0.0, baseCollisionShapeIndex=col,
                             baseVisualShapeIndex=vis, basePosition=pos,
                             baseOrientation=orn, useMaximalCoordinates=True,
                             physicsClientId=cid)
    p.changeVisualShape(body, -1, textureUniqueId=_texture(assets, solid), physicsClientId=cid)
    low, high = assets.bounds(vis)  # in the body frame: turn its centre by the body's yaw
    c, s = math.cos(solid.yaw if solid.kind != "wall" else 0.0), math.sin(
        solid.yaw if solid.kind != "wall" else 0.0)
    mid = (np.asarray(low) + np.asarray(high)) / 2.0
    centre = (pos[0] + c * mid[0] - s * mid[1], pos[1] + s * mid[0] + c * mid[1], pos[2] + mid[2])
    radius = float(np.linalg.norm(np.asarray(high) - np.asarray(low))) / 2.0
    return body, BoundingSphere(body, -1, (float(centre[0]), float(centre[1]),
                                           float(centre[2])), radius)
