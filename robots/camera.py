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
with TinyRenderer). With TinyRenderer, no shadows and a scene's culler, the ground plane is
drawn in numpy (:mod:`robots.ground_render`) and TinyRenderer draws only the rest.
"""

from __future__ import annotations

import importlib.util
import logging
import math
from dataclasses import dataclass, field
from fractions import Fraction

import cv2
import numpy as np
import pybullet as pb
from numpy.typing import ArrayLike, NDArray

from robots.camera_model import (  # noqa: F401 - the camera model, re-exported
    _PIXEL_SHIFT,
    MOUNT_YAW_DEG,
    CameraConfigError,
    CameraIntrinsics,
    CameraMount,
    MountKind,
    Renderer,
    RigidPose,
    _finite,
    _positive,
    body_from_camera,
    quat_to_matrix,
    view_matrix,
)
from robots.camera_noise import CameraNoise, LatencyBuffer, apply_photometric_noise, jpeg_stage
from robots.culling import FrustumCuller
from robots.ground_render import GroundRenderer

logger = logging.getLogger(__name__)

FloatArray = NDArray[np.float64]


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
        jpeg: the camera's own JPEG bytes, which ``rgb`` is decoded from, when it streams JPEG
            (:attr:`robots.camera_noise.CameraNoise.jpeg_quality`); else None.
    """

    rgb: NDArray[np.uint8]
    t: float
    index: int
    depth: NDArray[np.float32] | None = None
    seg: NDArray[np.int32] | None = None
    jpeg: bytes | None = None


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
    camera its own :class:`Camera`. With a ``culler`` (:class:`robots.culling.FrustumCuller`,
    shared by the cameras of one client) it hides the static scenery outside its view before
    each render on the culler's client; the image is the same. When that culler knows the
    scene's ground (:class:`robots.ground_render.GroundPlane`) and the camera renders with
    TinyRenderer without shadows, TinyRenderer draws everything but the ground and the camera
    draws the ground in numpy (:meth:`ground_renderer`): pixels differ from TinyRenderer's on
    about 1e-5 of a frame (tests/test_ground_render.py), and depth and segmentation hold the
    plane's depth and tile ids as before.
    """

    def __init__(self, config: CameraConfig | None = None, rng: np.random.Generator | None = None,
                 culler: FrustumCuller | None = None):
        self.config = config if config is not None else CameraConfig()
        self.culler = culler  # hides scenery out of view before each render on its client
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

    def ground_renderer(self, client_id: int) -> GroundRenderer | None:
        """The culler's ground renderer when this camera draws the ground in numpy on a
        client: TinyRenderer (not EGL), no shadows, and a culler of that client that knows the
        scene's standard ground (:class:`robots.ground_render.GroundPlane`); else None, and
        TinyRenderer draws the ground's tiles."""
        c = self.culler
        if (c is None or c.client_id != client_id or c.ground is None or self.config.shadows
                or self.backend(client_id) != "tiny"):
            return None
        return c.ground_renderer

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
        view = view_matrix(p_wc, r_wc)
        ground = self.ground_renderer(client_id)
        if self.culler is not None and self.culler.client_id == client_id:
            self.culler.apply(p_wc, r_wc, k, cfg.near, cfg.far, hide_ground=ground is not None)
        try:
            _, _, rgba, depth_buf, seg = pb.getCameraImage(
                k.width,
                k.height,
                viewMatrix=view,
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
        rgba = np.asarray(rgba, dtype=np.uint8).reshape(k.height, k.width, 4)
        if ground is not None:  # the ground where no object fragment is nearer
            depth_buf = np.require(np.asarray(depth_buf, np.float32).reshape(k.height, k.width),
                                   requirements=("C", "W"))
            seg = (np.require(np.asarray(seg, np.int32).reshape(k.height, k.width),
                              requirements=("C", "W")) if want_seg else None)
            rgba = np.require(rgba, requirements=("C", "W"))
            ground.draw(rgba, depth_buf, seg, view, proj, cfg.near, cfg.far)
        # The RGB bytes as a new contiguous array: OpenCV's SIMD channel drop takes 0.01 ms of
        # a 320x240 frame, numpy's strided copy 0.3 ms.
        rgb = cv2.cvtColor(np.ascontiguousarray(rgba), cv2.COLOR_RGBA2RGB)
        depth = None
        if want_depth:
            d = np.asarray(depth_buf, dtype=np.float64).reshape(k.height, k.width)
            n, f = cfg.near, cfg.far
            depth = (f * n / (f - (f - n) * d)).astype(np.float32)
        mask = None
        if want_seg:
            mask = np.asarray(seg, dtype=np.int32).reshape(k.height, k.width)
        return rgb, depth, mask

    def render(self, client_id: int, body_pose: RigidPose, t: float = 0.0) -> Frame:
        """Render what the camera sees from ``body_pose`` at time ``t``, with the configured noise.

        With motion blur, the image is the mean of ``blur_samples`` renders at poses interpolated
        between the previous capture's pose and this one over the last ``blur_exposure_s``
        seconds (no blur on the first capture). Depth and segmentation are the sharp,
        noise-free ground truth at ``body_pose``. A camera that streams JPEG encodes the noisy
        image and returns what decodes from its bytes (:attr:`Frame.jpeg`). With a latency of
        N frames the frame returned is the one captured N calls ago (the oldest one while fewer
        than N exist).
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
        jpeg = None
        if noise.jpeg_quality > 0:
            rgb, jpeg = jpeg_stage(rgb, noise.jpeg_quality)
        frame = Frame(rgb=rgb, t=t, index=self._index, depth=depth, seg=seg, jpeg=jpeg)
        self._index += 1
        return self._latency.push(frame)
