"""Gymnasium environments of the corridor (docs/gym.md).

Importing this package registers them (Gymnasium 1.x has no plugin discovery, so registration
is on import of this one module)::

    import gymnasium
    import trials.gym  # noqa: F401  registers loomlab/Corridor-v0 and loomlab/CorridorPercept-v0

    env = gymnasium.make("loomlab/CorridorPercept-v0")
    # or, without the import: gymnasium.make("trials.gym:loomlab/CorridorPercept-v0")

- ``loomlab/Corridor-v0``: camera images (H×W×3 ``uint8``); ``observation="dict"`` adds the
  percept vector;
- ``loomlab/CorridorPercept-v0``: the percept vector (:mod:`trials.gym.observation`).

Both are :class:`trials.gym.env.CorridorEnv`; :class:`trials.gym.policy.SupervisorPolicy` is
the project's own strategy as a policy.
"""

from __future__ import annotations

from gymnasium.envs.registration import register, registry

from trials.gym.env import CorridorEnv
from trials.gym.policy import SupervisorPolicy
from trials.gym.settings import EnvSettingsError

ENTRY_POINT = "trials.gym.env:CorridorEnv"
ENVIRONMENTS = {"loomlab/Corridor-v0": "image", "loomlab/CorridorPercept-v0": "percept"}

__all__ = ["ENVIRONMENTS", "CorridorEnv", "EnvSettingsError", "SupervisorPolicy",
           "register_environments"]


def register_environments() -> None:
    """Register every loomlab environment with Gymnasium (idempotent)."""
    for env_id, observation in ENVIRONMENTS.items():
        if env_id not in registry:
            register(id=env_id, entry_point=ENTRY_POINT, kwargs={"observation": observation})


register_environments()
