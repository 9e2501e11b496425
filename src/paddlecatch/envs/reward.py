"""The environment's reward: shaped by the ball's distance and speed relative to the paddle,
plus a bonus for a catch (:class:`~paddlecatch.envs.config.RewardConfig`)."""

from __future__ import annotations

import math

from paddlecatch.envs.config import RewardConfig
from paddlecatch.simulator import Simulator

FAILURES = ("dropped", "blocked", "missed", "collided")


def step_reward(cfg: RewardConfig, sim: Simulator, standoff: float, step_s: float,
                outcome: str) -> float:
    """The reward of a step that lasted ``step_s`` [s] and left the world as ``sim`` holds it.

    ``-(w_d d + w_u u) step_s`` with d = max(|p_ball - p_tip| - standoff, 0) the ball's
    distance from resting on the disc centre [m] (``standoff``: ball radius plus half the
    disc's thickness) and u = |v_ball - v_tip| its speed relative to the disc centre
    [m/s]; plus ``success_bonus`` when ``outcome`` is ``caught``, minus
    ``failure_penalty`` when it is dropped, blocked, missed or collided.
    """
    ball = sim.ball
    d = max(math.dist(ball.p_world.tolist(), sim.arm.p_world_tip[0].tolist()) - standoff, 0.0)
    u = math.dist(ball.v_world.tolist(), sim.v_tip.tolist())
    reward = -(cfg.distance_weight * d + cfg.speed_weight * u) * step_s
    if outcome == "caught":
        reward += cfg.success_bonus
    elif outcome in FAILURES:
        reward -= cfg.failure_penalty
    return float(reward)


__all__ = ["FAILURES", "step_reward"]
