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
and feeds every sink the trial stream of :mod:`trials.sim.stream`.

Random streams (all from the one ``seed``): the entry pose uses ``default_rng(seed)``; the
first vehicle's odometry noise is drawn from ``[seed, 1]``, its odometry's white noise from
``[seed, 1, 1]`` and its camera noise from ``[seed, 2]``; vehicle ``k >= 1`` uses
``[seed, 3, k, 0]``, ``[seed, 3, k, 1]`` and ``[seed, 3, k, 2]``.
"""

from __future__ import annotations

import logging
import math
import time
from collections.abc import Callable, Sequence
from importlib import metadata

import numpy as np

from contract.checks import check_number
from contract.protocols import Observation, VehicleState, controller_mode, controller_switches
from robots.camera import Camera, CameraClock, CameraConfig
from robots.odometry import Pose2D
from robots.urdf import RoverSpec
from trials.sim.config import (
    CAMERA_MOUNT,
    FOLLOWER,
    LEADER,
    TrialConfig,
    TrialResult,
    default_supervisor_config,
    trial_settings,
)
from trials.sim.perception import TruthPerception
from trials.sim.simulation import Simulation
from trials.sim.stream import (
    CameraInfo,
    FrameSample,
    GuardedSink,
    SwitchEvent,
    TrialMeta,
    TrialSink,
    TrialSummary,
    VehicleSample,
)
from trials.sim.task import TAU_WINDOW_S, CorridorTask, in_view, primitive_landmarks, vision_share
from trials.sim.vehicle import (
    PERCEPTIONS,
    TrialConfigError,
    Vehicle,
    VehicleConfig,
    VehicleContext,
    VehicleLog,
    build_controller,
    build_perceiver,
    spec_name,
    uses_camera,
)
from worlds.geometry import WorldGeometry
from worlds.loader import load_world

log = logging.getLogger(__name__)

__all__ = ["FOLLOWER", "LEADER", "PERCEPTIONS", "TAU_WINDOW_S", "Trial", "TrialConfig",
           "TrialConfigError", "TrialResult", "VehicleConfig", "VehicleLog",
           "default_supervisor_config", "in_view", "primitive_landmarks", "trial_settings",
           "vision_share"]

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
        self.remembered = {lm.id: lm.position for lm in self.world.landmarks}
        self.truth = TruthPerception(self.remembered)

    # -- set-up -------------------------------------------------------------------------------

    def _entry_pose(self, rng: np.random.Generator) -> Pose2D:
        start = self.world.start
        if self.config.entry_noise:
            pos, head = start.sample(rng, 1)
            return Pose2D(float(pos[0, 0]), float(pos[0, 1]), float(head[0]))
        x, y, th = start.pose()
        return Pose2D(x, y, th)

    def _start_pose(self, entry: Pose2D, vc: VehicleConfig) -> Pose2D:
        """``vc.behind_m`` behind the entry pose along the entry model's mean heading."""
        if vc.behind_m == 0.0:
            return entry
        mean_heading = self.world.start.pose()[2]
        start = Pose2D(entry.x - vc.behind_m * math.cos(mean_heading),
                       entry.y - vc.behind_m * math.sin(mean_heading), entry.theta)
        xy = np.array([[start.x, start.y]])
        if not self.world.bounds.contains((start.x, start.y)) or (
                self.geometry.wood_edge is not None and self.geometry.in_woods(xy)[0]):
            raise TrialConfigError(
                f"vehicle {vc.name!r}: starting {vc.behind_m:g} m behind the entry puts it at "
                f"({start.x:.2f}, {start.y:.2f}), outside the world's bounds or in the woods "
                f"(leader_ahead / behind_m)")
        return start

    def _camera(self, seed_seq: list[int]) -> Camera:
        c = self.config
        return Camera(CameraConfig(intrinsics=c.intrinsics(), mount=c.camera_mount or CAMERA_MOUNT,
                                   rate_hz=c.camera_hz, noise=c.camera_noise()),
                      rng=np.random.default_rng(seed_seq))

    def _spawn(self, sim: Simulation) -> list[Vehicle]:
        """Every vehicle, in config order (bodies created in that order)."""
        c = self.config
        configs = self.config.vehicle_configs()
        followed = {v.follows for v in configs if v.follows is not None}
        specs = {v.name: RoverSpec.leader() if v.name in followed else RoverSpec()
                 for v in configs}
        entry = self._entry_pose(np.random.default_rng(c.seed))
        landmarks = {lm.id: (lm.position[0], lm.position[1], lm.radius)
                     for lm in self.world.landmarks}
        vehicles: list[Vehicle] = []
        for k, vc in enumerate(configs):
            draw, white, cam = _streams(c.seed, k)
            start = self._start_pose(entry, vc)
            noise = c.odometry_noise.draw(np.random.default_rng(draw), seed=c.seed)
            rover = sim.add_rover(start, spec=specs[vc.name], odometry_noise=noise,
                                  rng=np.random.default_rng(white))
            frames_wanted = k == 0 and c.render_frames  # the subject's frames for the sinks
            camera = (self._camera(cam) if frames_wanted or uses_camera(vc.perception) is not False
                      else None)
            ctx = VehicleContext(vc.name, vc.follows, self.world, self.supervisor_config,
                                 landmarks, camera,
                                 specs[vc.follows] if vc.follows is not None else None,
                                 c.seed, c.speed)
            perceiver = build_perceiver(vc.perception, ctx)
            if not (frames_wanted or getattr(perceiver, "uses_camera", False)):
                camera = None  # a custom perceiver that turned out not to use it
            controller = build_controller(vc.controller, ctx)
            vehicles.append(Vehicle(vc, k, rover, camera, perceiver, controller, noise))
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
            intr, mount = v.camera.intrinsics, v.camera.mount
            cameras[v.name] = CameraInfo(intr.width, intr.height, intr.fx, intr.fy, intr.cx,
                                         intr.cy, "forward", c.camera_hz,
                                         tuple(mount.offset_m), mount.yaw_deg, mount.pitch_deg)
        return TrialMeta(
            world_name=self.world.name,
            world_text=self.world.source.read_text() if self.world.source else "",
            seed=c.seed, perception=c.subject_perception, physics_hz=c.physics_hz,
            control_hz=c.camera_hz, vehicles=[v.name for v in vehicles], cameras=cameras,
            versions=_versions(), settings=trial_settings(c, self.supervisor_config))

    # -- the loop -----------------------------------------------------------------------------

    def run(self) -> TrialResult:
        """Run the trial to its end; the PyBullet client is always disconnected afterwards."""
        c = self.config
        with Simulation(self.world, c.physics_hz) as sim:
            vehicles = self._spawn(sim)
            meta = self._meta(vehicles)
            for s in self.sinks:
                s.start(meta)
            max_steps = int(round(c.timeout_s * c.physics_hz))
            timing = dict.fromkeys(("render", "vision", "control", "physics", "sinks"), 0.0)
            switches: list[SwitchEvent] = []
            outcome, collided, summary = "timeout", None, None
            clock = CameraClock(c.camera_hz, c.physics_hz)  # the control ticks
            wall0 = time.perf_counter()
            t = 0.0
            try:
                for step in range(max_steps + 1):
                    t = step / c.physics_hz
                    if clock.due(step):
                        self._control_tick(t, vehicles, timing, switches)
                        ended, collided = self.task.outcome(sim, vehicles)
                        if ended is not None:
                            outcome = ended
                            break
                        if self.progress is not None:
                            self.progress(t, c.timeout_s)
                    if step == max_steps:
                        break
                    tp = time.perf_counter()
                    sim.step()
                    timing["physics"] += time.perf_counter() - tp
                wall = time.perf_counter() - wall0
                subject = vehicles[0]
                logs = {v.name: v.log for v in vehicles}
                per_vehicle = {}
                hfov = c.hfov_deg if c.camera_intrinsics is None else c.intrinsics().hfov_deg
                for v in vehicles:
                    m = self.task.metrics(outcome, t, v, spec_name(v.config.perception),
                                          hfov, switches)
                    m["wall_s"] = wall
                    m["rtf"] = t / wall if wall > 0 else 0.0
                    m["odometry_noise"] = {"omega_bias": v.noise.omega_bias,
                                           "v_scale": v.noise.v_scale, "v_std": v.noise.v_std,
                                           "omega_std": v.noise.omega_std}
                    per_vehicle[v.name] = m
                metrics = per_vehicle[subject.name]
                summary = TrialSummary(t, outcome, metrics)
            finally:  # sinks are closed even when the trial fails (then without a summary)
                for s in self.sinks:
                    s.close(summary)
        return TrialResult(c, self.world, outcome, t, logs, subject.percepts,
                           subject.truth_percepts, switches, metrics, collided, wall, timing,
                           {v.name: v.percepts for v in vehicles},
                           {v.name: v.truth_percepts for v in vehicles}, per_vehicle,
                           self.supervisor_config)

    def _control_tick(self, t: float, vehicles: Sequence[Vehicle], timing: dict[str, float],
                      switches: list[SwitchEvent]) -> None:
        """Perceive, steer, log and tell the sinks, for every vehicle at a control tick."""
        c = self.config
        states = {}
        for v in vehicles:
            pose = v.rover.true_pose()
            speed, yaw = v.rover.true_twist()
            states[v.name] = (pose, VehicleState(pose.position, pose.heading, speed, yaw))
        for v in vehicles:
            odo = v.rover.odometry
            pose, me = states[v.name]
            lead = states[v.follows.name][1] if v.follows is not None else None
            exact = self.truth.percept(t, me, lead)
            frame = None
            if v.camera is not None and (v.uses_camera or (v.index == 0 and c.render_frames)):
                tr = time.perf_counter()
                frame = v.rover.render(v.camera)
                timing["render"] += time.perf_counter() - tr
            tv = time.perf_counter()
            percept = v.perceiver.perceive(Observation(t, odo, frame if v.uses_camera else None,
                                                       me, lead))
            timing["vision"] += time.perf_counter() - tv
            tc = time.perf_counter()
            v.u = check_number(f"vehicle {v.name!r}: controller output (curvature, 1/m)",
                               v.controller(percept), error=TrialConfigError)
            report = v.rover.command(c.speed, v.u)
            timing["control"] += time.perf_counter() - tc
            ts = time.perf_counter()
            events = controller_switches(v.controller)
            for sw in events[v.n_switches:]:
                ev = SwitchEvent(sw.t, v.name, sw.from_primitive, sw.to_primitive, sw.reason)
                switches.append(ev)
                for s in self.sinks:
                    s.switch(ev)
            v.n_switches = len(events)
            mode = controller_mode(v.controller)
            v.log.t.append(t)
            v.log.pose.append((pose.x, pose.y, pose.theta))
            v.log.odom.append((odo.x, odo.y, odo.theta))
            v.log.command.append((c.speed, v.u))
            v.log.mode.append(mode)
            v.log.clearance.append(self.task.clearance(v.rover, pose.position))
            v.percepts.append(percept)
            v.truth_percepts.append(exact)
            sample = VehicleSample(
                t, v.name, pose.x, pose.y, pose.theta, me.speed, me.yaw_rate, odo.x, odo.y,
                odo.theta, odo.v, odo.omega, c.speed, v.u, report.wheel_target[0],
                report.wheel_target[1], bool(report.speed_saturated), mode, odo.t)
            for s in self.sinks:
                s.vehicle(sample)
            if frame is not None:
                overlay = None
                draw = getattr(v.perceiver, "overlay", None)
                if c.overlay and v.index == 0 and callable(draw):
                    overlay = draw(frame.rgb)
                fs = FrameSample(t, v.name, frame.rgb, percept, overlay)
                for s in self.sinks:
                    s.frame(fs)
            timing["sinks"] += time.perf_counter() - ts
