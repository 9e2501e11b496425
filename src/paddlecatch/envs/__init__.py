"""Gymnasium environments (the ``gym`` extra): ``paddlecatch/Catch-v0``, registered on import.

::

    import gymnasium as gym
    import paddlecatch.envs  # registers paddlecatch/Catch-v0

    env = gym.make("paddlecatch/Catch-v0")             # 100 Hz, joint velocities
    obs, info = env.reset(seed=0)

(``gym.make("paddlecatch.envs:paddlecatch/Catch-v0")`` imports this module itself.)
An edge of the package, like the viewers: it imports the core, never the other way.
"""

from __future__ import annotations

from paddlecatch.exceptions import MissingDependency

try:
    import gymnasium
except ImportError as exc:  # pragma: no cover - the gym extra is missing
    raise MissingDependency("gymnasium", "pip install 'paddlecatch[gym]'") from exc

from paddlecatch.envs.catch_env import CatchEnv
from paddlecatch.envs.config import CatchEnvConfig, RewardConfig
from paddlecatch.envs.policy import PlannerPolicy
from paddlecatch.planner_controller import PlannerController

ENV_ID = "paddlecatch/Catch-v0"


def register_envs() -> None:
    """Register ``paddlecatch/Catch-v0`` with Gymnasium (once)."""
    if ENV_ID not in gymnasium.registry:
        gymnasium.register(id=ENV_ID, entry_point="paddlecatch.envs.catch_env:CatchEnv")


register_envs()

__all__ = ["ENV_ID", "CatchEnv", "CatchEnvConfig", "PlannerController", "PlannerPolicy",
           "RewardConfig", "register_envs"]
