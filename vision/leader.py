"""Leader percept: the leader found by its colour, its range from apparent size, and its
relative heading ``α`` from its image motion and the follower's odometry.

Detection uses only the image (a real camera has no segmentation mask): pixels whose HSV colour
lies in the leader's hue band with high saturation and value form a mask; the largest connected
blob of at least ``min_area_px`` pixels is the leader.

Measurement, per frame (:class:`LeaderAppearance` holds the leader's known size):

- bearing ``η`` of the blob's centroid column (at the principal row), from the camera;
- range from apparent size: the coloured face is ``height_m`` tall, so its depth along the
  optical axis is ``a = f_y height_m / h_px`` with ``h_px`` a high percentile of the blob's
  per-column heights (the nearest part of the face); lateral ``c = a tan η``. Both are moved to
  the body origin with the camera's ``offset_m``.

Each detection is placed in the odometry's world frame with the follower's odometry pose
``(x, y, θ)``, which removes the follower's own rotation frame by frame. Over the last
``window_s`` seconds of detections, line fits of that position give the leader's ground
velocity, hence its heading ``θ_l``, and ``α = θ_f - θ_l`` (docs/math.md's sign,
``x_l · y_f = -sin α``). Along the line of sight the size-based range is coarse, but a leader
ahead moves mostly along the line of sight, so its heading rests on the precise bearings. The
percept moves ``r`` from the coloured face to the leader's body origin (``face_to_origin_m``
along ``x_l``) and reports ``r_x``, ``r_y``, ``α``, the body-frame bearing rate and the virtual
loom ``λ = virtual_loom(r_x, α, v_f)`` (eq. 4).

Invalid (``valid=False`` with a reason): blob cut by the image border (its size is not the
leader's), too few frames for the rates, or leader not moving relative to the ground. The
virtual loom's own validity (``r_x > 0``, bounded) is ``virtual_loom_valid``. No blob at all gives
no percept (``None``).
"""

from __future__ import annotations

import math
from collections import deque
from dataclasses import dataclass
from typing import Any, NamedTuple

import numpy as np
from numpy.typing import NDArray

from contract.angles import wrap_angle
from contract.percept import LeaderPercept
from vision.errors import VisionConfigError
from vision.geometry import virtual_loom
from vision.view import CameraView


@dataclass(frozen=True)
class LeaderAppearance:
    """What the leader looks like and how big it is.

    Attributes:
        hue_ranges: OpenCV hue bands (0-180) of the leader's colour; the default covers saturated
            orange and red.
        min_saturation, min_value: lower HSV bounds (0-255).
        height_m: height of the coloured face seen from behind (m).
        face_to_origin_m: distance from that face forward to the leader's body origin (m).
        min_area_px: smallest blob that counts as the leader.
        min_height_px: smallest blob height with a usable range.
    """

    hue_ranges: tuple[tuple[int, int], ...] = ((0, 14), (170, 180))
    min_saturation: int = 170
    min_value: int = 90
    height_m: float = 0.24
    face_to_origin_m: float = 0.12
    min_area_px: int = 12
    min_height_px: float = 4.0

    def __post_init__(self) -> None:
        if not self.hue_ranges:
            raise VisionConfigError("leader hue_ranges must not be empty")
        for lo, hi in self.hue_ranges:
            if not 0 <= lo <= hi <= 180:
                raise VisionConfigError(f"leader hue range ({lo}, {hi}) must be within 0..180")
        for name in ("min_saturation", "min_value"):
            if not 0 <= getattr(self, name) <= 255:
                raise VisionConfigError(f"leader {name} must be in 0..255")
        if not self.height_m > 0.0:
            raise VisionConfigError(f"leader height_m must be > 0, got {self.height_m!r}")
        if self.min_area_px < 1 or not self.min_height_px > 0:
            raise VisionConfigError("leader min_area_px and min_height_px must be positive")

    @classmethod
    def from_rover_spec(cls, spec: Any, **overrides: Any) -> LeaderAppearance:
        """Sizes of a ``robots.urdf.RoverSpec`` leader: the coloured face runs from the chassis
        bottom to the marker panel's top; the body origin is ``-(chassis_offset_x - length/2)``
        ahead of the chassis' rear face."""
        try:
            length, _, height = spec.chassis_size
            top = spec.chassis_clearance + height + (spec.marker_size[2] if spec.marker_panel
                                                     else 0.0)
            face = float(top - spec.chassis_clearance)
            to_origin = float(-(spec.chassis_offset_x - 0.5 * length))
        except (AttributeError, TypeError, ValueError) as exc:
            raise VisionConfigError(f"cannot read the leader's size from {spec!r}") from exc
        kw: dict[str, Any] = {"height_m": face, "face_to_origin_m": to_origin}
        kw.update(overrides)
        return cls(**kw)


@dataclass(frozen=True)
class LeaderConfig:
    """Settings of the leader estimate.

    Attributes:
        window_s: window of the fits of the leader's position (s).
        min_frames: fewest detections in the window for a percept.
        height_percentile: percentile of per-column blob heights used as the face height.
        min_leader_speed: slowest leader speed (m/s) with a defined heading.
    """

    window_s: float = 0.4
    min_frames: int = 5
    height_percentile: float = 80.0
    min_leader_speed: float = 0.05

    def __post_init__(self) -> None:
        if not self.window_s > 0:
            raise VisionConfigError(f"leader window_s must be > 0, got {self.window_s!r}")
        if self.min_frames < 3:
            raise VisionConfigError(f"leader min_frames must be >= 3, got {self.min_frames!r}")
        if not 0 < self.height_percentile <= 100:
            raise VisionConfigError("leader height_percentile must be in (0, 100]")


class LeaderBlob(NamedTuple):
    """One detection: bounding box ``(x, y, w, h)`` (px), centroid ``(u, v)``, height (px),
    area (px) and whether the blob touches the image border."""

    bbox: tuple[int, int, int, int]
    centroid: tuple[float, float]
    height_px: float
    area: int
    touches_border: bool


class LeaderDetector:
    """Colour blob detection (OpenCV objects created once)."""

    def __init__(self, appearance: LeaderAppearance, config: LeaderConfig | None = None
                 ) -> None:
        import cv2

        self._cv2 = cv2
        self.appearance = appearance
        self.config = config if config is not None else LeaderConfig()
        a = appearance
        self._bands = [(np.array([lo, a.min_saturation, a.min_value], np.uint8),
                        np.array([hi, 255, 255], np.uint8)) for lo, hi in a.hue_ranges]

    def mask(self, rgb: NDArray[np.uint8]) -> NDArray[np.uint8]:
        """0/255 mask of leader-coloured pixels."""
        cv2 = self._cv2
        hsv = cv2.cvtColor(rgb, cv2.COLOR_RGB2HSV)
        out = None
        for lo, hi in self._bands:
            m = cv2.inRange(hsv, lo, hi)
            out = m if out is None else cv2.bitwise_or(out, m)
        return out

    def detect(self, rgb: NDArray[np.uint8]) -> LeaderBlob | None:
        """The largest leader-coloured blob, or None."""
        cv2 = self._cv2
        mask = self.mask(rgb)
        if cv2.countNonZero(mask) < self.appearance.min_area_px:
            return None
        n, labels, stats, cents = cv2.connectedComponentsWithStats(mask, connectivity=8)
        if n <= 1:
            return None
        k = 1 + int(np.argmax(stats[1:, cv2.CC_STAT_AREA]))
        area = int(stats[k, cv2.CC_STAT_AREA])
        if area < self.appearance.min_area_px:
            return None
        x, y, w, h = (int(v) for v in stats[k, :4])
        sub = labels[y:y + h, x:x + w] == k
        cols = sub.sum(axis=0)
        cols = cols[cols > 0]
        height = float(np.percentile(cols, self.config.height_percentile)) if len(cols) else 0.0
        hh, ww = mask.shape
        border = x <= 0 or y <= 0 or x + w >= ww or y + h >= hh
        return LeaderBlob((x, y, w, h), (float(cents[k, 0]), float(cents[k, 1])), height, area,
                          border)


def _slope(t: NDArray[np.float64], y: NDArray[np.float64]) -> tuple[float, float]:
    """Value at the last time and slope of a least-squares line ``y(t)``."""
    tm = t.mean()
    dt = t - tm
    stt = float((dt * dt).sum())
    slope = float((dt * (y - y.mean())).sum() / stt) if stt > 0 else 0.0
    return float(y.mean() + slope * (t[-1] - tm)), slope


class LeaderTracker:
    """Per-frame leader measurements over time, and the percept (see the module docstring)."""

    def __init__(self, view: CameraView, appearance: LeaderAppearance,
                 config: LeaderConfig | None = None) -> None:
        self.view = view
        self.appearance = appearance
        self.config = config if config is not None else LeaderConfig()
        self._hist: deque[tuple[float, float, float]] = deque()  # (t, x, y) of the face

    def reset(self) -> None:
        """Forget the measurement history."""
        self._hist.clear()

    def update(self, blob: LeaderBlob | None, t: float, v_f: float, omega: float,
               pose: tuple[float, float, float] = (0.0, 0.0, 0.0)) -> LeaderPercept | None:
        """Add this frame's detection (or its absence) and return the percept.

        ``pose`` is the follower's odometry pose ``(x, y, θ)``: each detection is placed in
        that (odometry) world frame, so the follower's own rotation is removed frame by frame
        before any fit.
        """
        c, app, view = self.config, self.appearance, self.view
        if blob is None:
            self._hist.clear()
            return None
        u, v = blob.centroid
        usable = blob.height_px >= app.min_height_px and not blob.touches_border
        # The centroid at its depth along the optical axis, z = f_y H / h, in the camera frame,
        # and through the mount's rotation in the body frame: any mount, turned, pitched or
        # rolled (a level, square camera gives a forward camera's a = z, c = z tan(eta)).
        z = view.fy * app.height_m / blob.height_px if blob.height_px > 0 else 0.0
        rot, (d_x, d_y, _) = view.rotation, view.offset_m
        p_cam = (z * (u - view.cx) / view.fx, z * (v - view.cy) / view.fy, z)
        r_x0 = d_x + rot[0, 0] * p_cam[0] + rot[0, 1] * p_cam[1] + rot[0, 2] * p_cam[2]
        r_y0 = d_y + rot[1, 0] * p_cam[0] + rot[1, 1] * p_cam[1] + rot[1, 2] * p_cam[2]
        x, y, theta = pose
        ct, st = math.cos(theta), math.sin(theta)
        if usable:
            self._hist.append((t, x + ct * r_x0 - st * r_y0, y + st * r_x0 + ct * r_y0))
        while self._hist and t - self._hist[0][0] > c.window_s + 1e-9:
            self._hist.popleft()
        if not usable:
            reason = ("leader cut by the image border" if blob.touches_border
                      else "leader too small in the image")
            return self._invalid(r_x0, r_y0, reason)
        if len(self._hist) < c.min_frames:
            return self._invalid(r_x0, r_y0, "too few frames of the leader")
        h = np.array(self._hist)
        px, vx = _slope(h[:, 0], h[:, 1])
        py, vy = _slope(h[:, 0], h[:, 2])
        speed_l = math.hypot(vx, vy)
        if not speed_l >= c.min_leader_speed:
            return self._invalid(r_x0, r_y0, "leader not moving: heading undefined")
        theta_l = math.atan2(vy, vx)
        # docs/math.md's sign: x_l . y_f = -sin(alpha), so alpha = theta_f - theta_l.
        alpha = wrap_angle(theta - theta_l)
        # The fitted face position, back in the body frame, moved from the coloured face to
        # the leader's body origin along x_l = (cos alpha, -sin alpha).
        dxw, dyw = px - x, py - y
        r_x = ct * dxw + st * dyw + app.face_to_origin_m * math.cos(alpha)
        r_y = -st * dxw + ct * dyw - app.face_to_origin_m * math.sin(alpha)
        # Body-frame bearing rate: line-of-sight rate of the fitted relative motion minus the
        # follower's yaw rate.
        rng2 = r_x * r_x + r_y * r_y
        vrx = ct * (vx - v_f * ct) + st * (vy - v_f * st)
        vry = -st * (vx - v_f * ct) + ct * (vy - v_f * st)
        los_rate = (r_x * vry - r_y * vrx) / rng2 if rng2 > 0 else 0.0
        lam = virtual_loom(r_x, alpha, v_f)
        return LeaderPercept(alpha=alpha, r_x=r_x, r_y=r_y, virtual_loom=float(lam.value),
                             bearing=math.atan2(r_y, r_x), bearing_rate=los_rate - omega,
                             virtual_loom_valid=bool(lam.valid), valid=True, reason="")

    @staticmethod
    def _invalid(r_x: float, r_y: float, reason: str) -> LeaderPercept:
        return LeaderPercept(alpha=0.0, r_x=float(r_x), r_y=float(r_y), virtual_loom=0.0,
                             bearing=math.atan2(r_y, r_x), bearing_rate=0.0,
                             virtual_loom_valid=False, valid=False, reason=reason)
