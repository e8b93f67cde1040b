"""A trial stepped one control tick at a time: :class:`TrialRun` (``Trial.start()``).

:meth:`trials.sim.trial.Trial.run` is a loop over a :class:`TrialRun`; a Gymnasium
environment (:mod:`trials.gym`) drives the same object one tick per ``step``, so both run the
same code. A control tick has two halves:

- **perceive** (done when the run reaches the tick, at ``t = step / physics_hz``): every
  vehicle's true state, exact percept, camera frame, percept and its controller's curvature
  (:attr:`TrialRun.suggested` for the subject), then the task's verdict on the poses
  (:attr:`TrialRun.ending`). A vehicle whose ``enter_s`` has come enters first, at its start
  pose (``Vehicle.enter``); until then it takes no part in the tick;
- **act** (:meth:`TrialRun.act`): every vehicle is commanded (the subject with the given
  curvature or wheel speeds, or its controller's), logged and reported to the sinks; unless
  the tick ended the trial, physics steps to the next tick, which is perceived.

The run owns its simulation from :meth:`Trial.start` until it ends (:attr:`TrialRun.done`,
then :attr:`TrialRun.result`) or :meth:`TrialRun.close`; any error closes the sinks (without a
summary) and the simulation before it propagates.
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable
from typing import Any

from contract.checks import check_number
from contract.percept import Percept
from contract.protocols import Observation, VehicleState, controller_mode, controller_switches
from robots.camera import CameraClock
from trials.sim.config import TrialResult
from trials.sim.perception import TruthPerceiver
from trials.sim.stream import FrameSample, SwitchEvent, TrialSummary, VehicleSample
from trials.sim.vehicle import TrialConfigError, Vehicle, spec_name

STAGES = ("render", "vision", "control", "physics", "sinks")


class TrialRun:
    """One trial in progress (see the module docstring); made by :meth:`Trial.start`.

    Args:
        trial: the :class:`trials.sim.trial.Trial` (config, world, task, sinks).
        simulation: ``factory(world, physics_hz)`` of an object with ``open()`` (returning the
            opened simulation), ``add_rover`` (with a ``t0`` keyword, the time of spawning,
            when a vehicle enters after t = 0), ``step``, ``contact`` and ``close``
            (default :class:`trials.sim.simulation.Simulation`); optionally ``advance(n)``,
            ``n`` steps at once, which the run then uses between control ticks (the kinematic
            corridor's :class:`trials.gym.kinematic.KinematicSimulation`).
    """

    def __init__(self, trial: Any, simulation: Callable[[Any, float], Any]) -> None:
        self.trial = trial
        c = trial.config
        self.sim = simulation(trial.world, c.physics_hz).open()
        try:
            self.vehicles: list[Vehicle] = trial._spawn(self.sim)
            meta = trial._meta(self.vehicles)
        except BaseException:
            self.sim.close()
            raise
        for s in trial.sinks:
            s.start(meta)
        self.max_steps = int(round(c.timeout_s * c.physics_hz))
        self.timing = dict.fromkeys(STAGES, 0.0)
        # Per control tick: each stage's time (s) from one tick's perception to the next's.
        self.tick_timing: dict[str, list[float]] = {k: [] for k in STAGES}
        self._tick_mark: dict[str, float] | None = None
        self.switches: list[SwitchEvent] = []
        self.clock = CameraClock(c.camera_hz, c.physics_hz)  # the control ticks
        self.step = 0
        self.t = 0.0
        self.ending: str | None = None  # the outcome this tick ends the trial with
        self.collided: str | None = None
        self.done = False
        self.result: TrialResult | None = None
        self._closed = False
        self._tick: dict[str, tuple[Any, ...]] = {}
        self._wall0 = time.perf_counter()
        self._guard(self._advance if not self.clock.due(0) else self._perceive)

    # -- what the current tick perceived ------------------------------------------------------

    @property
    def subject(self) -> Vehicle:
        return self.vehicles[0]

    @property
    def percept(self) -> Percept:
        """The subject's percept at the current tick."""
        return self._tick[self.subject.name][2]

    @property
    def frame(self) -> Any:
        """The subject's camera frame at the current tick (``None`` when none was rendered)."""
        return self._tick[self.subject.name][3]

    @property
    def pose(self) -> Any:
        """The subject's true pose (``robots.odometry.Pose2D``) at the current tick."""
        return self._tick[self.subject.name][0]

    @property
    def suggested(self) -> float:
        """The subject's own controller's curvature (1/m) at the current tick."""
        return self._tick[self.subject.name][4]

    # -- stepping -----------------------------------------------------------------------------

    def act(self, u: float | None = None, wheels: tuple[float, float] | None = None) -> None:
        """Command the current tick (the subject with curvature ``u`` at the trial's speed, or
        with the (left, right) wheel speeds ``wheels`` in rad/s, else its controller's
        curvature), then run to the next tick or to the end."""
        if self.done:
            raise RuntimeError("the trial has ended")
        self._guard(lambda: self._act(u, wheels))

    def close(self) -> None:
        """Close the sinks (without a summary when the trial has not ended) and the
        simulation; idempotent."""
        if self._closed:
            return
        self._closed = True
        try:
            if self.result is None:
                for s in self.trial.sinks:
                    s.close(None)
        finally:
            self.sim.close()

    def _guard(self, fn: Callable[[], None]) -> None:
        try:
            fn()
        except BaseException:
            self.close()
            raise

    def _perceive(self) -> None:
        """Perceive and steer every vehicle at the current tick, and the task's verdict."""
        c, timing = self.trial.config, self.timing
        self._close_tick()
        self.t = t = self.step / c.physics_hz
        for v in self.vehicles:
            if v.rover is None and v.config.enter_s <= t + 0.5 / c.physics_hz:
                v.rover = v.enter(t)
        present = [v for v in self.vehicles if v.rover is not None]
        states = {}
        for v in present:
            pose = v.rover.true_pose()
            speed, yaw = v.rover.true_twist()
            states[v.name] = (pose, VehicleState(pose.position, pose.heading, speed, yaw))
        tick = {}
        for v in present:
            pose, me = states[v.name]
            lead = (states[v.follows.name][1]
                    if v.follows is not None and v.follows.name in states else None)
            exact = self.trial.truth.percept(t, me, lead)
            frame = None
            if v.camera is not None and (v.uses_camera or (v.index == 0 and c.render_frames)):
                tr = time.perf_counter()
                frame = v.rover.render(v.camera)
                timing["render"] += time.perf_counter() - tr
            tv = time.perf_counter()
            if type(v.perceiver) is TruthPerceiver and v.perceiver.regions is None:
                percept = exact  # its percept is the exact one
            else:
                percept = v.perceiver.perceive(Observation(t, v.rover.odometry,
                                                           frame if v.uses_camera else None,
                                                           me, lead))
            timing["vision"] += time.perf_counter() - tv
            tc = time.perf_counter()
            u = check_number(f"vehicle {v.name!r}: controller output (curvature, 1/m)",
                             v.controller(percept), error=TrialConfigError)
            timing["control"] += time.perf_counter() - tc
            tick[v.name] = (pose, me, percept, frame, u, exact)
        self._tick = tick
        ended, self.collided = self.trial.task.outcome(self.sim, self.vehicles)
        self.ending = ended if ended is not None else (
            "timeout" if self.step == self.max_steps else None)

    def _close_tick(self) -> None:
        """End the last tick's stage times and start the next tick's."""
        if self._tick_mark is not None:
            for k in STAGES:
                self.tick_timing[k].append(self.timing[k] - self._tick_mark[k])
        self._tick_mark = dict(self.timing)

    def _act(self, u: float | None, wheels: tuple[float, float] | None) -> None:
        c = self.trial.config
        for v in self.vehicles:
            if v.name not in self._tick:  # not entered yet
                continue
            pose, me, percept, frame, v.u, exact = self._tick[v.name]
            tc = time.perf_counter()
            speed = c.drive_speed
            if v.index == 0 and wheels is not None:
                report = v.rover.command_wheels(*wheels)
                speed, v.u = report.v_requested, report.u_requested
            else:
                if v.index == 0 and u is not None:
                    v.u = check_number("action (curvature, 1/m)", u)
                report = v.rover.command(speed, v.u)
            self.timing["control"] += time.perf_counter() - tc
            self._record(v, pose, me, percept, frame, exact, speed, report)
        if self.ending is not None:
            return self._finish(self.ending)
        if self.trial.progress is not None:
            self.trial.progress(self.t, c.timeout_s)
        self._advance()

    def _advance(self) -> None:
        """Physics steps to the next control tick (then perceive it), or to the timeout."""
        due = self.clock.step_of_frame(self.clock.frames_up_to(self.step))  # the next tick
        advance = getattr(self.sim, "advance", None)  # many steps at once, where it can
        while True:
            if self.step == self.max_steps:
                self.t = self.step / self.trial.config.physics_hz
                return self._finish("timeout")
            tp = time.perf_counter()
            if advance is not None:
                n = min(due, self.max_steps) - self.step
                advance(n)
                self.step += n
            else:
                self.sim.step()
                self.step += 1
            self.timing["physics"] += time.perf_counter() - tp
            if self.step == due:
                return self._perceive()

    def _record(self, v: Vehicle, pose: Any, me: VehicleState, percept: Percept, frame: Any,
                exact: Percept, speed: float, report: Any) -> None:
        """Log vehicle ``v``'s tick and tell the sinks (switches, sample, frame)."""
        c, t, sinks = self.trial.config, self.t, self.trial.sinks
        odo = v.rover.odometry
        ts = time.perf_counter()
        events = controller_switches(v.controller)
        for sw in events[v.n_switches:]:
            ev = SwitchEvent(sw.t, v.name, sw.from_primitive, sw.to_primitive, sw.reason)
            self.switches.append(ev)
            for s in sinks:
                s.switch(ev)
        v.n_switches = len(events)
        mode = controller_mode(v.controller)
        v.log.t.append(t)
        v.log.pose.append((pose.x, pose.y, pose.theta))
        v.log.odom.append((odo.x, odo.y, odo.theta))
        v.log.command.append((speed, v.u))
        v.log.mode.append(mode)
        v.log.clearance.append(self.trial.task.clearance(v.rover, pose.position))
        v.percepts.append(percept)
        v.truth_percepts.append(exact)
        if sinks:
            sample = VehicleSample(
                t, v.name, pose.x, pose.y, pose.theta, me.speed, me.yaw_rate, odo.x, odo.y,
                odo.theta, odo.v, odo.omega, speed, v.u, report.wheel_target[0],
                report.wheel_target[1], bool(report.speed_saturated), mode, odo.t)
            for s in sinks:
                s.vehicle(sample)
        if frame is not None and sinks:
            overlay, draw = None, None
            if c.overlay and v.index == 0:
                later = getattr(v.perceiver, "overlay_later", None)
                if callable(later):  # bound to this frame's result: may be drawn later
                    draw = later(frame.rgb)
                elif callable(getattr(v.perceiver, "overlay", None)):
                    overlay = v.perceiver.overlay(frame.rgb)  # reads the perceiver's state now
            fs = FrameSample(t, v.name, frame.rgb, percept, overlay, draw, frame.jpeg)
            drawn: FrameSample | None = None
            for s in sinks:
                if getattr(s, "defers_overlay", False):  # draws it beside the loop
                    s.frame(fs)
                else:
                    drawn = drawn or fs.with_overlay()
                    s.frame(drawn)
        self.timing["sinks"] += time.perf_counter() - ts

    def _finish(self, outcome: str) -> None:
        """The metrics and the result; the sinks and the simulation are closed."""
        trial, c = self.trial, self.trial.config
        self._close_tick()
        wall = time.perf_counter() - self._wall0
        t = self.t
        per_vehicle = {}
        hfov = c.hfov_deg if c.camera_intrinsics is None else c.camera_intrinsics.hfov_deg
        if c.focal_error_frac:  # the field of view the cameras have, not the calibration's
            hfov = math.degrees(2.0 * math.atan(math.tan(math.radians(hfov) / 2.0)
                                                / (1.0 + c.focal_error_frac)))
        for v in self.vehicles:
            m = trial.task.metrics(outcome, t, v, spec_name(v.config.perception), hfov,
                                   self.switches)
            m["wall_s"] = wall
            m["rtf"] = t / wall if wall > 0 else 0.0
            m["odometry_noise"] = {"omega_bias": v.noise.omega_bias,
                                   "v_scale": v.noise.v_scale, "v_std": v.noise.v_std,
                                   "omega_std": v.noise.omega_std}
            per_vehicle[v.name] = m
        subject = self.subject
        metrics = per_vehicle[subject.name]
        vs = self.vehicles
        self.result = TrialResult(
            c, trial.world, outcome, t, {v.name: v.log for v in vs}, subject.percepts,
            subject.truth_percepts, self.switches, metrics,
            self.collided if outcome == "collision" else None, wall, self.timing,
            {v.name: v.percepts for v in vs}, {v.name: v.truth_percepts for v in vs},
            per_vehicle, trial.supervisor_config, self.tick_timing)
        self.done = True
        self._closed = True
        try:
            summary = TrialSummary(t, outcome, metrics)
            for s in trial.sinks:
                s.close(summary)
        finally:
            self.sim.close()
