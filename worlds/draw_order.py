"""Mesh order and hidden triangles, for TinyRenderer's sake: the same images, drawn faster.

TinyRenderer (docs/worlds.md, "Scenes") draws a mesh's triangles in order and tests depth
before it shades, and it transforms every triangle of a visible shape. Two things therefore
speed it up without changing a pixel: storing the parts of a mesh that hide others first
(:func:`nearest_first`), and leaving out triangles no camera can see because they lie inside a
closed part (:func:`enclosed_faces`). Both work on plain arrays; :mod:`worlds.meshes` applies
them to trees and bushes.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np
from numpy.typing import ArrayLike, NDArray


def nearest_first(centroids: Sequence[ArrayLike], viewer: tuple[float, float]) -> list[int]:
    """Indices of ``centroids`` (3-D points) by their horizontal distance from the ground point
    ``viewer`` ``(x, y)``, nearest first (stable)."""
    at = np.asarray(viewer, float)
    dist = [float(np.hypot(*(np.asarray(c, float)[:2] - at))) for c in centroids]
    return sorted(range(len(dist)), key=dist.__getitem__)


def inscribed_radius(centre: ArrayLike, vertices: NDArray[np.floating], faces: NDArray[np.integer],
                     squash: float) -> float:
    """A radius ``r`` such that the ellipsoid ``|(p - centre) / (1, 1, squash)| < r`` holds no
    point of the closed mesh ``(vertices, faces)``: the least distance from the centre to a
    face's plane, in the frame where the squashed mesh is round (every surface point lies on a
    face, no nearer to the centre than that face's plane)."""
    q = (np.asarray(vertices, float) - np.asarray(centre, float)) / np.array([1.0, 1.0, squash])
    a, b, c = (q[faces[:, i]] for i in range(3))
    n = np.cross(b - a, c - a)
    dist = np.abs(np.einsum("ij,ij->i", n, a)) / np.linalg.norm(n, axis=1)
    return float(dist.min())


def enclosed_faces(vertices: NDArray[np.floating], faces: NDArray[np.integer],
                   solids: Sequence[tuple[ArrayLike, NDArray[np.floating], NDArray[np.integer],
                                          float]]) -> NDArray[np.bool_]:
    """Which of the triangles ``faces`` lie wholly inside one of ``solids``, each a closed mesh
    ``(centre, vertices, faces, squash)`` star-shaped about its centre: all three vertices
    inside its inscribed ellipsoid (:func:`inscribed_radius`, less 0.1 %). No camera outside
    the solids can see those triangles, as the solid's surface hides them."""
    v = np.asarray(vertices, float)
    inside = np.zeros(len(faces), bool)
    for centre, s_vertices, s_faces, squash in solids:
        r = 0.999 * inscribed_radius(centre, s_vertices, s_faces, squash)
        q = (v - np.asarray(centre, float)) / np.array([1.0, 1.0, squash])
        inside |= (np.linalg.norm(q, axis=1) < r)[faces].all(axis=1)
    return inside
