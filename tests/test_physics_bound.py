"""The physics bound (:mod:`paddlecatch.planning.physics_bound`): throws with a known answer,
a ball the arm never meets, a fast throw, monotonicity in speed, and the real-time
planner's own plans as upper bounds on it."""

import dataclasses
import itertools

import numpy as np
import pytest

from paddlecatch.ball.scenarios import PADDLE_UP_POSE, from_start
from paddlecatch.ball.state import BallState
from paddlecatch.episode import with_start_pose
from paddlecatch.exceptions import ConfigError
from paddlecatch.planning.physics_bound import (
    PhysicsBoundConfig,
    contact_joint_velocity,
    physics_bound,
    summary_block,
    thresholds,
)
from paddlecatch.planning.realtime import plan_realtime
from paddlecatch.throw_family import draw_throw

Q_UP = np.array(PADDLE_UP_POSE)
ANY_SPEED = PhysicsBoundConfig(max_relative_speed_m_s=np.inf)  # no cap on the relative speed


@pytest.fixture(scope="module")
def up_system(panda_system):
    """The panda system, paddle-up (face level at (0.45, 0, 0.45) m)."""
    robot = dataclasses.replace(panda_system.robot, q_start=Q_UP.copy())
    return dataclasses.replace(panda_system, robot=robot)


@pytest.fixture(scope="module")
def weightless(up_system):
    """Paddle-up with no gravity: a ball flies a straight line at constant speed."""
    physics = dataclasses.replace(up_system.physics, gravity=0.0)
    return dataclasses.replace(up_system, physics=physics)


def _contact_point(system) -> np.ndarray:
    """Where a ball resting on the start pose's face centre has its centre [m]."""
    tip = system.robot.tip_pose(system.q_start)
    return tip.p_world_tip + system.standoff * tip.n_world


def test_apex_on_the_waiting_face_needs_no_motion(up_system):
    """Known answer: a ball whose apex is the waiting face's contact point (0.3 s after
    release, 2 cm/s across) meets the face at rest with (almost) no normal speed: the
    bound is within the stickiness, a catch in one contact."""
    t_apex, g = 0.3, up_system.physics.gravity
    p_apex, v_across = _contact_point(up_system), np.array([0.02, 0.0, 0.0])
    p0 = p_apex - v_across * t_apex - np.array([0.0, 0.0, 0.5 * g * t_apex ** 2])
    ball = BallState.at(p0, v_across + np.array([0.0, 0.0, g * t_apex]))
    bound = physics_bound(up_system, ball)
    assert bound.reason == ""
    assert bound.best_normal_speed_m_s <= 0.01
    assert summary_block(up_system, ball)["allows"] == {"catch_again": True, "one_contact": True}


def test_drop_onto_the_face_is_bounded_by_gravity(up_system):
    """Known answer (README, the face cannot give faster than g): a ball released at rest
    0.3 m above the waiting face. Its fall at g outruns any face that gives at most
    a < g, so some normal speed is left - but never more than the ball's own speed
    when it reaches the waiting face, sqrt(2 g h), which meeting it there at rest leaves."""
    h, g = 0.3, up_system.physics.gravity
    ball = BallState.at(_contact_point(up_system) + [0.0, 0.0, h], np.zeros(3))
    bound = physics_bound(up_system, ball, config=ANY_SPEED)
    assert 0.05 < bound.best_normal_speed_m_s <= np.sqrt(2.0 * g * h) + 1e-6
    assert bound.full_normal_speed_m_s <= np.sqrt(2.0 * g * h) + 0.05


def test_ball_that_never_enters_the_workspace(up_system):
    """No candidate: an infinite bound and the reason, not an error."""
    ball = BallState.at([3.0, 2.0, 1.0], [0.0, 1.0, 2.0])
    bound = physics_bound(up_system, ball)
    assert bound.best_normal_speed_m_s == np.inf and bound.n_candidates == 0
    assert "never enters the workspace" in bound.reason
    block = summary_block(up_system, ball)
    assert block["best_normal_speed_m_s"] is None
    assert block["allows"] == {"catch_again": False, "one_contact": False}


def test_fast_throw_keeps_nearly_its_whole_normal_speed(weightless):
    """A ball falling straight down at 5 m/s onto the waiting face (0.6 m above it, no
    gravity): every face normal tried is vertical, so the whole speed is normal (5 m/s,
    a known answer), and in the 0.12 s it takes the arm gathers under 15 % of it."""
    speed, p = 5.0, _contact_point(weightless)
    ball = BallState.at(p + [0.0, 0.0, 0.12 * speed], [0.0, 0.0, -speed])
    bound = physics_bound(weightless, ball, config=ANY_SPEED)
    assert bound.reason == ""
    assert bound.full_normal_speed_m_s == pytest.approx(speed, abs=1e-6)
    assert bound.speed_share < 0.15
    assert 0.85 * speed <= bound.best_normal_speed_m_s <= speed
    capped = summary_block(weightless, ball)  # the default: at most 1.5 m/s relative speed
    assert capped["best_normal_speed_m_s"] is None and "1.5 m/s" in capped["reason"]
    assert not capped["allows"]["catch_again"]


def test_a_grazing_face_does_not_count_beyond_the_planners_cap(up_system):
    """A ball crossing the waiting level face at its apex at 2 m/s: its normal speed there
    is nearly nil, but the slip is 2 m/s - more than the 1.5 m/s of relative speed a
    contact may leave; at most 1.5 m/s the bound lies within it, any contact counted it
    is about zero."""
    t_apex, g = 0.3, up_system.physics.gravity
    p_apex, v_across = _contact_point(up_system), np.array([-2.0, 0.0, 0.0])
    p0 = p_apex - v_across * t_apex - np.array([0.0, 0.0, 0.5 * g * t_apex ** 2])
    ball = BallState.at(p0, v_across + np.array([0.0, 0.0, g * t_apex]))
    free = physics_bound(up_system, ball, config=ANY_SPEED)
    assert free.best_normal_speed_m_s <= 0.05 and free.slip_m_s > 1.5
    capped = physics_bound(up_system, ball)
    if np.isfinite(capped.best_normal_speed_m_s):
        total = np.hypot(capped.best_normal_speed_m_s, capped.slip_m_s)
        assert total <= up_system.planner.max_partial_mismatch + 1e-6
    assert capped.best_normal_speed_m_s >= free.best_normal_speed_m_s


@pytest.mark.parametrize("direction, back_m, speeds", [
    ((-1.0, -0.4, -0.2), 0.7, (2.0, 3.0, 4.0, 5.0, 6.0)),
    ((0.0, 0.0, -1.0), 0.6, (1.5, 2.0, 2.5, 3.0, 4.0, 5.0)),
])
def test_faster_version_of_a_throw_is_never_bounded_lower(weightless, direction, back_m, speeds):
    """The same straight path (no gravity) flown faster - the same points, k times the
    speed, 1/k of the time - leaves at least as much normal speed."""
    d = np.array(direction) / np.linalg.norm(direction)
    start = _contact_point(weightless) - back_m * d
    bounds = [physics_bound(weightless, BallState.at(start, k * d),
                            config=ANY_SPEED).best_normal_speed_m_s for k in speeds]
    assert all(np.isfinite(bounds)), bounds
    assert all(b1 <= b2 + 1e-6 for b1, b2 in itertools.pairwise(bounds)), bounds
    assert bounds[-1] > bounds[0] + 0.5


@pytest.mark.parametrize("stage1, family, start, seeds", [
    ("cartesian", "gentle", None, range(6)), ("cartesian", "toss", "paddle-up", range(24)),
    ("joint", "gentle", None, range(16)), ("joint", "toss", "ready", range(12))])
def test_never_above_the_planners_own_plan(panda_system, stage1, family, start, seeds):
    """The real-time planner's plans move within the limits, so the relative normal speed
    a plan leaves, (1 - match) |v_ball . n_c|, is an upper bound on the least: the
    bound is never above it (the throws with a plan: all the gentle lobs, tosses 8 and
    22 from paddle-up; with the joint stage 1, whose intercept states the bound asks
    too - without them 71 of 200 gentle lobs were bounded above its plan)."""
    planner = dataclasses.replace(panda_system.planner, stage1=stage1)
    panda_system = dataclasses.replace(panda_system, planner=planner)
    compared = 0
    for seed in seeds:
        scenario = from_start(draw_throw(family, seed, ()), start)
        system = with_start_pose(panda_system, scenario)
        ball = scenario.initial_state()
        plan = plan_realtime(system, ball).plan
        if plan is None:
            continue
        planned = (1.0 - plan.match) * abs(float(plan.v_ball @ plan.n_c))
        bound = physics_bound(system, ball)
        assert bound.best_normal_speed_m_s <= planned + 1e-6, (seed, bound, planned)
        compared += 1
    assert compared >= 2


def test_least_norm_contact_velocity_moves_the_tip_as_asked(up_system):
    """dq = D (A D)^+ [u; 0; 0] gives the tip velocity u and no tilt rate of the face."""
    arm = up_system.arm_at(Q_UP)
    J, R = arm.J_world_tip[0], arm.R_world_face[0]
    u = np.array([[0.3, -0.2, -0.5], [0.0, 0.0, 1.0]])
    dq_max = up_system.profile.limits.dq_max
    dq = contact_joint_velocity(J, R, u, dq_max)
    np.testing.assert_allclose(dq @ J[:3].T, u, atol=1e-9)
    w = dq @ J[3:].T
    np.testing.assert_allclose(w @ R[:, :2], 0.0, atol=1e-9)


def test_thresholds_are_the_planners_cap_and_the_stickiness(panda_system):
    limits = thresholds(panda_system)
    assert limits["catch_again"] == panda_system.planner.max_partial_mismatch
    assert limits["one_contact"] == panda_system.physics.stickiness


@pytest.mark.parametrize("field, value", [("candidate_stride", 0), ("grid_points", 1),
                                          ("bisection_steps", -1), ("limit_share", 1.5),
                                          ("velocity_modes", ("sideways",)),
                                          ("normal_blends", (1.2,)),
                                          ("max_relative_speed_m_s", 0.0)])
def test_config_rejects_bad_values(field, value):
    with pytest.raises(ConfigError, match=field):
        PhysicsBoundConfig(**{field: value})


def test_panda_summary_says_what_physics_allows(panda_system):
    """``summary.json`` of a panda run carries the bound of its throw (short-drop, from
    paddle-up: the planner's partial match leaves more than it), in the run's text too;
    an ideal run's does not."""
    from paddlecatch.ball.scenarios import get_scenario
    from paddlecatch.episode import run_episode
    from paddlecatch.outcome import summarize
    from paddlecatch.report import format_summary

    episode = run_episode(panda_system, get_scenario("short-drop"))
    summary = summarize(episode)
    block = summary["physics_bound"]
    plan = episode.plan.plan
    planned = (1.0 - plan.match) * abs(float(plan.v_ball @ plan.n_c))
    assert block["best_normal_speed_m_s"] <= planned + 1e-6
    assert block["thresholds_m_s"] == thresholds(panda_system)
    assert block["allows"]["catch_again"] == (block["best_normal_speed_m_s"] <= 1.5)
    assert "physics" in format_summary(summary)
    assert "physics_bound" not in summarize(episode, physics_bound=False)


def test_eval_report_counts_the_throws_the_bound_allows(panda_system):
    """report.json's block: allowed at each threshold, caught among them, caught beyond."""
    from paddlecatch.eval_worker import WorkerSetup
    from paddlecatch.evaluate import format_physics_bound_block, physics_bound_block

    results = [{"outcome": o, "physics_bound": b, "physics_bound_ms": 10.0}
               for o, b in (("caught", 0.0), ("caught", 1.2), ("infeasible", 0.05),
                            ("infeasible", None), ("caught", 2.0), ("dropped", 1.4))]
    block = physics_bound_block(results, WorkerSetup(robot="panda"))
    assert block["catch_again"] == {"allowed": 4, "caught": 2}
    assert block["one_contact"] == {"allowed": 2, "caught": 1}
    assert block["reached"] == pytest.approx(0.5, abs=1e-12)
    assert block["caught_beyond"] == 1 and block["unreachable"] == 1
    assert "caught 2 of the 4" in "\n".join(format_physics_bound_block(block, len(results)))
