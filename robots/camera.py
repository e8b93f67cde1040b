"""Pinhole cameras on the rover, rendered off-screen with PyBullet.

Frames and signs
----------------
*Body frame* (docs/math.md): ``x_f`` ahead, ``y_f`` left, ``z`` up; its origin is on the ground
under the midpoint of the wheel axle (the rover's "footprint").

*Camera frame* (OpenCV): ``Z`` along the optical axis, ``X`` to the image right, ``Y`` to the image
bottom. *Pixel coordinates* (OpenCV): ``u`` to the right, ``v`` down, origin at the centre of the
top-left pixel; the principal point is ``(cx, cy)``. A camera point ``(X, Y, Z)`` with ``Z > 0``
lands at ``u = cx + fx X / Z``, ``v = cy + fy Y / Z``. Row ``i`` of a :class:`Frame` image is
``v = i`` and column ``j`` is ``u = j``.

Mounts (:class:`CameraMount`), for a point at body coordinates ``(a, c, z)`` *relative to the
camera centre* (``a`` ahead, ``c`` left, ``z`` up):

- ``forward`` (optical axis ``+x_f``): ``u = cx - fx c / a``, ``v = cy - fy z / a``.
  ``vision.geometry`` uses the image offset ``s = f c / a`` from the principal point, positive to
  the LEFT of the image, so ``s = cx - u`` (with ``f = fx``): a feature on the vehicle's left
  (``c > 0``) appears left of the principal point.
- ``left`` (optical axis ``+y_f``, the paper's Fig. 2 side-looking eye) and ``right`` (optical axis
  ``-y_f``): ``u = cx + fx a / c``, ``v = cy - fy z / |c|``; docs/math.md's side-camera offset is
  ``s = f a / c = u - cx``. For the left camera the image right is the direction of travel; for
  the right camera the image left is.
- ``pitch_deg > 0`` tilts the optical axis down, toward the ground.

The intrinsics object and the renderer agree: :meth:`CameraIntrinsics.projection_matrix` builds
the OpenGL projection matrix from ``fx, fy, cx, cy, near, far`` (so an off-centre principal point
renders where :meth:`CameraIntrinsics.project` predicts), and that matrix is what PyBullet gets.

Renderers: ``"tiny"`` (PyBullet's TinyRenderer, CPU, works anywhere; the default) or ``"egl"``
(the ``eglRenderer`` plugin; on a machine without it the camera logs one warning and renders
with TinyRenderer).
"""

from __future__ import annotations

import importlib.util
import logging
import math
from dataclasses import dataclass, field
from fractions import Fraction
from typing import Literal

import numpy as np
import pybullet as pb
from numpy.typing import ArrayLike, NDArray

from robots.camera_noise import CameraNoise, LatencyBuffer, apply_photometric_noise

logger = logging.getLogger(__name__)

FloatArray = NDArray[np.float64]
MountKind = Literal["forward", "left", "right"]
Renderer = Literal["tiny", "egl"]

_MOUNT_YAW_DEG: dict[str, float] = {"forward": 0.0, "left": 90.0, "right": -90.0}
# Window position of pixel (u, v) is (u + ax, height - v - ay) for each renderer (measured; see
# CameraIntrinsics.projection_matrix and tests/test_camera_projection.py).
_PIXEL_SHIFT: dict[str, tuple[float, float]] = {"tiny": (0.0, 1.0), "egl": (0.5, 0.5)}


class CameraConfigError(ValueError):
    """A camera parameter is invalid; the message names the parameter and the reason."""


def _finite(name: str, value: float) -> float:
    try:
        value = float(value)
    except (TypeError, ValueError) as exc:
        raise CameraConfigError(f"{name} must be a number, got {value!r}") from exc
    if not math.isfinite(value):
        raise CameraConfigError(f"{name} must be finite, got {value!r}")
    return value


def _positive(name: str, value: float) -> float:
    value = _finite(name, value)
    if value <= 0.0:
        raise CameraConfigError(f"{name} must be > 0, got {value!r}")
    return value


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
    """

    kind: MountKind = "forward"
    offset_m: tuple[float, float, float] = (0.20, 0.0, 0.15)
    pitch_deg: float = 0.0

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
        """Yaw of the optical axis from ``x_f`` (0, +90 or -90 degrees)."""
        return _MOUNT_YAW_DEG[self.kind]

    @property
    def rotation(self) -> FloatArray:
        """3x3 body-from-camera rotation: its columns are the camera's X, Y, Z axes in the body
        frame."""
        psi = math.radians(self.yaw_deg)
        phi = math.radians(self.pitch_deg)
        cp = math.cos(phi)
        z_c = np.array([cp * math.cos(psi), cp * math.sin(psi), -math.sin(phi)])
        x_c = np.array([math.sin(psi), -math.cos(psi), 0.0])
        y_c = np.cross(z_c, x_c)
        m = np.column_stack((x_c, y_c, z_c))
        m[np.abs(m) < 1e-15] = 0.0
        return m

    def camera_pose(self, body_pose: RigidPose) -> tuple[FloatArray, FloatArray]:
        """World position (3,) and world-from-camera rotation (3, 3) for a body pose."""
        r_wb = body_pose.rotation
        return body_pose.position + r_wb @ np.asarray(self.offset_m), r_wb @ self.rotation

    def world_to_camera(self, body_pose: RigidPose, points_world: ArrayLike) -> FloatArray:
        """World points (N, 3) in this camera's OpenCV frame."""
        p_wc, r_wc = self.camera_pose(body_pose)
        return (np.atleast_2d(np.asarray(points_world, dtype=float)) - p_wc) @ r_wc

    def rpy(self) -> tuple[float, float, float]:
        """Roll, pitch, yaw (rad, URDF fixed-axis convention) of a link whose ``x`` axis is the
        optical axis, ``y`` the image left and ``z`` the image up (the ROS camera-link frame)."""
        return (0.0, math.radians(self.pitch_deg), math.radians(self.yaw_deg))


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


class CameraClock:
    """Which physics steps a camera frame is due on, for a frame rate independent of physics.

    Frame ``k`` belongs at time ``k / rate_hz``; it is due on the first physics step ``n`` with
    ``n / physics_rate_hz >= k / rate_hz`` (exact rational arithmetic, so no drift). Step 0 always
    has frame 0. ``rate_hz`` may exceed ``physics_rate_hz``; then some frames share a step and
    :meth:`due` is true on every step.
    """

    def __init__(self, rate_hz: float = 30.0, physics_rate_hz: float = 240.0) -> None:
        self.rate_hz = _positive("rate_hz", rate_hz)
        self.physics_rate_hz = _positive("physics_rate_hz", physics_rate_hz)
        self._ratio = Fraction(self.physics_rate_hz).limit_denominator(10**6) / Fraction(
            self.rate_hz
        ).limit_denominator(10**6)

    def step_of_frame(self, k: int) -> int:
        """The physics step on which frame ``k`` is rendered."""
        return math.ceil(k * self._ratio)

    def frames_up_to(self, step: int) -> int:
        """How many frames are due on steps ``0 .. step`` inclusive."""
        return math.floor(step / self._ratio) + 1

    def due(self, step: int) -> bool:
        """True when a frame is due on physics step ``step`` (>= 0)."""
        if step < 0:
            raise CameraConfigError(f"step must be >= 0, got {step}")
        return step == 0 or self.frames_up_to(step) > self.frames_up_to(step - 1)


# --------------------------------------------------------------------------------------------
# Camera
# --------------------------------------------------------------------------------------------


@dataclass(frozen=True)
class CameraConfig:
    """Everything that defines one camera.

    Attributes:
        intrinsics: pinhole intrinsics (default 320x240, 60 degrees horizontal FOV).
        mount: mount pose on the rover (default forward-looking).
        rate_hz: frame rate, used by :meth:`Camera.clock`.
        renderer: ``"tiny"`` (TinyRenderer) or ``"egl"`` (falls back to tiny with a warning).
        near, far: clipping distances in m.
        depth: also return metric depth (ground truth only).
        segmentation: also return the segmentation mask of body ids (ground truth only).
        shadows: let TinyRenderer cast shadows (slower).
        noise: sim-to-real image noise (all off by default).
    """

    intrinsics: CameraIntrinsics = field(default_factory=CameraIntrinsics.from_fov)
    mount: CameraMount = field(default_factory=CameraMount.forward)
    rate_hz: float = 30.0
    renderer: Renderer = "tiny"
    near: float = 0.02
    far: float = 100.0
    depth: bool = False
    segmentation: bool = False
    shadows: bool = False
    noise: CameraNoise = field(default_factory=CameraNoise)

    def __post_init__(self) -> None:
        if not isinstance(self.intrinsics, CameraIntrinsics):
            raise CameraConfigError(f"intrinsics must be CameraIntrinsics, got {self.intrinsics!r}")
        if not isinstance(self.mount, CameraMount):
            raise CameraConfigError(f"mount must be CameraMount, got {self.mount!r}")
        if not isinstance(self.noise, CameraNoise):
            raise CameraConfigError(f"noise must be CameraNoise, got {self.noise!r}")
        _positive("rate_hz", self.rate_hz)
        if self.renderer not in ("tiny", "egl"):
            raise CameraConfigError(f"renderer must be 'tiny' or 'egl', got {self.renderer!r}")
        self.intrinsics.projection_matrix(self.near, self.far)  # validates near and far


@dataclass(frozen=True, eq=False)
class Frame:
    """One camera image.

    Attributes:
        rgb: (height, width, 3) uint8 image.
        t: capture time in s (with latency, earlier than the time it is delivered).
        index: running number of the capture (0, 1, ...).
        depth: (height, width) float32 metric depth along the optical axis (m), or None.
        seg: (height, width) int32 PyBullet body id per pixel (-1 for background), or None.
    """

    rgb: NDArray[np.uint8]
    t: float
    index: int
    depth: NDArray[np.float32] | None = None
    seg: NDArray[np.int32] | None = None


def egl_plugin_path() -> str | None:
    """File of PyBullet's ``eglRenderer`` plugin, or None when it is not installed."""
    try:
        spec = importlib.util.find_spec("eglRenderer")
    except (ImportError, ValueError):
        return None
    return None if spec is None or spec.origin is None else spec.origin


def enable_egl(client_id: int) -> bool:
    """Load PyBullet's EGL renderer plugin into a client; True on success, False when unavailable.

    Call it right after connecting, before building the scene: bodies created before the plugin
    is loaded become invisible to every renderer of that client. Loading it again is harmless.
    A :class:`Camera` with ``renderer="egl"`` calls this itself when it first renders into a client
    that has no bodies yet; otherwise it checks that EGL is active and, when it is not (or the
    plugin is not installed), logs one warning and renders with TinyRenderer.
    """
    path = egl_plugin_path()
    if path is None:
        return False
    try:
        plugin = pb.loadPlugin(path, "_eglRendererPlugin", physicsClientId=client_id)
    except pb.error:  # pragma: no cover - depends on the machine
        return False
    return plugin >= 0


def egl_active(client_id: int) -> bool:
    """True when a client renders through the EGL plugin.

    Probes with a 4x4 image of empty space (1e5 m up, a 1 cm deep view volume): the two
    renderers clear to different background colours (TinyRenderer white, EGL grey-blue).
    """
    view = view_matrix([0.0, 0.0, 1.0e5], np.eye(3))  # looking straight up
    proj = CameraIntrinsics.from_fov(4, 4, 60.0).gl_projection(0.01, 0.02)
    try:
        rgba = pb.getCameraImage(4, 4, viewMatrix=view, projectionMatrix=proj,
                                 renderer=pb.ER_BULLET_HARDWARE_OPENGL,
                                 flags=pb.ER_NO_SEGMENTATION_MASK, physicsClientId=client_id)[2]
    except pb.error as exc:
        raise CameraConfigError(f"cannot render on PyBullet client {client_id}: {exc}") from exc
    return not bool(np.all(np.asarray(rgba, dtype=np.uint8).reshape(4, 4, 4)[:, :, :3] == 255))


class Camera:
    """An off-screen pinhole camera: :meth:`render` a :class:`Frame` for a body pose.

    The camera owns its noise generator (``rng``, by default ``default_rng(config.noise.seed)``),
    its latency buffer and the pose of its previous capture (for motion blur); give every rover
    camera its own :class:`Camera`.
    """

    def __init__(self, config: CameraConfig | None = None, rng: np.random.Generator | None = None):
        self.config = config if config is not None else CameraConfig()
        self.rng = rng if rng is not None else np.random.default_rng(self.config.noise.seed)
        self._proj = {
            name: self.config.intrinsics.gl_projection(self.config.near, self.config.far, name)
            for name in _PIXEL_SHIFT
        }
        self._latency = LatencyBuffer(self.config.noise.latency_frames)
        self._last: tuple[float, RigidPose] | None = None
        self._index = 0
        self._backends: dict[int, Renderer] = {}
        self._warned_egl = False

    @property
    def intrinsics(self) -> CameraIntrinsics:
        return self.config.intrinsics

    @property
    def mount(self) -> CameraMount:
        return self.config.mount

    def clock(self, physics_rate_hz: float = 240.0) -> CameraClock:
        """A :class:`CameraClock` for this camera's ``rate_hz`` at the given physics rate."""
        return CameraClock(self.config.rate_hz, physics_rate_hz)

    def project_world(self, body_pose: RigidPose, points_world: ArrayLike) -> FloatArray:
        """Pixels (N, 2) where world points land for a body pose (nan for points behind)."""
        return self.intrinsics.project(self.mount.world_to_camera(body_pose, points_world))

    def backend(self, client_id: int) -> Renderer:
        """The renderer this camera uses on a client (decided on first use, then cached).

        ``"egl"`` when the client renders through the EGL plugin: either it was enabled before
        the scene was built (:func:`enable_egl`), or this camera asked for EGL and the client had
        no bodies yet, so the camera loaded the plugin. Otherwise ``"tiny"``; a camera that asked
        for EGL then logs one warning. (A client with the plugin renders everything through
        EGL, so a ``"tiny"`` camera there gets ``"egl"`` too, and its projection follows.)
        """
        backend = self._backends.get(client_id)
        if backend is not None:
            return backend
        active = egl_active(client_id)
        reason = ""
        if not active and self.config.renderer == "egl":
            if egl_plugin_path() is None:
                reason = "the eglRenderer plugin is not installed"
            elif pb.getNumBodies(physicsClientId=client_id) > 0:
                reason = ("EGL was not enabled before the scene was built (call "
                          "robots.camera.enable_egl(client) right after connecting)")
            else:
                active = enable_egl(client_id)
                reason = "the eglRenderer plugin failed to load"
            if not active and not self._warned_egl:
                logger.warning("EGL renderer unavailable on client %d: %s; rendering with "
                               "TinyRenderer instead", client_id, reason)
                self._warned_egl = True
        backend = "egl" if active else "tiny"
        self._backends[client_id] = backend
        return backend

    def _render_raw(
        self, client_id: int, body_pose: RigidPose, want_depth: bool, want_seg: bool
    ) -> tuple[NDArray[np.uint8], NDArray[np.float32] | None, NDArray[np.int32] | None]:
        cfg = self.config
        k = cfg.intrinsics
        p_wc, r_wc = cfg.mount.camera_pose(body_pose)
        flags = 0 if want_seg else pb.ER_NO_SEGMENTATION_MASK
        backend = self.backend(client_id)
        renderer = pb.ER_BULLET_HARDWARE_OPENGL if backend == "egl" else pb.ER_TINY_RENDERER
        proj = self._proj[backend]
        try:
            _, _, rgba, depth_buf, seg = pb.getCameraImage(
                k.width,
                k.height,
                viewMatrix=view_matrix(p_wc, r_wc),
                projectionMatrix=proj,
                renderer=renderer,
                shadow=1 if cfg.shadows else 0,
                flags=flags,
                physicsClientId=client_id,
            )
        except pb.error as exc:
            raise CameraConfigError(
                f"cannot render on PyBullet client {client_id}: {exc}"
            ) from exc
        rgb = np.asarray(rgba, dtype=np.uint8).reshape(k.height, k.width, 4)[:, :, :3]
        depth = None
        if want_depth:
            d = np.asarray(depth_buf, dtype=np.float64).reshape(k.height, k.width)
            n, f = cfg.near, cfg.far
            depth = (f * n / (f - (f - n) * d)).astype(np.float32)
        mask = None
        if want_seg:
            mask = np.asarray(seg, dtype=np.int32).reshape(k.height, k.width)
        return np.ascontiguousarray(rgb), depth, mask

    def render(self, client_id: int, body_pose: RigidPose, t: float = 0.0) -> Frame:
        """Render what the camera sees from ``body_pose`` at time ``t``, with the configured noise.

        With motion blur, the image is the mean of ``blur_samples`` renders at poses interpolated
        between the previous capture's pose and this one over the last ``blur_exposure_s``
        seconds (no blur on the first capture). Depth and segmentation are the sharp,
        noise-free ground truth at ``body_pose``. With a latency of N frames the frame returned
        is the one captured N calls ago (the oldest one while fewer than N exist).
        """
        if not isinstance(body_pose, RigidPose):
            raise CameraConfigError(
                f"body_pose must be a RigidPose, got {type(body_pose).__name__}"
            )
        t = _finite("t", t)
        cfg, noise = self.config, self.config.noise
        img, depth, seg = self._render_raw(client_id, body_pose, cfg.depth, cfg.segmentation)
        blurred: FloatArray | None = None
        if noise.blur_exposure_s > 0.0 and noise.blur_samples > 1 and self._last is not None:
            t0, pose0 = self._last
            span = t - t0
            if span > 0.0:
                acc = img.astype(np.float64)
                for i in range(1, noise.blur_samples):
                    back = noise.blur_exposure_s * i / (noise.blur_samples - 1)
                    s = max(0.0, 1.0 - back / span)
                    sub_pose = pose0.interpolate(body_pose, s)
                    sub, _, _ = self._render_raw(client_id, sub_pose, False, False)
                    acc += sub
                blurred = acc / noise.blur_samples
        self._last = (t, body_pose)
        if blurred is None and noise.pixel_std == 0.0 and noise.brightness_jitter == 0.0:
            rgb = img  # noise off: the rendered bytes as they are (no float round trip)
        else:
            rgb = apply_photometric_noise(img if blurred is None else blurred, noise, self.rng)
        frame = Frame(rgb=rgb, t=t, index=self._index, depth=depth, seg=seg)
        self._index += 1
        return self._latency.push(frame)
