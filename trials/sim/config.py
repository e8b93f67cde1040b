"""Settings and results of a trial: :class:`TrialConfig` in, :class:`TrialResult` out.

The strategy parameters scale with the world (:func:`default_supervisor_config`);
:func:`trial_settings` is the JSON form recorded in a trial's metadata and ``results.json``.
"""

from __future__ import annotations

import functools
from dataclasses import asdict, dataclass, field, fields
from typing import TYPE_CHECKING, Any

import numpy as np

from contract.checks import MAX_SEED, check_int, check_number
from contract.percept import Percept
from controllers.supervisor import SupervisorConfig
from robots.camera import CameraConfigError, CameraIntrinsics, CameraMount
from robots.camera_noise import CameraNoise, CameraNoiseError
from robots.odometry import OdometryNoiseModel
from robots.urdf import RoverSpec
from trials.sim.stream import SwitchEvent
from trials.sim.vehicle import (
    TrialConfigError,
    VehicleConfig,
    VehicleLog,
    check_vehicles,
    spec_name,
)
from worlds.types import World

if TYPE_CHECKING:
    from vision.estimator import EstimatorConfig

FOLLOWER, LEADER = "follower", "leader"
CAMERA_MOUNT = CameraMount.forward()  # every vehicle's camera (rendering and the metrics)
#: the longest trial (simulated s): an hour, 90 times the paper's 40 s runs
MAX_TIMEOUT_S = 3600.0
#: the highest physics rate (Hz)
MAX_PHYSICS_HZ = 10000.0
#: TrialConfig's calibration errors of the cameras' mount, deg
MOUNT_ERRORS = ("mount_yaw_error_deg", "mount_pitch_error_deg", "mount_roll_error_deg")
#: TrialConfig's calibration errors of the cameras' intrinsics: focal length (fraction) and
#: principal point (px)
INTRINSICS_ERRORS = ("focal_error_frac", "principal_x_error_px", "principal_y_error_px")


@functools.cache  # a function of the default specs alone; each TrialConfig checks against it
def top_speed() -> float:
    """The fastest the trial's rovers drive (m/s): the follower's and the leader's
    :class:`~robots.urdf.RoverSpec` with the default :class:`~robots.drive.DriveLimits`, straight
    ahead with both wheels at their speed limit (1.5 m/s: 0.05 m x 30 rad/s)."""
    return min(spec.drive().top_speed for spec in (RoverSpec(), RoverSpec.leader()))


@dataclass(frozen=True)
class TrialConfig:
    """Settings of one trial. Its lengths and speeds (``leader_ahead``, each vehicle's
    ``behind_m``, ``speed``) are given at scale 1, as a world file's are, and scale with the
    world's ``scale``; times do not, nor do the rover's body and its camera mount.

    Attributes:
        world: bundled world name or path of a world file.
        scale: world scale (1 = the field's metres).
        seed: one seed for everything random (entry pose, noise).
        perception: the follower's perception: ``"truth"``, ``"vision"``, ``"blind"`` (the
            ablation of vision: every landmark dead-reckoned from memory and the odometry, no
            image measured nor rendered), a ``"module:factory"`` spec or a factory.
        controller: the follower's controller: ``"plan"`` (what the world's plan names),
            ``"supervisor"``, ``"tau-balancing"``, a spec or a factory.
        leader: add a marked leader rover (truth perception) ahead of the follower.
        vehicles: the trial's vehicles, any number (:class:`VehicleConfig`); the first is the
            subject, whose percepts, frames and metrics are the trial's. ``None``: the
            follower (``perception``, ``controller``) and, with ``leader``, the leader
            ``leader_ahead`` ahead of it.
        timeout_s: simulated seconds before the trial ends as a timeout (a time: the same
            at every scale).
        speed: forward speed of the rovers (m/s) at scale 1; they drive at
            :attr:`drive_speed`, ``speed * scale``, so times-to-transit, loom and the
            trial's timings are the same at every scale (docs/worlds.md, "Scale"), at most
            their top speed (:func:`top_speed`, 1.5 m/s); a turn may lower the speed the
            wheels reach (the curvature is kept).
        physics_hz, camera_hz: fixed rates; control runs at the camera rate.
        width, height, hfov_deg: the forward camera.
        entry_noise: draw the start pose from the world's Gaussian entry model (else its mean).
        leader_ahead: distance (m) at scale 1 the follower starts behind the leader along the
            corridor (the entry model's mean heading): ``leader_ahead * scale`` in the trial's
            world, as the distance offset ``D`` scales (:func:`default_supervisor_config`,
            2.5 m at scale 1 like ``leader_ahead``); the leader enters at the drawn entry pose
            as any vehicle does, the follower with the same heading.
        render_frames: render the subject's camera frames whatever its perception (for video
            or recording sinks).
        overlay: draw the vision debug overlay into each of the subject's frame samples.
        supervisor: strategy parameters (``None``: :func:`default_supervisor_config`).
        vision: the settings of every ``"vision"`` perceiver's estimator
            (:class:`vision.estimator.EstimatorConfig`; ``None``: its defaults). They go into
            the trial's recording, so a replay of it measures with them.
        odometry_noise: the distributions each rover's odometry noise is drawn from
            (:class:`robots.odometry.OdometryNoiseModel`; its default is realistic wheel
            odometry, ``OdometryNoiseModel.none()`` is perfect odometry).
        pixel_std: camera pixel noise (intensity units of 255), 0 for noise-free images.
        blur_exposure_s, blur_samples, brightness_jitter, latency_frames: the rest of the
            camera noise model (:class:`robots.camera_noise.CameraNoise`, all off by default):
            motion blur over an exposure (s) from that many sub-frame renders, a per-frame
            brightness gain's standard deviation, and frames of latency.
        jpeg_quality: 0 (the default) for cameras that deliver raw pixels; 1..100 for cameras
            that stream JPEG at that quality, as USB cameras streaming MJPEG do: perception
            sees each frame as decoded from the camera's bytes, and recordings and ROS 2 bags
            with JPEG frames keep those bytes, so their replay is exact
            (docs/recording.md, "A camera that streams JPEG").
        camera_intrinsics: the cameras' pinhole intrinsics instead of ``width``, ``height``,
            ``hfov_deg`` (e.g. from a ROS ``camera_info`` YAML, :func:`trials.sim.camera_file.
            camera_file_settings`); its size must equal ``width`` x ``height``.
        camera_mount: the cameras' mount (``None``: forward, the default offset, level); only
            forward mounts, as the corridor metrics measure the field of view ahead.
        mount_yaw_error_deg, mount_pitch_error_deg, mount_roll_error_deg: a calibration error
            (deg, 0 by default): the cameras as mounted are turned left, pitched down and
            rolled (left side up) by this much from ``camera_mount``, which is what
            perception, the recordings and their ``/tf_static`` are told
            (:meth:`calibrated_mount`); the images are rendered at :meth:`mounted`.
        focal_error_frac, principal_x_error_px, principal_y_error_px: a calibration error of
            the intrinsics (0 by default): the cameras' focal lengths are ``1 +
            focal_error_frac`` times those of :meth:`intrinsics` (the calibration perception
            and the recordings are told) and their principal point is that many pixels right
            and down of it; the images are rendered with :meth:`rendered_intrinsics`.
    """

    world: str = "bamberger-corridor"
    scale: float = 1.0
    seed: int = 0
    perception: Any = "vision"
    leader: bool = False
    timeout_s: float = 40.0
    speed: float = 1.0
    physics_hz: float = 240.0
    camera_hz: float = 30.0
    width: int = 320
    height: int = 240
    hfov_deg: float = 90.0
    entry_noise: bool = True
    leader_ahead: float = 2.5
    render_frames: bool = False
    overlay: bool = False
    supervisor: SupervisorConfig | None = None
    vision: EstimatorConfig | None = None
    odometry_noise: OdometryNoiseModel = OdometryNoiseModel()
    pixel_std: float = 2.0
    controller: Any = "plan"
    vehicles: tuple[VehicleConfig, ...] | None = None
    blur_exposure_s: float = 0.0
    blur_samples: int = 5
    brightness_jitter: float = 0.0
    latency_frames: int = 0
    jpeg_quality: int = 0
    camera_intrinsics: CameraIntrinsics | None = None
    camera_mount: CameraMount | None = None
    mount_yaw_error_deg: float = 0.0
    mount_pitch_error_deg: float = 0.0
    mount_roll_error_deg: float = 0.0
    focal_error_frac: float = 0.0
    principal_x_error_px: float = 0.0
    principal_y_error_px: float = 0.0

    def __post_init__(self) -> None:
        check_int("seed", self.seed, error=TrialConfigError, ge=0, le=MAX_SEED)
        for name in ("scale", "timeout_s", "speed", "physics_hz", "camera_hz", "leader_ahead"):
            check_number(name, getattr(self, name), error=TrialConfigError, gt=0)
        check_number("timeout_s", self.timeout_s, error=TrialConfigError, le=MAX_TIMEOUT_S)
        check_number("physics_hz", self.physics_hz, error=TrialConfigError, le=MAX_PHYSICS_HZ)
        check_number("hfov_deg", self.hfov_deg, error=TrialConfigError, gt=0, lt=180)
        self._check_speed()
        if not isinstance(self.odometry_noise, OdometryNoiseModel):
            raise TrialConfigError(f"odometry_noise must be an OdometryNoiseModel, got "
                                   f"{self.odometry_noise!r}")
        check_number("pixel_std", self.pixel_std, error=TrialConfigError, ge=0)
        if self.vision is not None and not _is_estimator_config(self.vision):
            raise TrialConfigError(f"vision must be a vision.estimator.EstimatorConfig or None, "
                                   f"got {self.vision!r}")
        try:
            self.camera_noise_model()
        except CameraNoiseError as exc:
            raise TrialConfigError(f"camera noise: {exc}") from None
        self._check_camera()
        if self.camera_hz > self.physics_hz:
            raise TrialConfigError(f"camera_hz ({self.camera_hz}) must not exceed physics_hz "
                                   f"({self.physics_hz})")
        if self.blur_exposure_s > 1.0 / self.camera_hz:
            raise TrialConfigError(f"blur_exposure_s ({self.blur_exposure_s:g} s) must not "
                                   f"exceed the frame period 1/camera_hz "
                                   f"({1.0 / self.camera_hz:.4g} s)")
        for name in ("width", "height"):
            check_int(name, getattr(self, name), error=TrialConfigError, ge=16, le=4096)
        if self.vehicles is not None:
            object.__setattr__(self, "vehicles", tuple(self.vehicles))
        check_vehicles(self.vehicle_configs())

    def _check_speed(self) -> None:
        """The rovers drive at ``speed * scale`` (:attr:`drive_speed`): at most their top
        speed, else the wheels would cap it without a word."""
        top = top_speed()
        drive_speed = self.speed * self.scale
        if drive_speed > top:
            drive = RoverSpec().drive()
            at = "" if self.scale == 1.0 else f" (x scale {self.scale:g}: {drive_speed:g} m/s)"
            raise TrialConfigError(
                f"speed {self.speed:g} m/s{at} is above the rovers' top speed {top:g} m/s (wheel "
                f"radius {drive.wheel_radius:g} m x wheel speed limit "
                f"{drive.limits.max_wheel_speed_rad_s:g} rad/s)")

    def _check_camera(self) -> None:
        intr, mount = self.camera_intrinsics, self.camera_mount
        if intr is not None:
            if not isinstance(intr, CameraIntrinsics):
                raise TrialConfigError(f"camera_intrinsics must be CameraIntrinsics, got "
                                       f"{intr!r}")
            if (intr.width, intr.height) != (self.width, self.height):
                raise TrialConfigError(
                    f"camera_intrinsics are {intr.width}x{intr.height} but width x height is "
                    f"{self.width}x{self.height}; set both from the same camera")
        if mount is not None and (not isinstance(mount, CameraMount)
                                  or mount.kind != "forward"):
            raise TrialConfigError(f"camera_mount must be a forward CameraMount, got {mount!r}")
        for name in MOUNT_ERRORS:
            check_number(name, getattr(self, name), error=TrialConfigError)
        try:
            self.mounted()
        except CameraConfigError as exc:
            raise TrialConfigError(f"the camera as mounted (camera_mount turned by "
                                   f"{', '.join(MOUNT_ERRORS)}): {exc}") from None
        check_number("focal_error_frac", self.focal_error_frac, error=TrialConfigError,
                     gt=-0.5, lt=1.0)
        for name in INTRINSICS_ERRORS[1:]:
            check_number(name, getattr(self, name), error=TrialConfigError)
        k = self.intrinsics()
        if not (abs(self.principal_x_error_px) <= k.width / 4
                and abs(self.principal_y_error_px) <= k.height / 4):
            raise TrialConfigError(
                f"principal_x_error_px and principal_y_error_px must be within a quarter of the "
                f"image ({k.width / 4:g}, {k.height / 4:g} px), got "
                f"{self.principal_x_error_px!r}, {self.principal_y_error_px!r}")

    def rendered_intrinsics(self) -> CameraIntrinsics:
        """The cameras' intrinsics as they are: :meth:`intrinsics` with the calibration errors
        (the same object when they are 0)."""
        k = self.intrinsics()
        if not (self.focal_error_frac or self.principal_x_error_px
                or self.principal_y_error_px):
            return k
        f = 1.0 + self.focal_error_frac
        return CameraIntrinsics(k.width, k.height, k.fx * f, k.fy * f,
                                k.cx + self.principal_x_error_px,
                                k.cy + self.principal_y_error_px)

    def calibrated_mount(self) -> CameraMount:
        """The cameras' mount as perception is told it: ``camera_mount`` or the default."""
        return self.camera_mount or CAMERA_MOUNT

    def mounted(self) -> CameraMount:
        """The cameras' mount as they sit on the rover: :meth:`calibrated_mount` turned by the
        mount errors (the mount itself when they are 0)."""
        m = self.calibrated_mount()
        if not (self.mount_yaw_error_deg or self.mount_pitch_error_deg
                or self.mount_roll_error_deg):
            return m
        return CameraMount(m.kind, m.offset_m, m.pitch_deg + self.mount_pitch_error_deg,
                           m.yaw_offset_deg + self.mount_yaw_error_deg,
                           m.roll_deg + self.mount_roll_error_deg)

    def camera_noise_model(self) -> CameraNoise:
        """The cameras' noise model from :attr:`pixel_std` and the other noise fields."""
        return CameraNoise(pixel_std=self.pixel_std, blur_exposure_s=self.blur_exposure_s,
                           blur_samples=self.blur_samples,
                           brightness_jitter=self.brightness_jitter,
                           latency_frames=self.latency_frames,
                           jpeg_quality=self.jpeg_quality)

    def intrinsics(self) -> CameraIntrinsics:
        """The cameras' intrinsics: :attr:`camera_intrinsics` or those of ``width``,
        ``height`` and ``hfov_deg``."""
        if self.camera_intrinsics is not None:
            return self.camera_intrinsics
        return CameraIntrinsics.from_fov(self.width, self.height, self.hfov_deg)

    def vehicle_configs(self) -> tuple[VehicleConfig, ...]:
        """The trial's vehicles, subject first (see :attr:`vehicles`)."""
        if self.vehicles is not None:
            return self.vehicles
        follower = VehicleConfig(FOLLOWER, self.perception, self.controller,
                                 follows=LEADER if self.leader else None,
                                 behind_m=self.leader_ahead if self.leader else 0.0)
        if not self.leader:
            return (follower,)
        return (follower, VehicleConfig(LEADER, "truth"))

    @property
    def drive_speed(self) -> float:
        """The rovers' forward speed (m/s) in the scaled world: ``speed * scale``."""
        return self.speed * self.scale

    @property
    def subject_perception(self) -> str:
        """The subject's perception setting, as a name (a spec or a factory's name)."""
        return spec_name(self.vehicle_configs()[0].perception)


def default_supervisor_config(world: World) -> SupervisorConfig:
    """Strategy parameters for a world: lengths scale with the world (values for scale 1)."""
    s = world.scale
    return SupervisorConfig(
        following_gain=2.0 / s,
        circling_radius=1.5 * s,
        distance_offset=2.5 * s,
        intersubjective_distance=world.vehicle.intersubjective_distance,
        safety_radius=0.45 * s,
        horizon_s=1.5,
        length_scale=s,
    )


@dataclass(frozen=True)
class TrialResult:
    """What a trial produced.

    Attributes:
        config: the settings.
        outcome: ``"goal"``, ``"collision"``, ``"out_of_bounds"`` or ``"timeout"``.
        t_end: simulated time at the end (s).
        logs: per-vehicle logs, by vehicle name.
        percepts: the subject's percepts, one per control tick.
        truth_percepts: the subject's exact percepts at the same ticks (for error statistics).
        switches: every switch of every vehicle.
        metrics: JSON-ready numbers of the subject (see
            :meth:`trials.sim.task.CorridorTask.metrics`).
        collided_with: obstacle id of a collision, else ``None``.
        wall_s: wall-clock seconds of the loop; ``timing``: seconds per stage.
        vehicle_percepts, vehicle_truth: every vehicle's percepts and exact percepts.
        vehicle_metrics: every vehicle's metrics (the subject's are :attr:`metrics`).
        supervisor: the strategy parameters the supervisors used.
        tick_timing: seconds per stage in each control tick (one camera frame per vehicle with
            a camera), for ``loomlab run --profile``; ``timing`` holds their sums.
    """

    config: TrialConfig
    world: World
    outcome: str
    t_end: float
    logs: dict[str, VehicleLog]
    percepts: list[Percept]
    truth_percepts: list[Percept]
    switches: list[SwitchEvent]
    metrics: dict[str, Any]
    collided_with: str | None
    wall_s: float
    timing: dict[str, float]
    vehicle_percepts: dict[str, list[Percept]] = field(default_factory=dict)
    vehicle_truth: dict[str, list[Percept]] = field(default_factory=dict)
    vehicle_metrics: dict[str, dict[str, Any]] = field(default_factory=dict)
    supervisor: SupervisorConfig | None = None
    tick_timing: dict[str, list[float]] = field(default_factory=dict)

    @property
    def subject(self) -> str:
        """The subject vehicle's name."""
        return next(iter(self.logs))

    def path(self, vehicle: str | None = None) -> np.ndarray:
        """(T, 2) true positions of a vehicle (default: the subject)."""
        return np.asarray(self.logs[vehicle or self.subject].pose, float)[:, :2]


def _is_estimator_config(value: Any) -> bool:
    from vision.estimator import EstimatorConfig  # imported when a trial sets one

    return isinstance(value, EstimatorConfig)


def trial_settings(config: TrialConfig, supervisor: SupervisorConfig | None) -> dict[str, Any]:
    """The JSON-ready settings of a trial for its metadata (factories by name); ``vision``
    only when the trial sets it (a replay of the recording measures with it)."""
    out: dict[str, Any] = {}
    for k, v in vars(config).items():
        if k == "supervisor" or (k == "vision" and v is None):
            continue  # the supervisor's is below; default vision settings are not written
        if k in ("perception", "controller"):
            out[k] = spec_name(v)
        elif k == "vehicles":
            out[k] = None if v is None else [  # every field, so the list rebuilds them
                {**{f.name: getattr(c, f.name) for f in fields(c)},
                 "perception": spec_name(c.perception), "controller": spec_name(c.controller)}
                for c in v]
        else:
            out[k] = asdict(v) if hasattr(v, "__dataclass_fields__") else v
    out["supervisor"] = asdict(supervisor) if supervisor is not None else None
    return out
