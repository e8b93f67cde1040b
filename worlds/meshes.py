"""Procedural meshes for world scenes: poles, hanging vines, trees, branches, foliage, ground.

All meshes are built with numpy from explicit parameters and a seeded
``numpy.random.Generator``; nothing is downloaded. A :class:`Mesh` holds per-vertex positions,
normals and texture coordinates and writes itself as a Wavefront OBJ file that
``pybullet.createVisualShape(GEOM_MESH, fileName=...)`` loads.

Conventions: lengths in world-file metres (scale 1); the mesh origin is the landmark's base
point on the ground, ``z`` up. Texture coordinates are in units of ``tile_m`` metres, so a
texture repeats every ``tile_m`` metres on every surface (textures tile seamlessly).

Triangle counts stay modest (a tree is ~2-3 k triangles) so TinyRenderer renders a whole
corridor at 320x240 in tens of milliseconds.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np

from worlds.draw_order import enclosed_faces, nearest_first


@dataclass(frozen=True)
class Mesh:
    """A triangle mesh with per-vertex normals and texture coordinates.

    Attributes:
        vertices: ``(N, 3)`` float positions in metres.
        normals: ``(N, 3)`` unit normals.
        uvs: ``(N, 2)`` texture coordinates.
        faces: ``(M, 3)`` int vertex indices, counter-clockwise seen from outside.
    """

    vertices: np.ndarray
    normals: np.ndarray
    uvs: np.ndarray
    faces: np.ndarray

    @property
    def n_triangles(self) -> int:
        return int(self.faces.shape[0])

    def transformed(self, offset: np.ndarray | tuple[float, float, float]) -> Mesh:
        """The mesh translated by ``offset`` (normals and uvs unchanged)."""
        return Mesh(self.vertices + np.asarray(offset, float), self.normals, self.uvs, self.faces)

    def to_obj(self) -> str:
        """The mesh as Wavefront OBJ text (``v``/``vt``/``vn`` and ``f a/a/a`` faces)."""
        lines = ["# loomlab procedural mesh"]
        lines += [f"v {x:.5f} {y:.5f} {z:.5f}" for x, y, z in self.vertices]
        lines += [f"vt {u:.5f} {v:.5f}" for u, v in self.uvs]
        lines += [f"vn {x:.4f} {y:.4f} {z:.4f}" for x, y, z in self.normals]
        f1 = self.faces + 1
        lines += [f"f {a}/{a}/{a} {b}/{b}/{b} {c}/{c}/{c}" for a, b, c in f1]
        return "\n".join(lines) + "\n"

    def write_obj(self, path: str | Path) -> Path:
        """Write the mesh as OBJ to ``path`` and return it."""
        path = Path(path)
        path.write_text(self.to_obj())
        return path


def merge(meshes: list[Mesh]) -> Mesh:
    """One mesh holding all of ``meshes`` (faces re-indexed)."""
    if not meshes:
        raise ValueError("merge needs at least one mesh")
    offsets = np.cumsum([0] + [m.vertices.shape[0] for m in meshes[:-1]])
    return Mesh(
        np.concatenate([m.vertices for m in meshes]),
        np.concatenate([m.normals for m in meshes]),
        np.concatenate([m.uvs for m in meshes]),
        np.concatenate([m.faces + o for m, o in zip(meshes, offsets, strict=True)]),
    )


def _unit(v: np.ndarray) -> np.ndarray:
    n = np.linalg.norm(v, axis=-1, keepdims=True)
    return v / np.maximum(n, 1e-12)


def tube(
    centerline: np.ndarray,
    radii: np.ndarray | float,
    *,
    segments: int = 12,
    tile_m: float = 1.0,
    cap_top: bool = False,
    cap_bottom: bool = False,
) -> Mesh:
    """A tube of circular cross-section along a 3-D polyline.

    Args:
        centerline: ``(K, 3)`` points, K >= 2.
        radii: radius at each point (scalar or ``(K,)``), metres.
        segments: vertices around each ring.
        tile_m: metres per texture repeat (u around the tube, v along it).
        cap_top, cap_bottom: close the ends with a disc.
    """
    c = np.asarray(centerline, float)
    if c.ndim != 2 or c.shape[1] != 3 or c.shape[0] < 2:
        raise ValueError(f"centerline must be (K>=2, 3), got {c.shape}")
    k = c.shape[0]
    r = np.broadcast_to(np.asarray(radii, float), (k,)).copy()
    tangents = np.gradient(c, axis=0)
    tangents = _unit(tangents)
    # Parallel-transport frames (no twist), started from a vector not parallel to the tangent.
    ref = np.array([1.0, 0.0, 0.0]) if abs(tangents[0, 0]) < 0.9 else np.array([0.0, 1.0, 0.0])
    normal = _unit(np.cross(tangents[0], ref))
    frames_n = np.empty_like(c)
    frames_b = np.empty_like(c)
    for i in range(k):
        normal = _unit(normal - np.dot(normal, tangents[i]) * tangents[i])
        frames_n[i] = normal
        frames_b[i] = np.cross(tangents[i], normal)
    theta = np.linspace(0.0, 2.0 * np.pi, segments + 1)  # seam vertex duplicated for uvs
    cos_t, sin_t = np.cos(theta), np.sin(theta)
    dirs = cos_t[None, :, None] * frames_n[:, None, :] + sin_t[None, :, None] * frames_b[:, None, :]
    verts = c[:, None, :] + r[:, None, None] * dirs
    arc = np.concatenate([[0.0], np.cumsum(np.linalg.norm(np.diff(c, axis=0), axis=1))])
    circumference = 2.0 * np.pi * float(r.mean())
    u = np.broadcast_to(theta[None, :] / (2 * np.pi) * circumference / tile_m, (k, segments + 1))
    v = np.broadcast_to(arc[:, None] / tile_m, (k, segments + 1))
    uvs = np.stack([u, v], axis=-1).reshape(-1, 2)
    ring = segments + 1
    i, j = np.meshgrid(np.arange(k - 1), np.arange(segments), indexing="ij")
    a = i * ring + j
    b = a + 1
    cc = a + ring
    d = cc + 1
    faces = np.concatenate(
        [np.stack([a, b, d], -1).reshape(-1, 3), np.stack([a, d, cc], -1).reshape(-1, 3)]
    )
    parts = [Mesh(verts.reshape(-1, 3), dirs.reshape(-1, 3), uvs, faces)]
    if cap_top:
        parts.append(
            _disc(c[-1], tangents[-1], frames_n[-1], frames_b[-1], r[-1], segments, tile_m)
        )
    if cap_bottom:
        parts.append(_disc(c[0], -tangents[0], frames_b[0], frames_n[0], r[0], segments, tile_m))
    return merge(parts)


def _disc(
    centre: np.ndarray,
    normal: np.ndarray,
    e1: np.ndarray,
    e2: np.ndarray,
    radius: float,
    segments: int,
    tile_m: float,
) -> Mesh:
    theta = np.linspace(0.0, 2.0 * np.pi, segments, endpoint=False)
    rim = centre + radius * (np.cos(theta)[:, None] * e1 + np.sin(theta)[:, None] * e2)
    verts = np.vstack([centre, rim])
    local = np.vstack([[0.0, 0.0], np.stack([np.cos(theta), np.sin(theta)], -1) * radius])
    idx = np.arange(segments)
    faces = np.stack([np.zeros(segments, int), 1 + idx, 1 + (idx + 1) % segments], -1)
    normals = np.broadcast_to(normal, verts.shape).copy()
    return Mesh(verts, normals, local / tile_m, faces)


_BLOB_SQUASH = 0.8  # a foliage cluster's vertical scale


def blob(
    centre: np.ndarray | tuple[float, float, float],
    radius: float,
    rng: np.random.Generator,
    *,
    subdivisions: int = 1,
    jitter: float = 0.25,
    squash: float = _BLOB_SQUASH,
    tile_m: float = 1.0,
) -> Mesh:
    """A lumpy sphere (an icosphere with seeded radial jitter): a foliage cluster.

    ``squash`` scales the vertical axis; ``jitter`` is the relative radial noise.
    """
    verts, faces = _icosphere(subdivisions)
    scale = 1.0 + jitter * (rng.random(verts.shape[0]) * 2.0 - 1.0)
    pts = verts * (radius * scale)[:, None]
    pts[:, 2] *= squash
    pts = pts + np.asarray(centre, float)
    # Triplanar-ish texture coordinates: distinct in every direction, metres / tile.
    uvs = np.stack([pts[:, 0] + 0.7 * pts[:, 2], pts[:, 1] + 0.7 * pts[:, 2]], -1) / tile_m
    return Mesh(pts, verts.copy(), uvs, faces)


def _icosphere(subdivisions: int) -> tuple[np.ndarray, np.ndarray]:
    t = (1.0 + 5.0**0.5) / 2.0
    v = [
        (-1, t, 0), (1, t, 0), (-1, -t, 0), (1, -t, 0),
        (0, -1, t), (0, 1, t), (0, -1, -t), (0, 1, -t),
        (t, 0, -1), (t, 0, 1), (-t, 0, -1), (-t, 0, 1),
    ]  # fmt: skip
    f = [
        (0, 11, 5), (0, 5, 1), (0, 1, 7), (0, 7, 10), (0, 10, 11),
        (1, 5, 9), (5, 11, 4), (11, 10, 2), (10, 7, 6), (7, 1, 8),
        (3, 9, 4), (3, 4, 2), (3, 2, 6), (3, 6, 8), (3, 8, 9),
        (4, 9, 5), (2, 4, 11), (6, 2, 10), (8, 6, 7), (9, 8, 1),
    ]  # fmt: skip
    verts = [np.array(p, float) / np.linalg.norm(p) for p in v]
    faces = list(f)
    for _ in range(subdivisions):
        midpoints: dict[tuple[int, int], int] = {}
        new = []
        for a, b, c in faces:
            ab, bc, ca = (_midpoint(verts, midpoints, i, j) for i, j in ((a, b), (b, c), (c, a)))
            new += [(a, ab, ca), (b, bc, ab), (c, ca, bc), (ab, bc, ca)]
        faces = new
    return np.array(verts), np.array(faces, dtype=np.int64)


def _midpoint(
    verts: list[np.ndarray], midpoints: dict[tuple[int, int], int], a: int, b: int
) -> int:
    """Index of the unit-sphere midpoint of edge ``a-b``, adding it to ``verts`` once."""
    key = (min(a, b), max(a, b))
    if key not in midpoints:
        m = verts[a] + verts[b]
        verts.append(m / np.linalg.norm(m))
        midpoints[key] = len(verts) - 1
    return midpoints[key]


def ground_grid(
    x_range: tuple[float, float], y_range: tuple[float, float], *, cell_m: float, tile_m: float
) -> Mesh:
    """A flat, upward-facing grid at ``z = 0`` covering the rectangle; cells of ``cell_m``.

    The ground is subdivided (rather than two huge triangles) so that a camera standing on it
    never sees a triangle reaching far behind it, which TinyRenderer would clip away.
    """
    xs, ys = ground_lines(x_range, y_range, cell_m)
    return ground_cells(xs, ys, tile_m=tile_m)


def ground_lines(
    x_range: tuple[float, float], y_range: tuple[float, float], cell_m: float
) -> tuple[np.ndarray, np.ndarray]:
    """The grid lines ``(xs, ys)`` of :func:`ground_grid`: cells of at most ``cell_m``."""
    nx = max(1, int(np.ceil((x_range[1] - x_range[0]) / cell_m)))
    ny = max(1, int(np.ceil((y_range[1] - y_range[0]) / cell_m)))
    return np.linspace(x_range[0], x_range[1], nx + 1), np.linspace(*y_range, ny + 1)


def ground_cells(xs: np.ndarray, ys: np.ndarray, *, tile_m: float) -> Mesh:
    """A flat, upward-facing grid at ``z = 0`` on the grid lines ``xs`` by ``ys``; texture
    coordinates are world ``(x, y) / tile_m``, so pieces of one grid join seamlessly."""
    nx, ny = len(xs) - 1, len(ys) - 1
    gx, gy = np.meshgrid(xs, ys, indexing="ij")
    verts = np.stack([gx.ravel(), gy.ravel(), np.zeros(gx.size)], -1)
    uvs = verts[:, :2] / tile_m
    i, j = np.meshgrid(np.arange(nx), np.arange(ny), indexing="ij")
    a = i * (ny + 1) + j
    b = a + (ny + 1)
    c = b + 1
    d = a + 1
    faces = np.concatenate(
        [np.stack([a, b, c], -1).reshape(-1, 3), np.stack([a, c, d], -1).reshape(-1, 3)]
    )
    normals = np.tile([0.0, 0.0, 1.0], (verts.shape[0], 1))
    return Mesh(verts, normals, uvs, faces)


# ---------------------------------------------------------------------------------------------
# Landmark meshes. Each returns (solid, foliage); foliage is None when the kind has none.


def pole_mesh(radius: float, height: float, *, tile_m: float = 0.5) -> Mesh:
    """A straight pole: a capped cylinder of ``radius`` from the ground to ``height``."""
    line = np.array([[0.0, 0.0, z] for z in np.linspace(0.0, height, 9)])
    return tube(line, radius, segments=20, tile_m=tile_m, cap_top=True)


def vine_mesh(
    radius: float,
    height: float,
    rng: np.random.Generator,
    *,
    sway: float,
    limb_length: float,
    bottom: float = 0.0,
    tile_m: float = 0.3,
) -> Mesh:
    """A hanging vine: a slightly curved strand from ``bottom`` up to ``height``.

    The strand's centreline leaves the vertical axis by at most ``sway`` metres (a gentle bow
    and twist); at the top it joins a short horizontal limb of ``limb_length`` toward +y (the
    overhanging branch of the woods it hangs from; above flight height). The radius tapers a
    little toward the free lower end.
    """
    z = np.linspace(bottom, height, 24)
    s = (z - bottom) / max(height - bottom, 1e-9)
    phase = rng.uniform(0.0, 2.0 * np.pi)
    bow = np.sin(np.pi * s)  # 0 at both ends, 1 in the middle
    twist = np.sin(3.0 * np.pi * s + phase)
    dx = sway * (0.8 * bow + 0.2 * twist) * np.cos(phase)
    dy = sway * (0.8 * bow + 0.2 * twist) * np.sin(phase)
    off = np.stack([dx, dy], -1)
    norm = np.linalg.norm(off, axis=1, keepdims=True)
    off = np.where(norm > sway, off * sway / np.maximum(norm, 1e-12), off)  # never beyond sway
    line = np.column_stack([off, z])
    radii = radius * (0.85 + 0.15 * s)
    parts = [tube(line, radii, segments=10, tile_m=tile_m, cap_bottom=True)]
    if limb_length > 0:
        limb = np.array(
            [[line[-1, 0], line[-1, 1] + t * limb_length, height + 0.15 * t * radius * 10]
             for t in np.linspace(0.0, 1.0, 6)]
        )  # fmt: skip
        parts.append(tube(limb, radius * 1.6, segments=10, tile_m=tile_m, cap_top=True))
    return merge(parts)


def tree_meshes(
    radius: float,
    height: float,
    rng: np.random.Generator,
    *,
    branches: int,
    foliage: int,
    crown_base: float,
    tile_m: float = 0.6,
    foliage_subdivisions: int = 2,
    trunk_segments: int = 16,
    limb_segments: int = 8,
    viewer: tuple[float, float] | None = None,
    drop_hidden: bool = False,
) -> tuple[Mesh, Mesh | None]:
    """A tree: a tapering, slightly leaning trunk, ``branches`` limbs and ``foliage`` clusters.

    The trunk is exactly ``radius`` at the base and stays within its base circle up to
    ``crown_base`` (a fraction of ``height``), so the 2-D footprint (the trunk circle) is right
    at flight height. Limbs start above ``crown_base``; foliage clusters sit at limb tips and the
    crown top; ``foliage_subdivisions`` sets their smoothness (each step x4 triangles), and
    ``trunk_segments`` / ``limb_segments`` the vertices around trunk and limb rings. With a
    ``viewer`` (where cameras look from, in the tree's frame) the foliage clusters are stored
    nearest to it first (:func:`worlds.draw_order.nearest_first`; the same clusters, drawn
    faster). With ``drop_hidden`` the trunk's and limbs' triangles enclosed by a foliage
    cluster are left out (:func:`worlds.draw_order.enclosed_faces`: never visible, so the
    image is the same).
    Returns ``(trunk_and_limbs, foliage_or_None)``.
    """
    zb = crown_base * height
    z = np.linspace(0.0, height * 0.92, 14)
    lean_dir = rng.uniform(0.0, 2.0 * np.pi)
    lean = 0.04 * height * np.clip((z - zb) / max(height - zb, 1e-9), 0.0, None) ** 1.5
    trunk_line = np.column_stack([lean * np.cos(lean_dir), lean * np.sin(lean_dir), z])
    trunk_r = radius * np.where(
        z <= zb, 1.0 - 0.1 * z / max(zb, 1e-9), 0.9 * (1 - 0.7 * (z - zb) / max(height - zb, 1e-9))
    )
    parts = [tube(trunk_line, trunk_r, segments=trunk_segments, tile_m=tile_m)]
    tips = [trunk_line[-1] + np.array([0.0, 0.0, 0.02 * height])]
    for k in range(branches):
        zs = zb + (0.15 + 0.75 * rng.random()) * (height * 0.9 - zb)
        az = 2.0 * np.pi * (k + rng.uniform(-0.3, 0.3)) / max(branches, 1)
        length = height * rng.uniform(0.18, 0.32)
        elev = rng.uniform(0.35, 0.8)
        root = np.array(
            [np.interp(zs, z, trunk_line[:, 0]), np.interp(zs, z, trunk_line[:, 1]), zs]
        )
        t = np.linspace(0.0, 1.0, 6)[:, None]
        direction = np.array([np.cos(az) * np.cos(elev), np.sin(az) * np.cos(elev), np.sin(elev)])
        droop = np.array([0.0, 0.0, -0.25 * length]) * t**2
        limb = root + t * length * direction + droop
        r0 = float(np.interp(zs, z, trunk_r)) * 0.45
        parts.append(tube(limb, r0 * (1.0 - 0.6 * t[:, 0]), segments=limb_segments,
                          tile_m=tile_m))
        tips.append(limb[-1])
    solid = merge(parts)
    if foliage <= 0:
        return solid, None
    clusters, centres = [], []
    for k in range(foliage):
        anchor = tips[k % len(tips)]
        jitter = rng.normal(0.0, 0.06 * height, 3)
        centre = anchor + jitter
        centre[2] = max(centre[2], zb + 0.16 * height)  # lowest leaf above the crown base
        clusters.append(
            blob(
                centre,
                height * rng.uniform(0.10, 0.16),
                rng,
                subdivisions=foliage_subdivisions,
                jitter=0.18,
                tile_m=tile_m,
            )
        )
        centres.append(centre)
    if drop_hidden:
        hidden = enclosed_faces(solid.vertices, solid.faces,
                                [(c, m.vertices, m.faces, _BLOB_SQUASH)
                                 for c, m in zip(centres, clusters, strict=True)])
        solid = Mesh(solid.vertices, solid.normals, solid.uvs, solid.faces[~hidden])
    return solid, merge(_nearest_first(clusters, viewer))


def _nearest_first(parts: list[Mesh], viewer: tuple[float, float] | None) -> list[Mesh]:
    """``parts`` in :func:`worlds.draw_order.nearest_first` order of their vertex centroids
    (as given without a viewer)."""
    if viewer is None:
        return list(parts)
    return [parts[i] for i in nearest_first([m.vertices.mean(axis=0) for m in parts], viewer)]


def branch_mesh(
    radius: float,
    height: float,
    rng: np.random.Generator,
    *,
    twigs: int,
    tile_m: float = 0.5,
) -> Mesh:
    """A bare branch (snag) rising from the wood edge: a crooked stem with forked twigs.

    Like a tree trunk it keeps its base ``radius`` in its lower half, so its footprint is its
    base circle.
    """
    z = np.linspace(0.0, height, 12)
    s = z / height
    bend_dir = rng.uniform(0.0, 2.0 * np.pi)
    bend = 0.08 * height * np.clip(s - 0.5, 0.0, None) ** 1.5 * 2.8
    line = np.column_stack([bend * np.cos(bend_dir), bend * np.sin(bend_dir), z])
    radii = radius * np.where(s <= 0.5, 1.0, 1.0 - 1.2 * (s - 0.5))
    parts = [tube(line, radii, segments=12, tile_m=tile_m, cap_top=True)]
    for _ in range(twigs):
        zs = height * rng.uniform(0.5, 0.9)
        az = rng.uniform(0.0, 2.0 * np.pi)
        root = np.array([np.interp(zs, z, line[:, 0]), np.interp(zs, z, line[:, 1]), zs])
        length = height * rng.uniform(0.12, 0.25)
        elev = rng.uniform(0.2, 0.9)
        t = np.linspace(0.0, 1.0, 4)[:, None]
        twig = root + t * length * np.array(
            [np.cos(az) * np.cos(elev), np.sin(az) * np.cos(elev), np.sin(elev)]
        )
        parts.append(tube(twig, radius * 0.35 * (1.0 - 0.7 * t[:, 0]), segments=6, tile_m=tile_m))
    return merge(parts)


def bush_mesh(
    radius: float, height: float, rng: np.random.Generator, *, tile_m: float = 0.6,
    viewer: tuple[float, float] | None = None,
) -> Mesh:
    """Undergrowth: a few lumpy foliage clusters inside a cylinder of ``radius`` and ``height``
    (stored nearest to ``viewer`` first when given, as :func:`tree_meshes` does)."""
    n = 3 + int(rng.integers(0, 3))
    jitter = 0.25
    parts = []
    for _ in range(n):
        ang = rng.uniform(0.0, 2.0 * np.pi)
        offset = 0.3 * radius * rng.random()
        size = radius * rng.uniform(0.4, 0.55)  # offset + size * (1 + jitter) <= radius
        centre = (offset * np.cos(ang), offset * np.sin(ang), 0.5 * height)
        squash = 0.45 * height / (size * (1.0 + jitter))  # stays between 0.05 h and 0.95 h
        parts.append(blob(centre, size, rng, jitter=jitter, squash=squash, tile_m=tile_m))
    return merge(_nearest_first(parts, viewer))
