"""Stage 0: what it accepts, what it rejects, and that it picks the best."""

import numpy as np
import pytest

from paddlecatch.ball.state import BallState
from paddlecatch.planning import intercept as planner
from paddlecatch.planning.candidates import choose_slowdown, in_workspace, stop_path_ok
from paddlecatch.robot.kinematics import condition_numbers


def test_ball_that_never_enters_the_workspace_is_unreachable(system):
    ball = BallState.at([3.0, 3.0, 1.0], [1.0, 1.0, 0.0])  # flies away
    res = planner.plan_intercept(system, ball)
    assert not res.reachable
    assert "never enters the workspace" in res.reason
    assert res.counts["in_workspace"] == 0


def test_ball_skimming_the_ground_is_unreachable(system):
    # inside the hemisphere only below the lowest intercept height
    res = planner.plan_intercept(system, BallState.at([0.5, 1.5, 0.1], [0.0, -3.0, 0.3]))
    assert not res.reachable
    assert res.counts["in_workspace"] == 0


def test_too_fast_ball_is_unreachable_with_a_reason(system):
    # 20 m/s through the workspace: no intercept leaves room to stop it
    res = planner.plan_intercept(system, BallState.at([0.5, 3.0, 0.5], [0.0, -20.0, 1.0]))
    assert not res.reachable
    assert res.counts["in_workspace"] > 0
    assert res.reason and "never enters" not in res.reason


def test_stop_path_through_the_floor_is_rejected(system):
    p = np.array([[0.5, 0.0, 0.3]])
    v = np.array([[0.0, 0.0, -4.4]])
    a = np.array([[0.0, 0.0, -9.81]])
    # a fixed 0.35 s slowdown from 4.4 m/s needs about 0.7 m: below the floor
    assert not stop_path_ok(system, p, v, a, np.array([0.35]))[0]
    # the automatic choice finds a shorter one, or none
    T = choose_slowdown(system, p, v, a)[0]
    assert np.isnan(T) or stop_path_ok(system, p, v, a, np.array([T]))[0]


def test_workspace_mask():
    pts = np.array([[0.5, 0.0, 0.3], [0.9, 0.0, 0.2], [0.5, 0.0, 0.05]])
    assert in_workspace(pts, 0.855, 0.15).tolist() == [True, False, False]


def test_chosen_intercept_has_the_lowest_condition_number(system):
    captured = {}

    def spy(*args, **path):
        captured["result"] = result = planner.rollout(*args, **path)
        return result

    ball = BallState.at([0.507, 0.0, 1.33], [0.0, 0.0, 0.0])
    res = planner.plan_intercept(system, ball, rollout_fn=spy)
    assert res.reachable
    result = captured["result"]
    ok = np.ones(len(result.max_position_error), dtype=bool)
    for mask in planner.accept(system, result).values():
        ok &= mask
    kappa = condition_numbers(result.J_task_contact[ok], system.length_scale)
    assert res.plan.condition_number == pytest.approx(kappa.min(), rel=1e-12)
    # rejected candidates exist and really fail a check
    assert ok.sum() < len(ok) or res.counts["stop_path_rejected"] > 0


def test_plan_meets_the_ball_with_its_velocity(system):
    ball = BallState.at([0.45, 1.3, 0.75], [0.0, -2.2, 2.3])
    res = planner.plan_intercept(system, ball)
    plan = res.plan
    assert plan is not None
    end = plan.spline.at(plan.t_c)
    assert np.allclose(end.v_d[0], plan.v_ball, atol=1e-9)
    assert np.allclose(end.p_d[0] + system.standoff * plan.n_c, plan.p_ball, atol=1e-9)
    assert plan.n_c @ plan.v_ball < 0  # the face opposes the ball
    # the catching face is the one needing less rotation from the start pose
    n0 = system.robot.tip_pose(system.q_start).n_world * plan.face
    assert n0 @ plan.n_c >= 0
