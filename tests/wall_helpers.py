"""Test scaffolding: a straight corridor of two textured walls (and an optional end wall) on a
textured ground, rendered by a tiny numpy ray caster written independently of ``vision.view``,
and the exact time-to-transit of the wall point behind any pixel.

Walls are the vertical planes ``y = ±half_width`` and, when ``end_x`` is given, ``x = end_x``;
all ``height`` tall. A pixel's ray from a level camera at ``cam_offset`` (ahead, left, up) on a
vehicle at ``(x, y, θ)`` hits the nearest of them; its time-to-transit is ``a / v`` with ``a``
the hit point's distance ahead of the body origin (docs/math.md, "Time-to-transit and loom").
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from test_vision_synthetic import Intr, _sample, _texture_pyramid

INTR = Intr()


@dataclass
class WallCorridor:
    half_width: float = 0.75
    height: float = 2.5
    end_x: float | None = None
    seed: int = 3
    texel_m: float = 0.01

    def __post_init__(self) -> None:
        rng = np.random.default_rng(self.seed)
        self._tex = _texture_pyramid(rng, (512, 512), sigma=1.0)
        self._ground = _texture_pyramid(rng, (512, 512), sigma=1.5)

    def _rays(self, u: np.ndarray, v: np.ndarray, pose, intr, cam_offset):
        x, y, theta = pose
        xn = (u - intr.cx) / intr.fx
        yn = (v - intr.cy) / intr.fy
        da, dc, dh = np.ones_like(xn), -xn, -yn
        ct, st = math.cos(theta), math.sin(theta)
        dx, dy = ct * da - st * dc, st * da + ct * dc
        ox = x + ct * cam_offset[0] - st * cam_offset[1]
        oy = y + st * cam_offset[0] + ct * cam_offset[1]
        return ox, oy, cam_offset[2], dx, dy, dh

    def _hit(self, ox, oy, oz, dx, dy, dh):
        """Ray parameter of the nearest wall hit (inf where none) and its texture coordinates
        (along the wall, up)."""
        best = np.full(dx.shape, np.inf)
        tu = np.zeros(dx.shape)
        planes = [(dy, oy, w, 0) for w in (self.half_width, -self.half_width)]
        if self.end_x is not None:
            planes.append((dx, ox, self.end_x, 1))
        for d, o, at, axis in planes:
            with np.errstate(divide="ignore", invalid="ignore"):
                t = (at - o) / d
            z = oz + t * dh
            ok = (t > 1e-6) & (z >= 0) & (z <= self.height) & (t < best)
            along = (ox + t * dx) if axis == 0 else (oy + t * dy)
            best = np.where(ok, t, best)
            tu = np.where(ok, along, tu)
        return best, tu

    def render(self, pose, intr=INTR, cam_offset=(0.2, 0.0, 0.3)) -> np.ndarray:
        uu, vv = np.meshgrid(np.arange(intr.width, dtype=np.float64),
                             np.arange(intr.height, dtype=np.float64))
        ox, oy, oz, dx, dy, dh = self._rays(uu, vv, pose, intr, cam_offset)
        val = np.full(dx.shape, 0.8, np.float32)
        down = dh < -1e-9
        tg = np.where(down, -oz / np.where(down, dh, -1.0), np.inf)
        tw, tu = self._hit(ox, oy, oz, dx, dy, dh)
        ground = np.isfinite(tg) & (tg < tw)
        gx, gy = ox + tg * dx, oy + tg * dy
        lvl_g = np.clip(np.floor(np.log2(np.maximum(tg / intr.fx / 0.03 / np.maximum(
            np.abs(dh), 0.05), 1e-6)) + 1), 0, 3).astype(int)
        val[ground] = 0.25 + 0.5 * _sample(self._ground, gx[ground] / 0.03, gy[ground] / 0.03,
                                           lvl_g[ground])
        wall = np.isfinite(tw) & ~ground
        z = oz + tw * dh
        lvl = np.clip(np.floor(np.log2(np.maximum(tw * np.hypot(dx, dy) / intr.fx
                                                  / self.texel_m, 1e-6)) + 1), 0, 3).astype(int)
        val[wall] = 0.1 + 0.8 * _sample(self._tex, tu[wall] / self.texel_m,
                                        z[wall] / self.texel_m, lvl[wall])
        img = np.repeat((val * 255.0)[..., None], 3, axis=2)
        return np.clip(img, 0, 255).astype(np.uint8)

    def pixel_tau(self, points: np.ndarray, pose, speed: float, intr=INTR,
                  cam_offset=(0.2, 0.0, 0.3)) -> np.ndarray:
        """Exact time-to-transit (s) of the wall point behind each pixel ``(u, v)``; NaN
        where the ray hits no wall."""
        pts = np.asarray(points, float).reshape(-1, 2)
        ox, oy, oz, dx, dy, dh = self._rays(pts[:, 0], pts[:, 1], pose, intr, cam_offset)
        t, _ = self._hit(ox, oy, oz, dx, dy, dh)
        x, y, theta = pose
        hit = np.isfinite(t)
        t = np.where(hit, t, 0.0)
        hx, hy = ox + t * dx, oy + t * dy
        a = (hx - x) * math.cos(theta) + (hy - y) * math.sin(theta)
        return np.where(hit, a / speed, np.nan)
