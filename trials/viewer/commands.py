"""MeshCat commands: the ZeroMQ frames of ``set_object``, ``set_transform``, ``set_property``
and ``delete``, and the (warning-free, lazy) import of :mod:`meshcat` they are built with."""

from __future__ import annotations

import sys
import warnings
from dataclasses import dataclass
from typing import Any

import numpy as np

#: The MeshCat path everything loomlab draws hangs under.
_ROOT = "/meshcat"


def _import_meshcat() -> Any:
    """``import meshcat`` without its pyzmq deprecation warning (it imports its server)."""
    module = sys.modules.get("meshcat")
    if module is not None:
        return module
    with warnings.catch_warnings():
        warnings.filterwarnings("ignore", category=DeprecationWarning, module="meshcat.*")
        warnings.filterwarnings("ignore", message=".*zmq.eventloop.ioloop is deprecated.*")
        import meshcat
    return meshcat


def _geometry_module() -> Any:
    _import_meshcat()
    import meshcat.geometry as g

    return g


@dataclass(frozen=True)
class Command:
    """One MeshCat command: the ZeroMQ frames ``(type, path, msgpack body)``."""

    kind: str
    path: str
    body: bytes


def _pack(lowered: dict) -> bytes:
    import umsgpack

    return umsgpack.packb(lowered)


def set_object(path: str, obj: Any) -> Command:
    """``set_object`` of a meshcat Object (or camera) at ``path``."""
    _import_meshcat()
    from meshcat.commands import SetObject
    from meshcat.path import Path as McPath

    return Command("set_object", path, _pack(SetObject(obj, path=McPath(_split(path))).lower()))


def set_transform(path: str, matrix: np.ndarray) -> Command:
    """``set_transform`` (a 4x4 homogeneous matrix) at ``path``."""
    body = {"type": "set_transform", "path": path,
            "matrix": [float(v) for v in np.asarray(matrix, float).T.flatten()]}
    return Command("set_transform", path, _pack(body))


def set_property(path: str, key: str, value: Any) -> Command:
    """``set_property`` ``key = value`` at ``path`` (e.g. ``visible``, ``position``)."""
    body = {"type": "set_property", "path": path, "property": key, "value": value}
    return Command("set_property", path, _pack(body))


def _split(path: str) -> tuple[str, ...]:
    return tuple(p for p in path.split("/") if p)


def delete(path: str) -> Command:
    """``delete`` of the subtree at ``path``."""
    return Command("delete", path, _pack({"type": "delete", "path": path}))
