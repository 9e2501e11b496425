"""The real-time planner chooses the exhaustive search's intercept (not timed)."""

import numpy as np

from paddlecatch.ball.scenarios import NAMED_SCENARIOS, get_scenario
from paddlecatch.planning.fast_rollout import fast_rollout
from paddlecatch.planning.intercept import plan_intercept
from paddlecatch.planning.realtime import plan_realtime


def agrees(exhaustive, fast) -> bool:
    if exhaustive.plan is None or fast.plan is None:
        return exhaustive.plan is None and fast.plan is None
    return (abs(exhaustive.plan.t_c - fast.plan.t_c) <= 0.002 + 1e-9
            or fast.plan.condition_number <= 1.02 * exhaustive.plan.condition_number)


def test_agrees_with_exhaustive_search_on_named_and_200_random_throws(system):
    scenarios = [*NAMED_SCENARIOS.values(), *(get_scenario("random", s) for s in range(200))]
    results = []
    for sc in scenarios:
        ball = sc.initial_state()
        results.append(agrees(plan_intercept(system, ball, rollout_fn=fast_rollout),
                              plan_realtime(system, ball)))
    assert all(results[:3])  # every named scenario
    assert np.mean(results) >= 0.95


def test_unreachable_is_not_a_shortcut(system):
    ball = get_scenario("random", 2).initial_state()  # rejected by the exhaustive search
    ex = plan_intercept(system, ball, rollout_fn=fast_rollout)
    rt = plan_realtime(system, ball)
    assert (ex.plan is None) == (rt.plan is None)
    if rt.plan is None:
        assert rt.counts["stage1_rollouts"] == rt.counts["candidates"]  # it tried them all
