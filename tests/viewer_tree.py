"""Reading back what a :class:`trials.viewer.recorder.SceneRecorder` holds, as a browser's scene
tree would: a node by its ``/meshcat/...`` path, its properties, object and transform. Shared by
the viewer tests."""

from __future__ import annotations

from typing import Any

import numpy as np
import umsgpack

from trials.viewer.recorder import SceneRecorder, _tree_module


def node(rec: SceneRecorder, path: str) -> Any:
    """The scene-tree node at ``path`` (meshcat's own ``find_node``)."""
    return _tree_module().find_node(rec.tree, [p for p in path.split("/") if p])


def property_list(rec: SceneRecorder, path: str) -> list[dict]:
    """Every ``set_property`` the node received, in order."""
    return [umsgpack.unpackb(b) for b in node(rec, path).properties]


def properties(rec: SceneRecorder, path: str) -> dict:
    """The node's properties, each at the last value it was set to."""
    return {p["property"]: p["value"] for p in property_list(rec, path)}


def scene_object(rec: SceneRecorder, path: str) -> dict:
    """The three.js object set at ``path``."""
    return umsgpack.unpackb(node(rec, path).object)["object"]


def matrix(rec: SceneRecorder, path: str) -> np.ndarray:
    """The node's 4x4 transform (meshcat stores it column-major)."""
    return np.array(umsgpack.unpackb(node(rec, path).transform)["matrix"]).reshape(4, 4).T
