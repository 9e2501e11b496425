"""The controller interface: what a controller gets every 1 ms tick and what it returns.

The world steps at ``physics.dt`` (1 ms). Before each step, starting at t_k, it
asks its controller for a joint velocity command, exactly as
:func:`paddlecatch.episode.run_episode` ticks the built-in
:class:`~paddlecatch.control.catcher.Catcher`::

    dq_k = controller.tick(t_k, q_k, arm_k, p_ball, v_ball)     # (7,) [rad/s]
    q_{k+1} = q_k + dq_k dt                                      # the arm integrates it

with ``arm_k`` the kinematics at q_k and the ball *as sensed*
(:mod:`paddlecatch.sensing`). Between the controller and the arm sits the
profile's :class:`CommandFilter` - the same one the command line applies: the
``panda`` profile's jerk-limited filter to Franka's limits
(:class:`~paddlecatch.control.limiter.JointLimiter`), the ``ideal`` arm's guard
that scales a command faster than ``planner.max_speed_ratio`` times Franka's
velocity limits down as a whole.

:class:`EpisodeController` adapts any :class:`Controller` to the episode loop
(:func:`paddlecatch.simulate` uses it).
"""

from __future__ import annotations

from typing import Protocol, runtime_checkable

import numpy as np

from paddlecatch.control.limiter import JointLimiter
from paddlecatch.control.phases import Phase
from paddlecatch.control.tracking import ArmKinematics
from paddlecatch.exceptions import ConfigError
from paddlecatch.planning.system import CatchSystem
from paddlecatch.sensing import make_sensor

GUARD_TOLERANCE = 1e-12  # a command the guard has scaled already passes it unchanged


@runtime_checkable
class Controller(Protocol):
    """Anything that turns the tick's state into a joint velocity command.

    Optional attributes, read when present: ``phase`` (an int recorded per row,
    see :class:`~paddlecatch.control.phases.Phase`), ``arm_stopped_t`` and
    ``frozen_t`` [s] (None until then): the episode ends
    ``controller.record_after_stop`` after either. Without them the episode
    runs its whole duration and the arm's stop is read from the commands.
    """

    def tick(self, t: float, q: np.ndarray, arm: ArmKinematics, p_ball: np.ndarray,
             v_ball: np.ndarray) -> np.ndarray:
        """The joint velocity command (7,) [rad/s] for the tick [t, t + dt).

        Args:
            t: start of the tick [s] (0 at the throw's release).
            q: (7,) joint positions panda_joint1..7 [rad] (the arm's velocity is the
                last command returned: the arm integrates it exactly).
            arm: kinematics at q, a batch of one: ``p_world_tip`` (1, 3) disc centre [m],
                ``R_world_face`` (1, 3, 3) face frame (z its normal), ``J_world_tip``
                (1, 6, 7) tip Jacobian, world axes.
            p_ball, v_ball: (3,) the ball's centre [m] and velocity [m/s] as sensed,
                world frame.
        """
        ...


def check_command(dq, where: str = "controller.tick") -> np.ndarray:
    """``dq`` as a (7,) float array; :class:`ConfigError` naming ``where`` unless it is
    seven finite joint velocities [rad/s]."""
    out = np.asarray(dq, dtype=float)
    if out.shape != (7,) or not np.all(np.isfinite(out)):
        raise ConfigError(where, f"returned {np.array2string(out, precision=3)} "
                          f"(shape {out.shape})", "seven finite joint velocities [rad/s]")
    return out


def speed_guard(dq: np.ndarray, max_speed: np.ndarray) -> np.ndarray:
    """``dq`` [rad/s] scaled down as a whole so that no joint is faster than ``max_speed``
    (within ``GUARD_TOLERANCE``, so a guarded command is returned unchanged)."""
    ratio = float(np.max(np.abs(dq) / max_speed))
    return dq if ratio <= 1.0 + GUARD_TOLERANCE else dq / ratio


class CommandFilter:
    """What stands between a controller's command and the arm, per profile: Franka's
    limits (``panda``, :class:`JointLimiter`) or the speed guard (``ideal``).

    Stateful (the limiter remembers the last command): one per episode.

    Attributes:
        max_speed: (7,) the fastest command that passes [rad/s].
    """

    def __init__(self, system: CatchSystem) -> None:
        limits = system.profile.limits
        self._limiter = (JointLimiter(limits, system.physics.dt)
                         if system.profile.enforce_limits else None)
        self.max_speed = (self._limiter.lim[2].copy() if self._limiter is not None
                          else system.planner.max_speed_ratio * limits.dq_max)
        self._last_zero = True

    @property
    def at_rest(self) -> bool:
        """The last command (and, with the limiter, its acceleration) is zero."""
        return self._limiter.at_rest if self._limiter is not None else self._last_zero

    def __call__(self, dq_des: np.ndarray, q: np.ndarray) -> np.ndarray:
        """The command (7,) [rad/s] that moves the arm, for a desired ``dq_des`` at ``q``."""
        if self._limiter is not None:
            return self._limiter(dq_des, q)
        dq = speed_guard(dq_des, self.max_speed)
        self._last_zero = not np.any(dq)
        return dq


class EpisodeController:
    """A user's :class:`Controller` as the episode loop's controller.

    It senses the ball (:func:`paddlecatch.sensing.make_sensor`), checks each
    command (:func:`check_command`) and passes it through the profile's
    :class:`CommandFilter`. It never asks for a replan and holds the front face.

    Args:
        controller: the user's controller; system: the episode's system;
        sensing: the sensing mode.
    """

    needs_replan = False
    replan_enabled = False
    face = 1

    def __init__(self, controller: Controller, system: CatchSystem, sensing: str = "perfect"):
        if not callable(getattr(controller, "tick", None)):
            raise ConfigError("controller", f"{type(controller).__name__} has no tick method",
                              "an object with tick(t, q, arm, p_ball, v_ball) -> (7,) rad/s")
        self.controller = controller
        self.sensor = make_sensor(sensing, physics=system.physics)
        self.filter = CommandFilter(system)

    @property
    def name(self) -> str:
        """The controller's ``name``, or its class name (``Episode.controller``)."""
        return str(getattr(self.controller, "name", type(self.controller).__name__))

    @property
    def phase(self) -> int:
        return int(getattr(self.controller, "phase", Phase.WAITING))

    @property
    def arm_stopped_t(self) -> float | None:
        return getattr(self.controller, "arm_stopped_t", None)

    @property
    def frozen_t(self) -> float | None:
        return getattr(self.controller, "frozen_t", None)

    @property
    def reports_stop(self) -> bool:
        """Whether the controller says when it stopped the arm (``arm_stopped_t``)."""
        return hasattr(self.controller, "arm_stopped_t")

    def tick(self, t: float, q: np.ndarray, arm: ArmKinematics, p_ball: np.ndarray,
             v_ball: np.ndarray) -> np.ndarray:
        sensed = self.sensor.observe(t, p_ball, v_ball)
        dq = check_command(self.controller.tick(t, q, arm, sensed.p_world, sensed.v_world))
        return self.filter(dq, q)


def stopped_since(t: np.ndarray, dq: np.ndarray) -> float | None:
    """When the arm stopped for good [s]: the start of the tick of the last run of zero
    commands that lasts to the end of a recording (``t`` (N,) [s], ``dq`` (N, 7)
    [rad/s], ``dq[k]`` the command of the tick that ended at ``t[k]``), or None if the
    last command moves it. A recording whose commands are all zero stopped at t[0]."""
    moving = np.flatnonzero(np.any(dq != 0.0, axis=1))
    if not len(moving):
        return float(t[0])
    last = int(moving[-1])
    return None if last == len(t) - 1 else float(t[last])


__all__ = [
    "GUARD_TOLERANCE",
    "CommandFilter",
    "Controller",
    "EpisodeController",
    "check_command",
    "speed_guard",
    "stopped_since",
]
