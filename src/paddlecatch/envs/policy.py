"""``PlannerPolicy``: the built-in planner and catcher as a policy of the environment.

The catcher is a 1 kHz controller. Two ways to run it through the environment:

* ``action_repeat=1``: one step is one tick, and the policy computes the
  catcher's command from each observation (the time, the joints, the sensed
  ball; the arm's kinematics from the joints) with a
  :class:`~paddlecatch.planner_controller.PlannerController` - it plans when it sees
  an episode start (``t_s == 0``). The environment then moves exactly as
  ``paddlecatch run`` does, bit for bit.
* ``base_controller="planner"`` (any action repeat, the default 10 too): the
  environment runs the catcher inside the repeat, every tick, and adds the
  action to its command; this policy's action is zero. The same commands again.

Any other configuration raises :class:`~paddlecatch.exceptions.ConfigError` (a
100 Hz catcher would not be the built-in one: its gains, 500/s, need 1 ms).
"""

from __future__ import annotations

import numpy as np

from paddlecatch.exceptions import ConfigError
from paddlecatch.planner_controller import PlannerController
from paddlecatch.simulator import FRONT_FACE


class PlannerPolicy:
    """``action = policy(observation)`` for a ``paddlecatch/Catch-v0`` environment.

    Args:
        env: the environment (wrappers allowed: ``env.unwrapped`` is used).

    Raises:
        ConfigError: the environment neither steps once per tick (``action_repeat=1``,
            ``joint_velocity``) nor runs the planner itself (``base_controller``).
    """

    def __init__(self, env) -> None:
        from paddlecatch.envs.catch_env import CatchEnv

        self.env = env.unwrapped
        if not isinstance(self.env, CatchEnv):
            raise ConfigError("env", f"got {type(self.env).__name__}", "a paddlecatch CatchEnv")
        cfg = self.env.config
        self.inside = cfg.base_controller == "planner"
        if not self.inside:
            if cfg.control_mode != "joint_velocity":
                raise ConfigError("control_mode", f"the planner commands joint velocities, "
                                  f"not {cfg.control_mode!r}", "joint_velocity")
            if cfg.action_repeat != 1:
                raise ConfigError("action_repeat", f"got {cfg.action_repeat}: the catcher "
                                  "ticks every 1 ms", "1, or base_controller='planner' "
                                  "(the environment runs the catcher inside the repeat)")
        self.controller: PlannerController | None = None

    def reset(self) -> None:
        """Forget the current throw (done by itself when an observation has ``t_s == 0``)."""
        self.controller = None

    def __call__(self, observation: dict, info: dict | None = None) -> np.ndarray:
        """The action for ``observation`` [rad/s]."""
        if self.inside:
            return np.zeros(self.env.action_space.shape)
        t = float(observation["t_s"][0])
        if t == 0.0 or self.controller is None:
            self.controller = PlannerController(self.env.sim.system)
        system = self.controller.system
        q = observation["q_rad"]
        return self.controller.tick(t, q, system.arm_at(q, FRONT_FACE),
                                    observation["p_ball_world"], observation["v_ball_world"])


__all__ = ["PlannerPolicy"]
