"""Generated scene assets: OBJ meshes and PNG textures cached on disk, and the PyBullet ids made
from them on one client.

Generated files are cached by a hash of their parameters (:func:`default_cache_dir`), so only
the first build of a world generates them. PyBullet cannot unload textures or visual shapes: a
:class:`SceneAssets` remembers the ids it has created on one client and hands them out again,
so rebuilding a world many times on one client adds no memory after the first build.
"""

from __future__ import annotations

import hashlib
import json
import logging
import os
import tempfile
from collections.abc import Callable, Mapping
from pathlib import Path

import numpy as np
import pybullet as p

from worlds import meshes
from worlds.textures import make_texture, write_png

log = logging.getLogger(__name__)

#: Bump when generated assets change, so stale cache files are not reused.
ASSET_VERSION = 5
#: Side in texels of generated textures.
TEXTURE_SIZE = 256
#: Scenery shares this many bark / foliage textures (fewer textures to load).
SCENERY_TEXTURE_VARIANTS = 4
#: A mesh's triangles are cut into up to ``2 ** PART_LEVELS`` groups for culling
#: (:meth:`SceneAssets.parts`).
PART_LEVELS = 4


def default_cache_dir() -> Path:
    """Where generated meshes and textures are cached.

    ``$LOOMLAB_CACHE_DIR`` if set, else ``$XDG_CACHE_HOME/loomlab/worlds`` (``~/.cache/...``),
    else a per-user directory under the system temp dir when the home cache is not writable.
    """
    env = os.environ.get("LOOMLAB_CACHE_DIR")
    candidates = [Path(env)] if env else []
    xdg = os.environ.get("XDG_CACHE_HOME")
    candidates.append((Path(xdg) if xdg else Path.home() / ".cache") / "loomlab" / "worlds")
    uid = os.getuid() if hasattr(os, "getuid") else 0
    candidates.append(Path(tempfile.gettempdir()) / f"loomlab-worlds-{uid}")
    for c in candidates:
        try:
            c.mkdir(parents=True, exist_ok=True)
            if os.access(c, os.W_OK):
                return c
        except OSError:
            continue
    raise OSError(f"no writable cache directory among {[str(c) for c in candidates]}")


def _key(params: Mapping[str, object]) -> str:
    blob = json.dumps({"v": ASSET_VERSION, **params}, sort_keys=True, default=repr)
    return hashlib.sha256(blob.encode()).hexdigest()[:24]


class SceneAssets:
    """Textures, visual shapes and collision shapes created on one PyBullet client, by key.

    Reuse one instance for every build on the same client: PyBullet frees textures, visual and
    collision shapes only when the client disconnects (or resets), so a new instance per build
    adds their memory again (about 9 MB per build of the default world). Not thread-safe.
    """

    def __init__(self, client_id: int, cache_dir: str | Path | None = None):
        if not p.isConnected(physicsClientId=client_id):
            raise ValueError(f"PyBullet client {client_id} is not connected")
        self.client_id = client_id
        self.cache_dir = Path(cache_dir) if cache_dir is not None else default_cache_dir()
        self.cache_dir.mkdir(parents=True, exist_ok=True)
        self._textures: dict[str, int] = {}
        self._visuals: dict[str, int] = {}
        self._collisions: dict[str, int] = {}
        self._bounds: dict[int, tuple[np.ndarray, np.ndarray]] = {}
        self._paths: dict[int, Path] = {}
        self._parts: dict[int, tuple[np.ndarray, np.ndarray]] = {}
        self.generated_files = 0  # files written by this instance (cache misses)

    def _file(self, key: str, suffix: str, write: Callable[[Path], object]) -> Path:
        path = self.cache_dir / f"{key}{suffix}"
        if not path.is_file():
            tmp = path.with_name(f".{path.stem}.{os.getpid()}.{id(self)}.tmp{suffix}")
            write(tmp)
            tmp.replace(path)  # atomic: concurrent builders never see half a file
            self.generated_files += 1
        return path

    def texture(
        self, kind: str, seed: int, colour: tuple[float, float, float] | None = None
    ) -> int:
        """The texture id of a generated texture (loaded once per client)."""
        params = {"tex": kind, "seed": seed, "size": TEXTURE_SIZE, "colour": colour}
        key = _key(params)
        if key not in self._textures:
            path = self._file(
                key,
                ".png",
                lambda f: write_png(make_texture(kind, seed, TEXTURE_SIZE, colour), f),
            )
            self._textures[key] = p.loadTexture(str(path), physicsClientId=self.client_id)
        return self._textures[key]

    def visual(self, params: Mapping[str, object], build: Callable[[], meshes.Mesh]) -> int:
        """The visual shape id of a generated mesh, built by ``build`` on a cache miss."""
        key = _key(params)
        if key not in self._visuals:
            path = self._file(key, ".obj", lambda f: build().write_obj(f))
            vid = p.createVisualShape(
                p.GEOM_MESH,
                fileName=str(path),
                rgbaColor=[1, 1, 1, 1],
                physicsClientId=self.client_id,
            )
            if vid < 0:
                raise RuntimeError(f"PyBullet could not load mesh {path}")
            self._visuals[key] = vid
            self._bounds[vid] = obj_bounds(path)
            self._paths[vid] = path
        return self._visuals[key]

    def visual_file(self, params: Mapping[str, object]) -> Path:
        """The cached OBJ file of a visual made by :meth:`visual` with these ``params``."""
        return self.cache_dir / f"{_key(params)}.obj"

    def image_texture(self, path: str | Path) -> int:
        """The texture id of an image file (a world's own texture; loaded once per client)."""
        key = f"image:{Path(path).resolve()}"
        if key not in self._textures:
            tid = p.loadTexture(str(path), physicsClientId=self.client_id)
            if tid < 0:
                raise RuntimeError(f"PyBullet could not load texture {path}")
            self._textures[key] = tid
        return self._textures[key]

    def shape(self, key: object, create: Callable[[], int]) -> int:
        """A collision shape made once per ``key`` by ``create`` (shared between bodies)."""
        k = f"shape:{key!r}"
        if k not in self._collisions:
            sid = create()
            if sid < 0:
                raise RuntimeError(f"PyBullet could not create collision shape {key!r}")
            self._collisions[k] = sid
        return self._collisions[k]

    def bounds(self, visual_id: int) -> tuple[np.ndarray, np.ndarray]:
        """Axis-aligned bounds ``(low (3,), high (3,))`` of a visual shape made by
        :meth:`visual`, in its own frame (for view-frustum culling)."""
        return self._bounds[visual_id]

    def parts(self, visual_id: int) -> tuple[np.ndarray, np.ndarray]:
        """Axis-aligned boxes ``(low (P, 3), high (P, 3))`` of groups of the triangles of a
        visual shape made by :meth:`visual`, in its own frame (:func:`obj_part_boxes`, cached
        on disk beside the OBJ file)."""
        if visual_id not in self._parts:
            obj = self._paths[visual_id]
            path = self._file(f"{obj.stem}.parts{PART_LEVELS}", ".npy",
                              lambda f: np.save(f, np.stack(obj_part_boxes(obj))))
            boxes = np.load(path)
            self._parts[visual_id] = (boxes[0], boxes[1])
        return self._parts[visual_id]

    def cylinder(self, radius: float, height: float, bottom: float = 0.0) -> int:
        """A collision cylinder standing on ``z = bottom`` (shared between bodies)."""
        key = f"{radius:.6f}/{height:.6f}/{bottom:.6f}"
        if key not in self._collisions:
            self._collisions[key] = p.createCollisionShape(
                p.GEOM_CYLINDER,
                radius=radius,
                height=height - bottom,
                collisionFramePosition=[0, 0, bottom + (height - bottom) / 2],
                physicsClientId=self.client_id,
            )
        return self._collisions[key]

    def plane(self) -> int:
        if "plane" not in self._collisions:
            self._collisions["plane"] = p.createCollisionShape(
                p.GEOM_PLANE, physicsClientId=self.client_id
            )
        return self._collisions["plane"]


def obj_bounds(path: Path) -> tuple[np.ndarray, np.ndarray]:
    """Axis-aligned bounds ``(low, high)`` of the vertices (``v`` lines) of an OBJ file."""
    with open(path, "rb") as f:
        rows = [line[2:] for line in f if line.startswith(b"v ")]
    if not rows:
        raise ValueError(f"{path}: no vertices")
    verts = np.loadtxt(rows, dtype=np.float64, ndmin=2)[:, :3]
    return verts.min(axis=0), verts.max(axis=0)


def obj_part_boxes(path: Path, levels: int = PART_LEVELS) -> tuple[np.ndarray, np.ndarray]:
    """Boxes ``(low (P, 3), high (P, 3))`` of up to ``2 ** levels`` groups of an OBJ file's
    triangles: the triangles are halved by their centres along the centres' longest extent,
    recursively, and each group's box holds every vertex of its triangles (so every triangle
    lies in its group's box; vertices no face uses lie in none). ``P = 0`` without faces."""
    import trimesh  # the OBJ reader of the world files' meshes (worlds.solid_parse)

    mesh = trimesh.load(str(path), force="mesh", process=False)  # polygons as fans
    verts, tris = np.asarray(mesh.vertices, float), np.asarray(mesh.faces, np.intp)
    lows: list[np.ndarray] = []
    highs: list[np.ndarray] = []

    def split(tri: np.ndarray, level: int) -> None:
        if level == 0 or len(tri) < 8:
            pts = tri.reshape(-1, 3)
            lows.append(pts.min(axis=0))
            highs.append(pts.max(axis=0))
            return
        centres = tri.mean(axis=1)
        axis = int(np.argmax(np.ptp(centres, axis=0)))
        order = np.argsort(centres[:, axis], kind="stable")
        half = len(order) // 2
        split(tri[order[:half]], level - 1)
        split(tri[order[half:]], level - 1)

    if len(tris):
        split(verts[tris], levels)
    return np.array(lows).reshape(-1, 3), np.array(highs).reshape(-1, 3)
