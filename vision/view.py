"""Where a camera looks from: pixels to body-frame rays and docs/math.md image offsets.

A :class:`CameraView` combines pinhole intrinsics (any object with ``fx, fy, cx, cy, width,
height``, e.g. ``robots.camera.CameraIntrinsics`` or values read from a calibration YAML) with
a mount (``"forward"``, ``"left"``, ``"right"`` or any object with ``kind``, ``offset_m``,
``pitch_deg`` and optionally ``yaw_offset_deg`` and ``roll_deg``, e.g.
``robots.camera.CameraMount``). It converts pixels to ray directions in the
body frame (``a`` ahead, ``c`` left, ``h`` up, docs/math.md) and those rays to the image offsets of
docs/math.md with ``f = fx``:

- forward camera: ``s = f c / a`` (positive left; ``s = cx - u`` for a level camera) and the
  vertical offset ``q = f h / a`` (positive up);
- side camera (optical axis ``±y_f``): ``s = f a / c`` (``s = u - cx`` for a level camera) and
  ``q = f h / |c|``.

Working from rays makes a pitched, rolled or slightly turned mount behave like a level one
looking square along its kind's axis (the offsets are those of that virtual camera at the same
place), so the docs/math.md relations hold unchanged.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any, Literal

import numpy as np
from numpy.typing import ArrayLike, NDArray

from contract.checks import check_number
from robots.camera_model import MAX_MOUNT_DEVIATION_DEG, MOUNT_YAW_DEG
from robots.camera_model import body_from_camera as camera_rotation
from vision.errors import VisionConfigError
from vision.geometry import image_offset_forward, image_offset_side

FloatArray = NDArray[np.float64]
ViewKind = Literal["forward", "left", "right"]

_DEFAULT_OFFSETS: dict[str, tuple[float, float, float]] = {
    "forward": (0.20, 0.0, 0.15), "left": (0.05, 0.12, 0.15), "right": (0.05, -0.12, 0.15),
}


def _number(name: str, value: Any, positive: bool = False) -> float:
    return check_number(name, value, error=VisionConfigError, gt=0 if positive else None)


def body_from_camera(kind: str, pitch_rad: float, yaw_offset_rad: float = 0.0,
                     roll_rad: float = 0.0) -> FloatArray:
    """3x3 body-from-camera rotation (columns: OpenCV ``X`` right, ``Y`` down, ``Z`` optical axis
    in the body frame) of a camera of ``kind`` tilted down by ``pitch_rad``, turned left of the
    kind's axis by ``yaw_offset_rad`` and rolled by ``roll_rad``: the camera model's
    :func:`robots.camera_model.body_from_camera`."""
    return camera_rotation(MOUNT_YAW_DEG[kind] + math.degrees(yaw_offset_rad),
                           math.degrees(pitch_rad), math.degrees(roll_rad))


@dataclass(frozen=True, eq=False)
class CameraView:
    """Intrinsics plus mount of one camera (see the module docstring).

    Attributes:
        fx, fy, cx, cy: pinhole intrinsics in pixels.
        width, height: image size in pixels.
        kind: ``"forward"``, ``"left"`` or ``"right"``.
        offset_m: camera centre in the body frame (ahead, left, up), m.
        pitch_rad: tilt of the optical axis below the horizontal.
        yaw_offset_rad: heading of the optical axis left of the kind's axis.
        roll_rad: rotation about the optical axis (positive lifts the camera's left side).
    """

    fx: float
    fy: float
    cx: float
    cy: float
    width: int
    height: int
    kind: ViewKind = "forward"
    offset_m: tuple[float, float, float] = (0.20, 0.0, 0.15)
    pitch_rad: float = 0.0
    yaw_offset_rad: float = 0.0
    roll_rad: float = 0.0

    def __post_init__(self) -> None:
        for name in ("fx", "fy"):
            object.__setattr__(self, name, _number(name, getattr(self, name), positive=True))
        for name in ("cx", "cy", "pitch_rad", "yaw_offset_rad", "roll_rad"):
            object.__setattr__(self, name, _number(name, getattr(self, name)))
        for name in ("width", "height"):
            value = getattr(self, name)
            if isinstance(value, bool) or int(value) != value or int(value) < 8:
                raise VisionConfigError(f"{name} must be an integer >= 8, got {value!r}")
            object.__setattr__(self, name, int(value))
        if self.kind not in MOUNT_YAW_DEG:
            raise VisionConfigError(
                f"camera kind must be 'forward', 'left' or 'right', got {self.kind!r}")
        off = tuple(_number(f"offset_m[{i}]", c) for i, c in enumerate(self.offset_m))
        if len(off) != 3:
            raise VisionConfigError(f"offset_m must have 3 components, got {self.offset_m!r}")
        object.__setattr__(self, "offset_m", off)
        if not abs(self.pitch_rad) < 0.5 * math.pi - 1e-3:
            raise VisionConfigError(f"pitch_rad must be in (-pi/2, pi/2), got {self.pitch_rad!r}")
        for name in ("yaw_offset_rad", "roll_rad"):
            if not abs(getattr(self, name)) < math.radians(MAX_MOUNT_DEVIATION_DEG):
                raise VisionConfigError(f"{name} must be within ±{MAX_MOUNT_DEVIATION_DEG:g} deg, "
                                        f"got {getattr(self, name)!r} rad")
        rot = body_from_camera(self.kind, self.pitch_rad, self.yaw_offset_rad, self.roll_rad)
        # ray_body = R @ K^-1 [u, v, 1]: fold K^-1 into one 3x3 matrix.
        kinv = np.array([[1.0 / self.fx, 0.0, -self.cx / self.fx],
                         [0.0, 1.0 / self.fy, -self.cy / self.fy], [0.0, 0.0, 1.0]])
        ray_matrix = rot @ kinv
        object.__setattr__(self, "_ray_matrix", ray_matrix)
        object.__setattr__(self, "_rotation", rot)
        # The matrix's rows as floats, for ray_components.
        object.__setattr__(self, "_ray_rows", tuple(tuple(float(v) for v in row)
                                                    for row in ray_matrix))
        # The same camera mounted square (no yaw offset, no roll): for square_columns.
        object.__setattr__(self, "_square_rotation",
                           None if self.yaw_offset_rad == 0.0 and self.roll_rad == 0.0
                           else body_from_camera(self.kind, self.pitch_rad))
        edge = self.bearings(self.rays(np.array([[-0.5, self.cy], [self.width - 0.5, self.cy]])))
        lo, hi = np.sort(edge)
        object.__setattr__(self, "_bearing_limits", (float(lo), float(hi)))

    # --- construction -------------------------------------------------------------------------

    @classmethod
    def from_camera(cls, intrinsics: Any, mount: Any = "forward") -> CameraView:
        """A view from an intrinsics object (``fx, fy, cx, cy, width, height``) and a mount: a kind
        string (default offsets of ``robots.camera.CameraMount``), or an object with ``kind``,
        ``offset_m``, ``pitch_deg`` and optionally ``yaw_offset_deg`` and ``roll_deg``
        (``robots.camera.CameraMount``)."""
        missing = [n for n in ("fx", "fy", "cx", "cy", "width", "height")
                   if not hasattr(intrinsics, n)]
        if missing:
            raise VisionConfigError(
                f"intrinsics {intrinsics!r} lacks the attribute(s) {', '.join(missing)}")
        if isinstance(mount, CameraView):
            mount = mount.kind
        yaw = roll = 0.0
        if isinstance(mount, str):
            if mount not in _DEFAULT_OFFSETS:
                raise VisionConfigError(
                    f"mount must be 'forward', 'left' or 'right', got {mount!r}")
            kind, offset, pitch = mount, _DEFAULT_OFFSETS[mount], 0.0
        else:
            try:
                kind = mount.kind
                offset = tuple(mount.offset_m)
                pitch = math.radians(_number("mount.pitch_deg", mount.pitch_deg))
            except AttributeError as exc:
                raise VisionConfigError(
                    f"mount must be a kind string or have kind, offset_m and pitch_deg, got "
                    f"{mount!r}") from exc
            yaw = math.radians(_number("mount.yaw_offset_deg",
                                       getattr(mount, "yaw_offset_deg", 0.0)))
            roll = math.radians(_number("mount.roll_deg", getattr(mount, "roll_deg", 0.0)))
        return cls(intrinsics.fx, intrinsics.fy, intrinsics.cx, intrinsics.cy,
                   intrinsics.width, intrinsics.height, kind, offset, pitch, yaw, roll)

    # --- geometry -----------------------------------------------------------------------------

    @property
    def f(self) -> float:
        """The focal length ``f`` (px) of docs/math.md's image offsets: ``fx``."""
        return self.fx

    @property
    def side(self) -> int:
        """0 for a forward camera, +1 for a left one, -1 for a right one."""
        return {"forward": 0, "left": 1, "right": -1}[self.kind]

    @property
    def rotation(self) -> FloatArray:
        """Body-from-camera rotation (3x3)."""
        return self._rotation  # type: ignore[attr-defined]

    def rays(self, pixels: ArrayLike) -> FloatArray:
        """Body-frame ray directions ``(a, c, h)`` (not normalised) of pixels ``(..., 2)``."""
        p = np.asarray(pixels, dtype=np.float64)
        m = self._ray_matrix  # type: ignore[attr-defined]
        return p[..., 0:1] * m[:, 0] + p[..., 1:2] * m[:, 1] + m[:, 2]

    def ray_components(self, u: ArrayLike, v: ArrayLike
                       ) -> tuple[FloatArray, FloatArray, FloatArray]:
        """The components ``(a, c, h)`` of :meth:`rays` of the pixels ``(u, v)`` (equally
        shaped arrays), each as an array of that shape: the same values, without the
        ``(..., 3)`` array."""
        u, v = np.asarray(u, dtype=np.float64), np.asarray(v, dtype=np.float64)
        rows = self._ray_rows  # type: ignore[attr-defined]
        return tuple(u * mu + v * mv + m1 for mu, mv, m1 in rows)  # type: ignore[return-value]

    def offsets(self, rays: ArrayLike) -> tuple[FloatArray, FloatArray, NDArray[np.bool_]]:
        """docs/math.md offsets ``(s, q, valid)`` (px, ``f = fx``) of body-frame rays ``(..., 3)``.

        ``valid`` is False for rays the offset is not defined for (behind a forward camera, on the
        wrong side of a side camera); ``s`` and ``q`` are then finite placeholders.
        """
        r = np.asarray(rays, dtype=np.float64)
        return self.offsets_of(r[..., 0], r[..., 1], r[..., 2])

    def offsets_of(self, a: FloatArray, c: FloatArray, h: FloatArray
                   ) -> tuple[FloatArray, FloatArray, NDArray[np.bool_]]:
        """:meth:`offsets` of the rays with components ``a``, ``c``, ``h`` (float arrays)."""
        if self.kind == "forward":
            s, ok = image_offset_forward(a, c, self.f)
            depth = a
        else:
            s, ok = image_offset_side(a, c, self.f, self.side)
            depth = np.abs(c)
        q = np.divide(self.f * h, depth, out=np.zeros(np.shape(h)), where=depth > 1e-9)
        return np.asarray(s, float), q, np.asarray(ok, bool)

    def bearings(self, rays: ArrayLike) -> FloatArray:
        """Bearing ``η = atan2(c, a)`` (rad) of body-frame rays, as seen from the camera."""
        r = np.asarray(rays, dtype=np.float64)
        return np.arctan2(r[..., 1], r[..., 0])

    def bearing_limits(self) -> tuple[float, float]:
        """The horizontal field of view as a bearing interval ``(low, high)`` (rad) seen from the
        camera centre, measured at the principal row."""
        return self._bearing_limits  # type: ignore[attr-defined]

    def bearing_to_column(self, eta: ArrayLike) -> FloatArray:
        """Image column ``u`` where a horizontal direction of bearing ``eta`` lands at the
        principal row (for overlays and association); NaN outside the camera's half-space."""
        eta = np.asarray(eta, dtype=np.float64)
        d = np.stack([np.cos(eta), np.sin(eta), np.zeros_like(eta)], axis=-1)
        return self._columns(d @ self.rotation)  # camera-frame coordinates

    def _columns(self, cam: FloatArray) -> FloatArray:
        """Image columns of camera-frame directions ``(..., 3)``; NaN behind the camera."""
        z = cam[..., 2]
        with np.errstate(divide="ignore", invalid="ignore"):
            return np.where(z > 1e-9, self.cx + self.fx * cam[..., 0] / z, np.nan)

    def square_columns(self, pixels: ArrayLike) -> FloatArray:
        """The columns ``u`` that pixels ``(..., 2)`` of this camera would have in the same
        camera mounted square: same kind, place, pitch and intrinsics, without the yaw offset
        and the roll. A square camera's own columns (the same floats); NaN for a direction
        behind the square camera. Image bands cut by these columns look where a square
        camera's do, wherever the camera is turned (:mod:`vision.regions`)."""
        p = np.asarray(pixels, dtype=np.float64)
        square = self._square_rotation  # type: ignore[attr-defined]
        if square is None:
            return p[..., 0].copy()
        return self._columns(self.rays(p) @ square)  # in the square camera's frame

    def square_view(self) -> CameraView:
        """This camera mounted square: the same kind, place, pitch and intrinsics, without
        the yaw offset and the roll (itself when it is square)."""
        if self._square_rotation is None:  # type: ignore[attr-defined]
            return self
        return CameraView(self.fx, self.fy, self.cx, self.cy, self.width, self.height,
                          self.kind, self.offset_m, self.pitch_rad)

    def project_body(self, points: ArrayLike) -> FloatArray:
        """Pixels ``(..., 2)`` of body-frame points ``(..., 3)``; NaN behind the camera."""
        p = np.asarray(points, dtype=np.float64) - np.asarray(self.offset_m)
        cam = p @ self.rotation
        z = cam[..., 2]
        with np.errstate(divide="ignore", invalid="ignore"):
            u = np.where(z > 1e-9, self.cx + self.fx * cam[..., 0] / z, np.nan)
            v = np.where(z > 1e-9, self.cy + self.fy * cam[..., 1] / z, np.nan)
        return np.stack([u, v], axis=-1)
