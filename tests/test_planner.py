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


@pytest.mark.parametrize("profile", ["system", "panda_system"])
def test_passes_is_the_and_of_every_accept_check(profile, request):
    """The planner's one-comparison ``passes`` gives accept's masks: on records spread
    around every threshold, with NaN and infinities, in every mode, the same
    candidates pass and the same failures are counted per check, in accept's order."""
    from paddlecatch.planning.rollout import RolloutResult
    from paddlecatch.planning.screen import screen_system

    base = request.getfixturevalue(profile)
    rng = np.random.default_rng(3)
    B = 400
    for system in (base, screen_system(base)):
        cfg = system.planner
        lim = system.profile.limits
        near = {  # field: a value its threshold is near
            "max_position_error": cfg.max_track_error, "max_normal_error": cfg.max_normal_error,
            "contact_position_error": cfg.contact_position_error,
            "contact_velocity_error": cfg.contact_velocity_error,
            "contact_normal_error": cfg.contact_normal_error,
            "min_disc_height": cfg.min_disc_clearance,
            "max_normal_speed_error": cfg.normal_speed_margin * system.physics.stickiness,
            "min_joint_margin": cfg.min_joint_margin, "min_self_clearance": cfg.self_clearance,
            "min_arm_clearance": cfg.arm_clearance, "min_robot_height": cfg.min_robot_height,
            "min_ball_clearance": cfg.ball_clearance,
            "turning_deceleration": cfg.max_compliance_slip / cfg.contact_lag,
        }
        fields = {}
        for name in RolloutResult._fields:
            if name in near:
                good, bad = (1.3, 0.7) if name.startswith("min_") else (0.7, 1.3)
                x = (near[name] * rng.choice([good, 1.0, bad], B, p=[0.92, 0.05, 0.03])
                     + rng.normal(0, 1e-4, B))
                x[rng.random(B) < 0.005] = np.nan
                x[rng.random(B) < 0.005] = np.inf
                x[rng.random(B) < 0.005] = -np.inf
            elif name in ("max_joint_speed", "max_joint_accel", "max_joint_jerk"):
                scale = {"max_joint_speed": lim.dq_max, "max_joint_accel": lim.ddq_max,
                         "max_joint_jerk": lim.dddq_max}[name]
                top = cfg.limit_margin if system.profile.enforce_limits else cfg.max_speed_ratio
                x = scale * rng.uniform(0.0, 1.005 * top, (B, 7))
                x[rng.random((B, 7)) < 0.002] = np.nan
            elif name == "q_contact":
                x = rng.normal(size=(B, 7))
            elif name == "J_task_contact":
                x = rng.normal(size=(B, 5, 7))
            else:
                raise AssertionError(f"a record the test does not know: {name}")
            fields[name] = x
        result = RolloutResult(**fields)
        for stage1_only in (False, True):
            for follow in (False, True):
                checks = planner.accept(system, result, stage1_only=stage1_only)
                if follow:
                    checks.pop("keeps_ball_on_paddle", None)
                expected = np.all(np.stack(list(checks.values())), axis=0)
                counted: dict[str, int] = {}
                ok = planner.passes(system, result, stage1_only, follow, counted)
                assert np.array_equal(ok, expected)
                assert list(counted) == list(checks)
                assert counted == {k: int(np.sum(~m)) for k, m in checks.items()}
                assert 0 < ok.sum() < B  # the records straddle the thresholds
