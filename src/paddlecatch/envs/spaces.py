"""The environment's observation and action spaces, and the observation of a world state.

Observation (a ``Dict`` of float64 boxes; SI units, world = robot base frame, z up):

=================  ======  ====================================================
key                shape   meaning
=================  ======  ====================================================
``t_s``            (1,)    time since the release [s]
``q_rad``          (7,)    joint positions panda_joint1..7 [rad]
``dq_rad_s``       (7,)    joint velocities: the last 1 ms command [rad/s]
``p_tip_world``    (3,)    disc centre [m]
``R_world_tip``    (3, 3)  tip frame, z the front face's normal
``v_tip_world``    (3,)    disc centre velocity over the last tick [m/s]
``p_ball_world``   (3,)    ball centre, as sensed [m]
``v_ball_world``   (3,)    ball velocity, as sensed [m/s]
=================  ======  ====================================================

The bounds hold every reachable state: the ideal arm's joints turn at most
``max_speed_ratio`` times Franka's velocity limits for ``max_time_s``; the ball
ends the episode when it leaves the scene. Values are clipped to the bounds
(nothing a throw or a catch does reaches them; ``|v_ball| <= V_BALL_MAX``).

Action: ``joint_velocity`` - (7,) joint velocities [rad/s] within
``max_speed_ratio`` times Franka's velocity limits (the ``panda`` profile's
filter then keeps each 1 ms command within Franka's limits; the ``ideal`` arm
scales a faster command down as a whole); ``tip_twist`` - (6,) the disc
centre's linear [m/s] and angular [rad/s] velocity, world frame, within
Franka's Cartesian limits (``panda``) or ``max_speed_ratio`` times them
(``ideal``), clipped to them.
"""

from __future__ import annotations

import numpy as np
from gymnasium import spaces

from paddlecatch.envs.config import CatchEnvConfig
from paddlecatch.envs.judge import SCENE_HALF_WIDTH, SCENE_HEIGHT
from paddlecatch.planning.system import CatchSystem
from paddlecatch.robot.limits import FRANKA_CARTESIAN_LIMITS
from paddlecatch.sensing import SensedBall
from paddlecatch.simulator import Simulator

V_BALL_MAX = 100.0  # m/s: the observed ball speed's bound per axis
REACH = 1.5  # m: no point of the robot is farther from the base
KEYS = ("t_s", "q_rad", "dq_rad_s", "p_tip_world", "R_world_tip", "v_tip_world", "p_ball_world",
        "v_ball_world")


def joint_speed_bound(system: CatchSystem) -> np.ndarray:
    """(7,) the fastest joint velocity an action may ask for [rad/s]."""
    return system.planner.max_speed_ratio * system.profile.limits.dq_max


def _box(low, high, shape=None) -> spaces.Box:
    low = np.broadcast_to(np.asarray(low, float), shape or np.shape(low)).copy()
    high = np.broadcast_to(np.asarray(high, float), low.shape).copy()
    return spaces.Box(low, high, dtype=np.float64)


def observation_space(system: CatchSystem, config: CatchEnvConfig) -> spaces.Dict:
    """The observation space (see the module docstring)."""
    limits = system.profile.limits
    dq_max = (1.01 * limits.dq_max if system.profile.enforce_limits
              else 1.01 * joint_speed_bound(system))
    if system.profile.enforce_limits:  # the filter keeps the joints in Franka's range
        q_low, q_high = limits.q_min - 0.1, limits.q_max + 0.1
    else:
        travel = np.pi + dq_max * config.max_time_s
        q_low, q_high = -travel, travel
    v_tip = float(np.sum(dq_max)) * REACH
    width = SCENE_HALF_WIDTH + 1.0
    return spaces.Dict({
        "t_s": _box([0.0], [config.max_time_s + 1.0]),
        "q_rad": _box(q_low, q_high),
        "dq_rad_s": _box(-dq_max, dq_max),
        "p_tip_world": _box(-REACH, REACH, (3,)),
        "R_world_tip": _box(-1.0 - 1e-6, 1.0 + 1e-6, (3, 3)),
        "v_tip_world": _box(-v_tip, v_tip, (3,)),
        "p_ball_world": _box([-width, -width, -1.0], [width, width, SCENE_HEIGHT + 1.0]),
        "v_ball_world": _box(-V_BALL_MAX, V_BALL_MAX, (3,)),
    })


def twist_bound(system: CatchSystem) -> np.ndarray:
    """(6,) the fastest tip twist an action may ask for [m/s, rad/s]."""
    c = FRANKA_CARTESIAN_LIMITS
    scale = 1.0 if system.profile.enforce_limits else system.planner.max_speed_ratio
    return scale * np.array([c.v_trans] * 3 + [c.v_rot] * 3)


def action_space(system: CatchSystem, config: CatchEnvConfig) -> spaces.Box:
    """The action space of ``config.control_mode`` (see the module docstring)."""
    bound = (joint_speed_bound(system) if config.control_mode == "joint_velocity"
             else twist_bound(system))
    return _box(-bound, bound)


def observe(sim: Simulator, sensed: SensedBall, space: spaces.Dict) -> dict[str, np.ndarray]:
    """The observation of the world ``sim`` holds, with the ball as ``sensed`` (new arrays,
    clipped to ``space``)."""
    values = {
        "t_s": [sim.t], "q_rad": sim.q, "dq_rad_s": sim.dq, "p_tip_world": sim.arm.p_world_tip[0],
        "R_world_tip": sim.arm.R_world_face[0], "v_tip_world": sim.v_tip,
        "p_ball_world": sensed.p_world, "v_ball_world": sensed.v_world,
    }
    return {key: np.clip(np.array(values[key], dtype=np.float64), space[key].low, space[key].high)
            for key in KEYS}


__all__ = ["KEYS", "V_BALL_MAX", "action_space", "joint_speed_bound", "observation_space",
           "observe", "twist_bound"]
