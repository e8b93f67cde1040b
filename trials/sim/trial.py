"""The closed loop: world, rovers, cameras, perception, supervisor, wheels.

A :class:`Trial` builds a world in its own PyBullet DIRECT client, spawns the rover (and, with
``leader=True``, a marked leader rover that enters first, ``leader_ahead`` ahead of it), and
runs at fixed rates: physics at ``physics_hz`` (240 Hz); camera, perception and control at
``camera_hz`` (30 Hz). Perception is ``"truth"`` (exact percepts from the 2-D geometry) or
``"vision"`` (the follower's camera frames through :class:`vision.estimator.LoomEstimator`),
behind the same :class:`~controllers.percept.Percept` interface; the supervisor never sees a
pose.

With vision, a remembered landmark that the images did not measure (outside the field of view,
occluded, too few tracks) is dead-reckoned from its remembered position and the odometry pose
(``support = 0``); the metrics report how often landmarks in view were measured.

A trial ends at the goal line, on a collision (a contact between a rover and any obstacle
body, or a rover's footprint reaching the wood edge), on leaving the bounds, or at the
timeout. :meth:`Trial.run` returns a
:class:`TrialResult` (trajectories, percepts, switches, metrics) and feeds every sink the
trial stream of :mod:`trials.sim.stream`.
"""

from __future__ import annotations

import logging
import math
import time
from collections.abc import Callable, Sequence
from dataclasses import asdict, dataclass, field
from importlib import metadata
from typing import Any

import numpy as np
import pybullet as pb

from controllers.percept import LandmarkPercept, Percept
from controllers.supervisor import Supervisor, SupervisorConfig
from robots.camera import Camera, CameraConfig, CameraIntrinsics, CameraMount
from robots.camera_noise import CameraNoise
from robots.odometry import Odometry, OdometryNoiseModel, Pose2D
from robots.rover import Rover, step_rovers
from robots.urdf import RoverSpec
from trials.sim.perception import (
    TruthPerception,
    VehicleState,
    VisionPerceiver,
    dead_reckon_unmeasured,
)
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
from worlds.geometry import WOODS, WorldGeometry
from worlds.loader import load_world
from worlds.scene import build_scene
from worlds.types import World

log = logging.getLogger(__name__)

PERCEPTIONS = ("truth", "vision", "blind")
FOLLOWER, LEADER = "follower", "leader"
# Streams of the trial's seed: the entry pose uses default_rng(seed) itself, these are apart.
_ODOMETRY_STREAM, _CAMERA_STREAM = 1, 2
CAMERA_MOUNT = CameraMount.forward()  # the follower's camera, for rendering and the metrics


@dataclass(frozen=True)
class TrialConfig:
    """Settings of one trial (lengths in m at the world's ``scale``).

    Attributes:
        world: bundled world name or path of a world file.
        scale: world scale (1 = the field's metres).
        seed: one seed for everything random (entry pose, noise).
        perception: ``"truth"``, ``"vision"`` or ``"blind"`` for the follower (a leader always
            uses truth). ``"blind"`` is the ablation of vision: every landmark is dead-reckoned
            from memory and the odometry, no image is measured (nor rendered).
        leader: add a marked leader rover ahead of the follower.
        timeout_s: simulated seconds before the trial ends as a timeout.
        speed: forward speed of the rovers (m/s).
        physics_hz, camera_hz: fixed rates; control runs at the camera rate.
        width, height, hfov_deg: the forward camera.
        entry_noise: draw the start pose from the world's Gaussian entry model (else its mean).
        leader_ahead: distance (m) the follower starts behind the leader along the corridor
            (the entry model's mean heading); the leader enters at the drawn entry pose as any
            vehicle does, the follower with the same heading.
        render_frames: render camera frames in truth mode too (for video or recording sinks).
        overlay: draw the vision debug overlay into each frame sample.
        supervisor: strategy parameters (``None``: :func:`default_supervisor_config`).
        odometry_noise: the distributions each rover's odometry noise is drawn from
            (:class:`robots.odometry.OdometryNoiseModel`; its default is realistic wheel
            odometry, ``OdometryNoiseModel.none()`` is perfect odometry).
        pixel_std: camera pixel noise (intensity units of 255), 0 for noise-free images.
    """

    world: str = "bamberger-corridor"
    scale: float = 1.0
    seed: int = 0
    perception: str = "vision"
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
    odometry_noise: OdometryNoiseModel = OdometryNoiseModel()
    pixel_std: float = 2.0

    def __post_init__(self) -> None:
        if self.perception not in PERCEPTIONS:
            raise ValueError(f"perception must be one of {PERCEPTIONS}, got {self.perception!r}")
        for name in ("scale", "timeout_s", "speed", "physics_hz", "camera_hz", "hfov_deg",
                     "leader_ahead"):
            value = getattr(self, name)
            if not (isinstance(value, int | float) and math.isfinite(value) and value > 0):
                raise ValueError(f"{name} must be a number > 0, got {value!r}")
        if not isinstance(self.odometry_noise, OdometryNoiseModel):
            raise ValueError(f"odometry_noise must be an OdometryNoiseModel, got "
                             f"{self.odometry_noise!r}")
        if not (isinstance(self.pixel_std, int | float) and math.isfinite(self.pixel_std)
                and self.pixel_std >= 0):
            raise ValueError(f"pixel_std must be a number >= 0, got {self.pixel_std!r}")
        if self.camera_hz > self.physics_hz:
            raise ValueError(f"camera_hz ({self.camera_hz}) must not exceed physics_hz "
                             f"({self.physics_hz})")
        for name in ("width", "height"):
            value = getattr(self, name)
            if not (isinstance(value, int) and 16 <= value <= 4096):
                raise ValueError(f"{name} must be an integer in [16, 4096], got {value!r}")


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
    )


@dataclass
class VehicleLog:
    """Per-tick samples of one vehicle (arrays after :meth:`arrays`)."""

    t: list[float] = field(default_factory=list)
    pose: list[tuple[float, float, float]] = field(default_factory=list)
    odom: list[tuple[float, float, float]] = field(default_factory=list)
    command: list[tuple[float, float]] = field(default_factory=list)
    mode: list[str] = field(default_factory=list)
    clearance: list[float] = field(default_factory=list)


@dataclass(frozen=True)
class TrialResult:
    """What a trial produced.

    Attributes:
        config: the settings.
        outcome: ``"goal"``, ``"collision"``, ``"out_of_bounds"`` or ``"timeout"``.
        t_end: simulated time at the end (s).
        logs: per-vehicle logs (``"follower"``, ``"leader"``).
        percepts: the follower's percepts, one per control tick.
        truth_percepts: exact percepts at the same ticks (for error statistics).
        switches: every switch of every vehicle.
        metrics: JSON-ready numbers (see :func:`trial_metrics`).
        collided_with: obstacle id of a collision, else ``None``.
        wall_s: wall-clock seconds of the loop; ``timing``: seconds per stage.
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

    def path(self, vehicle: str = FOLLOWER) -> np.ndarray:
        """(T, 2) true positions of a vehicle."""
        return np.asarray(self.logs[vehicle].pose, float)[:, :2]


def _versions() -> dict[str, str]:
    out = {}
    for dist in ("loomlab", "pybullet", "numpy", "opencv-contrib-python-headless"):
        try:
            out[dist] = metadata.version(dist)
        except metadata.PackageNotFoundError:
            out[dist] = "unknown"
    return out


class _Vehicle:
    """One rover with its supervisor and perception."""

    def __init__(self, name: str, rover: Rover, supervisor: Supervisor,
                 perceive: Callable[[float, Odometry, Any], Percept], camera: Camera | None):
        self.name = name
        self.rover = rover
        self.supervisor = supervisor
        self.perceive = perceive
        self.camera = camera
        self.log = VehicleLog()
        self.n_switches = 0
        self.u = 0.0


@dataclass
class _RunLog:
    """What the control ticks of one run collect."""

    percepts: list[Percept] = field(default_factory=list)
    truth_percepts: list[Percept] = field(default_factory=list)
    switches: list[SwitchEvent] = field(default_factory=list)
    timing: dict[str, float] = field(default_factory=lambda: dict.fromkeys(
        ("render", "vision", "control", "physics", "sinks"), 0.0))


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
        self.sinks = [s if isinstance(s, GuardedSink) else GuardedSink(s) for s in sinks]
        self.progress = progress
        self.supervisor_config = self.config.supervisor or default_supervisor_config(self.world)
        self.remembered = {lm.id: lm.position for lm in self.world.landmarks}

    # -- set-up -------------------------------------------------------------------------------

    def _start_pose(self, rng: np.random.Generator) -> Pose2D:
        start = self.world.start
        if self.config.entry_noise:
            pos, head = start.sample(rng, 1)
            return Pose2D(float(pos[0, 0]), float(pos[0, 1]), float(head[0]))
        x, y, th = start.pose()
        return Pose2D(x, y, th)

    def _camera(self) -> Camera:
        c = self.config
        intr = CameraIntrinsics.from_fov(c.width, c.height, c.hfov_deg)
        noise = CameraNoise(pixel_std=c.pixel_std)
        return Camera(CameraConfig(intrinsics=intr, mount=CAMERA_MOUNT,
                                   rate_hz=c.camera_hz, noise=noise),
                      rng=np.random.default_rng([c.seed, _CAMERA_STREAM]))

    def _blind_perceiver(self) -> Callable[[float, Odometry, Any], Percept]:
        """Memory and odometry only: every landmark dead-reckoned, no image measured."""
        def perceive(t: float, odo: Odometry, frame: Any) -> Percept:
            empty = Percept(t=t, speed=odo.v, yaw_rate=odo.omega)
            return dead_reckon_unmeasured(empty, odo, self.remembered)

        return perceive

    def _vision_perceiver(self, camera: Camera, leader_spec: RoverSpec | None
                          ) -> tuple[Callable[[float, Odometry, Any], Percept], Any]:
        from vision.leader import LeaderAppearance

        appearance = LeaderAppearance.from_rover_spec(leader_spec) if leader_spec else None
        landmarks = {lm.id: (lm.position[0], lm.position[1], lm.radius)
                     for lm in self.world.landmarks}
        perceiver = VisionPerceiver(camera.intrinsics, camera.mount, landmarks,
                                    leader=appearance)

        def perceive(t: float, odo: Odometry, frame: Any) -> Percept:
            return perceiver(frame, odo, t)

        return perceive, perceiver.estimator

    # -- the loop -----------------------------------------------------------------------------

    def run(self) -> TrialResult:
        """Run the trial to its end; the PyBullet client is always disconnected afterwards."""
        client = pb.connect(pb.DIRECT)
        try:
            return self._run(client)
        finally:
            pb.disconnect(physicsClientId=client)

    def _run(self, client: int) -> TrialResult:
        c = self.config
        rng = np.random.default_rng(c.seed)
        pb.setTimeStep(1.0 / c.physics_hz, physicsClientId=client)
        pb.setGravity(0, 0, -9.81, physicsClientId=client)
        scene = build_scene(self.world, client)
        obstacle_bodies = {bid: oid for oid, bid in scene.bodies.items()}
        start = self._start_pose(rng)
        lead_start = start
        if c.leader:  # the leader enters first; the follower trails it by leader_ahead along
            # the corridor (the entry model's mean heading), with the same drawn heading
            mean_heading = self.world.start.pose()[2]
            start = Pose2D(start.x - c.leader_ahead * math.cos(mean_heading),
                           start.y - c.leader_ahead * math.sin(mean_heading), start.theta)
            xy = np.array([[start.x, start.y]])
            if not self.world.bounds.contains((start.x, start.y)) or (
                    self.geometry.wood_edge is not None and self.geometry.in_woods(xy)[0]):
                raise ValueError(f"leader_ahead={c.leader_ahead:g} m puts the follower's start "
                                 f"({start.x:.2f}, {start.y:.2f}) outside the world's bounds "
                                 f"or in the woods")
        camera = self._camera()
        truth = TruthPerception(self.remembered)
        vehicles: list[_Vehicle] = []
        leader_spec = RoverSpec.leader() if c.leader else None
        noise_rng = np.random.default_rng([c.seed, _ODOMETRY_STREAM])
        odometry_noise = c.odometry_noise.draw(noise_rng, seed=c.seed)
        follower_rover = Rover(client, start, odometry_noise=odometry_noise,
                               rng=np.random.default_rng([c.seed, _ODOMETRY_STREAM, 1]))
        perceive, estimator = None, None
        if c.perception == "vision":
            perceive, estimator = self._vision_perceiver(camera, leader_spec)
        elif c.perception == "blind":
            perceive = self._blind_perceiver()
        plan, leader_plan = self.world.plan, self.world.leader_plan if c.leader else ()
        follower = _Vehicle(FOLLOWER, follower_rover,
                            Supervisor(plan, leader_plan, self.supervisor_config), perceive, camera)
        vehicles.append(follower)
        if c.leader:
            vehicles.append(_Vehicle(LEADER, Rover(client, lead_start, spec=leader_spec),
                                     Supervisor(plan, (), self.supervisor_config), None, None))
        rovers = [v.rover for v in vehicles]
        intr = camera.intrinsics
        meta = TrialMeta(
            world_name=self.world.name,
            world_text=self.world.source.read_text() if self.world.source else "",
            seed=c.seed, perception=c.perception, physics_hz=c.physics_hz,
            control_hz=c.camera_hz, vehicles=[v.name for v in vehicles],
            cameras={FOLLOWER: CameraInfo(intr.width, intr.height, intr.fx, intr.fy, intr.cx,
                                          intr.cy, "forward", c.camera_hz,
                                          tuple(camera.mount.offset_m),
                                          camera.mount.yaw_deg, camera.mount.pitch_deg)},
            versions=_versions(),
            settings={k: v for k, v in asdict(c).items() if k != "supervisor"}
            | {"supervisor": asdict(self.supervisor_config)},
        )
        for s in self.sinks:
            s.start(meta)
        goal_crossed = self.world.goal.crossed
        clock = camera.clock(c.physics_hz)
        max_steps = int(round(c.timeout_s * c.physics_hz))
        run = _RunLog()
        outcome, collided, summary = "timeout", None, None
        prev_xy: tuple[float, float] | None = None
        wall0 = time.perf_counter()
        t = 0.0
        try:
            for step in range(max_steps + 1):
                t = step / c.physics_hz
                if clock.due(step):
                    self._control_tick(t, vehicles, truth, estimator, run)
                    fpose = follower.rover.true_pose()
                    collided = self._collision(client, rovers, obstacle_bodies)
                    if collided is None:
                        collided = self._woods_contact(rovers)
                    if collided is not None:
                        outcome = "collision"
                        break
                    if prev_xy is not None and goal_crossed(prev_xy, (fpose.x, fpose.y)):
                        outcome = "goal"
                        break
                    prev_xy = (fpose.x, fpose.y)
                    if not self.world.bounds.contains((fpose.x, fpose.y)):
                        outcome = "out_of_bounds"
                        break
                    if self.progress is not None:
                        self.progress(t, c.timeout_s)
                if step == max_steps:
                    break
                tp = time.perf_counter()
                step_rovers(rovers)
                run.timing["physics"] += time.perf_counter() - tp
            wall = time.perf_counter() - wall0
            logs = {v.name: v.log for v in vehicles}
            metrics = trial_metrics(self, outcome, t, logs, run.percepts, run.truth_percepts,
                                    run.switches)
            metrics["wall_s"] = wall
            metrics["rtf"] = t / wall if wall > 0 else 0.0
            metrics["odometry_noise"] = {"omega_bias": odometry_noise.omega_bias,
                                         "v_scale": odometry_noise.v_scale,
                                         "v_std": odometry_noise.v_std,
                                         "omega_std": odometry_noise.omega_std}
            summary = TrialSummary(t, outcome, metrics)
        finally:  # sinks are closed even when the trial fails (then without a summary)
            scene.remove()
            for s in self.sinks:
                s.close(summary)
        return TrialResult(c, self.world, outcome, t, logs, run.percepts, run.truth_percepts,
                           run.switches, metrics, collided, wall, run.timing)

    def _control_tick(self, t: float, vehicles: Sequence[_Vehicle], truth: TruthPerception,
                      estimator: Any, run: _RunLog) -> None:
        """Perceive, steer, log and tell the sinks, for every vehicle at a control tick."""
        c = self.config
        timing = run.timing
        states = {}
        for v in vehicles:
            speed, yaw = v.rover.true_twist()
            states[v.name] = (v.rover.true_pose(), speed, yaw)
        for v in vehicles:
            odo = v.rover.odometry
            pose, speed, yaw = states[v.name]
            me = VehicleState(pose.position, pose.heading, speed, yaw)
            lead = None
            if v.name == FOLLOWER and LEADER in states:
                lp, ls, ly = states[LEADER]
                lead = VehicleState(lp.position, lp.heading, ls, ly)
            exact = truth.percept(t, me, lead)
            frame = None
            sees = v.perceive is not None and c.perception == "vision"
            if v.camera is not None and (sees or c.render_frames):
                tr = time.perf_counter()
                frame = v.rover.render(v.camera)
                timing["render"] += time.perf_counter() - tr
            if v.perceive is not None:
                tv = time.perf_counter()
                percept = v.perceive(t, odo, frame)
                timing["vision"] += time.perf_counter() - tv
            else:
                percept = exact
            tc = time.perf_counter()
            v.u = v.supervisor(percept)
            report = v.rover.command(c.speed, v.u)
            timing["control"] += time.perf_counter() - tc
            ts = time.perf_counter()
            for sw in v.supervisor.switches[v.n_switches:]:
                ev = SwitchEvent(sw.t, v.name, sw.from_primitive, sw.to_primitive, sw.reason)
                run.switches.append(ev)
                for s in self.sinks:
                    s.switch(ev)
            v.n_switches = len(v.supervisor.switches)
            v.log.t.append(t)
            v.log.pose.append((pose.x, pose.y, pose.theta))
            v.log.odom.append((odo.x, odo.y, odo.theta))
            v.log.command.append((c.speed, v.u))
            v.log.mode.append(v.supervisor.active)
            v.log.clearance.append(float(self.geometry.clearance(pose.position[None])[0]))
            if v.name == FOLLOWER:
                run.percepts.append(percept)
                run.truth_percepts.append(exact)
            sample = VehicleSample(
                t, v.name, pose.x, pose.y, pose.theta, speed, yaw, odo.x, odo.y, odo.theta,
                odo.v, odo.omega, c.speed, v.u, report.wheel_target[0], report.wheel_target[1],
                bool(report.speed_saturated), v.supervisor.active, odo.t)
            for s in self.sinks:
                s.vehicle(sample)
            if frame is not None:
                overlay = None
                if c.overlay and estimator is not None and v.name == FOLLOWER:
                    overlay = _overlay(estimator, frame.rgb)
                fs = FrameSample(t, v.name, frame.rgb, percept, overlay)
                for s in self.sinks:
                    s.frame(fs)
            timing["sinks"] += time.perf_counter() - ts

    def _woods_contact(self, rovers: Sequence[Rover]) -> str | None:
        """``"woods"`` when a rover's footprint (the circle around its chassis) reaches the wood
        edge: the undergrowth along the edge is an obstacle, though only the trees and bushes
        standing on it are bodies in the scene."""
        if self.geometry.wood_edge is None:
            return None
        for r in rovers:
            xy = r.true_pose().position[None]
            radius = 0.5 * math.hypot(*r.spec.chassis_size[:2])
            if self.geometry.in_woods(xy)[0] or (
                    self.geometry.distance_to_wood_edge(xy)[0] < radius):
                return WOODS
        return None

    @staticmethod
    def _collision(client: int, rovers: Sequence[Rover], obstacles: dict[int, str]
                   ) -> str | None:
        for r in rovers:
            for cp in pb.getContactPoints(bodyA=r.body, physicsClientId=client):
                hit = obstacles.get(cp[2])
                if hit is not None:
                    return hit
        return None


def _overlay(estimator: Any, rgb: np.ndarray) -> np.ndarray | None:
    try:
        from vision.overlay import draw_overlay
    except ImportError:  # the overlay module is optional
        return None
    return draw_overlay(rgb, estimator.last, estimator.view)


TAU_WINDOW_S = (0.3, 5.0)  # landmarks "in view": true τ in this window, inside the FOV


def in_view(ref: LandmarkPercept, speed: float, half_fov: float,
            camera_offset: tuple[float, float] = (0.0, 0.0)) -> bool:
    """A landmark whose exact percept ``ref`` (vehicle at ``speed``) is ahead (τ in
    :data:`TAU_WINDOW_S`) and inside the horizontal field of view of a forward camera at body
    ``camera_offset`` ``(d_x, d_y)`` (its bearing from the camera within ``half_fov``)."""
    if not TAU_WINDOW_S[0] < ref.time_to_transit < TAU_WINDOW_S[1]:
        return False
    a = speed * ref.time_to_transit
    c = ref.lateral if ref.lateral is not None else a * math.tan(ref.bearing)
    return abs(math.atan2(c - camera_offset[1], a - camera_offset[0])) < half_fov


def _measured(lm: LandmarkPercept | None) -> bool:
    return lm is not None and lm.valid and lm.support > 0


def _tau_errors(percepts: Sequence[Percept], truths: Sequence[Percept],
                half_fov: float, camera_offset: tuple[float, float]) -> dict[str, Any]:
    """Relative τ errors of measured (support > 0) landmark percepts against truth, and the
    fraction of landmark sightings (:func:`in_view`) that the images measured."""
    errs: list[float] = []
    seen = measured = 0
    lo, hi = TAU_WINDOW_S
    for p, q in zip(percepts, truths, strict=True):
        for lid, ref in q.landmarks.items():
            if in_view(ref, q.speed, half_fov, camera_offset):
                seen += 1
                measured += _measured(p.landmarks.get(lid))
        for lid, lm in p.landmarks.items():
            ref: LandmarkPercept | None = q.landmarks.get(lid)
            if not _measured(lm) or ref is None or not (lo < ref.time_to_transit < hi):
                continue
            errs.append(abs(lm.time_to_transit - ref.time_to_transit) / ref.time_to_transit)
    out: dict[str, Any] = {"tau_measurements": len(errs),
                           "measured_fraction_in_view": measured / seen if seen else None}
    if errs:
        a = np.asarray(errs)
        out |= {"tau_median_rel_err": float(np.median(a)),
                "tau_p90_rel_err": float(np.percentile(a, 90))}
    return out


def primitive_landmarks(label: str) -> tuple[str, ...]:
    """The landmark ids of a primitive label such as ``"u_d[b,c]"`` (not the leader)."""
    inner = label.partition("[")[2].rstrip("]")
    return tuple(i for i in inner.split(",") if i and i != "leader")


def vision_share(modes: Sequence[str], percepts: Sequence[Percept], truths: Sequence[Percept],
                 half_fov: float, camera_offset: tuple[float, float] = (0.0, 0.0)
                 ) -> dict[str, Any]:
    """How much the images steered: over the control ticks at which a landmark of the active
    primitive is in view (:func:`in_view`), the fraction at which every such landmark's
    percept came from image measurements (valid, ``support > 0``) rather than from dead
    reckoning. ``None`` when no landmark of the active primitive was ever in view."""
    ticks = vision = 0
    for mode, p, q in zip(modes, percepts, truths, strict=True):
        ids = [i for i in primitive_landmarks(mode)
               if (ref := q.landmarks.get(i)) is not None
               and in_view(ref, q.speed, half_fov, camera_offset)]
        if ids:
            ticks += 1
            vision += all(_measured(p.landmarks.get(i)) for i in ids)
    return {"vision_share": vision / ticks if ticks else None, "ticks_in_view": ticks}


def trial_metrics(trial: Trial, outcome: str, t_end: float, logs: dict[str, VehicleLog],
                  percepts: Sequence[Percept], truths: Sequence[Percept],
                  switches: Sequence[SwitchEvent]) -> dict[str, Any]:
    """Success, collisions, minimum clearance, path length, time and τ error statistics."""
    log_f = logs[FOLLOWER]
    path = np.asarray(log_f.pose, float)[:, :2]
    length = float(np.sum(np.linalg.norm(np.diff(path, axis=0), axis=1))) if len(path) > 1 else 0.0
    robot_radius = 0.5 * math.hypot(*RoverSpec().chassis_size[:2])
    clear = np.asarray(log_f.clearance, float) - robot_radius
    out: dict[str, Any] = {
        "success": outcome == "goal",
        "outcome": outcome,
        "collisions": int(outcome == "collision"),
        "time_s": t_end,
        "path_length_m": length,
        "min_clearance_m": float(clear.min()) if clear.size else None,
        "switches": [{"t": s.t, "vehicle": s.vehicle, "from": s.from_primitive,
                      "to": s.to_primitive, "reason": s.reason} for s in switches],
    }
    half_fov = math.radians(trial.config.hfov_deg) / 2.0
    offset = tuple(CAMERA_MOUNT.offset_m[:2])  # the camera the trial mounts (Trial._camera)
    if trial.config.perception == "vision":
        out.update(_tau_errors(percepts, truths, half_fov, offset))
    if trial.config.perception != "truth":
        out.update(vision_share(log_f.mode, percepts, truths, half_fov, offset))
    return out
