"""The simulation: one PyBullet DIRECT client with a world's scene, its rovers and the physics
step.

A :class:`Simulation` owns the client from :meth:`open` (or ``with``) to :meth:`close`: it sets
the fixed time step and gravity, builds the world's scene (:func:`worlds.scene.build_scene`),
spawns rovers, steps physics for all of them at once, and answers which obstacle a rover
touches. Every PyBullet call passes its client id; nothing else of a trial touches PyBullet.
"""

from __future__ import annotations

import logging
from types import TracebackType

import numpy as np
import pybullet as pb

from robots.culling import FrustumCuller
from robots.odometry import Odometry, OdometryNoise, Pose2D
from robots.rover import Rover
from robots.urdf import RoverSpec
from worlds.scene import Scene, build_scene
from worlds.types import World

log = logging.getLogger(__name__)


class Simulation:
    """A world under physics (see the module docstring).

    Args:
        world: the world to build.
        physics_hz: physics rate (the fixed time step is ``1 / physics_hz``).
    """

    def __init__(self, world: World, physics_hz: float) -> None:
        self.world = world
        self.physics_hz = float(physics_hz)
        self.client: int | None = None
        self.scene: Scene | None = None
        self.culler: FrustumCuller | None = None  # the scene's view-frustum culling, for cameras
        self.rovers: list[Rover] = []
        self._obstacles: dict[int, str] = {}

    def open(self) -> Simulation:
        """Connect the client and build the scene."""
        client = pb.connect(pb.DIRECT)
        self.client = client
        try:
            pb.setTimeStep(1.0 / self.physics_hz, physicsClientId=client)
            pb.setGravity(0, 0, -9.81, physicsClientId=client)
            self.scene = build_scene(self.world, client)
            self.culler = FrustumCuller(client, self.scene.spheres, ground=self.scene.ground)
        except BaseException:
            self.close()
            raise
        self._obstacles = {bid: oid for oid, bid in self.scene.bodies.items()}
        return self

    def __enter__(self) -> Simulation:
        return self.open()

    def __exit__(self, exc_type: type[BaseException] | None, exc: BaseException | None,
                 tb: TracebackType | None) -> None:
        self.close()

    def close(self) -> None:
        """Remove the scene and disconnect the client (idempotent)."""
        if self.client is None:
            return
        try:
            if self.scene is not None:
                self.scene.remove()
        finally:
            pb.disconnect(physicsClientId=self.client)
            self.client, self.scene, self.rovers, self.culler = None, None, [], None

    def _client(self) -> int:
        if self.client is None:
            raise RuntimeError("the simulation is not open")
        return self.client

    def add_rover(self, pose: Pose2D, spec: RoverSpec | None = None,
                  odometry_noise: OdometryNoise | None = None,
                  rng: np.random.Generator | None = None, t0: float = 0.0) -> Rover:
        """Spawn a rover at ``pose`` (bodies are created in call order); ``t0`` is the
        simulated time it is spawned at (its clock and odometry start there)."""
        rover = Rover(self._client(), pose, spec=spec, odometry_noise=odometry_noise, rng=rng,
                      t0=t0)
        self.rovers.append(rover)
        return rover

    def step(self) -> list[Odometry]:
        """One physics step for every rover: wheel controls, ``stepSimulation``, odometry."""
        client = self._client()
        for r in self.rovers:
            r.apply_controls()
        pb.stepSimulation(physicsClientId=client)
        return [r.sense() for r in self.rovers]

    def contact(self, rover: Rover) -> str | None:
        """The id of an obstacle ``rover`` touches, else ``None``."""
        for cp in pb.getContactPoints(bodyA=rover.body, physicsClientId=self._client()):
            hit = self._obstacles.get(cp[2])
            if hit is not None:
                return hit
        return None
