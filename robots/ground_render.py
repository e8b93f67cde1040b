"""The ground drawn in numpy instead of by TinyRenderer: a flat textured plane, ray by ray.

TinyRenderer is fill-bound (docs/benchmarks.md): it shades every fragment it rasterises, and
the ground is half of a corridor frame. The ground is the plane ``z = 0`` with one repeating
texture, so each of its pixels has a closed form: the ray through the pixel meets the plane at
``t = h / -d_z``, the texel there is a lookup, and the lighting is one factor for the whole
plane. :class:`GroundRenderer` draws that into a frame TinyRenderer rendered with the ground's
tiles hidden, where no nearer object fragment is (depth test against TinyRenderer's own depth
buffer), and writes the plane's depth and body id into the depth and segmentation buffers.

What it reproduces of TinyRenderer (PyBullet's ``TinyRendererVisualShapeConverter``, ``our_gl``
``triangle`` and the ``Shader::fragment`` of ``TinyRenderer.cpp``):

- *Sampling*: pixel ``(col, row)`` is shaded at the window point ``(col, H - 1 - row)`` exactly
  (integer positions, the image flipped once at the end) with perspective-correct barycentric
  weights, so its uv is that of the true ray/plane intersection.
- *Texel*: nearest, ``int(frac(u) * S)`` by ``int(frac(v) * S)`` with the texture rows flipped
  at load (``v = 0`` is the image file's last row).
- *Colour*: ``int(ambient * c + (diffuse_k * n.L + specular_k * (r.L_z)^2) * c)`` per channel
  in float32, with the defaults PyBullet uses when no light is set: direction
  ``(-50, 30, 100)`` normalised, ambient 0.6, diffuse 0.35, specular 0.05 with exponent 2
  (there is no specular map), light colour 1, no shadow (the shadow buffer holds -1e30). On a
  flat plane with normal ``+z`` every term is a constant, so it is a 256-entry table per
  channel, times the shape's ``rgbaColor`` as the shader applies it (truncating to a byte).
- *Clipping*: only depths in ``[near, far]``, only inside the tiles' rectangle, only from above
  (TinyRenderer culls back faces).
- *Depth*: the buffer value ``f (z - n) / ((f - n) z)`` of eye depth ``z`` that PyBullet returns;
  the ground wins where it is nearer than the object fragment already there.

It differs from TinyRenderer only where single-precision rounding moves a sample across a texel
edge or a depth tie at an object's foot (tests/test_ground_render.py measures it).

:class:`GroundPlane` describes the ground (built by :func:`worlds.scene.build_scene`); a
:class:`robots.culling.FrustumCuller` carries it to the cameras of its client, which use it
when they render with TinyRenderer and without shadows (:class:`robots.camera.Camera`).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np
from numpy.typing import NDArray

#: PyBullet's default light when none is set (``z`` up): direction (normalised), colour, and
#: the ambient, diffuse and specular coefficients; the specular exponent without a specular map.
LIGHT_DIRECTION = (-50.0, 30.0, 100.0)
LIGHT_COLOUR = (1.0, 1.0, 1.0)
AMBIENT, DIFFUSE, SPECULAR, SPECULAR_EXPONENT = 0.6, 0.35, 0.05, 2.0


@dataclass(frozen=True, eq=False)
class GroundPlane:
    """The standard ground of a scene: the textured plane ``z = 0`` drawn by visual tiles.

    Attributes:
        texture: ``(S, S, 3)`` uint8 RGB, rows as in the image file PyBullet loaded.
        tile_m: metres per texture repeat (texture coordinates are world ``(x, y) / tile_m``).
        x_edges, y_edges: the tiles' grid lines (m), increasing; the ground covers
            ``[x_edges[0], x_edges[-1]] x [y_edges[0], y_edges[-1]]``.
        tile_ids: ``(len(x_edges) - 1, len(y_edges) - 1)`` body id of each tile (what
            TinyRenderer writes into the segmentation mask for a ground pixel).
        rgba: the tiles' ``rgbaColor`` (the shader multiplies the texel by it).
    """

    texture: NDArray[np.uint8]
    tile_m: float
    x_edges: tuple[float, ...]
    y_edges: tuple[float, ...]
    tile_ids: NDArray[np.int32]
    rgba: tuple[float, float, float, float] = (1.0, 1.0, 1.0, 1.0)
    tiles: tuple[int, ...] = field(init=False)

    def __post_init__(self) -> None:
        tex = np.asarray(self.texture)
        if tex.ndim != 3 or tex.shape[2] != 3 or tex.dtype != np.uint8:
            raise ValueError(f"GroundPlane.texture: must be (S, S, 3) uint8, got {tex.shape} "
                             f"{tex.dtype}")
        ids = np.asarray(self.tile_ids, np.int32)
        if ids.shape != (len(self.x_edges) - 1, len(self.y_edges) - 1):
            raise ValueError(f"GroundPlane.tile_ids: shape {ids.shape} does not match the "
                             f"{len(self.x_edges)} x {len(self.y_edges)} grid lines")
        if not self.tile_m > 0:
            raise ValueError(f"GroundPlane.tile_m: must be > 0, got {self.tile_m}")
        object.__setattr__(self, "tile_ids", ids)
        object.__setattr__(self, "tiles", tuple(int(b) for b in ids.ravel()))


def lit_texture(texture: NDArray[np.uint8], rgba: tuple[float, ...] = (1.0, 1.0, 1.0, 1.0),
                ) -> NDArray[np.uint8]:
    """The texture as TinyRenderer shades it on an upward-facing plane (see the module
    docstring), ``(S, S, 3)`` uint8 in the file's row order."""
    f32 = np.float32
    light = np.asarray(LIGHT_DIRECTION, np.float64)
    light = (light / np.linalg.norm(light)).astype(f32)
    normal = np.array([0.0, 0.0, 1.0], f32)
    diffuse = max(f32(0.0), f32(normal @ light))
    reflect = normal * (f32(2.0) * f32(normal @ light)) - light
    reflect = reflect / f32(np.sqrt(f32(reflect @ reflect)))
    specular = f32(max(f32(0.0), f32(reflect[2])) ** f32(SPECULAR_EXPONENT))
    gain = f32(1.0) * (f32(DIFFUSE) * diffuse + f32(SPECULAR) * specular)  # shadow = 1
    lut = np.empty((3, 256), np.uint8)
    for ch in range(3):
        c = np.floor(np.arange(256, dtype=f32) * f32(rgba[ch])).astype(f32)  # byte *= float
        value = f32(AMBIENT) * c + gain * c * f32(LIGHT_COLOUR[ch])
        lut[ch] = np.minimum(value.astype(np.int32), 255)
    tex = np.asarray(texture, np.uint8)
    return np.stack([lut[ch][tex[:, :, ch]] for ch in range(3)], axis=-1)


class GroundRenderer:
    """Draws a :class:`GroundPlane` into TinyRenderer's buffers (one per plane; any camera).

    Ray directions are cached per projection matrix and image size.
    """

    def __init__(self, plane: GroundPlane) -> None:
        self.plane = plane
        lit = lit_texture(plane.texture, plane.rgba)
        s = lit.shape[0]
        if lit.shape[1] != s:
            raise ValueError(f"GroundPlane.texture: must be square, got {lit.shape[:2]}")
        self._size = s
        # Texel (tx, ty) of TinyRenderer's flipped copy is file row S - 1 - ty: one packed
        # RGBA word per texel, indexed ty * S + tx.
        rgba = np.empty((s, s, 4), np.uint8)
        rgba[:, :, :3] = lit[::-1]
        rgba[:, :, 3] = 255
        self._texels = rgba.reshape(-1).view(np.uint32)
        self._scale = s / float(plane.tile_m)  # texels per metre
        self._rays: dict[tuple[int, int, tuple[float, ...]], tuple[NDArray, NDArray]] = {}

    def _eye_rays(self, width: int, height: int, proj: tuple[float, ...]
                  ) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
        """Per column ``a`` and per row ``b`` of the eye-frame ray ``(a, b, -1)`` through each
        pixel's sampling point (OpenGL eye frame, unit depth)."""
        key = (width, height, proj)
        if key not in self._rays:
            p = np.asarray(proj, np.float32).astype(np.float64).reshape(4, 4, order="F")
            x = np.arange(width, dtype=np.float64)
            y = (height - 1) - np.arange(height, dtype=np.float64)  # window y of each row
            ndc_x = (x - width / 2.0) / (width / 2.0)
            ndc_y = (y - height / 2.0) / (height / 2.0)
            # ndc = P00 * (X / -Z) - P02 (likewise y), with (X, Y, Z) in the eye frame.
            self._rays[key] = ((ndc_x + p[0, 2]) / p[0, 0], (ndc_y + p[1, 2]) / p[1, 1])
        return self._rays[key]

    def draw(self, rgba: NDArray[np.uint8], depth: NDArray[np.float32],
             seg: NDArray[np.int32] | None, view: tuple[float, ...] | list[float],
             proj: tuple[float, ...] | list[float], near: float, far: float) -> int:
        """Draw the ground into ``rgba`` (H, W, 4) and ``depth`` (H, W, buffer values in
        [0, 1]) in place, and its tile ids into ``seg`` when given; returns the pixels drawn.

        ``view`` and ``proj`` are the 16 column-major floats given to ``getCameraImage``
        (rounded to float32 as TinyRenderer holds them); ``near`` and ``far`` its clip planes.
        All three arrays must be C-contiguous and writable.
        """
        h, w = depth.shape
        a, b = self._eye_rays(w, h, tuple(proj))
        v = np.asarray(view, np.float32).astype(np.float64).reshape(4, 4, order="F")
        rot, trans = v[:3, :3], v[:3, 3]
        eye = -rot.T @ trans  # camera centre in the world
        cz = float(eye[2])
        if not cz > 0.0:
            return 0  # at or below the plane: TinyRenderer culls its back faces
        # World direction of the ray (a, b, -1) of column j and row i, rot.T @ (a, b, -1), is
        # d_col[:, j] + d_row[:, i]: every per-pixel quantity below is one broadcast sum.
        d_col = np.outer(rot[0], a)  # (3, W)
        d_row = np.outer(rot[1], b) - rot[2][:, None]  # (3, H)
        # The rows holding a downward ray (d_z < 0); d_z is monotone along a column.
        rows = np.flatnonzero(d_row[2] + min(d_col[2, 0], d_col[2, -1], 0.0) < 0.0)
        if rows.size == 0:
            return 0
        r0, r1 = int(rows[0]), int(rows[-1]) + 1
        n, f = float(near), float(far)
        # Depth-buffer value f/(f-n) (1 - n/z) of eye depth z = cz / -d_z: linear in d_z.
        k0, k1 = f / (f - n), f * n / ((f - n) * cz)
        gbuf = (k0 + k1 * d_row[2, r0:r1])[:, None] + (k1 * d_col[2])[None, :]
        # Not nearer than the near plane (gbuf >= 0), not beyond the far plane nor above the
        # horizon (gbuf > 1 there), nearer than what TinyRenderer drew (its background is 1).
        mask = gbuf >= 0.0
        mask &= gbuf < depth[r0:r1]
        # Ground point in texel units (x s, y s), shifted by whole textures so that every
        # point of the ground is positive (truncation is then the floor).
        s, size, p = self._scale, self._size, self.plane
        lo_x, hi_x = p.x_edges[0] * s, p.x_edges[-1] * s
        lo_y, hi_y = p.y_edges[0] * s, p.y_edges[-1] * s
        off_x = size * (1.0 - math.floor(lo_x / size))
        off_y = size * (1.0 - math.floor(lo_y / size))
        with np.errstate(divide="ignore", invalid="ignore", over="ignore"):
            t = np.divide(-cz, d_row[2, r0:r1, None] + d_col[2][None, :])  # eye depth
            gx = (s * d_row[0, r0:r1])[:, None] + (s * d_col[0])[None, :]
            gx *= t
            gx += s * eye[0] + off_x
            gy = (s * d_row[1, r0:r1])[:, None] + (s * d_col[1])[None, :]
            gy *= t
            gy += s * eye[1] + off_y
            mask &= gx >= lo_x + off_x  # inside the tiles' rectangle
            mask &= gx <= hi_x + off_x
            mask &= gy >= lo_y + off_y
            mask &= gy <= hi_y + off_y
        drawn = int(np.count_nonzero(mask))
        if drawn == 0:
            return 0
        # Nearly every pixel of the block is ground (99 % in a corridor), so the texel index
        # is computed for all of them and only the masked ones are written (no gathering and
        # scattering by index). An index is in range whatever its point, even a masked-off
        # nan or infinite one (undefined as an integer, but bounded by the modulo).
        with np.errstate(invalid="ignore"):
            tx = gx.astype(np.int32)
            texel = gy.astype(np.int32)
        if size & (size - 1) == 0:  # a power of two: the same values by bit operations
            tx &= size - 1
            texel &= size - 1
            texel <<= size.bit_length() - 1
        else:
            tx %= size
            texel %= size
            texel *= size
        texel += tx  # ty * S + tx
        block = rgba[r0:r1].reshape(-1, 4).view(np.uint32).reshape(r1 - r0, w)
        np.copyto(block, np.take(self._texels, texel), where=mask)
        np.copyto(depth[r0:r1], gbuf, casting="same_kind", where=mask)
        if seg is not None:
            sel = np.flatnonzero(mask)
            px, py = gx.reshape(-1)[sel], gy.reshape(-1)[sel]
            ix = np.searchsorted(np.asarray(p.x_edges) * s + off_x, px, side="right") - 1
            iy = np.searchsorted(np.asarray(p.y_edges) * s + off_y, py, side="right") - 1
            np.clip(ix, 0, p.tile_ids.shape[0] - 1, out=ix)
            np.clip(iy, 0, p.tile_ids.shape[1] - 1, out=iy)
            seg[r0:r1].reshape(-1)[sel] = p.tile_ids[ix, iy]
        return drawn
