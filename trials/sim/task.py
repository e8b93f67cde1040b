"""The corridor task: when a trial ends, and what it measured.

A trial ends (:meth:`CorridorTask.outcome`):

- ``"collision"`` when a rover touches an obstacle body, or a rover's footprint (the circle
  around its chassis, ``RoverSpec.footprint_radius``) reaches the wood edge: the undergrowth
  along the edge is an obstacle, though only the trees and bushes standing on it are bodies;
- ``"out_of_bounds"`` when a vehicle that has not yet finished leaves the world's bounds;
- ``"goal"`` when every vehicle has finished: crossed the goal line and done its plan, i.e.
  also crossed the *finish line* (:func:`plan_finish`), the goal line moved along the direction
  of travel to the plan feature furthest past it (in the default corridor the goal is at
  x = 12 m, the end of the analysed range, and the finish at x = 16.5 m, where feature ``e``
  of ``u_d[d,e]`` is abeam). A vehicle that has finished drives on, so the one following it
  still sees it;
- ``"timeout"`` at the trial's timeout.

The metrics (:meth:`CorridorTask.metrics`) are those of the trial's subject vehicle: success,
collisions, minimum clearance, path length, time, τ errors against the exact percepts in the
window :data:`TAU_WINDOW_S`, and how much the images steered (:func:`vision_share`).
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from typing import Any

import numpy as np

from contract.percept import LandmarkPercept, Percept
from robots.rover import Rover
from trials.sim.simulation import Simulation
from trials.sim.stream import SwitchEvent
from trials.sim.vehicle import Vehicle, VehicleLog
from worlds.geometry import WOODS, WorldGeometry
from worlds.types import GoalLine, World

#: landmarks "in view" and τ errors: true τ in this window (s), inside the field of view
TAU_WINDOW_S = (0.3, 5.0)
OUTCOMES = ("goal", "collision", "out_of_bounds", "timeout")


def in_view(ref: LandmarkPercept, speed: float, half_fov: float,
            camera_offset: tuple[float, float] = (0.0, 0.0), camera_yaw: float = 0.0) -> bool:
    """A landmark whose exact percept ``ref`` (vehicle at ``speed``) is ahead (τ in
    :data:`TAU_WINDOW_S`) and inside the horizontal field of view of a forward camera at body
    ``camera_offset`` ``(d_x, d_y)`` whose axis is turned ``camera_yaw`` (rad, left positive)
    from ``x_f`` (its bearing from the camera within ``half_fov`` of that axis)."""
    if not TAU_WINDOW_S[0] < ref.time_to_transit < TAU_WINDOW_S[1]:
        return False
    a = speed * ref.time_to_transit
    c = ref.lateral if ref.lateral is not None else a * math.tan(ref.bearing)
    eta = math.atan2(c - camera_offset[1], a - camera_offset[0]) - camera_yaw
    return abs(math.remainder(eta, math.tau)) < half_fov


def _measured(lm: LandmarkPercept | None) -> bool:
    return lm is not None and lm.valid and lm.support > 0


def tau_errors(percepts: Sequence[Percept], truths: Sequence[Percept],
               half_fov: float, camera_offset: tuple[float, float], camera_yaw: float = 0.0
               ) -> dict[str, Any]:
    """Relative τ errors of measured (support > 0) landmark percepts against truth, and the
    fraction of landmark sightings (:func:`in_view`) that the images measured."""
    errs: list[float] = []
    seen = measured = 0
    lo, hi = TAU_WINDOW_S
    for p, q in zip(percepts, truths, strict=True):
        for lid, ref in q.landmarks.items():
            if in_view(ref, q.speed, half_fov, camera_offset, camera_yaw):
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
                 half_fov: float, camera_offset: tuple[float, float] = (0.0, 0.0),
                 camera_yaw: float = 0.0) -> dict[str, Any]:
    """How much the images steered: over the control ticks at which a landmark of the active
    primitive is in view (:func:`in_view`), the fraction at which every such landmark's
    percept came from image measurements (valid, ``support > 0``) rather than from dead
    reckoning. ``None`` when no landmark of the active primitive was ever in view."""
    ticks = vision = 0
    for mode, p, q in zip(modes, percepts, truths, strict=True):
        ids = [i for i in primitive_landmarks(mode)
               if (ref := q.landmarks.get(i)) is not None
               and in_view(ref, q.speed, half_fov, camera_offset, camera_yaw)]
        if ids:
            ticks += 1
            vision += all(_measured(p.landmarks.get(i)) for i in ids)
    return {"vision_share": vision / ticks if ticks else None, "ticks_in_view": ticks}


def plan_finish(world: World) -> GoalLine | None:
    """The line a vehicle crosses when its plan is done: the goal line shifted along its normal
    (pointing away from the entry model's mean position) to the landmark of the world's plans
    furthest past it; ``None`` when no plan landmark lies past the goal line."""
    (x0, y0), (x1, y1) = world.goal.line
    length = math.hypot(x1 - x0, y1 - y0)
    nx, ny = (y1 - y0) / length, -(x1 - x0) / length
    mx, my = world.start.mean
    if nx * (x0 - mx) + ny * (y0 - my) < 0:
        nx, ny = -nx, -ny
    ids = {i for p in (*world.plan, *world.leader_plan) for i in p.landmarks if i != "leader"}
    past = [nx * (lm.position[0] - x0) + ny * (lm.position[1] - y0)
            for lm in world.landmarks if lm.id in ids]
    s = max(past, default=0.0)
    if s <= 0.0:
        return None
    return GoalLine(((x0 + s * nx, y0 + s * ny), (x1 + s * nx, y1 + s * ny)))


class CorridorTask:
    """Termination and metrics of a trial in a corridor world (see the module docstring)."""

    def __init__(self, world: World, geometry: WorldGeometry | None = None) -> None:
        self.world = world
        self.geometry = geometry if geometry is not None else WorldGeometry(world)
        self.finish = plan_finish(world)

    def clearance(self, rover: Rover, xy: np.ndarray) -> float:
        """Clearance (m) of ``rover``'s footprint at position ``xy``: the distance to the
        nearest obstacle surface minus the rover's own footprint radius."""
        return float(self.geometry.clearance(xy[None])[0]) - rover.spec.footprint_radius

    def woods_contact(self, rover: Rover) -> bool:
        """Whether ``rover``'s footprint reaches the wood edge (or stands in the woods)."""
        if self.geometry.wood_edge is None:
            return False
        xy = rover.true_pose().position[None]
        return bool(self.geometry.in_woods(xy)[0]
                    or self.geometry.distance_to_wood_edge(xy)[0] < rover.spec.footprint_radius)

    def collision(self, sim: Simulation, vehicles: Sequence[Vehicle]) -> str | None:
        """The obstacle id (or ``"woods"``) a vehicle has hit, else ``None``: contacts with
        obstacle bodies first (for every vehicle), then the wood edge."""
        for v in vehicles:
            hit = sim.contact(v.rover)
            if hit is not None:
                return hit
        for v in vehicles:
            if self.woods_contact(v.rover):
                return WOODS
        return None

    def outcome(self, sim: Simulation, vehicles: Sequence[Vehicle]
                ) -> tuple[str | None, str | None]:
        """``(outcome, obstacle)`` after a control tick: ``(None, None)`` while the trial goes
        on. Updates each vehicle's ``arrived`` (crossed the goal line), ``finished`` (crossed
        the finish line after the goal line, or the goal line when there is no finish line) and
        ``prev_xy``. A vehicle that has not entered yet (``rover is None``) is skipped, and
        the trial does not end with ``"goal"`` before it has entered and finished."""
        waiting = [v for v in vehicles if v.rover is None]  # not entered yet
        vehicles = [v for v in vehicles if v.rover is not None]
        hit = self.collision(sim, vehicles)
        if hit is not None:
            return "collision", hit
        for v in vehicles:
            pose = v.rover.true_pose()
            xy = (pose.x, pose.y)
            if not v.arrived and v.prev_xy is not None and self.world.goal.crossed(v.prev_xy, xy):
                v.arrived = True
            if v.arrived and not v.finished and (
                    self.finish is None or self.finish.crossed(v.prev_xy, xy)):
                v.finished = True
            v.prev_xy = xy
        if not waiting and all(v.finished for v in vehicles):
            return "goal", None
        for v in vehicles:
            if not v.finished and not self.world.bounds.contains(v.prev_xy):
                return "out_of_bounds", None
        return None, None

    def metrics(self, outcome: str, t_end: float, vehicle: Vehicle, perception: str,
                hfov_deg: float, switches: Sequence[SwitchEvent]) -> dict[str, Any]:
        """Success, collisions, minimum clearance, path length, time and τ error statistics of
        ``vehicle`` (its perception setting decides which vision statistics apply)."""
        log: VehicleLog = vehicle.log
        path = np.asarray(log.pose, float).reshape(-1, 3)[:, :2]  # empty: never entered
        length = (float(np.sum(np.linalg.norm(np.diff(path, axis=0), axis=1)))
                  if len(path) > 1 else 0.0)
        clear = np.asarray(log.clearance, float)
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
        camera = vehicle.camera
        half_fov = math.radians(hfov_deg) / 2.0
        offset = tuple(camera.mount.offset_m[:2]) if camera is not None else (0.0, 0.0)
        yaw = math.radians(camera.mount.yaw_deg) if camera is not None else 0.0
        if perception not in ("truth", "blind"):
            out.update(tau_errors(vehicle.percepts, vehicle.truth_percepts, half_fov, offset,
                                  yaw))
        if perception != "truth":
            out.update(vision_share(log.mode, vehicle.percepts, vehicle.truth_percepts,
                                    half_fov, offset, yaw))
        return out
