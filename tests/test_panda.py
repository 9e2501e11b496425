"""The panda profile beyond the limiter: joint-scaled solver, partial velocity
matching, replanning after a bounce, the paddle-up start pose."""

import dataclasses

import numpy as np
import pytest

from paddlecatch.ball.physics import ContactEvent
from paddlecatch.ball.scenarios import PADDLE_UP_POSE, PADDLE_UP_TIP_WORLD, get_scenario
from paddlecatch.control.catcher import Catcher, CatchTargets
from paddlecatch.control.phases import Phase
from paddlecatch.control.solve import SolverGains, solve_weighted, task_jacobian
from paddlecatch.episode import run_episode, with_start_pose
from paddlecatch.outcome import classify
from paddlecatch.planning.realtime import plan_realtime, tip_motion
from paddlecatch.robot.limits import motion_limit_usage


@pytest.fixture(scope="module")
def short_drop_panda(panda_system):
    return run_episode(panda_system, get_scenario("short-drop"))


def test_paddle_up_pose_holds_the_face_level_at_its_documented_point(system):
    tip = system.robot.tip_pose(np.array(PADDLE_UP_POSE))
    assert np.allclose(tip.p_world_tip, PADDLE_UP_TIP_WORLD, atol=2e-3)
    assert tip.n_world[2] > np.cos(np.deg2rad(1.0))


def test_joint_scaled_solution_meets_the_task_and_matches_the_kernel(system):
    rng = np.random.default_rng(3)
    d = np.array([1.5, 0.5, 1.0, 1.2, 1.5, 2.0, 2.0])
    gains = SolverGains(damping=1e-6, k_null=0.0, joint_scale=tuple(d))
    q = system.q_start + rng.normal(0.0, 0.2, 7)
    arm = system.arm(q[None], np.ones(1))
    J5 = task_jacobian(arm.J_world_tip, arm.R_world_face)
    x = rng.normal(0.0, 0.3, (1, 5))
    dq = solve_weighted(J5, x, q[None], system.q_start, system.length_scale, gains)[0]
    assert np.allclose(J5[0] @ dq, x[0], atol=1e-6)
    # it is the minimum of sum (dq_i / d_i)^2: any null-space step makes that larger
    null = np.linalg.svd(J5[0])[2][5:]
    cost = np.sum((dq / d) ** 2)
    for v in null:
        assert np.sum(((dq + 0.01 * v) / d) ** 2) > cost
    # and the plain solution differs (the scaling does something)
    plain = solve_weighted(J5, x, q[None], system.q_start, system.length_scale,
                           dataclasses.replace(gains, joint_scale=(1.0,) * 7))[0]
    assert not np.allclose(plain, dq, atol=1e-3)


def test_tip_acceleration_of_a_moving_arm_matches_finite_differences(system):
    rng = np.random.default_rng(5)
    q, dq, ddq = system.q_start, rng.normal(0, 1.0, 7), rng.normal(0, 5.0, 7)
    v, a = tip_motion(system, q, dq, ddq)
    h = 1e-4
    p = [system.robot.tip_pose(q + dq * t + 0.5 * ddq * t * t).p_world_tip for t in (-h, 0.0, h)]
    assert np.allclose(v, (p[2] - p[0]) / (2 * h), atol=1e-5)
    assert np.allclose(a, (p[2] - 2 * p[1] + p[0]) / h**2, atol=1e-3)


def test_limited_arm_plans_the_best_partial_match_and_says_what_it_leaves(system, panda_system):
    scenario = get_scenario("short-drop")
    ideal = plan_realtime(with_start_pose(system, scenario), scenario.initial_state())
    assert ideal.plan is not None and ideal.plan.match == 1.0
    limited = plan_realtime(with_start_pose(panda_system, scenario), scenario.initial_state())
    plan = limited.plan
    assert plan is not None and 0.0 <= plan.match < 1.0
    speed = np.linalg.norm(plan.v_ball)
    assert plan.mismatch == pytest.approx((1.0 - plan.match) * speed)
    assert plan.as_dict()["planned_mismatch"] == pytest.approx(plan.mismatch)


def test_bounce_triggers_a_replan_then_the_paddle_settles_the_ball(short_drop_panda):
    ep = short_drop_panda
    first = int(np.flatnonzero(ep.paddle_event != ContactEvent.NONE)[0])
    assert ep.paddle_event[first] == ContactEvent.BOUNCE  # partial match: it bounces
    assert ep.replans, "no replan after the bounce"
    assert 0.0 < ep.replans[0][0] - ep.t[first] <= 0.01  # asked for within a few ticks
    if not any(r.plan is not None for _, r in ep.replans):
        assert np.any(ep.phase == Phase.SETTLE)  # no intercept within the limits: settle
    outcome, reason, details = classify(ep)
    assert outcome == "caught", reason
    assert details["contacts"] >= 2


def test_replan_from_a_moving_arm_finds_the_same_intercept(system):
    """Mid-approach, the ball's state and the arm's motion give back the plan."""
    scenario = get_scenario("drop-down")
    ep = run_episode(system, scenario)
    plan = ep.plan.plan
    dt = system.physics.dt
    k = int(round((plan.t_start + 0.5 * (plan.t_c - plan.t_start)) / dt))
    assert np.abs(ep.dq[k]).max() > 0.1  # the arm is moving
    ball = scenario.initial_state()._replace(p_world=ep.ball_pos[k].copy(),
                                             v_world=ep.ball_vel[k].copy())
    ddq = (ep.dq[k] - ep.dq[k - 1]) / dt
    again = plan_realtime(system, ball, ep.t[k], ep.q[k], dq_now=ep.dq[k], ddq_now=ddq,
                          face=plan.face)
    assert again.plan is not None, again.reason
    assert again.plan.t_start == pytest.approx(ep.t[k])
    assert abs(again.plan.t_c - plan.t_c) <= 0.05


def test_panda_motion_stays_within_limits_through_replans(short_drop_panda):
    ep = short_drop_panda
    usage = motion_limit_usage(ep.q, ep.system.physics.dt, ep.system.profile.limits)
    for kind, u in usage.items():
        assert u.ratio <= 1.0, (kind, u)
    outcome, reason, details = classify(ep)
    assert outcome in ("caught", "dropped") and details["contacts"] >= 2


def test_catcher_asks_for_a_replan_only_when_the_ball_stays_off_the_face(system):
    scenario = get_scenario("drop-down")
    plan = plan_realtime(system, scenario.initial_state()).plan
    targets = CatchTargets(plan.t_start, plan.t_c, plan.face, plan.spline, plan.ball_ref)
    catcher = Catcher(system.controller, system.physics, system.q_start, system.length_scale,
                      system.standoff, system.planner.workspace_radius, targets,
                      paddle_radius=system.robot.paddle.radius, replan_enabled=True)
    catcher.phase = Phase.DECELERATE
    q = plan.q_contact
    arm = system.arm(q[None], np.array([float(plan.face)]))
    n = arm.R_world_face[0, :, 2]
    on_face = arm.p_world_tip[0] + system.standoff * n
    t = plan.t_c + 0.01
    for _ in range(5):
        catcher._watch_separation(t, arm, on_face)
    assert not catcher.needs_replan
    for i in range(Catcher.SEPARATION_TICKS - 1):
        catcher._watch_separation(t, arm, on_face + 0.01 * n)
    assert not catcher.needs_replan
    catcher._watch_separation(t, arm, on_face + 0.01 * n)
    assert catcher.needs_replan


@pytest.mark.parametrize("name", ["gentle-toss", "short-drop", "hand-off"])
def test_gentle_scenarios_are_caught_cleanly_by_the_ideal_arm(system, name):
    ep = run_episode(system, get_scenario(name))
    outcome, reason, details = classify(ep)
    assert outcome == "caught", reason
    assert details["contacts"] == 1
    assert np.sum(ep.paddle_event == ContactEvent.BOUNCE) == 0


@pytest.mark.parametrize("name", ["gentle-toss", "short-drop", "hand-off"])
def test_gentle_scenarios_are_caught_by_the_panda_within_its_limits(panda_system, name):
    ep = run_episode(panda_system, get_scenario(name))
    outcome, reason, details = classify(ep)
    assert outcome == "caught", reason
    usage = motion_limit_usage(ep.q, ep.system.physics.dt, ep.system.profile.limits)
    assert all(u.ratio <= 1.0 for u in usage.values()), usage
    # motions start and end at rest
    assert np.all(ep.dq[0] == 0.0) and np.all(ep.dq[-1] == 0.0) and np.all(ep.dq[-2] == 0.0)


def test_gentle_throws_start_above_the_face_outside_the_disc_and_stay_in_the_workspace():
    ux, uy, uz = PADDLE_UP_TIP_WORLD
    z_face = uz + 0.0335 + 0.0075
    g = np.array([0.0, 0.0, -9.81])
    for seed in range(1000):
        sc = get_scenario("random", seed, "gentle")
        p0, v0 = np.array(sc.p_world), np.array(sc.v_world)
        assert sc.q_start == PADDLE_UP_POSE
        assert p0[2] > z_face and np.hypot(p0[0] - ux, p0[1] - uy) >= 0.15
        # it reaches the face's height within 3 cm of the centre, inside the workspace
        t_land = (v0[2] + np.sqrt(v0[2] ** 2 + 2 * 9.81 * (p0[2] - z_face))) / 9.81
        land = p0 + v0 * t_land + 0.5 * g * t_land**2
        assert np.hypot(land[0] - ux, land[1] - uy) <= 0.03 + 1e-9
        t = np.linspace(0.0, t_land, 40)[:, None]
        assert np.all(np.linalg.norm(p0 + v0 * t + 0.5 * g * t**2, axis=1) <= 0.8 + 1e-9)
    assert get_scenario("random", 7, "gentle") == get_scenario("random", 7, "gentle")
    assert get_scenario("random", 7, "gentle") != get_scenario("random", 8, "gentle")
