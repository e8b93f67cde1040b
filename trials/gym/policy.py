"""The project's own strategy as a policy: the world's plan's controller on percept observations.

:class:`SupervisorPolicy` reads the percept vector back into a
:class:`~contract.percept.Percept` (:meth:`trials.gym.observation.PerceptLayout.decode`) and
runs the controller the world's plan names on it, as the trial's own follower does: a
:class:`controllers.supervisor.Supervisor` with the world's plans and the environment's
strategy parameters, or in a world whose plan steers by tau balancing (the wall corridors)
:class:`controllers.tau_balancing.TauBalancing` on the bands' ``τ`` the observation then
carries. An episode it drives on ``loomlab/CorridorPercept-v0`` follows the path of ``loomlab
run --perception truth`` for the same seed. Usage::

    env = gymnasium.make("loomlab/CorridorPercept-v0")
    policy = SupervisorPolicy(env)
    obs, info = env.reset(seed=3)
    policy.reset()
    while True:
        obs, reward, terminated, truncated, info = env.step(policy(obs))
        if terminated or truncated:
            break
"""

from __future__ import annotations

from typing import Any

import numpy as np

from trials.sim.vehicle import builtin_controller


class SupervisorPolicy:
    """The world's plan's controller (the switching supervisor, or tau balancing) on a corridor
    environment's percept observations.

    Args:
        env: a corridor environment (``percept`` or ``dict`` observations), wrapped or not.
    """

    def __init__(self, env: Any) -> None:
        base = getattr(env, "unwrapped", None)
        if not hasattr(base, "layout") or not hasattr(base, "settings"):
            raise TypeError(f"SupervisorPolicy needs a loomlab corridor environment, got "
                            f"{env!r}")
        if base.settings.observation == "image":
            raise ValueError("SupervisorPolicy needs percept observations (observation="
                             "'percept' or 'dict'), the environment gives images")
        self.env = base
        self.layout = base.layout
        self.dt = 1.0 / base.config.camera_hz
        self.reset()

    def reset(self) -> None:
        """A new controller at the head of its plan (call at each episode's start)."""
        self.supervisor = builtin_controller("plan", self.env.world,
                                             self.env.supervisor_config, self.env.config.leader)
        self.ticks = 0

    @property
    def mode(self) -> str:
        """The active primitive, e.g. ``"u_d[b,c]"``, or tau balancing's mode."""
        return self.supervisor.active

    def __call__(self, observation: Any) -> np.ndarray:
        """The action for one observation (the curvature, or the wheel speeds it needs)."""
        vector = observation["percept"] if isinstance(observation, dict) else observation
        shape = np.shape(vector)
        if shape != (self.layout.size,):
            raise ValueError(f"SupervisorPolicy: the percept observation has shape {shape}, "
                             f"the environment's is {(self.layout.size,)}")
        percept = self.layout.decode(vector, t=self.ticks * self.dt)
        self.ticks += 1
        return self.env.supervisor_action(self.supervisor(percept))
