"""Whether a physical rover fits a world at the trial's scale.

A world's lengths scale (docs/worlds.md, "Scale") but a rover's body does not: at a small
enough scale the corridor is narrower than the rover, and the trial would end in a collision
at t = 0 or at the first landmark, whatever the perception. :func:`rover_fit_problem` finds
that before any physics runs.

The rule: every passing distance the trial relies on must leave room for the rover's width
(``2 * RoverSpec.footprint_radius``, 0.39 m for the standard rover), i.e. a clearance of at
least one footprint radius on each side of the footprint circle's centre line:

- the entry: the clearance of the entry's mean position (to every obstacle and the wood edge);
- with the supervisor, each ``u_c[O]``: the circling radius minus ``O``'s radius, and each
  ``u_d[O1, O2]``: the distance offset minus each landmark's radius.

Every such distance scales with the world, so the smallest scale the rover fits is
``scale * width / shortest`` (:class:`RoverFit`).
"""

from __future__ import annotations

from collections.abc import Iterable
from dataclasses import dataclass
from typing import Any

from controllers.supervisor import SupervisorConfig
from robots.urdf import RoverSpec
from trials.sim.vehicle import builtin_name
from worlds.geometry import WorldGeometry
from worlds.types import World


@dataclass(frozen=True)
class RoverFit:
    """The shortest passing distance of a world for a rover, and what it is.

    Attributes:
        width: the rover's width (m), twice its footprint radius.
        shortest: the shortest passing distance (m) at the world's scale.
        where: what that distance is, in words.
        scale: the world's scale.
    """

    width: float
    shortest: float
    where: str
    scale: float

    @property
    def fits(self) -> bool:
        return self.shortest >= self.width

    @property
    def min_scale(self) -> float:
        """The smallest scale at which the rover fits (the distances scale with the world)."""
        return self.scale * self.width / self.shortest if self.shortest > 0 else float("inf")


def rover_fit(world: World, geometry: WorldGeometry, footprint_radius: float,
              supervisor: SupervisorConfig | None) -> RoverFit:
    """The shortest passing distance of ``world`` for a rover of ``footprint_radius`` (m);
    ``supervisor``: the strategy parameters when a vehicle runs the supervisor's plans, else
    ``None`` (then only the entry counts)."""
    mean = world.start.pose()[:2]
    ids, clearance = geometry.nearest([list(mean)])
    gaps: list[tuple[float, str]] = [
        (float(clearance[0]), f"the clearance of the entry ({mean[0]:.3g}, {mean[1]:.3g}) m "
                              f"(to {ids[0]!r})")]
    if supervisor is not None:
        gaps += _plan_gaps(world, world.plan, supervisor)
        gaps += _plan_gaps(world, world.leader_plan, supervisor)
    shortest, where = min(gaps, key=lambda g: g[0])
    return RoverFit(2.0 * footprint_radius, shortest, where, world.scale)


def _plan_gaps(world: World, plan: Iterable, c: SupervisorConfig) -> list[tuple[float, str]]:
    out = []
    for p in plan:
        ids = [i for i in p.landmarks if i != "leader"]
        if p.law == "u_c":
            for i in ids:
                out.append((c.circling_radius - world.landmark(i).radius,
                            f"{p.law}[{','.join(p.landmarks)}]'s circling radius "
                            f"({c.circling_radius:.3g} m) minus the radius of {i!r}"))
        elif p.law == "u_d":
            for i in ids:
                out.append((c.distance_offset - world.landmark(i).radius,
                            f"{p.law}[{','.join(p.landmarks)}]'s distance offset "
                            f"({c.distance_offset:.3g} m) minus the radius of {i!r}"))
    return out


def rover_fit_problem(world: World, geometry: WorldGeometry, footprint_radius: float,
                      supervisor: SupervisorConfig | None) -> str | None:
    """One line saying why the rover does not fit ``world`` at its scale, or ``None``."""
    fit = rover_fit(world, geometry, footprint_radius, supervisor)
    if fit.fits:
        return None
    return (f"scale {world.scale:g}: the rover ({fit.width:.2f} m wide) does not fit world "
            f"{world.name!r}: {fit.where} is {fit.shortest:.3f} m, less than its width; the "
            f"smallest scale it fits is {fit.min_scale:.3g}")


def trial_fit_problem(config: Any, world: World, geometry: WorldGeometry,
                      supervisor: SupervisorConfig) -> str | None:
    """:func:`rover_fit_problem` for the rovers of a trial ``config``
    (:class:`trials.sim.config.TrialConfig`) in its loaded ``world``: the widest rover's
    footprint, and the strategy's clearances when a vehicle follows ``supervisor``."""
    supervised = any(builtin_name(vc.controller, world) == "supervisor"
                     for vc in config.vehicle_configs())
    radius = max(RoverSpec().footprint_radius, RoverSpec.leader().footprint_radius)
    return rover_fit_problem(world, geometry, radius, supervisor if supervised else None)
