"""``dynamics="kinematic"``: the corridor without PyBullet, for fast percept-only training.

:class:`KinematicSimulation` stands in for :class:`trials.sim.simulation.Simulation` in
:meth:`trials.sim.trial.Trial.start`: its rovers are :class:`robots.kinematic_rover.
KinematicRover` s (the same wheel limits and ramp, then the exact arc of the achieved speed and
curvature), and a rover touches an obstacle when its footprint circle
(``RoverSpec.footprint_radius``) reaches an obstacle's footprint in the 2-D geometry
(:class:`worlds.geometry.WorldGeometry`). No scene exists, so nothing can be rendered: the
kinematic corridor takes truth or blind perception and percept observations only.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from robots.kinematic_rover import KinematicRover
from robots.odometry import Pose2D
from worlds.geometry import WorldGeometry
from worlds.types import World


class KinematicSimulation:
    """Kinematic rovers in a world's 2-D geometry (the interface of ``Simulation``)."""

    def __init__(self, world: World, physics_hz: float) -> None:
        self.world = world
        self.dt = 1.0 / float(physics_hz)
        self.geometry = WorldGeometry(world)
        self.rovers: list[KinematicRover] = []

    def open(self) -> KinematicSimulation:
        return self

    def close(self) -> None:
        self.rovers = []

    def add_rover(self, pose: Pose2D, spec: Any = None, odometry_noise: Any = None,
                  rng: np.random.Generator | None = None) -> KinematicRover:
        rover = KinematicRover(pose, spec=spec, odometry_noise=odometry_noise, rng=rng,
                               dt=self.dt)
        self.rovers.append(rover)
        return rover

    def step(self) -> list[Any]:
        return [r.step() for r in self.rovers]

    def advance(self, n: int) -> None:
        """``n`` steps at once (:meth:`KinematicRover.advance`: the same motion to rounding,
        the wheel speeds being constant once the ramp has reached them)."""
        for r in self.rovers:
            r.advance(n)

    def contact(self, rover: KinematicRover) -> str | None:
        """The id of an obstacle the rover's footprint reaches, else ``None``."""
        ids, clearance = self.geometry.nearest(rover.true_pose().position[None],
                                               include_woods=False)
        return ids[0] if clearance[0] < rover.spec.footprint_radius else None
