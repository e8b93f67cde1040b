"""View-frustum culling of static scenery before a camera renders.

TinyRenderer transforms and rasterises every visual shape of a client for every image, whether
the camera can see it or not. A :class:`FrustumCuller` knows a bounding sphere for each static
visual shape (a body's base or one of its links), and its axis-aligned bounding box when it
has one, and, before each render, hides the shapes whose sphere or box lies wholly outside the
camera's view volume: behind the near plane, beyond the far plane, or outside one of the four
side planes through the image border (the box is tighter for tall trees: about 15 % fewer
triangles transformed in a corridor frame). PyBullet draws
nothing of a shape whose colour has alpha 0, so hiding is ``changeVisualShape(rgbaColor=...)``
with alpha 0 and showing restores the shape's own colour. Only shapes whose state changes are
touched, so a camera moving smoothly pays a few calls per frame.

Culling changes no pixel: a shape is hidden only when no point of it can project inside the
image (the sphere and box tests are conservative, with a margin of ``margin_m``). Shapes left hidden
stay hidden for other renders on the same client until the next :meth:`FrustumCuller.apply`
or :meth:`FrustumCuller.show_all`.

Conventions: the camera pose is its world position ``p_wc`` and the world-from-camera rotation
``r_wc`` whose columns are the OpenCV camera axes (``X`` image right, ``Y`` image down, ``Z``
along the optical axis), as :meth:`robots.camera_model.CameraMount.camera_pose` returns them.
"""

from __future__ import annotations

import logging
import math
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
import pybullet as pb
from numpy.typing import ArrayLike, NDArray

from robots.camera_model import CameraIntrinsics
from robots.ground_render import GroundPlane, GroundRenderer

log = logging.getLogger(__name__)


@dataclass(frozen=True)
class BoundingSphere:
    """A sphere holding every vertex of one visual shape (world frame, static body).

    Attributes:
        body: PyBullet body id.
        link: link index (``-1`` for the base).
        center: world position (3,) of the sphere's centre, m.
        radius: m, > 0.
        half_extents: half the sides of the shape's axis-aligned box (world frame) centred on
            ``center``, m, or None when only the sphere is known.
        parts: boxes (world frame) of groups of the shape's triangles that together hold
            every triangle, each as ``(cx, cy, cz, hx, hy, hz)`` (centre and half sides), m;
            empty when unknown. A shape none of whose parts can show is hidden even when its
            own box reaches into view (a tree's crown beside the image, its trunk below).
    """

    body: int
    link: int
    center: tuple[float, float, float]
    radius: float
    half_extents: tuple[float, float, float] | None = None
    parts: tuple[tuple[float, float, float, float, float, float], ...] = ()

    @classmethod
    def of_box(cls, body: int, link: int, low: ArrayLike, high: ArrayLike,
               offset: ArrayLike = (0.0, 0.0, 0.0),
               parts: tuple[ArrayLike, ArrayLike] | None = None) -> BoundingSphere:
        """The sphere around an axis-aligned box ``[low, high]`` moved by ``offset``, with
        that box, and the boxes ``parts = (lows (P, 3), highs (P, 3))`` moved likewise."""
        lo, hi = np.asarray(low, float), np.asarray(high, float)
        off = np.asarray(offset, float)
        c = (lo + hi) / 2.0 + off
        h = (hi - lo) / 2.0
        boxes: tuple[tuple[float, float, float, float, float, float], ...] = ()
        if parts is not None:
            p_lo = np.asarray(parts[0], float).reshape(-1, 3)
            p_hi = np.asarray(parts[1], float).reshape(-1, 3)
            rows = np.hstack(((p_lo + p_hi) / 2.0 + off, (p_hi - p_lo) / 2.0))
            boxes = tuple((float(a), float(b), float(c_), float(d), float(e), float(f))
                          for a, b, c_, d, e, f in rows)
        return cls(body, link, (float(c[0]), float(c[1]), float(c[2])),
                   float(np.linalg.norm(hi - lo)) / 2.0,
                   (float(h[0]), float(h[1]), float(h[2])), boxes)


class FrustumCuller:
    """Hides, before each render, the static visual shapes a camera cannot see.

    Args:
        client_id: the PyBullet client the shapes live in.
        spheres: one bounding sphere per visual shape to cull (static bodies only: the sphere
            is not updated when a body moves).
        margin_m: added to every radius (m), so rounding never hides a visible shape.
        ground: the scene's textured ground (:class:`robots.ground_render.GroundPlane`), when
            its tiles are among ``spheres``: cameras that may draw it in numpy ask
            :meth:`apply` to hide its tiles and draw it with :attr:`ground_renderer`.
    """

    def __init__(self, client_id: int, spheres: Sequence[BoundingSphere],
                 margin_m: float = 0.05, ground: GroundPlane | None = None) -> None:
        self.client_id = client_id
        self.spheres = tuple(spheres)
        self.ground = ground
        self._ground_renderer: GroundRenderer | None = None
        n = len(self.spheres)
        self._centers = np.array([s.center for s in self.spheres], float).reshape(n, 3)
        self._radii = np.array([s.radius for s in self.spheres], float) + float(margin_m)
        # Half extents of the boxes with the margin; a shape without a box gets one so large
        # that only its sphere decides.
        self._half = np.array([s.half_extents if s.half_extents is not None else (1e9,) * 3
                               for s in self.spheres], float).reshape(n, 3) + float(margin_m)
        # The parts' boxes (with the margin) and the shape each belongs to.
        self._part_of = np.array([i for i, s in enumerate(self.spheres) for _ in s.parts],
                                 np.intp)
        boxes = np.array([b for s in self.spheres for b in s.parts], float).reshape(-1, 6)
        self._part_centers = boxes[:, :3]
        self._part_radii = np.linalg.norm(boxes[:, 3:], axis=1) + float(margin_m)
        self._part_half = boxes[:, 3:] + float(margin_m)
        self._has_parts = np.zeros(n, bool)
        self._has_parts[self._part_of] = True
        self._colours: list[tuple[float, ...]] = []
        for s in self.spheres:
            rows = [r for r in pb.getVisualShapeData(s.body, physicsClientId=client_id)
                    if r[1] == s.link]
            if not rows:
                raise ValueError(f"body {s.body} link {s.link} has no visual shape to cull")
            self._colours.append(tuple(float(c) for c in rows[0][7]))
        self._visible = np.ones(n, bool)
        tiles = set(ground.tiles) if ground is not None else set()
        self._ground_shapes = np.array([s.body in tiles and s.link == -1 for s in self.spheres],
                                       bool).reshape(n)
        if ground is not None and int(self._ground_shapes.sum()) != len(tiles):
            raise ValueError("FrustumCuller: every tile of the ground needs a bounding sphere")
        self.hidden_last = 0  # shapes hidden for the last render
        self._plane_cache: dict[tuple[CameraIntrinsics, float, float], tuple[
            list[NDArray[np.float64]], NDArray[np.float64], NDArray[np.float64]]] = {}

    def __len__(self) -> int:
        return len(self.spheres)

    def visible(self, p_wc: ArrayLike, r_wc: ArrayLike, intrinsics: CameraIntrinsics,
                near: float, far: float) -> NDArray[np.bool_]:
        """Which shapes may show in the image of a camera at ``(p_wc, r_wc)`` (no side
        effects)."""
        p, rot = np.asarray(p_wc, float), np.asarray(r_wc, float)
        planes = self._planes(intrinsics, near, far)
        keep = self._inside(self._centers - p, self._radii, self._half, rot, near, far, planes)
        if self._part_of.size:  # a shape with parts shows only where one of them may
            sel = np.flatnonzero(keep[self._part_of])
            if sel.size:
                seen = self._inside(self._part_centers[sel] - p, self._part_radii[sel],
                                    self._part_half[sel], rot, near, far, planes)
                shown = ~self._has_parts
                shown[self._part_of[sel[seen]]] = True
                keep &= shown
        return keep

    @staticmethod
    def _inside(rel: NDArray[np.float64], r: NDArray[np.float64], half: NDArray[np.float64],
                rot: NDArray[np.float64], near: float, far: float,
                planes: tuple[list[NDArray[np.float64]], NDArray[np.float64],
                              NDArray[np.float64]]) -> NDArray[np.bool_]:
        """Which spheres (centres ``rel`` from the camera, world frame; radii ``r``) and
        boxes (half sides ``half``) reach into the view volume of a camera turned by
        ``rot``."""
        c = rel @ rot
        z = c[:, 2]
        keep = (z + r >= near) & (z - r <= far)
        side, normals, offsets = planes
        for n_c in side:
            keep &= c @ n_c >= -r  # the sphere
        # The boxes: a box is outside when its corner farthest along a plane's normal is.
        n_w = rot @ normals  # (3, planes): normals, world frame
        reach = rel @ n_w + half @ np.abs(n_w)
        keep &= np.all(reach + offsets >= 0.0, axis=1)
        return keep

    def _planes(self, k: CameraIntrinsics, near: float, far: float
                ) -> tuple[list[NDArray[np.float64]], NDArray[np.float64], NDArray[np.float64]]:
        """The view volume's planes in the camera frame (made once per camera model), each as
        (normal, offset) with the inside where normal . X + offset >= 0: near, far, and the side
        planes through the camera centre and the outer pixel edges, X = a Z (a on the left, b
        on the right), Y likewise. Returns the side planes' unit normals, every normal as the
        columns of a (3, planes) array, and the offsets."""
        key = (k, float(near), float(far))
        got = self._plane_cache.get(key)
        if got is None:
            planes = [((0.0, 0.0, 1.0), -near), ((0.0, 0.0, -1.0), far)]
            side = []
            for axis, lo_px, hi_px, f, cc in ((0, -0.5, k.width - 0.5, k.fx, k.cx),
                                              (1, -0.5, k.height - 0.5, k.fy, k.cy)):
                a, b = (lo_px - cc) / f, (hi_px - cc) / f
                for sign, slope in ((1.0, a), (-1.0, b)):
                    normal = [0.0, 0.0, -sign * slope]
                    normal[axis] = sign
                    n_c = np.asarray(normal) / math.hypot(1.0, slope)
                    side.append(n_c)
                    planes.append((tuple(n_c), 0.0))
            got = (side, np.array([n for n, _ in planes]).T, np.array([o for _, o in planes]))
            self._plane_cache[key] = got
        return got

    @property
    def ground_renderer(self) -> GroundRenderer | None:
        """The :class:`~robots.ground_render.GroundRenderer` of :attr:`ground` (made on first
        use, shared by the cameras of this client), or None without a ground."""
        if self._ground_renderer is None and self.ground is not None:
            self._ground_renderer = GroundRenderer(self.ground)
        return self._ground_renderer

    def apply(self, p_wc: ArrayLike, r_wc: ArrayLike, intrinsics: CameraIntrinsics,
              near: float, far: float, *, hide_ground: bool = False) -> int:
        """Show what the camera may see and hide the rest; returns how many are hidden.

        With ``hide_ground`` the ground's tiles are hidden wherever they are (the camera
        draws the ground itself, :attr:`ground_renderer`).
        """
        want = self.visible(p_wc, r_wc, intrinsics, near, far)
        if hide_ground:
            want &= ~self._ground_shapes
        self._set(want)
        self.hidden_last = int((~want).sum())
        return self.hidden_last

    def show_all(self) -> None:
        """Make every shape visible again (before rendering from anywhere else)."""
        self._set(np.ones(len(self.spheres), bool))

    def _set(self, want: NDArray[np.bool_]) -> None:
        for i in np.nonzero(want != self._visible)[0]:
            s = self.spheres[i]
            rgba = self._colours[i] if want[i] else (*self._colours[i][:3], 0.0)
            pb.changeVisualShape(s.body, s.link, rgbaColor=list(rgba),
                                 physicsClientId=self.client_id)
        self._visible = want.copy()
