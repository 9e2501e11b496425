"""One throw's world, stepped one 1 ms tick at a time by a caller's joint velocity commands.

What :func:`paddlecatch.episode.run_episode` does between two controller ticks
(its module docstring, steps 2-3), for a caller that supplies the commands
itself - the Gymnasium environment: the arm integrates ``q + dq dt``, the
paddle and the rest of the robot's body move with it, and the ball advances
against them (:func:`paddlecatch.world_step.world_step`, redone against the
parts' exact geometry where a capsule touched). The same calls in the same
order, so a caller that ticks the built-in catcher gets the command line's
episode bit for bit (``tests/test_env_planner.py``).

The simulator owns the world's state and hands out what it holds: the arrays
are never changed in place (each step makes new ones).
"""

from __future__ import annotations

import numpy as np

from paddlecatch.ball.physics import StepResult
from paddlecatch.ball.scenarios import Scenario
from paddlecatch.ball.state import BallState
from paddlecatch.control.tracking import ArmKinematics
from paddlecatch.episode import check_start, with_start_pose
from paddlecatch.planning.system import CatchSystem
from paddlecatch.world_step import body_at, exact_body_step, world_step

FRONT_FACE = 1.0  # the kinematics' face: the tip frame (the disc's two faces collide alike)


class Simulator:
    """The arm and the ball of one throw.

    Args:
        system: the catch system (profile, physics, robot); scenario: the throw,
            whose start pose the arm takes.

    Attributes:
        system: ``system`` in the scenario's start pose.
        k: ticks done; q: (7,) joint positions [rad]; dq: (7,) the last command [rad/s];
        arm: kinematics at q (front face, a batch of one); v_tip: (3,) the disc
            centre's velocity over the last tick [m/s]; ball: the ball's state;
        last: the last tick's ball step (contacts, gaps), or None before the first.

    Raises:
        ScenarioError: the ball starts inside or touching the robot.
    """

    def __init__(self, system: CatchSystem, scenario: Scenario) -> None:
        check_start(system, scenario)
        self.system = with_start_pose(system, scenario)
        self.scenario = scenario
        self.k = 0
        self.q: np.ndarray = self.system.q_start.copy()
        self.dq = np.zeros(7)
        self.arm: ArmKinematics = self.system.arm_at(self.q, FRONT_FACE)
        self.body = body_at(self.system, self.q)
        self.ball: BallState = scenario.initial_state()
        self.v_tip = np.zeros(3)
        self.last: StepResult | None = None

    @property
    def t(self) -> float:
        """The time at the start of the next tick [s]."""
        return self.k * self.system.physics.dt

    def step(self, dq: np.ndarray) -> StepResult:
        """Move the world one tick with the joint velocity command ``dq`` (7,) [rad/s]."""
        system = self.system
        moved = world_step(system, self.q, dq, FRONT_FACE, self.arm, self.ball, self.body)
        step = moved.ball
        if step.body_gap_raw <= 0.0:  # a capsule touched: the part's exact geometry decides
            step = exact_body_step(system, system.hulls, self.ball, self.q, dq, FRONT_FACE,
                                   self.arm, moved, self.body)
        self.q, self.arm, self.v_tip, self.body = moved.q, moved.arm, moved.v_tip, moved.body
        self.dq = dq
        self.ball = step.state
        self.k += 1
        self.last = step
        return step


__all__ = ["FRONT_FACE", "Simulator"]
