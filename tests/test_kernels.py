"""The compiled fast path agrees with the numpy reference code."""

import dataclasses

import numpy as np
import pytest

from paddlecatch.ball.kernels import predict_flight_fast
from paddlecatch.ball.params import PhysicsConfig
from paddlecatch.ball.physics import predict_flight
from paddlecatch.ball.scenarios import get_scenario
from paddlecatch.ball.state import BallState
from paddlecatch.control import kernels as K
from paddlecatch.control.references import (
    BallStopReference,
    TipReference,
    at_midstep,
    decelerate_reference,
)
from paddlecatch.control.tracking import track_step
from paddlecatch.planning.candidates import (
    choose_slowdown,
    make_candidates,
    references,
    stop_path_ok,
)
from paddlecatch.planning.fast_rollout import fast_rollout, join_stages
from paddlecatch.planning.rollout import RolloutResult, rollout
from paddlecatch.planning.screen import screen_system

RNG = np.random.default_rng(9)


@pytest.mark.parametrize("joint_scale", [(1.0,) * 7, (1.5, 0.5, 1.0, 1.2, 1.5, 2.0, 2.0)])
def test_fk_and_track_match_numpy(system, joint_scale):
    kin = system.kinematics
    for _ in range(20):
        q = system.q_start + RNG.normal(scale=0.6, size=7)
        face = RNG.choice([-1.0, 1.0])
        arm = system.arm(q[None], np.array([face]))
        p, R, J = np.empty(3), np.empty((3, 3)), np.empty((6, 7))
        work = K.new_work()
        K.fk_into(q, kin.R_parent_joint, kin.p_parent_joint, kin.R_link7_tip, kin.p_link7_tip,
                  face, work, p, R, J)
        assert np.allclose(p, arm.p_world_tip[0], atol=1e-12)
        assert np.allclose(R, arm.R_world_face[0], atol=1e-12)
        assert np.allclose(J, arm.J_world_tip[0], atol=1e-12)
        ref = TipReference(*(RNG.normal(size=(1, 3)) for _ in range(4)))
        ref = ref._replace(n_d=ref.n_d / np.linalg.norm(ref.n_d))
        g = dataclasses.replace(system.controller.gains, joint_scale=joint_scale)
        lim = system.profile.limits
        q_range = np.stack([lim.q_min, lim.q_max])
        res = track_step(arm, q[None], ref, system.q_start, system.length_scale, g, q_range)
        J5, dq, e_p, e_n = np.empty((5, 7)), np.empty(7), np.empty(3), np.empty(3)
        K.track_into(p, R, J, q, ref.p_d[0], ref.v_d[0], ref.n_d[0], ref.w_d[0], system.q_start,
                     system.length_scale, g.k_position, g.k_normal, g.k_null, g.damping,
                     np.asarray(g.joint_scale, dtype=float), q_range, g.limit_zone, work,
                     J5, dq, e_p, e_n)
        assert np.allclose(dq, res.dq[0], atol=1e-9)
        assert np.allclose(J5, res.J_task[0], atol=1e-12)


def test_references_match_numpy(system):
    cands = _candidates(system, "side")
    tip = system.robot.tip_pose(system.q_start)
    spline, ball_ref = references(system, cands, 0.0, tip.p_world_tip, tip.n_world)
    b = len(cands) // 2
    one = np.array([b])
    sub = type(spline)(*(x[one] for x in spline))
    out = [np.empty(3) for _ in range(4)]
    for t in np.linspace(0.0, float(spline.t_c[b]), 17):
        ref = at_midstep(sub.at, t, 1e-3)
        K.spline_into(t, 1e-3, spline.t0[b], spline.t_c[b], spline.coeffs[b], spline.n0[b],
                      spline.axis[b], spline.angle[b], *out)
        for x, y in zip(out, ref):
            assert np.allclose(x, y[0], atol=1e-12)
    sub_ball = BallStopReference(*(x[one] for x in ball_ref))
    ctrl = system.controller
    n_prev = sub_ball.n_c + RNG.normal(scale=0.05, size=(1, 3))
    n_prev /= np.linalg.norm(n_prev)
    for t in spline.t_c[b] + np.linspace(0.0, 0.5, 11):
        p_ref, v_ref, a_ref = sub_ball.at(t)
        pk, vk, ak = np.empty(3), np.empty(3), np.empty(3)
        K.stop_into(t, ball_ref.t_c[b], ball_ref.slowdown[b], ball_ref.p_c[b], ball_ref.v_c[b],
                    ball_ref.a_c[b], pk, vk, ak)
        assert np.allclose(pk, p_ref[0]) and np.allclose(vk, v_ref[0]) and np.allclose(ak, a_ref[0])
        p_ball = p_ref + RNG.normal(scale=0.01, size=(1, 3))
        v_ball = v_ref + RNG.normal(scale=0.05, size=(1, 3))
        w = ctrl.feedback_weight(t - ball_ref.t_c[b])
        ref = decelerate_reference(p_ball, v_ball, (p_ref, v_ref, a_ref), sub_ball.n_c, n_prev,
                                   system.physics.g_world, system.standoff, 1e-3, ctrl.ball_kp,
                                   ctrl.ball_kd, ctrl.force_floor, w, ctrl.max_normal_rate)
        K.decelerate_into(p_ball[0], v_ball[0], pk, vk, ak, ball_ref.n_c[b], n_prev[0],
                          system.physics.g_world, system.standoff, 1e-3, ctrl.ball_kp,
                          ctrl.ball_kd, ctrl.force_floor, float(w), ctrl.max_normal_rate, *out)
        for x, y in zip(out, ref):
            assert np.allclose(x, y[0], atol=1e-9)


def _candidates(system, name, with_path=False):
    ball = get_scenario(name).initial_state()
    path = predict_flight(ball, system.planner.horizon, system.physics)
    cands = make_candidates(system, path, 0.0, 0.0).candidates
    return (cands, path) if with_path else cands


@pytest.mark.parametrize("name", ["drop-down", "other-side"])
def test_compiled_rollout_matches_numpy_rollout(system, name):
    cands, path = _candidates(system, name, with_path=True)
    cands = cands.take(np.arange(0, len(cands), max(1, len(cands) // 8)))
    tip = system.robot.tip_pose(system.q_start)
    spline, ball_ref = references(system, cands, 0.0, tip.p_world_tip, tip.n_world)
    ref = rollout(system, system.q_start, 0.0, cands.face, spline, ball_ref, ball_path=path)
    fast = fast_rollout(system, system.q_start, 0.0, cands.face, spline, ball_ref, ball_path=path)
    assert np.all(np.isfinite(fast.min_ball_clearance))  # the path was checked
    # finite differences amplify rounding: acceleration by 1/dt, jerk by 1/dt^2
    atol = {"max_joint_accel": 1e-6, "max_joint_jerk": 1e-3,
            "turning_deceleration": 1e-6}  # arccos near 1 amplifies rounding
    for field, a, b in zip(ref._fields, ref, fast):
        assert np.allclose(a, b, atol=atol.get(field, 1e-9), rtol=0), field
    stage1 = fast_rollout(system, system.q_start, 0.0, cands.face, spline, ball_ref, stage1_only=True)
    for field in ("contact_position_error", "contact_velocity_error", "q_contact", "J_task_contact"):
        assert np.allclose(getattr(stage1, field), getattr(ref, field), atol=1e-9), field


@pytest.mark.parametrize("robot, name, screen", [("ideal", "drop-down", False),
                                                  ("ideal", "side", True),
                                                  ("panda", "gentle-toss", True)])
def test_stage2_resumed_from_stage1_is_the_whole_rollout(system, panda_system, robot, name,
                                                         screen):
    """A stage-1 rollout's end state, resumed for stage 2 and joined, gives the whole
    rollout's records (stopped at a body check as the whole one is)."""
    base = system if robot == "ideal" else panda_system
    sy = screen_system(base) if screen else base
    cands, path = _candidates(base, name, with_path=True)
    tip = base.robot.tip_pose(base.q_start)
    spline, ball_ref = references(base, cands, 0.0, tip.p_world_tip, tip.n_world,
                                  match=1.0 if robot == "ideal" else 0.3)
    kw = dict(ball_path=path, path_t0=0.0, path_dt=base.physics.dt, stop_at_collision=True)
    stage1, state = fast_rollout(sy, base.q_start, 0.0, cands.face, spline, ball_ref,
                                 stage1_only=True, with_state=True, **kw)
    rows = np.flatnonzero(np.isfinite(stage1.contact_position_error))  # not stopped at a limit
    assert len(rows) >= 5
    rows = rows[np.linspace(0, len(rows) - 1, min(len(rows), 24)).astype(int)]
    whole = fast_rollout(sy, base.q_start, 0.0, cands.face, spline, ball_ref, rows=rows, **kw)
    stage2 = fast_rollout(sy, base.q_start, 0.0, cands.face, spline, ball_ref, rows=rows,
                          resume=state.take(rows), **kw)
    joined = join_stages(RolloutResult(*(x[rows] for x in stage1)), stage2)
    assert not np.array_equal(stage2.max_joint_speed, whole.max_joint_speed) or \
        not np.array_equal(stage2.min_ball_clearance, whole.min_ball_clearance)  # stage 2 alone differs
    stopped = ~np.isfinite(whole.contact_position_error)  # at a limit: rejected, no contact state
    assert np.array_equal(stopped, ~np.isfinite(joined.contact_position_error))
    for field, a, b in zip(whole._fields, whole, joined):
        if field in ("q_contact", "J_task_contact"):
            a, b = a[~stopped], b[~stopped]
        assert np.array_equal(np.isfinite(a), np.isfinite(b)), field
        fin = np.isfinite(a)
        assert np.allclose(a[fin], b[fin], atol=1e-9, rtol=0), field


@pytest.mark.parametrize("cfg", [PhysicsConfig(), PhysicsConfig(drag=True)])
def test_compiled_flight_matches_numpy(cfg):
    ball = BallState.at([0.4, 1.3, 0.75], [0.3, -2.2, 2.3], [1.0, -2.0, 3.0])
    assert np.allclose(predict_flight_fast(ball, 3.0, cfg), predict_flight(ball, 3.0, cfg),
                       atol=1e-12, rtol=0)


def test_compiled_slowdown_choice_matches_numpy(system):
    cands = _candidates(system, "drop-down")
    chosen = choose_slowdown(system, cands.p_ball, cands.v_ball, cands.a_ball)
    expected = np.full(len(cands), np.nan)
    for T in system.controller.slowdowns:  # longest first: keep the first that fits
        ok = stop_path_ok(system, cands.p_ball, cands.v_ball, cands.a_ball, np.full(len(cands), T))
        expected = np.where(np.isnan(expected) & ok, T, expected)
    assert np.array_equal(chosen, expected, equal_nan=True)
    assert np.isfinite(chosen).any() and len(set(chosen[np.isfinite(chosen)])) > 1


def test_follow_through_is_the_stopping_path_under_the_held_normal(system):
    """After a partial match the tip reference is the ball's stopping path (numpy
    BallStopReference), offset by the standoff along the contact normal, sampled mid-tick."""
    from paddlecatch.control.references import BallStopReference
    rng = np.random.default_rng(11)
    n_c = rng.normal(size=3)
    n_c /= np.linalg.norm(n_c)
    p_c, v_c, a_c = rng.normal(size=3), rng.normal(size=3), rng.normal(size=3)
    ref = BallStopReference(np.array([0.3]), np.array([0.4]), p_c[None], v_c[None], a_c[None],
                            n_c[None])
    dt, c = 1e-3, system.standoff
    for t in (0.3, 0.35, 0.5, 0.69, 0.8):
        out = [np.empty(3) for _ in range(4)]
        K.follow_through_into(t, dt, 0.3, 0.4, p_c, v_c, a_c, n_c, c, *out)
        p_mid, v_mid, _ = ref.at(t + 0.5 * dt)
        assert np.allclose(out[0], p_mid[0] - c * n_c - 0.5 * dt * v_mid[0], atol=1e-12)
        assert np.allclose(out[1], v_mid[0], atol=1e-12)
        assert np.allclose(out[2], n_c) and np.allclose(out[3], 0.0)


def test_septic_rows_match_numpy():
    from paddlecatch.control.splines import SEPTIC_END_INVERSE, septic_coefficients

    B = 40
    ends = [RNG.normal(size=(B, 3)) for _ in range(8)]
    ends[0] = np.broadcast_to(ends[0][0], (B, 3))  # a shared start, as the planner passes it
    T = RNG.uniform(0.1, 1.5, size=B)
    out = np.empty((B, 8, 3))
    K.septic_rows(*ends, T, SEPTIC_END_INVERSE, out)
    assert np.allclose(out, septic_coefficients(*ends, T), rtol=1e-12, atol=1e-12)


def test_world_step_is_arm_kinematics_then_ball_step(system):
    """The fused step equals its parts: q + dq dt, the kinematics there, the paddle's
    mean velocity over the step, the body's capsules there with their ends' mean
    velocities and their links' angular velocities, and the ball's step against
    both (a ball resting on the face, so the paddle branch runs; one touching
    panda_link3, so the body branch runs; one in flight)."""
    from paddlecatch.ball.kernels import step_ball_fast
    from paddlecatch.ball.physics import Body, Disc
    from paddlecatch.ball.state import BallState
    from paddlecatch.robot.collision import capsules_world, joint_frames
    from paddlecatch.world_step import body_at, world_step

    paddle, dt, cm = system.robot.paddle, system.physics.dt, system.collision
    link3 = cm.index("panda_link3")
    for trial in range(9):
        q = system.q_start + RNG.normal(scale=0.3, size=7)
        dq = RNG.normal(scale=0.5, size=7)
        face = 1.0 if trial % 2 else -1.0
        arm = system.arm_at(q, face)
        n = arm.R_world_face[0, :, 2]
        q1 = q + dt * dq
        a1, b1 = (x[0] for x in capsules_world(cm, q1[None]))
        if trial < 3:
            p_ball = arm.p_world_tip[0] + (system.standoff - 0.004) * n
        elif trial < 6:  # touching link3's capsule from the side, just inside it
            mid = 0.5 * (a1[link3] + b1[link3])
            side = np.cross(b1[link3] - a1[link3], [0.0, 0.0, 1.0])
            side /= np.linalg.norm(side)
            p_ball = mid + side * (cm.radius[link3] + system.physics.ball_radius - 0.002)
        else:
            p_ball = arm.p_world_tip[0] + 0.2 * n
        ball = BallState(p_ball, RNG.normal(scale=0.3, size=3), RNG.normal(scale=2.0, size=3))
        got = world_step(system, q, dq, face, arm, ball, body_at(system, q))
        want_arm = system.arm_at(q1, face)
        v_tip = (want_arm.p_world_tip[0] - arm.p_world_tip[0]) / dt
        w_tip = want_arm.J_world_tip[0, 3:] @ dq
        disc = Disc(want_arm.p_world_tip[0], want_arm.R_world_face[0], v_tip, w_tip,
                    paddle.radius, paddle.thickness, paddle.restitution, paddle.friction)
        a0, b0 = (x[0] for x in capsules_world(cm, q[None]))
        R_joint = joint_frames(cm, q1[None])[0][0]  # (8, 3, 3), frame 0 the world
        w_frame = np.vstack([np.zeros(3), np.cumsum(R_joint[1:, :, 2] * dq[:, None], axis=0)])
        body = Body(a1, b1, cm.radius, (a1 - a0) / dt, (b1 - b0) / dt, w_frame[cm.frame],
                    system.physics.robot_restitution, system.physics.robot_friction)
        want = step_ball_fast(ball, disc, system.physics, body)
        np.testing.assert_allclose(got.q, q1, rtol=0, atol=1e-15)
        for a, b in zip(got.arm, want_arm):
            np.testing.assert_allclose(a, b, rtol=0, atol=1e-12)
        for a, b in zip(got.body, (a1, b1)):
            np.testing.assert_allclose(a, b, rtol=0, atol=1e-12)
        np.testing.assert_allclose(got.v_tip, v_tip, rtol=0, atol=1e-9)
        np.testing.assert_allclose(got.w_tip, w_tip, rtol=0, atol=1e-12)
        assert got.ball.paddle_event == want.paddle_event
        assert got.ball.ground_event == want.ground_event
        assert (got.ball.body_event, got.ball.body_part) == (want.body_event, want.body_part)
        for a, b in zip(got.ball.state + (got.ball.paddle_gap_raw, got.ball.u_paddle,
                                          got.ball.body_gap_raw),
                        want.state + (want.paddle_gap_raw, want.u_paddle, want.body_gap_raw)):
            np.testing.assert_allclose(a, b, rtol=0, atol=1e-9)
        if trial < 3:
            assert want.paddle_gap_raw <= 0.0  # the contact branch was exercised
        elif trial < 6:
            assert want.body_part >= 0 and want.body_gap_raw < 0.0  # link3 (or a neighbour)


def test_linear_velocity_is_the_jacobians_product(system):
    """K.linear_velocity (the catcher's per-tick J dq, kept off BLAS) equals numpy's
    product on the arm's own Jacobians."""
    rng = np.random.default_rng(5)
    q = system.q_start + rng.normal(scale=0.3, size=(5, 7))
    _, _, J = system.kinematics.forward(q)
    for Jb in J:
        dq = rng.normal(size=7)
        assert np.allclose(K.linear_velocity(Jb, dq), Jb[:3] @ dq, atol=1e-12, rtol=0)
