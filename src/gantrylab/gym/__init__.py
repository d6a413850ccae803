"""Gymnasium environments of gantrylab's cranes: rest-to-rest moves stepped on the compiled engine.

Importing this package registers the ids of :data:`gantrylab.gym.cranes.REGISTERED`
with Gymnasium::

    import gymnasium as gym
    import gantrylab.gym  # noqa: F401 (registers the ids)

    env = gym.make("gantrylab/PaperCrane-v0")
    envs = gym.make_vec("gantrylab/PaperCrane-v0", num_envs=1024, vectorization_mode="vector_entry_point")

:class:`~gantrylab.gym.env.CraneEnv` is one crane, :class:`~gantrylab.gym.vector.CraneVectorEnv`
many stepped in one compiled call.  Needs the ``gymnasium`` package (the ``rl`` extra).
"""

from __future__ import annotations

import gymnasium

from gantrylab.gym.cranes import REGISTERED, hoisting_crane
from gantrylab.gym.env import CraneEnv
from gantrylab.gym.task import MoveTask
from gantrylab.gym.vector import CraneVectorEnv

__all__ = ["CraneEnv", "CraneVectorEnv", "MoveTask", "hoisting_crane", "REGISTERED"]


def _register() -> None:
    """Register every id of :data:`~gantrylab.gym.cranes.REGISTERED` that Gymnasium does not know yet."""
    for env_id, kwargs in REGISTERED.items():
        if env_id in gymnasium.registry:
            continue
        gymnasium.register(
            id=env_id,
            entry_point="gantrylab.gym.env:CraneEnv",
            vector_entry_point="gantrylab.gym.vector:CraneVectorEnv",
            kwargs=dict(kwargs),
        )


_register()
