"""MeshCat scene elements built on :mod:`meshcat.geometry` (meshes, lines, text labels, the
unit ray) and the transforms that place them."""

from __future__ import annotations

import math
from collections.abc import Sequence
from typing import Any

import numpy as np

from trials.viewer.commands import _geometry_module


def _rgb_int(rgb: Sequence[float]) -> int:
    r, g, b = (int(round(255 * min(max(float(c), 0.0), 1.0))) for c in rgb[:3])
    return (r << 16) | (g << 8) | b


def _tint(rgb: Sequence[float], amount: float = 0.5) -> tuple[float, float, float]:
    """``rgb`` blended toward white by ``amount``."""
    return tuple(float(c) + amount * (1.0 - float(c)) for c in rgb[:3])  # type: ignore[return-value]


def _buffer_mesh(vertices: np.ndarray, normals: np.ndarray | None, faces: np.ndarray) -> Any:
    """A MeshCat BufferGeometry with positions, optional normals and triangle indices."""
    g = _geometry_module()

    class _BufferMesh(g.Geometry):
        def lower(self, object_data: dict) -> dict:
            attrs = {"position": g.pack_numpy_array(np.asarray(vertices, np.float32).T)}
            if normals is not None:
                attrs["normal"] = g.pack_numpy_array(np.asarray(normals, np.float32).T)
            return {"uuid": self.uuid, "type": "BufferGeometry",
                    "data": {"attributes": attrs,
                             "index": g.pack_numpy_array(np.asarray(faces, np.uint32).T)}}

    return _BufferMesh()


def _solid(vertices: np.ndarray, normals: np.ndarray | None, faces: np.ndarray,
           rgb: Sequence[float]) -> Any:
    g = _geometry_module()
    material = g.MeshLambertMaterial(color=_rgb_int(rgb))
    return g.Mesh(_buffer_mesh(vertices, normals, faces), material)


def _lines(points: np.ndarray, colours: np.ndarray | Sequence[float], *, segments: bool) -> Any:
    """A line strip (``segments=False``) or pairs of points (``True``); one colour or one per
    point."""
    g = _geometry_module()
    pts = np.asarray(points, np.float32).reshape(-1, 3)
    col = np.asarray(colours, np.float32)
    if col.ndim == 1:
        col = np.broadcast_to(col[:3], pts.shape)
    geom = g.PointsGeometry(pts.T.copy(), np.ascontiguousarray(col.T, np.float32))
    mat = g.LineBasicMaterial(vertexColors=True)
    return (g.LineSegments if segments else g.Line)(geom, mat)


def _text_sprite(text: str, *, size_m: float) -> Any:
    """A text label that always faces the viewer (a three.js Sprite with MeshCat's ``_text``
    canvas texture, 256x256 px, the text centred), ``size_m`` wide."""
    g = _geometry_module()
    texture = g.GenericTexture({"type": "_text", "text": text, "font_size": 44,
                                "font_face": "sans-serif"})
    material = g.GenericMaterial(map=texture, transparent=True, depthTest=False)
    material._type = "SpriteMaterial"

    class _Sprite(g.Object):
        _type = "Sprite"

        def lower(self) -> dict:
            data = {"metadata": {"version": 4.5, "type": "Object"}, "geometries": [],
                    "materials": [], "textures": [], "images": [],
                    "object": {"uuid": self.uuid, "type": "Sprite",
                               "material": self.material.uuid, "renderOrder": 10,
                               "matrix": [size_m, 0, 0, 0, 0, size_m, 0, 0, 0, 0, 1, 0,
                                          0, 0, 0, 1]}}
            self.material.lower_in_object(data)
            return data

    return _Sprite(g.Box([0, 0, 0]), material)


def _unit_ray() -> Any:
    """A white segment from the origin to (1, 0, 0) (coloured by its material's colour)."""
    return _lines(np.array([[0.0, 0.0, 0.0], [1.0, 0.0, 0.0]]), (1.0, 1.0, 1.0), segments=True)


def _ray_yaw_length(a: np.ndarray, b: np.ndarray) -> tuple[float, float]:
    """Yaw and horizontal length (at least 1e-6) of the ray from ``a`` to ``b``."""
    d = np.asarray(b, float) - np.asarray(a, float)
    return math.atan2(d[1], d[0]), max(math.hypot(d[0], d[1]), 1e-6)


def _ray_matrix(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """The transform that lays :func:`_unit_ray` from ``a`` to ``b`` (at ``a``'s height)."""
    yaw, length = _ray_yaw_length(a, b)
    m = _translation(float(a[0]), float(a[1]), float(a[2]), yaw)
    m[:3, 0] *= length
    return m


def _translation(x: float, y: float, z: float = 0.0, yaw: float = 0.0) -> np.ndarray:
    c, s = math.cos(yaw), math.sin(yaw)
    return np.array([[c, -s, 0, x], [s, c, 0, y], [0, 0, 1, z], [0, 0, 0, 1]], float)


def _yaw_quaternion(yaw: float) -> list[float]:
    """The rotation by ``yaw`` about z as a three.js quaternion ``[x, y, z, w]``."""
    return [0.0, 0.0, math.sin(yaw / 2), math.cos(yaw / 2)]
