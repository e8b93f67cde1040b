"""A trial: a world, any number of vehicles, their perceivers and controllers, at fixed rates.

A :class:`Trial` runs in the spirit of dm_control's physics / task / agent split:

- a :class:`~trials.sim.simulation.Simulation` owns the PyBullet DIRECT client, the world's
  scene and the physics step;
- :class:`~trials.sim.vehicle.Vehicle` s, each a rover body with its camera and odometry, a
  perceiver (:class:`contract.protocols.Perceiver`) and a controller
  (:class:`contract.protocols.Controller`), as the config's
  :class:`~trials.sim.vehicle.VehicleConfig` s say;
- a :class:`~trials.sim.task.CorridorTask` decides when the trial ends (goal, collision,
  bounds) and computes the metrics.

Physics runs at ``physics_hz`` (240 Hz); camera, perception and control at ``camera_hz`` (30
Hz). Controllers never see a pose: they read percepts. The leader–follower pair is the case of
two vehicles (``TrialConfig(leader=True)``); ``TrialConfig(vehicles=...)`` lists any number.

With vision, a remembered landmark that the images did not measure (outside the field of view,
occluded, too few tracks) is dead-reckoned from its remembered position and the corrected pose
(``support = 0``); the metrics report how often landmarks in view were measured.

:meth:`Trial.run` returns a :class:`TrialResult` (trajectories, percepts, switches, metrics)
and feeds every sink the trial stream of :mod:`trials.sim.stream`; it is a loop over
:meth:`Trial.start`, the trial stepped one control tick at a time
(:class:`trials.sim.stepping.TrialRun`, what the Gymnasium environments of :mod:`trials.gym`
drive).

Random streams (all from the one ``seed``): the entry pose uses ``default_rng(seed)``; the
first vehicle's odometry noise is drawn from ``[seed, 1]``, its odometry's white noise from
``[seed, 1, 1]`` and its camera noise from ``[seed, 2]``; vehicle ``k >= 1`` uses
``[seed, 3, k, 0]``, ``[seed, 3, k, 1]`` and ``[seed, 3, k, 2]``.
"""

from __future__ import annotations

import logging
import math
from collections.abc import Callable, Sequence
from importlib import metadata
from typing import Any

import numpy as np

from robots.camera import Camera, CameraConfig
from robots.odometry import Pose2D
from robots.rover import Rover
from robots.urdf import RoverSpec
from trials.sim.config import (
    FOLLOWER,
    LEADER,
    TrialConfig,
    TrialResult,
    default_supervisor_config,
    trial_settings,
)
from trials.sim.fit import trial_fit_problem
from trials.sim.perception import TruthPerception
from trials.sim.plugins import PluginError, load_factory
from trials.sim.simulation import Simulation
from trials.sim.stepping import TrialRun
from trials.sim.stream import (
    CameraInfo,
    GuardedSink,
    TrialMeta,
    TrialSink,
)
from trials.sim.task import TAU_WINDOW_S, CorridorTask, in_view, primitive_landmarks, vision_share
from trials.sim.vehicle import (
    CONTROLLERS,
    PERCEPTIONS,
    TrialConfigError,
    Vehicle,
    VehicleConfig,
    VehicleContext,
    VehicleLog,
    build_controller,
    build_perceiver,
    builtin_controller,
    builtin_name,
    uses_camera,
)
from worlds.geometry import WorldGeometry
from worlds.loader import load_world

log = logging.getLogger(__name__)

__all__ = ["FOLLOWER", "LEADER", "PERCEPTIONS", "TAU_WINDOW_S", "Trial", "TrialConfig",
           "TrialConfigError", "TrialResult", "TrialRun", "VehicleConfig", "VehicleLog",
           "check_config", "default_supervisor_config", "in_view", "primitive_landmarks",
           "trial_settings", "vision_share"]

def check_config(config: TrialConfig) -> None:
    """Every check a trial makes before its physics runs, without running any: the world (name
    or file, at the scale), whether the rovers fit it (:mod:`trials.sim.fit`), and the
    vehicles' perceptions and controllers (:meth:`Trial.check`). ``TrialConfig`` checked its
    own fields when it was made.

    Raises:
        ValueError: (``TrialConfigError``, ``WorldFileError``, ...) naming the setting.
        OSError: a world file that cannot be read.
    """
    Trial(config).check()


def _versions() -> dict[str, str]:
    out = {}
    for dist in ("loomlab", "pybullet", "numpy", "opencv-contrib-python-headless"):
        try:
            out[dist] = metadata.version(dist)
        except metadata.PackageNotFoundError:
            out[dist] = "unknown"
    return out


def _streams(seed: int, k: int) -> tuple[list[int], list[int], list[int]]:
    """Seed sequences of vehicle ``k``'s odometry-noise draw, odometry white noise and camera
    (see the module docstring)."""
    if k == 0:
        return [seed, 1], [seed, 1, 1], [seed, 2]
    return [seed, 3, k, 0], [seed, 3, k, 1], [seed, 3, k, 2]


class Trial:
    """One closed-loop trial (see the module docstring).

    Args:
        config: settings.
        sinks: observers of the trial stream (each wrapped in a :class:`GuardedSink`).
        progress: called as ``progress(t, timeout_s)`` once per control tick.
    """

    def __init__(self, config: TrialConfig | None = None, sinks: Sequence[TrialSink] = (),
                 progress: Callable[[float, float], None] | None = None) -> None:
        self.config = config if config is not None else TrialConfig()
        self.world = load_world(self.config.world, scale=self.config.scale)
        self.geometry = WorldGeometry(self.world)
        self.task = CorridorTask(self.world, self.geometry)
        self.sinks = [s if isinstance(s, GuardedSink) else GuardedSink(s) for s in sinks]
        self.progress = progress
        self.supervisor_config = self.config.supervisor or default_supervisor_config(self.world)
        self._check_fit()
        self._check_supervisor_used()
        self.remembered = {lm.id: lm.position for lm in self.world.landmarks}
        self.truth = TruthPerception(self.remembered)

    # -- set-up -------------------------------------------------------------------------------

    def _check_fit(self) -> None:
        """Refuse a world scale at which the rovers do not fit (:mod:`trials.sim.fit`)."""
        why = trial_fit_problem(self.config, self.world, self.geometry, self.supervisor_config)
        if why is not None:
            raise TrialConfigError(why)

    def _check_supervisor_used(self) -> None:
        """Refuse strategy settings (``supervisor``) that no vehicle would use: every vehicle
        runs tau balancing (``--set supervisor.*`` in a wall corridor was silently ignored).
        A plug-in controller may read them from its context, so with one they stand."""
        if self.config.supervisor is None:
            return
        runs = [builtin_name(vc.controller, self.world) for vc in self.config.vehicle_configs()]
        if None not in runs and "supervisor" not in runs:
            raise TrialConfigError(
                f"supervisor settings: no vehicle runs the switching supervisor (each drives "
                f"tau-balancing in world {self.world.name!r}), so they would be ignored")

    def _entry_pose(self, rng: np.random.Generator, footprint_m: float) -> Pose2D:
        """The mean entry pose, or with ``entry_noise`` a draw from the world's entry model
        clipped to the part of the entry line where a footprint of radius ``footprint_m``
        touches nothing (:meth:`~worlds.geometry.WorldGeometry.entry_span`)."""
        start = self.world.start
        if self.config.entry_noise:
            pos, head = start.sample(rng, 1, span=self.geometry.entry_span(footprint_m))
            return Pose2D(float(pos[0, 0]), float(pos[0, 1]), float(head[0]))
        x, y, th = start.pose()
        return Pose2D(x, y, th)

    def _start_pose(self, entry: Pose2D, vc: VehicleConfig) -> Pose2D:
        """``vc.behind_m`` (given at scale 1, so ``behind_m * scale`` in the world) behind the
        entry pose along the entry model's mean heading."""
        if vc.behind_m == 0.0:
            return entry
        s = self.world.scale
        behind = vc.behind_m * s
        mean_heading = self.world.start.pose()[2]
        start = Pose2D(entry.x - behind * math.cos(mean_heading),
                       entry.y - behind * math.sin(mean_heading), entry.theta)
        xy = np.array([[start.x, start.y]])
        if not self.world.bounds.contains((start.x, start.y)) or (
                self.geometry.wood_edge is not None and self.geometry.in_woods(xy)[0]):
            at = "" if s == 1.0 else f" (x scale {s:g}: {behind:g} m)"
            raise TrialConfigError(
                f"vehicle {vc.name!r}: starting {vc.behind_m:g} m{at} behind the entry puts it "
                f"at ({start.x:.2f}, {start.y:.2f}), outside the world's bounds or in the woods "
                f"(leader_ahead / behind_m)")
        return start

    def _camera(self, seed_seq: list[int], sim: Simulation) -> Camera:
        c = self.config
        return Camera(CameraConfig(intrinsics=c.rendered_intrinsics(), mount=c.mounted(),
                                   rate_hz=c.camera_hz, noise=c.camera_noise_model()),
                      rng=np.random.default_rng(seed_seq), culler=sim.culler)

    def _spawn(self, sim: Simulation) -> list[Vehicle]:
        """Every vehicle, in config order: the bodies of those entering at t = 0 created in that
        order, the others' when they enter (``Vehicle.enter``, ``VehicleConfig.enter_s``)."""
        c = self.config
        configs = self.config.vehicle_configs()
        followed = {v.follows for v in configs if v.follows is not None}
        specs = {v.name: RoverSpec.leader() if v.name in followed else RoverSpec()
                 for v in configs}
        entry = self._entry_pose(np.random.default_rng(c.seed),
                                 max(spec.footprint_radius for spec in specs.values()))
        landmarks = {lm.id: (lm.position[0], lm.position[1], lm.radius)
                     for lm in self.world.landmarks}
        vehicles: list[Vehicle] = []
        for k, vc in enumerate(configs):
            draw, white, cam = _streams(c.seed, k)
            start = self._start_pose(entry, vc)
            noise = c.odometry_noise.draw(np.random.default_rng(draw), seed=c.seed)
            def enter(t: float, start: Pose2D = start, spec: RoverSpec = specs[vc.name],
                      noise: Any = noise, white: list[int] = white) -> Rover:
                late = {"t0": t} if t > 0 else {}  # a simulation without late entry needs none
                return sim.add_rover(start, spec=spec, odometry_noise=noise,
                                     rng=np.random.default_rng(white), **late)

            rover = enter(0.0) if vc.enter_s == 0 else None
            frames_wanted = k == 0 and c.render_frames  # the subject's frames for the sinks
            wants = frames_wanted or uses_camera(vc.perception) is not False
            camera = self._camera(cam, sim) if wants else None
            ctx = VehicleContext(vc.name, vc.follows, self.world, self.supervisor_config,
                                 landmarks, camera,
                                 specs[vc.follows] if vc.follows is not None else None,
                                 c.seed, c.drive_speed, (c.rendered_intrinsics(), c.mounted()),
                                 (c.intrinsics(), c.calibrated_mount()), c.vision)
            perceiver = build_perceiver(vc.perception, ctx)
            if not (frames_wanted or getattr(perceiver, "uses_camera", False)):
                camera = None  # a custom perceiver that turned out not to use it
            controller = build_controller(vc.controller, ctx)
            vehicles.append(Vehicle(vc, k, rover, camera, perceiver, controller, noise, enter))
        by_name = {v.name: v for v in vehicles}
        for v in vehicles:
            v.follows = by_name[v.config.follows] if v.config.follows else None
        return vehicles

    def _meta(self, vehicles: Sequence[Vehicle]) -> TrialMeta:
        c = self.config
        cameras = {}
        for v in vehicles:
            if v.camera is None:
                continue
            # what the robot is told of its camera (a real robot's calibration and /tf_static)
            intr, mount = c.intrinsics(), c.calibrated_mount()
            cameras[v.name] = CameraInfo(intr.width, intr.height, intr.fx, intr.fy, intr.cx,
                                         intr.cy, "forward", c.camera_hz,
                                         tuple(mount.offset_m), mount.yaw_deg, mount.pitch_deg,
                                         mount.roll_deg)
        return TrialMeta(
            world_name=self.world.name,
            world_text=self.world.source.read_text() if self.world.source else "",
            seed=c.seed, perception=c.subject_perception, physics_hz=c.physics_hz,
            control_hz=c.camera_hz, vehicles=[v.name for v in vehicles], cameras=cameras,
            versions=_versions(), settings={
                **trial_settings(c, self.supervisor_config),
                # where the world text's mesh and image files are (its file's folder), so
                # that a recording is viewed and replayed from any working folder
                **({"world_folder": str(self.world.source.resolve().parent)}
                   if self.world.source else {})})

    def check(self) -> None:
        """Check what building the vehicles would, without physics: each vehicle's perception
        and controller names or ``module:factory`` specs (a spec's module is imported, its
        factory not called) and the built-in controllers against the world (the supervisor
        needs ``[plan]`` primitives).

        Raises:
            TrialConfigError: naming the vehicle and the setting (a ``ValueError``).
        """
        for vc in self.config.vehicle_configs():
            specs = []
            if isinstance(vc.perception, str) and vc.perception not in PERCEPTIONS:
                specs.append(("perception", vc.perception))
            if vc.controller in CONTROLLERS:
                builtin_controller(vc.controller, self.world, self.supervisor_config,
                                   vc.follows is not None)
            elif isinstance(vc.controller, str):
                specs.append(("controller", vc.controller))
            for what, spec in specs:
                try:
                    load_factory(spec)
                except PluginError as exc:
                    raise TrialConfigError(f"vehicle {vc.name!r} {what}: {exc}") from None

    # -- the loop -----------------------------------------------------------------------------

    def start(self, simulation: Callable[[Any, float], Any] = Simulation) -> TrialRun:
        """Open the simulation and perceive the first control tick: the trial stepped one tick
        at a time (:class:`trials.sim.stepping.TrialRun`; ``simulation`` builds the physics,
        by default :class:`~trials.sim.simulation.Simulation`)."""
        return TrialRun(self, simulation)

    def run(self) -> TrialResult:
        """Run the trial to its end; the PyBullet client is always disconnected afterwards."""
        run = self.start()
        while not run.done:
            run.act()
        assert run.result is not None
        return run.result
