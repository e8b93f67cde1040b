"""Parsing a world file's ``[[obstacles]]``: boxes, walls, cylinders, spheres and meshes, each
with a texture (docs/worlds.md, "Obstacles"). :mod:`worlds.schema` calls :func:`parse_solids`.

Checked, with the loader's one-line :class:`~worlds.tables.WorldFileError`: kinds and keys,
positive sizes, distinct consecutive wall points, walls that cross each other (or
themselves), footprints inside the bounds, overlaps with landmarks, ids unique among obstacles
and landmarks, and the files next to the world file (a mesh OBJ/STL that exists and reads as a
mesh with a footprint of some area; a PNG/JPEG texture that exists and is one).
"""

from __future__ import annotations

import math
import zlib
from pathlib import Path
from typing import Any

import numpy as np

from worlds.features import _colour
from worlds.solid_geometry import SolidGeometry
from worlds.solids import IMAGE_TEXTURE, SOLID_KINDS, Solid, Texture, convex_hull_ccw, footprint
from worlds.tables import _Context, _Table
from worlds.textures import TEXTURE_KINDS
from worlds.types import LEADER, Bounds, Landmark

#: At most this many ``[[obstacles]]``, wall points per wall, wall segments in all, and bytes
#: of a mesh file.
MAX_SOLIDS = 500
MAX_WALL_POINTS = 1000
MAX_WALL_SEGMENTS = 2000
MAX_MESH_BYTES = 20_000_000
MESH_SUFFIXES = (".obj", ".stl")
IMAGE_MAGIC = {".png": b"\x89PNG\r\n\x1a\n", ".jpg": b"\xff\xd8", ".jpeg": b"\xff\xd8"}



def base_dir(ctx: _Context) -> Path:
    """The folder files of the world are looked up in: the one given with the text (a
    recording's world file's), else the world file's (the working folder for text)."""
    if ctx.files_dir is not None:
        return ctx.files_dir
    return Path.cwd() if ctx.path.startswith("<") else Path(ctx.path).parent


def parse_solids(ctx: _Context, raw: Any, bounds: Bounds,
                 landmarks: tuple[Landmark, ...]) -> tuple[Solid, ...]:
    """Every ``[[obstacles]]`` table as a :class:`Solid`, validated (module docstring)."""
    if not isinstance(raw, list):
        raise ctx.error(("obstacles",), "must be an array of tables [[obstacles]]")
    if len(raw) > MAX_SOLIDS:
        raise ctx.error(("obstacles",), f"at most {MAX_SOLIDS} obstacles, got {len(raw)}")
    lm_ids = {lm.id for lm in landmarks}
    seen: dict[str, int] = {}
    out: list[Solid] = []
    for i, item in enumerate(raw):
        t = _Table(ctx, item, ("obstacles", i))
        kind = t.string("kind", choices=SOLID_KINDS)
        sid = t.string("id", f"{kind}-{i + 1}")
        if not sid or not all(c.isalnum() or c in "_-" for c in sid) or not sid.isascii():
            raise t.err("id", f"must be letters, digits, '_' or '-', got {sid!r}")
        if sid == LEADER or sid in lm_ids:
            raise t.err("id", f"{sid!r} is reserved or the id of a landmark")
        if sid in seen:
            raise t.err("id", f"duplicate obstacle id {sid!r} (also obstacles[{seen[sid]}])")
        seen[sid] = i
        texture = _texture(ctx, t, sid)
        solid = _KIND_PARSERS[kind](ctx, t, sid, texture)
        t.finish()
        _check_placement(t, solid, bounds, landmarks)
        out.append(solid)
    _check_crossings(ctx, out)
    return tuple(out)


def _texture(ctx: _Context, t: _Table, sid: str) -> Texture:
    seed = zlib.crc32(sid.encode()) & 0x7FFFFFFF
    present, v = t.get("texture", None)
    if not present:
        return Texture("binary", seed)
    if isinstance(v, str):
        if v not in TEXTURE_KINDS:
            raise t.err("texture", f"must be one of {', '.join(TEXTURE_KINDS)} or a table; "
                                   f"got {v!r}")
        return Texture(v, seed)
    tt = _Table(ctx, v, t.key + ("texture",))
    tile = tt.number("tile", 1.0, positive=True)
    if "image" in tt.data:
        name = tt.string("image")
        path = _file(tt, "image", name, tuple(IMAGE_MAGIC))
        try:
            with path.open("rb") as f:
                head = f.read(8)
        except OSError as exc:
            raise tt.err("image", f"{name!r} cannot be read ({exc.strerror or exc})") from None
        if not head.startswith(IMAGE_MAGIC[path.suffix.lower()]):
            raise tt.err("image", f"{name!r} is not a {path.suffix.lower()[1:].upper()} image")
        tt.finish()
        return Texture(IMAGE_TEXTURE, 0, tile, None, path)
    tex = Texture(tt.string("kind", "binary", TEXTURE_KINDS),
                  tt.integer("seed", seed, minimum=0), tile, _colour(tt, "colour"))
    tt.finish()
    return tex


def _file(t: _Table, key: str, name: str, suffixes: tuple[str, ...]) -> Path:
    """The file ``name`` next to the world file, checked to exist with one of ``suffixes``."""
    path = Path(name)
    if path.is_absolute():
        raise t.err(key, f"{name!r} must be a path relative to the world file's folder")
    if path.suffix.lower() not in suffixes:
        raise t.err(key, f"{name!r} must end in {' or '.join(suffixes)}")
    try:
        full = (base_dir(t.ctx) / path).resolve()
        found = full.is_file()
    except (OSError, ValueError):  # e.g. a name too long for the file system, a NUL byte
        found = False
    if not found:
        where = (f"in {t.ctx.files_dir}, the recorded world file's folder" if t.ctx.files_dir
                 else "next to the world file" if not t.ctx.path.startswith("<")
                 else f"in {base_dir(t.ctx)} (a text world's files are looked up in the working "
                      "folder)")
        raise t.err(key, f"file {name!r} not found {where}")
    return full


def _yaw(t: _Table) -> float:
    return math.radians(t.number("yaw_deg", 0.0))


def _box(ctx: _Context, t: _Table, sid: str, tex: Texture) -> Solid:
    size = t.vector("size", 3)
    if not all(s > 0 for s in size):
        raise t.err("size", f"must be three sizes > 0 [length, width, height], got {list(size)}")
    return Solid(sid, "box", tex, position=t.vector("position", 2), yaw=_yaw(t),
                 z=t.number("z", 0.0, nonnegative=True), size=size)


def _wall(ctx: _Context, t: _Table, sid: str, tex: Texture) -> Solid:
    pts = t.points("points", 2, maximum=MAX_WALL_POINTS)
    for k in range(1, len(pts)):
        if math.dist(pts[k - 1], pts[k]) <= 0:
            raise t.err("points", f"points {k - 1} and {k} coincide (a segment of length 0)")
    return Solid(sid, "wall", tex, points=pts, thickness=t.number("thickness", positive=True),
                 height=t.number("height", positive=True))


def _cylinder(ctx: _Context, t: _Table, sid: str, tex: Texture) -> Solid:
    return Solid(sid, "cylinder", tex, position=t.vector("position", 2),
                 z=t.number("z", 0.0, nonnegative=True), radius=t.number("radius", positive=True),
                 height=t.number("height", positive=True))


def _sphere(ctx: _Context, t: _Table, sid: str, tex: Texture) -> Solid:
    return Solid(sid, "sphere", tex, position=t.vector("position", 2),
                 z=t.number("z", 0.0, nonnegative=True), radius=t.number("radius", positive=True))


def _mesh(ctx: _Context, t: _Table, sid: str, tex: Texture) -> Solid:
    name = t.string("file")
    path = _file(t, "file", name, MESH_SUFFIXES)
    if path.stat().st_size > MAX_MESH_BYTES:
        raise t.err("file", f"{name!r} is larger than {MAX_MESH_BYTES} bytes")
    present, sc = t.get("scale", 1.0)
    if isinstance(sc, list):
        scale = t.vector("scale", 3)
    else:
        scale = (t.number("scale", 1.0, positive=True),) * 3
    if not all(s > 0 for s in scale):
        raise t.err("scale", f"must be > 0, got {list(scale)}")
    vertices = read_mesh_vertices(t, "file", path) * np.asarray(scale)
    try:
        hull = convex_hull_ccw(vertices[:, :2])
    except Exception:  # noqa: BLE001 - qhull refuses a footprint without area
        raise t.err("file", f"{name!r}: its footprint on the ground has no area") from None
    return Solid(sid, "mesh", tex, position=t.vector("position", 2), yaw=_yaw(t),
                 z=t.number("z", 0.0), mesh=path, mesh_scale=scale,
                 hull=tuple((float(x), float(y)) for x, y in hull),
                 mesh_height=float(np.ptp(vertices[:, 2])))


def read_mesh_vertices(t: _Table, key: str, path: Path) -> np.ndarray:
    """The ``(n, 3)`` vertices of an OBJ/STL file (``trimesh``), refused in one line when the
    file is not a mesh with faces."""
    import trimesh

    try:
        mesh = trimesh.load(str(path), force="mesh", process=False)
    except Exception as exc:  # noqa: BLE001 - any reader failure is one line about the file
        raise t.err(key, f"{path.name!r} cannot be read as a mesh ({exc})") from None
    vertices = np.asarray(getattr(mesh, "vertices", np.zeros((0, 3))), float).reshape(-1, 3)
    faces = np.asarray(getattr(mesh, "faces", np.zeros((0, 3))))
    if len(vertices) < 3 or len(faces) == 0 or not np.isfinite(vertices).all():
        raise t.err(key, f"{path.name!r} holds no triangles")
    return vertices


_KIND_PARSERS = {"box": _box, "wall": _wall, "cylinder": _cylinder, "sphere": _sphere,
                 "mesh": _mesh}


def _check_placement(t: _Table, solid: Solid, bounds: Bounds,
                     landmarks: tuple[Landmark, ...]) -> None:
    fp = footprint(solid)
    pts = np.vstack(fp.polygons)
    key = "points" if solid.kind == "wall" else "position"
    for x, y in pts:
        if not bounds.contains((float(x), float(y)), margin=1e-9):
            raise t.err(key, f"obstacle {solid.id!r} reaches ({x:.3g}, {y:.3g}), outside the "
                             "world's bounds")
    if landmarks:
        geo = SolidGeometry((solid,))
        _, clear = geo.nearest(np.array([lm.position for lm in landmarks]))
        for lm, c in zip(landmarks, clear, strict=True):
            if c < lm.radius:
                raise t.err(key, f"obstacle {solid.id!r} overlaps landmark {lm.id!r} by "
                                 f"{lm.radius - c:.3g} m")


def _check_crossings(ctx: _Context, solids: list[Solid]) -> None:
    """Walls may meet at their points but not cross each other (or themselves)."""
    segs = [(i, k, s.points[k], s.points[k + 1])
            for i, s in enumerate(solids) if s.kind == "wall" for k in range(len(s.points) - 1)]
    if len(segs) < 2:
        return
    if len(segs) > MAX_WALL_SEGMENTS:
        raise ctx.error(("obstacles",), f"at most {MAX_WALL_SEGMENTS} wall segments in all, "
                                        f"got {len(segs)}")
    wall = np.array([w for w, _, _, _ in segs])
    index = np.array([k for _, k, _, _ in segs])
    a = np.array([q for _, _, q, _ in segs], float)
    b = np.array([q for _, _, _, q in segs], float)

    def orient(o: np.ndarray, p: np.ndarray, r: np.ndarray) -> np.ndarray:
        return (p[..., 0] - o[..., 0]) * (r[..., 1] - o[..., 1]) - \
            (p[..., 1] - o[..., 1]) * (r[..., 0] - o[..., 0])

    A, B = a[:, None, :], b[:, None, :]  # segment m (rows) against segment n (columns)
    C, D = a[None, :, :], b[None, :, :]
    cross = ((orient(C, D, A) * orient(C, D, B) < 0) & (orient(A, B, C) * orient(A, B, D) < 0))
    same = wall[:, None] == wall[None, :]
    cross &= ~(same & (np.abs(index[:, None] - index[None, :]) <= 1))  # neighbours share ends
    cross &= np.triu(np.ones_like(cross), 1)
    if cross.any():
        m, n = (int(v) for v in np.argwhere(cross)[0])
        i, j = segs[m][0], segs[n][0]
        other = "itself" if i == j else f"wall {solids[j].id!r} (obstacles[{j}])"
        raise ctx.error(("obstacles", i, "points"), f"wall {solids[i].id!r} segment "
                        f"{segs[m][1]} crosses {other} segment {segs[n][1]}")
