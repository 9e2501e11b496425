"""The built-in planner and catcher as a 1 kHz :class:`~paddlecatch.controller.Controller`.

:func:`paddlecatch.episode.run_episode` plans before the first tick, ticks the
:class:`~paddlecatch.control.catcher.Catcher` and serves its replans (``panda``:
after a bounce). :class:`PlannerController` does the same from what a
controller is given - the time, the joints, the sensed ball - so that the
environment (or a policy) can run it: it plans at its first tick, builds the
catcher as the episode does, and replans when the catcher asks.

The episode filters every command through the profile's
:class:`~paddlecatch.controller.CommandFilter`, and so does the environment.
The catcher filters its own commands too (its ``JointLimiter``, ``panda``), and
its state - the last command, whether the arm has stopped - is that filter's
output. So this controller returns the catcher's *desired* command (before
its limiter): the environment's filter, the same deterministic filter fed the
same commands, turns it into exactly the command the catcher's limiter made.
With the ``ideal`` arm the catcher's guard has already scaled the command, and
the environment's guard lets it pass unchanged. Either way the world moves as
in ``paddlecatch run``, bit for bit (``tests/test_env_planner.py``; a replan
starts from the sensed ball, whose spin a sensor does not see: zero).
"""

from __future__ import annotations

import numpy as np

from paddlecatch.ball.state import BallState
from paddlecatch.control.catcher import Catcher, CatchTargets
from paddlecatch.control.limiter import JointLimiter
from paddlecatch.control.tracking import ArmKinematics
from paddlecatch.episode import MAX_REPLAN_TRIES
from paddlecatch.planning.intercept import PlanResult
from paddlecatch.planning.realtime import plan_realtime
from paddlecatch.planning.system import CatchSystem
from paddlecatch.robot.collision_kernels import BodyClearance


class _DesiredCommand:
    """The catcher's limiter, remembering the desired command it was last given."""

    def __init__(self, limiter: JointLimiter) -> None:
        self.limiter = limiter
        self.desired: np.ndarray | None = None

    @property
    def at_rest(self) -> bool:
        return self.limiter.at_rest

    def __call__(self, dq_des: np.ndarray, q: np.ndarray) -> np.ndarray:
        self.desired = dq_des
        return self.limiter(dq_des, q)


class PlannerController:
    """The planner and catcher of one throw (make a new one per episode).

    Args:
        system: the episode's system, in the throw's start pose.

    Attributes:
        plan: the first plan (None before the first tick); replans: ``(t, PlanResult)``
            of each replan; catcher: the :class:`Catcher` (None before the first tick).
    """

    name = "planner"

    def __init__(self, system: CatchSystem) -> None:
        self.system = system
        self.catcher: Catcher | None = None
        self.plan: PlanResult | None = None
        self.replans: list[tuple[float, PlanResult]] = []
        self._desired: _DesiredCommand | None = None
        profile = system.profile
        self._max_replans = system.planner.max_replans if profile.recover_bounces else 0

    @property
    def phase(self) -> int:
        """The catcher's :class:`~paddlecatch.control.phases.Phase` (0 before the first tick)."""
        return 0 if self.catcher is None else int(self.catcher.phase)

    @property
    def arm_stopped_t(self) -> float | None:
        """When the catcher stopped the arm [s] (None until then)."""
        return None if self.catcher is None else self.catcher.arm_stopped_t

    @property
    def frozen_t(self) -> float | None:
        """When the catcher froze the arm [s] (the ball left the workspace; None until then)."""
        return None if self.catcher is None else self.catcher.frozen_t

    def _start(self, t: float, q: np.ndarray, p_ball: np.ndarray, v_ball: np.ndarray) -> None:
        system, physics = self.system, self.system.physics
        limits = system.profile.limits
        q_now = None if np.array_equal(q, system.q_start) else q
        self.plan = plan_realtime(system, BallState.at(p_ball, v_ball), t, q_now)
        if system.profile.enforce_limits:
            self._desired = _DesiredCommand(JointLimiter(limits, physics.dt))
        self.catcher = Catcher(  # as run_episode builds it
            system.controller, physics, system.q_start, system.length_scale, system.standoff,
            system.planner.workspace_radius, CatchTargets.of(self.plan.plan), limiter=self._desired,
            paddle_radius=system.robot.paddle.radius, replan_enabled=self._max_replans > 0,
            q_range=np.stack([limits.q_min, limits.q_max]),
            max_speed=system.planner.max_speed_ratio * limits.dq_max,
            body=BodyClearance(system.collision),
        )

    def _serve_replan(self, t: float, q: np.ndarray, p_ball: np.ndarray,
                      v_ball: np.ndarray) -> None:
        """Replan as run_episode does when the catcher asks (at most ``max_replans``
        successful ones, ``MAX_REPLAN_TRIES`` in all)."""
        catcher = self.catcher
        n_ok = sum(r.plan is not None for _, r in self.replans)
        if n_ok < self._max_replans and len(self.replans) < MAX_REPLAN_TRIES:
            dq_now, ddq_now = catcher.arm_state
            new = plan_realtime(self.system, BallState.at(p_ball, v_ball), t, q, dq_now=dq_now,
                                ddq_now=ddq_now, face=catcher.face)
            self.replans.append((t, new))
            catcher.retarget(t, CatchTargets.of(new.plan))
        else:
            catcher.needs_replan = False
            catcher.replan_enabled = False

    def tick(self, t: float, q: np.ndarray, arm: ArmKinematics, p_ball: np.ndarray,
             v_ball: np.ndarray) -> np.ndarray:
        """The catcher's desired joint velocity command (7,) [rad/s] for the tick at ``t``."""
        if self.catcher is None:
            self._start(t, q, p_ball, v_ball)
        catcher = self.catcher
        if catcher.needs_replan:
            self._serve_replan(t, q, p_ball, v_ball)
        if catcher.face != 1:  # the catcher holds its face; the world reports the front one
            arm = self.system.arm_at(q, catcher.face)
        dq = catcher.tick(t, q, arm, p_ball, v_ball)
        return dq if self._desired is None else self._desired.desired


__all__ = ["PlannerController"]
