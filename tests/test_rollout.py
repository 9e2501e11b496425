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


def test_stopping_at_a_failed_body_check_changes_no_verdict(system):
    """fast_rollout(stop_at_collision=True) stops a candidate in stage 2 at the first
    body check it fails, or at its first joint speed past the whip bound: every
    candidate passes or fails exactly as when unrolled to the end; a whip is recorded
    as there unless a body check stopped the candidate before it (underhand tosses
    whose stage 2 folds the paddle into the arm or whips it)."""
    from paddlecatch.episode import with_start_pose
    from paddlecatch.planning.fast_rollout import fast_rollout
    from paddlecatch.planning.intercept import accept, passes

    failed = whips = 0
    for seed in (3, 91):
        sc = get_scenario("random", seed, "toss")
        sy, ball = with_start_pose(system, sc), sc.initial_state()
        path = predict_flight(ball, sy.planner.horizon, sy.physics)
        tip = sy.robot.tip_pose(sy.q_start)
        cands = make_candidates(sy, path, 0.0, 0.0, n0=tip.n_world).candidates
        spline, ball_ref = references(sy, cands, 0.0, tip.p_world_tip, tip.n_world)
        rows = np.arange(0, len(cands), 4)
        kw = dict(rows=rows, ball_path=path, path_t0=0.0, path_dt=sy.physics.dt)
        full = fast_rollout(sy, sy.q_start, 0.0, cands.face, spline, ball_ref, **kw)
        cut = fast_rollout(sy, sy.q_start, 0.0, cands.face, spline, ball_ref,
                           stop_at_collision=True, **kw)
        ok = passes(sy, full)
        assert np.array_equal(ok, passes(sy, cut))
        assert np.array_equal(full.q_contact, cut.q_contact)  # stage 1 is never cut
        whip, checks = ~accept(sy, full)["no_whip"], accept(sy, cut)
        body = ~(checks["no_self_collision"] & checks["no_arm_collision"]
                 & checks["clear_of_ball_path"] & checks["robot_above_ground"])
        assert np.array_equal(whip & ~body, ~checks["no_whip"] & ~body)
        failed += int(np.sum(~ok))
        whips += int(np.sum(whip))
    assert failed > 0 and whips > 0  # some candidates do fail after the intercept, some whip
