"""The real-time planner chooses the exhaustive search's intercept (not timed)."""

import numpy as np

import pytest

from paddlecatch.ball.scenarios import NAMED_SCENARIOS, get_scenario
from paddlecatch.episode import with_start_pose
from paddlecatch.planning.fast_rollout import fast_rollout
from paddlecatch.planning.intercept import plan_intercept
from paddlecatch.planning.realtime import exhaustive_partial_match, plan_realtime, prescreen


def agrees(exhaustive, fast) -> bool:
    """Same full-match choice (a partial match counts as none): both none, the same
    candidate time within 2 ms, or a condition number within 2 %."""
    full = fast.plan if fast.plan is None or fast.plan.match == 1.0 else None
    if exhaustive.plan is None or full is None:
        return exhaustive.plan is None and full is None
    return (abs(exhaustive.plan.t_c - full.t_c) <= 0.002 + 1e-9
            or full.condition_number <= 1.02 * exhaustive.plan.condition_number)


@pytest.mark.parametrize("robot, throws", [("ideal", "human"), ("panda", "human"),
                                           ("panda", "gentle")])
def test_agrees_with_exhaustive_search_on_named_and_200_random_throws(
        system, panda_system, robot, throws):
    base = system if robot == "ideal" else panda_system
    scenarios = [*NAMED_SCENARIOS.values(), *(get_scenario("random", s, throws) for s in range(200))]
    results = []
    for sc in scenarios:
        sy, ball = with_start_pose(base, sc), sc.initial_state()
        results.append(agrees(plan_intercept(sy, ball, rollout_fn=fast_rollout),
                              plan_realtime(sy, ball)))
    assert all(results[:len(NAMED_SCENARIOS)])  # every named scenario
    assert np.mean(results) >= 0.95


def test_best_partial_match_agrees_with_the_exhaustive_partial_search(panda_system):
    """Same match level, and the same candidate (2 ms) or a relative speed within 2 %."""
    hits = []
    for sc in [NAMED_SCENARIOS[n] for n in ("gentle-toss", "short-drop", "hand-off")] + [
            get_scenario("random", s, "gentle") for s in range(12)]:
        sy, ball = with_start_pose(panda_system, sc), sc.initial_state()
        ex = exhaustive_partial_match(sy, ball)
        rt = plan_realtime(sy, ball).plan
        if ex is None or rt is None or rt.match == 1.0:
            hits.append(ex is None and (rt is None or rt.match == 1.0))
            continue
        same_level = rt.match == ex.match
        hits.append(same_level and (abs(rt.t_c - ex.t_c) <= 0.002 + 1e-9
                                    or rt.mismatch <= 1.02 * ex.mismatch))
    assert np.mean(hits) >= 0.9, hits


def test_prescreen_never_prunes_a_candidate_the_limits_allow(panda_system):
    """Pruning keeps every candidate whose unrolled stage 1 is within the limits."""
    from paddlecatch.planning.candidates import make_candidates, references
    from paddlecatch.ball.kernels import predict_flight_fast
    from paddlecatch.planning.intercept import within_limits
    for name in ("gentle-toss", "short-drop", "hand-off"):
        sc = NAMED_SCENARIOS[name]
        sy = with_start_pose(panda_system, sc)
        path = predict_flight_fast(sc.initial_state(), sy.planner.horizon, sy.physics)
        tip = sy.robot.tip_pose(sy.q_start)
        cands = make_candidates(sy, path, 0.0, 0.0, n0=tip.n_world).candidates
        for match in (1.0, 0.4, 0.0):
            spline, ball_ref = references(sy, cands, 0.0, tip.p_world_tip, tip.n_world, match=match)
            kept = prescreen(sy, sy.q_start, spline)
            result = fast_rollout(sy, sy.q_start, 0.0, cands.face, spline, ball_ref,
                                  stage1_only=True)
            fits = within_limits(sy, result)
            assert np.all(kept[fits]), (name, match)


def test_unreachable_is_not_a_shortcut(system):
    ball = get_scenario("random", 2).initial_state()  # rejected by the exhaustive search
    ex = plan_intercept(system, ball, rollout_fn=fast_rollout)
    rt = plan_realtime(system, ball)
    assert (ex.plan is None) == (rt.plan is None)
    if rt.plan is None:
        assert rt.counts["stage1_rollouts"] == rt.counts["candidates"]  # it tried them all
