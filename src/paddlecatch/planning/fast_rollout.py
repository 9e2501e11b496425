"""Compiled rollouts: :func:`paddlecatch.planning.rollout.rollout`, candidate by candidate
in numba, in parallel over the candidates.

Same closed loop, same records (``tests/test_kernels.py`` checks the results
against the numpy rollout to 1e-9). Two options make it cheaper without
changing any result that is computed:

* ``skip_wait``: when the arm starts at rest at its null-space target, nothing
  moves before a candidate's stage 1 starts (the reference is clamped to the
  start pose, every error is exactly zero), so its rollout starts there;
* ``panda`` profile: a candidate's rollout stops at the first command past
  ``limit_margin`` of Franka's joint speed, acceleration or jerk - it is rejected
  whatever follows (its contact errors are set to infinity);
* ``stage1_only``: stop at the intercept - enough for the contact checks and
  the condition number; stage 2 is then unrolled only for the candidates the
  planner is about to choose. The peak joint speed, acceleration and jerk are
  then those of stage 1 alone (the command of the contact tick, the first of
  stage 2, is left out).
"""

from __future__ import annotations

from typing import NamedTuple

import numpy as np
from numba import njit, prange

from paddlecatch.control import kernels as K
from paddlecatch.control.references import BallStopReference, InterceptSpline
from paddlecatch.identity_cache import by_identity
from paddlecatch.planning.rollout import CLEARANCE_CAP, RolloutResult, collision_stride
from paddlecatch.planning.system import CatchSystem
from paddlecatch.robot import collision_kernels as CK

_NO_PATH = np.zeros((0, 3))
_NO_JOINT_MOTION = np.zeros((1, 0, 7))
_NO_STATE = np.zeros((0, 7))
_REST = np.zeros(7)  # the joint velocity and acceleration of an arm at rest (never written)


class ContactState(NamedTuple):
    """Where rollouts stand at the start of their intercept tick, row by row: the
    configuration ``q`` [rad] and the last command's joint velocity ``dq`` [rad/s]
    and acceleration ``ddq`` [rad/s^2] (the finite differences the limits are
    measured by), each (B, 7). A stage-2 rollout resumed from it
    (``fast_rollout(..., resume=state)``) continues the same closed loop."""

    q: np.ndarray
    dq: np.ndarray
    ddq: np.ndarray

    def take(self, index) -> ContactState:
        """The rows ``index`` (an index array or mask)."""
        return ContactState(self.q[index], self.dq[index], self.ddq[index])


@njit(cache=True, nogil=True, parallel=True, error_model="numpy", fastmath=True)
def _rollouts(
    kin, q0, q_rest, length_scale, gains, dt, t_start, g_world, standoff, ball_gains,
    hold_time, disc_radius, stage1_only, skip_wait, follow, follow_for, abort_lim, d_joint, dq_init,
    ddq_init, q_range, body, ball_path, path_t0, path_dt, stride, clear_lim,
    t0, t_c, coeffs, n0, axis, angle, face, slowdown, p_c, v_c, a_c, n_c, rows, joint_dq,
    resume, q_res, dq_res, ddq_res,
):
    Rp, pp, R7, p7 = kin
    k_p, k_n, k_0, mu, zone = gains
    k_bp, k_bd, f_min, ramp, max_rate = ball_gains
    B = len(rows)
    # every record in one buffer (see _SECTIONS): returning twenty arrays cost 30 us a call
    # in boxing them, a plan makes a dozen calls
    out = np.empty(_WIDTH * B)
    (frame_c, a_loc_c, b_loc_c, R7d_c, p7d_c, rad_c, pairs_c, arm_pairs_c, ground_c, disc_r,
     disc_h, r_ball) = body
    C = rad_c.shape[0]
    M = ball_path.shape[0]
    for b in prange(B):
        i = rows[b]  # the candidate this row unrolls
        # the row's own copies of everything its ticks read: every use of a shared array
        # (or of a view into one) counts references on it, and the threads would take
        # turns at that count's cache line every tick
        Rp_, pp_, R7_, p7_ = Rp.copy(), pp.copy(), R7.copy(), p7.copy()
        q_rest_, d_joint_ = q_rest.copy(), d_joint.copy()
        g_, lim_, q_range_ = g_world.copy(), abort_lim.copy(), q_range.copy()
        coeffs_i, n0_i, axis_i = coeffs[i].copy(), n0[i].copy(), axis[i].copy()
        p_c_i, v_c_i, a_c_i, n_c_i = p_c[i].copy(), v_c[i].copy(), a_c[i].copy(), n_c[i].copy()
        work = K.new_work()
        frame_, a_loc, b_loc, R7d, p7d = (frame_c.copy(), a_loc_c.copy(), b_loc_c.copy(),
                                          R7d_c.copy(), p7d_c.copy())
        rad_, pairs_, ground_ = rad_c.copy(), pairs_c.copy(), ground_c.copy()
        arm_pairs_ = arm_pairs_c.copy()
        p_path = np.empty(3)  # the ball's predicted position at a tick (read from ball_path)
        R_joint, p_joint = CK.new_collision_work()
        a_w, b_w, R_disc, p_disc = np.empty((C, 3)), np.empty((C, 3)), np.empty((3, 3)), np.empty(3)
        row_self, row_height, row_ball, row_turn = np.inf, np.inf, np.inf, 0.0
        row_arm = np.inf
        n_face_prev = np.zeros(3)
        q = q0.copy()
        q_c_row = q0.copy()  # the contact records, written out at the row's end
        J_c_row, dq_c_row, ddq_c_row = np.zeros((5, 7)), np.zeros(7), np.zeros(7)
        c_pos_row, c_vel_row, c_nrm_row = np.inf, np.inf, np.inf
        p_tip, R_face, J = np.empty(3), np.empty((3, 3)), np.empty((6, 7))
        J5, dq, e_p, e_n = np.empty((5, 7)), np.empty(7), np.empty(3), np.empty(3)
        p_d, v_d, n_d, w_d = np.empty(3), np.empty(3), np.empty(3), np.empty(3)
        p_ref, v_ref, a_ref = np.empty(3), np.empty(3), np.empty(3)
        v_spline_c = np.empty(3)
        # this row's records, kept here and written out once at its end: rows are
        # neighbours in the shared outputs, and threads writing the same cache line
        # every tick would take turns at it
        row_pos, row_nrm, row_low, row_nse, row_margin = 0.0, 0.0, np.inf, 0.0, np.inf
        row_dq, row_acc, row_jrk = np.zeros(7), np.zeros(7), np.zeros(7)
        dq_prev, acc_prev = dq_init.copy(), ddq_init.copy()
        if resume:  # stage 2 only, from the state a stage-1 rollout reached at the intercept
            q[:] = q_res[b]
            dq_prev[:] = dq_res[b]
            acc_prev[:] = ddq_res[b]
        n_prev = n_c[i].copy()
        p_prev = np.zeros(3)
        v_cmd_prev = np.zeros(3)
        n_cmd_prev = np.zeros(3)
        t0_i, t_c_i, angle_i, face_i, slowdown_i = t0[i], t_c[i], angle[i], face[i], slowdown[i]
        k_contact = int(np.rint((t_c[i] - t_start) / dt))
        # a follow-through ends at rest (or is unrolled for follow_for at most)
        tail = min(slowdown[i], follow_for) if follow else slowdown[i] + hold_time
        k_end = k_contact if stage1_only else k_contact + int(np.rint(tail / dt))
        k_begin = max(0, int(np.floor((t0[i] - t_start) / dt)) - 1) if skip_wait else 0
        if resume:
            k_begin = k_contact
        K.spline_at_into(t_c[i], t0[i], t_c[i], coeffs[i], n0[i], axis[i], angle[i],
                         p_d, v_spline_c, n_d, w_d)
        if M > 0 and k_begin > 0 and not resume:  # the ball's path past the arm waiting at q0
            CK.capsules_into(q, Rp_, pp_, frame_, a_loc, b_loc, R7d, p7d, R_joint, p_joint,
                             a_w, b_w, R_disc, p_disc)
            row_self = CK.self_collision_clearance_capped(a_w, b_w, rad_, pairs_, p_disc, R_disc,
                                                          disc_r, disc_h, CLEARANCE_CAP)
            row_arm = CK.self_collision_clearance_capped(a_w, b_w, rad_, arm_pairs_, p_disc,
                                                         R_disc, disc_r, disc_h, CLEARANCE_CAP)
            row_height = CK.ground_clearance(a_w, b_w, rad_, ground_, p_disc, R_disc, disc_r,
                                             disc_h)[0]
            for k in range(0, k_begin, stride):
                m = min(max(int(np.rint((t_start + k * dt - path_t0) / path_dt)), 0), M - 1)
                # element reads: a view into the shared path would count references on it
                p_path[0], p_path[1], p_path[2] = ball_path[m, 0], ball_path[m, 1], ball_path[m, 2]
                row_ball = min(row_ball, CK.point_capsules_clearance(p_path, a_w, b_w, rad_)
                               - r_ball)
        for k in range(k_begin, k_end + 1):
            t = t_start + k * dt
            if k == k_contact:  # the state a resumed stage 2 starts from
                dq_c_row[:] = dq_prev
                ddq_c_row[:] = acc_prev
            K.fk_into(q, Rp_, pp_, R7_, p7_, face_i, work, p_tip, R_face, J)
            if k % stride == 0 or k == k_contact:
                CK.capsules_into(q, Rp_, pp_, frame_, a_loc, b_loc, R7d, p7d, R_joint, p_joint,
                                 a_w, b_w, R_disc, p_disc)
                row_self = min(row_self, CK.self_collision_clearance_capped(
                    a_w, b_w, rad_, pairs_, p_disc, R_disc, disc_r, disc_h, CLEARANCE_CAP))
                row_arm = min(row_arm, CK.self_collision_clearance_capped(
                    a_w, b_w, rad_, arm_pairs_, p_disc, R_disc, disc_r, disc_h, CLEARANCE_CAP))
                row_height = min(row_height, CK.ground_clearance(
                    a_w, b_w, rad_, ground_, p_disc, R_disc, disc_r, disc_h)[0])
                if M > 0 and k <= k_contact:  # the ball on its predicted path
                    m = min(max(int(np.rint((t - path_t0) / path_dt)), 0), M - 1)
                    p_path[0], p_path[1] = ball_path[m, 0], ball_path[m, 1]
                    p_path[2] = ball_path[m, 2]
                    row_ball = min(row_ball, CK.point_capsules_clearance(
                        p_path, a_w, b_w, rad_) - r_ball)
                elif M > 0 and not follow:  # stage 2: the ball on its stopping path
                    K.stop_into(t, t_c_i, slowdown_i, p_c_i, v_c_i, a_c_i, p_ref, v_ref, a_ref)
                    row_ball = min(row_ball, CK.point_capsules_clearance(
                        p_ref, a_w, b_w, rad_) - r_ball)
                if k > k_contact and (row_self < clear_lim[0] or row_ball < clear_lim[1]
                                      or row_height < clear_lim[2] or row_arm < clear_lim[3]):
                    break  # stage 2 has failed a body check: the row is rejected whatever follows
            joint = k < k_contact and k < joint_dq.shape[1]
            if joint:  # stage 1 in joint space: the planned motion's own commands
                for j in range(7):
                    dq[j] = joint_dq[b, k, j]
                for r in range(3):
                    e_p[r] = 0.0
                    e_n[r] = 0.0
            elif k < k_contact:
                K.spline_into(t, dt, t0_i, t_c_i, coeffs_i, n0_i, axis_i, angle_i,
                              p_d, v_d, n_d, w_d)
            elif follow:  # partial match: the tip follows through along the stopping path
                K.follow_through_into(t, dt, t_c_i, slowdown_i, p_c_i, v_c_i, a_c_i, n_c_i,
                                      standoff, p_d, v_d, n_d, w_d)
            else:
                K.stop_into(t, t_c_i, slowdown_i, p_c_i, v_c_i, a_c_i, p_ref, v_ref, a_ref)
                K.decelerate_into(p_ref, v_ref, p_ref, v_ref, a_ref, n_c_i, n_prev, g_,
                                  standoff, dt, k_bp, k_bd, f_min,
                                  K.feedback_weight(t - t_c_i, ramp), max_rate, p_d, v_d, n_d, w_d)
                n_prev[:] = n_d
                if k > k_contact:  # the face turning while it decelerates the ball
                    cos = (R_face[0, 2] * n_face_prev[0] + R_face[1, 2] * n_face_prev[1]
                           + R_face[2, 2] * n_face_prev[2])
                    row_turn += np.sqrt(a_ref[0] ** 2 + a_ref[1] ** 2 + a_ref[2] ** 2) * \
                        np.arccos(min(max(cos, -1.0), 1.0))
            for r in range(3):
                n_face_prev[r] = R_face[r, 2]
            if not joint:
                K.track_into(p_tip, R_face, J, q, p_d, v_d, n_d, w_d, q_rest_, length_scale,
                             k_p, k_n, k_0, mu, d_joint_, q_range_, zone, work, J5, dq, e_p, e_n)
            # squared errors per tick, the root and the angle at the row's end (and the
            # contact tick): both are increasing, so the worst is the same
            ep2 = e_p[0] ** 2 + e_p[1] ** 2 + e_p[2] ** 2
            en2 = e_n[0] ** 2 + e_n[1] ** 2 + e_n[2] ** 2
            row_pos = max(row_pos, ep2)
            row_nrm = max(row_nrm, en2)
            nz = R_face[2, 2]
            rim = disc_radius * np.sqrt(min(max(1.0 - nz * nz, 0.0), 1.0))
            row_low = min(row_low, p_tip[2] - rim)
            over = False
            whip = False
            if not (stage1_only and k == k_contact):  # stage 1's own motion only
                for j in range(7):
                    acc_j = (dq[j] - dq_prev[j]) / dt
                    jrk_j = (acc_j - acc_prev[j]) / dt
                    row_dq[j] = max(row_dq[j], abs(dq[j]))
                    row_acc[j] = max(row_acc[j], abs(acc_j))
                    row_jrk[j] = max(row_jrk[j], abs(jrk_j))
                    dq_prev[j] = dq[j]
                    acc_prev[j] = acc_j
                    over = over or (abs(dq[j]) > lim_[0, j] or abs(acc_j) > lim_[1, j]
                                    or abs(jrk_j) > lim_[2, j])
                    whip = whip or abs(dq[j]) > clear_lim[4 + j]
            if over:  # past the limits: this candidate is out, stop unrolling it
                c_pos_row = np.inf
                c_vel_row = np.inf
                c_nrm_row = np.inf
                break
            if whip and k > k_contact:  # stage 2 has failed the whip check: rejected
                break
            if k == k_contact:
                c_vel_row = np.sqrt(sum([((p_tip[r] - p_prev[r]) / dt - v_spline_c[r]) ** 2
                                         for r in range(3)]))
                c_pos_row = np.sqrt(ep2)
                c_nrm_row = np.arcsin(min(np.sqrt(en2), 1.0))
                q_c_row[:] = q
                J_c_row[:, :] = J5
            if k > k_contact:
                err = 0.0
                for r in range(3):
                    err += ((p_tip[r] - p_prev[r]) / dt - v_cmd_prev[r]) * n_cmd_prev[r]
                row_nse = max(row_nse, abs(err))
            for j in range(7):
                row_margin = min(row_margin, q[j] - q_range_[0, j], q_range_[1, j] - q[j])
                q[j] += dt * dq[j]
            v_cmd_prev[:] = v_d
            n_cmd_prev[:] = n_d
            p_prev[:] = p_tip
        row_pos, row_nrm = np.sqrt(row_pos), np.arcsin(min(np.sqrt(row_nrm), 1.0))
        scalars = (row_pos, row_nrm, c_pos_row, c_vel_row, c_nrm_row, row_low, row_nse,
                   row_margin, row_self, row_arm, row_height, row_ball, row_turn)
        for f in range(len(scalars)):
            out[_SCALAR_AT[f] * B + b] = scalars[f]
        for f, vector in enumerate((q_c_row, row_dq, row_acc, row_jrk, dq_c_row, ddq_c_row)):
            at = _VECTOR_AT[f] * B + 7 * b
            for j in range(7):
                out[at + j] = vector[j]
        at = _JACOBIAN_AT * B + 35 * b
        for r in range(5):
            for j in range(7):
                out[at + 7 * r + j] = J_c_row[r, j]
    return out


# The kernel's records in one flat buffer of _WIDTH * B values: (name, values per row) of
# each section in order, each section row by row (every field a C-contiguous view). The
# kernel writes its scalar records, then its (7,) records, in this order
_SECTIONS = (("max_position_error", 1), ("max_normal_error", 1), ("contact_position_error", 1),
             ("contact_velocity_error", 1), ("contact_normal_error", 1), ("q_contact", 7),
             ("J_task_contact", 35), ("min_disc_height", 1), ("max_joint_speed", 7),
             ("max_normal_speed_error", 1), ("max_joint_accel", 7), ("max_joint_jerk", 7),
             ("min_joint_margin", 1), ("min_self_clearance", 1), ("min_arm_clearance", 1),
             ("min_robot_height", 1), ("min_ball_clearance", 1), ("turning_deceleration", 1),
             ("dq_contact", 7), ("ddq_contact", 7))
_OFFSETS = np.cumsum([0] + [w for _, w in _SECTIONS[:-1]])
_WIDTH = int(sum(w for _, w in _SECTIONS))
_SCALAR_AT = np.array([at for at, (_, w) in zip(_OFFSETS, _SECTIONS) if w == 1])
_VECTOR_AT = np.array([at for at, (_, w) in zip(_OFFSETS, _SECTIONS) if w == 7])
_JACOBIAN_AT = int(_OFFSETS[[name for name, _ in _SECTIONS].index("J_task_contact")])
_LAYOUT = tuple((int(at), w, {1: (), 7: (7,), 35: (5, 7)}[w])
                for at, (_, w) in zip(_OFFSETS, _SECTIONS))
assert tuple(name for name, _ in _SECTIONS[:-2]) == RolloutResult._fields


def _unpack(flat: np.ndarray, B: int) -> tuple[RolloutResult, np.ndarray, np.ndarray]:
    """The kernel's buffer as a RolloutResult and the rows' contact joint velocity and
    acceleration (views into it)."""
    views = [flat[at * B:(at + width) * B].reshape((B,) + shape) for at, width, shape in _LAYOUT]
    return RolloutResult._make(views[:-2]), views[-2], views[-1]


def _abort_limits(system: CatchSystem) -> np.ndarray:
    """(3, 7) joint speed, acceleration and jerk past which a rollout stops: the
    ``panda`` profile's acceptance bound (its result is then a rejection anyway,
    :func:`paddlecatch.planning.intercept.within_limits`); infinite for ``ideal``."""
    if not system.profile.enforce_limits:
        return np.full((3, 7), np.inf)
    lim, margin = system.profile.limits, system.planner.limit_margin
    return margin * np.stack([lim.dq_max, lim.ddq_max, lim.dddq_max])


@by_identity
def _constants(system: CatchSystem) -> tuple:
    """The kernel's arguments that depend on the system alone (computed once per system)."""
    ctrl, gains, kin = system.controller, system.controller.gains, system.kinematics
    return ((kin.R_parent_joint, kin.p_parent_joint, kin.R_link7_tip, kin.p_link7_tip),
            np.ascontiguousarray(system.q_start, dtype=float), system.length_scale,
            (gains.k_position, gains.k_normal, gains.k_null, gains.damping, gains.limit_zone),
            system.physics.dt, system.physics.g_world, system.standoff,
            (ctrl.ball_kp, ctrl.ball_kd, ctrl.force_floor, ctrl.feedback_ramp,
             ctrl.max_normal_rate),
            system.planner.hold_time, system.robot.paddle.radius, _abort_limits(system),
            np.asarray(gains.joint_scale, dtype=float),
            np.stack([system.profile.limits.q_min, system.profile.limits.q_max]),
            body_args(system), collision_stride(system))


_NO_BOUNDS = np.r_[np.full(4, -np.inf), np.full(7, np.inf)]


@by_identity
def _clearance_bounds(system: CatchSystem) -> np.ndarray:
    """(11,) the self clearance, ball clearance, robot height and arm clearance [m] under
    which a candidate fails (:func:`paddlecatch.planning.intercept.accept`), then the
    joint speeds [rad/s] over which it whips (``planner.max_speed_ratio`` times Franka's)."""
    p = system.planner
    return np.r_[p.self_clearance, p.ball_clearance, p.min_robot_height, p.arm_clearance,
                 p.max_speed_ratio * system.profile.limits.dq_max]


def body_args(system: CatchSystem) -> tuple:
    """The collision model's arrays the rollout kernel checks against, with the ball's
    radius [m]: (frame, a_local, b_local, R_frame7_disc, p_frame7_disc, radius,
    self_pairs, arm_pairs, ground_parts, disc radius, disc thickness, ball radius)."""
    cm = system.collision
    return (cm.frame, cm.a_local, cm.b_local, cm.R_frame7_disc, cm.p_frame7_disc, cm.radius,
            cm.self_pairs, cm.arm_pairs, cm.ground_parts, cm.disc_radius, cm.disc_thickness,
            system.physics.ball_radius)



def fast_rollout(
    system: CatchSystem,
    q0: np.ndarray,
    t0: float,
    face: np.ndarray,
    spline: InterceptSpline,
    ball_ref: BallStopReference,
    stage1_only: bool = False,
    dq0: np.ndarray | None = None,
    ddq0: np.ndarray | None = None,
    follow_through: bool = False,
    rows: np.ndarray | None = None,
    follow_for: float = np.inf,
    ball_path: np.ndarray | None = None,
    path_t0: float = 0.0,
    path_dt: float = 1e-3,
    stop_at_collision: bool = False,
    joint_dq: np.ndarray | None = None,
    resume: ContactState | None = None,
    with_state: bool = False,
):
    """:func:`paddlecatch.planning.rollout.rollout` in numba (same signature and result).

    ``dq0``, ``ddq0`` (7,): the arm's joint velocity [rad/s] and acceleration
    [rad/s^2] at ``t0`` (default rest) - a replan starts from a moving arm; the
    acceleration and jerk of the first commands are measured from that state.
    ``follow_through``: after t_c the tip follows through along the (scaled)
    stopping path with the contact normal held, instead of stage 2 - what the
    catcher does after a partial match (:func:`paddlecatch.control.kernels.follow_through_into`).
    ``rows``: unroll only these candidates (indices into ``face``, ``spline`` and
    ``ball_ref``); the result then has one row per index. ``follow_for``: unroll
    the follow-through for at most this long [s] (a screen's shortcut).
    ``ball_path``: the ball's predicted path, rows [p, ...] every ``path_dt`` [s] from
    ``path_t0`` [s]: the rollout measures how close the robot's body comes to the
    ball on it (up to the intercept, then along the stopping path; None: not
    measured, ``min_ball_clearance`` is inf). ``stop_at_collision``: stop unrolling a
    candidate in stage 2 at the first body check it fails (ball clearance, self
    clearance or height under the planner's bound) or at its first joint speed past
    the whip bound (``planner.max_speed_ratio``): it is rejected whatever follows, as
    past the limits; its stage-2 records are then those up to there.
    ``joint_dq``: (len(rows), K, 7) stage 1 in joint space - row b's commands for its
    first K ticks from ``t0`` (its planned joint motion,
    :mod:`paddlecatch.planning.joint_motion`) in place of the tracked spline, up to
    its intercept; the spline then only gives the planned contact velocity, and the
    tracking errors are stage 2's.
    ``resume``: unroll stage 2 only, row b from ``resume`` row b (the
    :class:`ContactState` a ``stage1_only`` rollout of the same system and rows
    reached); its records are stage 2's alone (the contact tick's included), and
    :func:`join_stages` joins them with stage 1's into the whole rollout's.
    ``with_state``: return ``(result, ContactState)`` instead of the result.
    """
    kin, q_rest, length_scale, gains, dt, g_world, standoff, ball_gains, hold, radius, abort, \
        d_joint, q_range, body, stride = _constants(system)
    if ball_path is None:
        ball_path, path_t0, path_dt = _NO_PATH, 0.0, 1.0
    else:
        ball_path = np.ascontiguousarray(np.asarray(ball_path)[:, :3], dtype=float)
    q0 = np.ascontiguousarray(q0, dtype=float)
    at_rest = (dq0 is None or not np.any(dq0)) and (ddq0 is None or not np.any(ddq0))
    dq0 = _REST if dq0 is None else np.ascontiguousarray(dq0, dtype=float)
    ddq0 = _REST if ddq0 is None else np.ascontiguousarray(ddq0, dtype=float)
    skip_wait = bool(at_rest and joint_dq is None and (q0 == q_rest).all())
    joint_dq = _NO_JOINT_MOTION if joint_dq is None else np.ascontiguousarray(joint_dq, float)
    out = _rollouts(
        kin, q0, q_rest, length_scale, gains, dt, float(t0), g_world, standoff, ball_gains, hold,
        radius, stage1_only, skip_wait, follow_through, float(follow_for), abort, d_joint, dq0,
        ddq0, q_range, body, ball_path, float(path_t0), float(path_dt), stride,
        _clearance_bounds(system) if stop_at_collision else _NO_BOUNDS,
        *(np.ascontiguousarray(x, dtype=float) for x in (
            spline.t0, spline.t_c, spline.coeffs, spline.n0, spline.axis, spline.angle, face,
            ball_ref.slowdown, ball_ref.p_c, ball_ref.v_c, ball_ref.a_c, ball_ref.n_c)),
        np.arange(len(spline.t_c)) if rows is None else np.ascontiguousarray(rows, dtype=np.int64),
        joint_dq,
        resume is not None,
        *((_NO_STATE,) * 3 if resume is None
          else (np.ascontiguousarray(x, dtype=float) for x in resume)),
    )
    result, dq_c, ddq_c = _unpack(out, len(spline.t_c) if rows is None else len(rows))
    if with_state:
        return result, ContactState(result.q_contact, dq_c, ddq_c)
    return result


_STAGE1_ONLY_FIELDS = ("contact_position_error", "contact_velocity_error", "contact_normal_error",
                       "q_contact", "J_task_contact")
_STAGE2_ONLY_FIELDS = ("max_normal_speed_error", "turning_deceleration")
_LOWEST_FIELDS = ("min_disc_height", "min_joint_margin", "min_self_clearance",
                  "min_arm_clearance", "min_robot_height", "min_ball_clearance")


def join_stages(stage1: RolloutResult, stage2: RolloutResult) -> RolloutResult:
    """The whole rollout's records from a ``stage1_only`` rollout and the stage 2
    resumed from its :class:`ContactState` (same rows): the contact records are
    stage 1's, the stopping records stage 2's, the peaks the larger and the
    clearances the smaller of the two (``tests/test_kernels.py`` checks this
    against the whole rollout). A row stage 2 stopped at a limit is rejected as
    the whole rollout's (infinite contact errors; its contact configuration is
    stage 1's)."""
    joined = {}
    # a stage 2 stopped past the limits marks its row as the whole rollout does
    aborted = ~np.isfinite(stage2.contact_position_error)
    for name, a, b in zip(RolloutResult._fields, stage1, stage2):
        if name in _STAGE1_ONLY_FIELDS[:3]:
            joined[name] = np.where(aborted, np.inf, a)
        elif name in _STAGE1_ONLY_FIELDS:
            joined[name] = a
        elif name in _STAGE2_ONLY_FIELDS:
            joined[name] = b
        elif name in _LOWEST_FIELDS:
            joined[name] = np.minimum(a, b)
        else:
            joined[name] = np.maximum(a, b)
    return RolloutResult(**joined)
