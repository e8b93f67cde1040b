"""The camera model shared by rendering, vision, the recorder and the viewer: pinhole
intrinsics, the mount on the rover, rigid poses, and the one body-from-camera rotation.

Pure numpy (no renderer, no PyBullet), so perception and the trial's sinks import it without
the simulator. Frames, signs and pixel conventions are those of :mod:`robots.camera` (which
re-exports every name here) and docs/math.md.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Literal

import numpy as np
from numpy.typing import ArrayLike, NDArray

from contract.checks import check_number

FloatArray = NDArray[np.float64]
MountKind = Literal["forward", "left", "right"]
Renderer = Literal["tiny", "egl"]

MOUNT_YAW_DEG: dict[str, float] = {"forward": 0.0, "left": 90.0, "right": -90.0}
_MOUNT_YAW_DEG = MOUNT_YAW_DEG
#: largest heading away from a mount kind's axis, and largest roll, of a camera (deg, exclusive)
MAX_MOUNT_DEVIATION_DEG = 45.0
# Window position of pixel (u, v) is (u + ax, height - v - ay) for each renderer (measured; see
# CameraIntrinsics.projection_matrix and tests/test_camera_projection.py).
_PIXEL_SHIFT: dict[str, tuple[float, float]] = {"tiny": (0.0, 1.0), "egl": (0.5, 0.5)}


def body_from_camera(yaw_deg: float, pitch_deg: float, roll_deg: float = 0.0) -> FloatArray:
    """3x3 body-from-camera rotation: its columns are the OpenCV camera axes (``X`` image right,
    ``Y`` image down, ``Z`` optical axis) in the body frame, for an optical axis yawed by
    ``yaw_deg`` from ``x_f`` (left positive), pitched down by ``pitch_deg`` and rolled about
    itself by ``roll_deg``: the URDF roll, pitch and yaw of the camera link (ROS REP 103: ``x``
    the optical axis, ``y`` the image's left, ``z`` its up), so a positive roll lifts the
    camera's left side and turns the image ``X`` axis toward ``Y``."""
    psi, phi = math.radians(yaw_deg), math.radians(pitch_deg)
    z_c = np.array([math.cos(phi) * math.cos(psi), math.cos(phi) * math.sin(psi),
                    -math.sin(phi)])
    x_c = np.array([math.sin(psi), -math.cos(psi), 0.0])
    m = np.column_stack((x_c, np.cross(z_c, x_c), z_c))
    if roll_deg:
        rho = math.radians(roll_deg)
        c, s = math.cos(rho), math.sin(rho)
        # About the optical axis Z: X turns toward Y (the link's left, -X, toward its up, -Y).
        m = m @ np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])
    m[np.abs(m) < 1e-15] = 0.0
    return m


class CameraConfigError(ValueError):
    """A camera parameter is invalid; the message names the parameter and the reason."""


def _finite(name: str, value: float) -> float:
    return check_number(name, value, error=CameraConfigError)


def _positive(name: str, value: float) -> float:
    return check_number(name, value, error=CameraConfigError, gt=0)


# --------------------------------------------------------------------------------------------
# Intrinsics
# --------------------------------------------------------------------------------------------


@dataclass(frozen=True)
class CameraIntrinsics:
    """Pinhole intrinsics in pixels (OpenCV convention, see the module docstring).

    Attributes:
        width, height: image size in pixels (positive integers).
        fx, fy: focal lengths in pixels (> 0).
        cx, cy: principal point in pixels; the image centre is ``((width-1)/2, (height-1)/2)``.
    """

    width: int
    height: int
    fx: float
    fy: float
    cx: float
    cy: float

    def __post_init__(self) -> None:
        for name in ("width", "height"):
            value = getattr(self, name)
            if isinstance(value, bool) or not isinstance(value, (int, np.integer)) or value <= 0:
                raise CameraConfigError(f"{name} must be a positive integer, got {value!r}")
            object.__setattr__(self, name, int(value))
        for name in ("fx", "fy"):
            object.__setattr__(self, name, _positive(name, getattr(self, name)))
        for name in ("cx", "cy"):
            object.__setattr__(self, name, _finite(name, getattr(self, name)))

    @classmethod
    def from_fov(
        cls, width: int = 320, height: int = 240, hfov_deg: float = 60.0
    ) -> CameraIntrinsics:
        """Square pixels, principal point at the image centre, horizontal field of view in degrees.

        ``fx = fy = (width / 2) / tan(hfov / 2)``; ``hfov_deg`` must lie in (0, 180).
        """
        hfov = _finite("hfov_deg", hfov_deg)
        if not 0.0 < hfov < 180.0:
            raise CameraConfigError(f"hfov_deg must be in (0, 180), got {hfov_deg!r}")
        if not isinstance(width, (int, np.integer)) or width <= 0:
            raise CameraConfigError(f"width must be a positive integer, got {width!r}")
        f = 0.5 * width / math.tan(math.radians(hfov) / 2.0)
        return cls(width, height, f, f, (width - 1) / 2.0, (height - 1) / 2.0)

    @property
    def hfov_deg(self) -> float:
        """Horizontal field of view in degrees (for a centred principal point)."""
        return math.degrees(2.0 * math.atan(0.5 * self.width / self.fx))

    @property
    def vfov_deg(self) -> float:
        """Vertical field of view in degrees (for a centred principal point)."""
        return math.degrees(2.0 * math.atan(0.5 * self.height / self.fy))

    @property
    def matrix(self) -> FloatArray:
        """The 3x3 camera matrix ``K`` (OpenCV)."""
        return np.array([[self.fx, 0.0, self.cx], [0.0, self.fy, self.cy], [0.0, 0.0, 1.0]])

    def projection_matrix(
        self, near: float = 0.02, far: float = 100.0, renderer: Renderer = "tiny"
    ) -> FloatArray:
        """The 4x4 OpenGL projection matrix (row-major, on column vectors) of these intrinsics.

        Eye coordinates are OpenGL's (``x`` right, ``y`` up, looking along ``-z``). The two
        renderers sample pixels at different window positions, and the matrix accounts for it so
        that an image rendered with it puts a point where :meth:`project` says:

        - ``"egl"`` (OpenGL): pixel ``(u, v)`` is sampled at window ``(u + 1/2, height - v - 1/2)``,
          i.e. ``x_ndc = (2 u + 1) / width - 1``, ``y_ndc = 1 - (2 v + 1) / height``;
        - ``"tiny"`` (TinyRenderer): at window ``(u, height - 1 - v)``, i.e.
          ``x_ndc = 2 u / width - 1``, ``y_ndc = 1 - 2 (v + 1) / height``.
        """
        n = _positive("near", near)
        f = _positive("far", far)
        if f <= n:
            raise CameraConfigError(f"far ({far}) must be greater than near ({near})")
        if renderer not in _PIXEL_SHIFT:
            raise CameraConfigError(f"renderer must be 'tiny' or 'egl', got {renderer!r}")
        ax, ay = _PIXEL_SHIFT[renderer]
        w, h = self.width, self.height
        return np.array(
            [
                [2.0 * self.fx / w, 0.0, 1.0 - 2.0 * (self.cx + ax) / w, 0.0],
                [0.0, 2.0 * self.fy / h, 2.0 * (self.cy + ay) / h - 1.0, 0.0],
                [0.0, 0.0, -(f + n) / (f - n), -2.0 * f * n / (f - n)],
                [0.0, 0.0, -1.0, 0.0],
            ]
        )

    def gl_projection(
        self, near: float = 0.02, far: float = 100.0, renderer: Renderer = "tiny"
    ) -> list[float]:
        """:meth:`projection_matrix` as the 16 column-major floats PyBullet expects."""
        return [float(x) for x in self.projection_matrix(near, far, renderer).flatten(order="F")]

    def project(self, points_cam: ArrayLike) -> FloatArray:
        """Pixels ``(u, v)`` of camera-frame points (OpenCV frame), shape (N, 3) -> (N, 2).

        Points with ``Z <= 0`` (on or behind the camera plane) get ``(nan, nan)``; use
        :meth:`in_front` to mask them. A single point of shape (3,) gives shape (2,).
        """
        p = np.asarray(points_cam, dtype=float)
        single = p.ndim == 1
        p = np.atleast_2d(p)
        if p.shape[-1] != 3:
            raise CameraConfigError(
                f"points_cam must have shape (N, 3), got {np.shape(points_cam)}"
            )
        z = p[:, 2]
        ok = z > 0.0
        out = np.full((p.shape[0], 2), np.nan)
        out[ok, 0] = self.cx + self.fx * p[ok, 0] / z[ok]
        out[ok, 1] = self.cy + self.fy * p[ok, 1] / z[ok]
        return out[0] if single else out

    @staticmethod
    def in_front(points_cam: ArrayLike) -> NDArray[np.bool_]:
        """Mask of camera-frame points with ``Z > 0``."""
        p = np.atleast_2d(np.asarray(points_cam, dtype=float))
        return p[:, 2] > 0.0

    def in_image(self, pixels: ArrayLike) -> NDArray[np.bool_]:
        """Mask of pixels that fall inside the image (``-0.5 <= u < width - 0.5``, same for v)."""
        q = np.atleast_2d(np.asarray(pixels, dtype=float))
        with np.errstate(invalid="ignore"):
            return (
                (q[:, 0] >= -0.5)
                & (q[:, 0] < self.width - 0.5)
                & (q[:, 1] >= -0.5)
                & (q[:, 1] < self.height - 0.5)
            )


# --------------------------------------------------------------------------------------------
# Poses and mounts
# --------------------------------------------------------------------------------------------


def quat_to_matrix(quaternion: ArrayLike) -> FloatArray:
    """3x3 rotation matrix of a unit quaternion ``(x, y, z, w)`` (PyBullet order)."""
    x, y, z, w = (float(c) for c in np.asarray(quaternion, dtype=float))
    n = x * x + y * y + z * z + w * w
    if not n > 0.0:
        raise CameraConfigError(f"quaternion must be non-zero, got {quaternion!r}")
    s = 2.0 / n
    return np.array(
        [
            [1 - s * (y * y + z * z), s * (x * y - z * w), s * (x * z + y * w)],
            [s * (x * y + z * w), 1 - s * (x * x + z * z), s * (y * z - x * w)],
            [s * (x * z - y * w), s * (y * z + x * w), 1 - s * (x * x + y * y)],
        ]
    )


@dataclass(frozen=True, eq=False)
class RigidPose:
    """A pose in the world: ``position`` (3,) in m and ``quaternion`` (x, y, z, w).

    For a rover this is the body frame (origin on the ground under the axle midpoint).
    """

    position: FloatArray
    quaternion: FloatArray

    def __post_init__(self) -> None:
        p = np.asarray(self.position, dtype=float).reshape(-1)
        q = np.asarray(self.quaternion, dtype=float).reshape(-1)
        if p.shape != (3,) or not np.all(np.isfinite(p)):
            raise CameraConfigError(f"position must be 3 finite numbers, got {self.position!r}")
        if q.shape != (4,) or not np.all(np.isfinite(q)) or not np.linalg.norm(q) > 0:
            raise CameraConfigError(f"quaternion must be 4 finite numbers, got {self.quaternion!r}")
        object.__setattr__(self, "position", p)
        object.__setattr__(self, "quaternion", q / np.linalg.norm(q))

    @classmethod
    def from_planar(cls, x: float, y: float, theta: float, z: float = 0.0) -> RigidPose:
        """A level pose at ``(x, y, z)`` with heading ``theta`` (rad, from world ``x``, CCW)."""
        half = 0.5 * float(theta)
        quaternion = np.array([0.0, 0.0, math.sin(half), math.cos(half)])
        return cls(np.array([x, y, z], dtype=float), quaternion)

    @property
    def rotation(self) -> FloatArray:
        """3x3 world-from-body rotation."""
        return quat_to_matrix(self.quaternion)

    def transform_points(self, points: ArrayLike) -> FloatArray:
        """Body-frame points (N, 3) to world coordinates."""
        return np.atleast_2d(np.asarray(points, dtype=float)) @ self.rotation.T + self.position

    def inverse_transform_points(self, points: ArrayLike) -> FloatArray:
        """World points (N, 3) to body-frame coordinates."""
        return (np.atleast_2d(np.asarray(points, dtype=float)) - self.position) @ self.rotation

    def interpolate(self, other: RigidPose, s: float) -> RigidPose:
        """Pose a fraction ``s`` of the way from ``self`` (0) to ``other`` (1): lerp + slerp."""
        p = (1.0 - s) * self.position + s * other.position
        q0, q1 = self.quaternion, other.quaternion
        d = float(np.dot(q0, q1))
        if d < 0.0:
            q1, d = -q1, -d
        if d > 0.9995:
            q = (1.0 - s) * q0 + s * q1
        else:
            om = math.acos(min(1.0, d))
            q = (math.sin((1.0 - s) * om) * q0 + math.sin(s * om) * q1) / math.sin(om)
        return RigidPose(p, q)


@dataclass(frozen=True)
class CameraMount:
    """Where a camera sits on the rover and where it looks.

    Attributes:
        kind: ``"forward"`` (optical axis ``+x_f``), ``"left"`` (``+y_f``) or ``"right"``
            (``-y_f``).
        offset_m: camera centre in the body frame (m): ``(ahead, left, up)`` from the footprint
            origin on the ground under the axle midpoint.
        pitch_deg: tilt of the optical axis below the horizontal (positive looks down).
        yaw_offset_deg: heading of the optical axis away from the kind's axis (left positive;
            a real camera is seldom mounted square), less than
            :data:`MAX_MOUNT_DEVIATION_DEG` either way.
        roll_deg: rotation of the camera about its optical axis (positive lifts its left side:
            :func:`body_from_camera`), less than :data:`MAX_MOUNT_DEVIATION_DEG` either way.
    """

    kind: MountKind = "forward"
    offset_m: tuple[float, float, float] = (0.20, 0.0, 0.15)
    pitch_deg: float = 0.0
    yaw_offset_deg: float = 0.0
    roll_deg: float = 0.0

    def __post_init__(self) -> None:
        if self.kind not in _MOUNT_YAW_DEG:
            raise CameraConfigError(
                f"mount kind must be one of {sorted(_MOUNT_YAW_DEG)}, got {self.kind!r}"
            )
        off = tuple(_finite(f"offset_m[{i}]", c) for i, c in enumerate(self.offset_m))
        if len(off) != 3:
            raise CameraConfigError(f"offset_m must have 3 components, got {self.offset_m!r}")
        object.__setattr__(self, "offset_m", off)
        pitch = _finite("pitch_deg", self.pitch_deg)
        if not -90.0 < pitch < 90.0:
            raise CameraConfigError(f"pitch_deg must be in (-90, 90), got {self.pitch_deg!r}")
        object.__setattr__(self, "pitch_deg", pitch)
        for name in ("yaw_offset_deg", "roll_deg"):
            value = _finite(name, getattr(self, name))
            if not abs(value) < MAX_MOUNT_DEVIATION_DEG:
                raise CameraConfigError(
                    f"{name} must be in (-{MAX_MOUNT_DEVIATION_DEG:g}, "
                    f"{MAX_MOUNT_DEVIATION_DEG:g}), got {getattr(self, name)!r}")
            object.__setattr__(self, name, value)
        # camera_pose's constants, made once (not fields: no part of eq, hash or repr).
        rot = body_from_camera(self.yaw_deg, pitch, self.roll_deg)
        rot.flags.writeable = False
        offset = np.asarray(off)
        offset.flags.writeable = False
        object.__setattr__(self, "_rotation", rot)
        object.__setattr__(self, "_offset", offset)

    @classmethod
    def forward(cls, pitch_deg: float = 0.0) -> CameraMount:
        """The default forward-looking mount at the chassis front, 0.15 m above the ground."""
        return cls("forward", (0.20, 0.0, 0.15), pitch_deg)

    @classmethod
    def left(cls, pitch_deg: float = 0.0) -> CameraMount:
        """The default left-looking mount (optical axis ``+y_f``), on the chassis' left side."""
        return cls("left", (0.05, 0.12, 0.15), pitch_deg)

    @classmethod
    def right(cls, pitch_deg: float = 0.0) -> CameraMount:
        """The default right-looking mount (optical axis ``-y_f``), on the chassis' right side."""
        return cls("right", (0.05, -0.12, 0.15), pitch_deg)

    @property
    def yaw_deg(self) -> float:
        """Yaw of the optical axis from ``x_f`` (left positive): the kind's (0, +90 or -90
        degrees) plus :attr:`yaw_offset_deg`."""
        return _MOUNT_YAW_DEG[self.kind] + self.yaw_offset_deg

    @property
    def rotation(self) -> FloatArray:
        """3x3 body-from-camera rotation: its columns are the camera's X, Y, Z axes in the body
        frame."""
        return body_from_camera(self.yaw_deg, self.pitch_deg, self.roll_deg)

    def camera_pose(self, body_pose: RigidPose) -> tuple[FloatArray, FloatArray]:
        """World position (3,) and world-from-camera rotation (3, 3) for a body pose."""
        r_wb = body_pose.rotation
        return body_pose.position + r_wb @ self._offset, r_wb @ self._rotation

    def world_to_camera(self, body_pose: RigidPose, points_world: ArrayLike) -> FloatArray:
        """World points (N, 3) in this camera's OpenCV frame."""
        p_wc, r_wc = self.camera_pose(body_pose)
        return (np.atleast_2d(np.asarray(points_world, dtype=float)) - p_wc) @ r_wc

    def rpy(self) -> tuple[float, float, float]:
        """Roll, pitch, yaw (rad, URDF fixed-axis convention) of a link whose ``x`` axis is the
        optical axis, ``y`` the image left and ``z`` the image up (the ROS camera-link frame)."""
        return (math.radians(self.roll_deg), math.radians(self.pitch_deg),
                math.radians(self.yaw_deg))


def view_matrix(position: ArrayLike, rotation_wc: ArrayLike) -> list[float]:
    """PyBullet view matrix (16 column-major floats) of a camera at ``position`` whose OpenCV axes
    in the world are the columns of ``rotation_wc``."""
    r_gl = np.asarray(rotation_wc, dtype=float) @ np.diag([1.0, -1.0, -1.0])  # OpenCV -> OpenGL eye
    m = np.eye(4)
    m[:3, :3] = r_gl.T
    m[:3, 3] = -r_gl.T @ np.asarray(position, dtype=float)
    return [float(x) for x in m.flatten(order="F")]


# --------------------------------------------------------------------------------------------
# Camera clock
# --------------------------------------------------------------------------------------------
