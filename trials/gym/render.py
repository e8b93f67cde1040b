"""The top-down map of ``render_view="map"``: the world's bounds, obstacles, wooded regions,
goal line and the vehicles' paths, drawn with OpenCV into an RGB ``uint8`` array (``x`` to the
right, ``y`` up, as in docs/math.md)."""

from __future__ import annotations

from collections.abc import Sequence

import cv2
import numpy as np

from worlds.geometry import WorldGeometry
from worlds.types import World

MAP_WIDTH_PX = 480
PATH_COLOURS = ((220, 40, 40), (40, 90, 220), (40, 160, 60))  # RGB: subject first


def draw_map(world: World, paths: Sequence[Sequence[tuple[float, float, float]]],
             width_px: int = MAP_WIDTH_PX) -> np.ndarray:
    """The map with each path (true ``(x, y, θ)`` per tick) and its current heading."""
    b = world.bounds
    px_per_m = width_px / (b.x_max - b.x_min)
    height_px = max(16, int(round((b.y_max - b.y_min) * px_per_m)))
    img = np.full((height_px, width_px, 3), 245, np.uint8)

    def px(xy: np.ndarray) -> np.ndarray:
        xy = np.atleast_2d(np.asarray(xy, float))
        return np.stack([(xy[:, 0] - b.x_min) * px_per_m,
                         (b.y_max - xy[:, 1]) * px_per_m], axis=1).round().astype(np.int32)

    geometry = WorldGeometry(world)
    for polygon, edge in zip(geometry.woods_polygons, geometry.wood_edges, strict=True):
        cv2.fillPoly(img, [px(polygon)], (200, 225, 195))
        cv2.polylines(img, [px(edge)], False, (60, 110, 50), 2)
    for centre, radius in zip(geometry.centres, geometry.radii, strict=True):
        c = px(centre)[0]
        cv2.circle(img, (int(c[0]), int(c[1])), max(2, int(radius * px_per_m)), (90, 70, 50), -1)
    for fp in geometry.solid_footprints:  # walls, boxes, cylinders, spheres, meshes
        cv2.fillPoly(img, [px(poly) for poly in fp.polygons], (90, 90, 102))
    g = px(np.asarray(world.goal.line, float))
    cv2.line(img, tuple(map(int, g[0])), tuple(map(int, g[1])), (200, 160, 0), 2)
    for k, path in enumerate(paths):
        if not len(path):
            continue
        colour = PATH_COLOURS[k % len(PATH_COLOURS)]
        p = np.asarray(path, float)
        cv2.polylines(img, [px(p[:, :2])], False, colour, 2)
        x, y, th = p[-1]
        tip = px([x + 0.6 * np.cos(th), y + 0.6 * np.sin(th)])[0]
        at = px([x, y])[0]
        cv2.arrowedLine(img, (int(at[0]), int(at[1])), (int(tip[0]), int(tip[1])), colour, 2)
    return img
