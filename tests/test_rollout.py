"""Batched rollouts equal the per-candidate loop."""

import numpy as np

from paddlecatch.ball.physics import predict_flight
from paddlecatch.ball.scenarios import get_scenario
from paddlecatch.planning.candidates import make_candidates, references
from paddlecatch.planning.rollout import rollout, rollout_each


def test_batched_rollout_equals_loop(system):
    ball = get_scenario("side").initial_state()
    path = predict_flight(ball, system.planner.horizon, system.physics)
    cands = make_candidates(system, path, 0.0, 0.0).candidates
    cands = cands.take(np.arange(0, len(cands), max(1, len(cands) // 6)))
    tip = system.robot.tip_pose(system.q_start)
    spline, ball_ref = references(system, cands, 0.0, tip.p_world_tip, tip.n_world)
    batched = rollout(system, system.q_start, 0.0, cands.face, spline, ball_ref)
    looped = rollout_each(system, system.q_start, 0.0, cands.face, spline, ball_ref)
    for a, b in zip(batched, looped):
        assert np.allclose(a, b, atol=1e-10, rtol=0)
