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

import numpy as np
from numba import njit, prange

from paddlecatch.control import kernels as K
from paddlecatch.control.references import BallStopReference, InterceptSpline
from paddlecatch.identity_cache import by_identity
from paddlecatch.planning.rollout import RolloutResult
from paddlecatch.planning.system import CatchSystem


@njit(cache=True, nogil=True, parallel=True, error_model="numpy", fastmath=True)
def _rollouts(
    kin, q0, q_rest, length_scale, gains, dt, t_start, g_world, standoff, ball_gains,
    hold_time, disc_radius, stage1_only, skip_wait, follow, follow_for, abort_lim, d_joint, dq_init,
    ddq_init, q_range,
    t0, t_c, coeffs, n0, axis, angle, face, slowdown, p_c, v_c, a_c, n_c, rows,
):
    Rp, pp, R7, p7 = kin
    k_p, k_n, k_0, mu, zone = gains
    k_bp, k_bd, f_min, ramp, max_rate = ball_gains
    B = len(rows)
    max_pos = np.zeros(B)
    max_nrm = np.zeros(B)
    c_pos = np.full(B, np.inf)
    c_vel = np.full(B, np.inf)
    c_nrm = np.full(B, np.inf)
    q_c = np.empty((B, 7))
    J_c = np.zeros((B, 5, 7))
    low = np.full(B, np.inf)
    max_dq = np.zeros((B, 7))
    max_nse = np.zeros(B)
    max_acc = np.zeros((B, 7))
    max_jrk = np.zeros((B, 7))
    min_margin = np.full(B, np.inf)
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
        q = q0.copy()
        q_c[b] = q0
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
        K.spline_at_into(t_c[i], t0[i], t_c[i], coeffs[i], n0[i], axis[i], angle[i],
                         p_d, v_spline_c, n_d, w_d)
        for k in range(k_begin, k_end + 1):
            t = t_start + k * dt
            K.fk_into(q, Rp_, pp_, R7_, p7_, face_i, work, p_tip, R_face, J)
            if k < k_contact:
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
            K.track_into(p_tip, R_face, J, q, p_d, v_d, n_d, w_d, q_rest_, length_scale,
                         k_p, k_n, k_0, mu, d_joint_, q_range_, zone, work, J5, dq, e_p, e_n)
            ep = np.sqrt(e_p[0] ** 2 + e_p[1] ** 2 + e_p[2] ** 2)
            en = np.arcsin(min(np.sqrt(e_n[0] ** 2 + e_n[1] ** 2 + e_n[2] ** 2), 1.0))
            row_pos = max(row_pos, ep)
            row_nrm = max(row_nrm, en)
            nz = R_face[2, 2]
            rim = disc_radius * np.sqrt(min(max(1.0 - nz * nz, 0.0), 1.0))
            row_low = min(row_low, p_tip[2] - rim)
            over = False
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
            if over:  # past the limits: this candidate is out, stop unrolling it
                c_pos[b] = np.inf
                c_vel[b] = np.inf
                c_nrm[b] = np.inf
                break
            if k == k_contact:
                c_vel[b] = np.sqrt(sum([((p_tip[r] - p_prev[r]) / dt - v_spline_c[r]) ** 2
                                        for r in range(3)]))
                c_pos[b] = ep
                c_nrm[b] = en
                q_c[b] = q
                J_c[b] = J5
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
        max_pos[b], max_nrm[b], low[b], max_nse[b] = row_pos, row_nrm, row_low, row_nse
        min_margin[b] = row_margin
        max_dq[b], max_acc[b], max_jrk[b] = row_dq, row_acc, row_jrk
    return (max_pos, max_nrm, c_pos, c_vel, c_nrm, q_c, J_c, low, max_dq, max_nse, max_acc,
            max_jrk, min_margin)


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
            np.stack([system.profile.limits.q_min, system.profile.limits.q_max]))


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
) -> RolloutResult:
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
    """
    kin, q_rest, length_scale, gains, dt, g_world, standoff, ball_gains, hold, radius, abort, \
        d_joint, q_range = _constants(system)
    q0 = np.ascontiguousarray(q0, dtype=float)
    dq0 = np.zeros(7) if dq0 is None else np.ascontiguousarray(dq0, dtype=float)
    ddq0 = np.zeros(7) if ddq0 is None else np.ascontiguousarray(ddq0, dtype=float)
    at_rest = not (dq0.any() or ddq0.any())
    skip_wait = bool(at_rest and np.array_equal(q0, q_rest))
    out = _rollouts(
        kin, q0, q_rest, length_scale, gains, dt, float(t0), g_world, standoff, ball_gains, hold,
        radius, stage1_only, skip_wait, follow_through, float(follow_for), abort, d_joint, dq0,
        ddq0, q_range,
        *(np.ascontiguousarray(x, dtype=float) for x in (
            spline.t0, spline.t_c, spline.coeffs, spline.n0, spline.axis, spline.angle, face,
            ball_ref.slowdown, ball_ref.p_c, ball_ref.v_c, ball_ref.a_c, ball_ref.n_c)),
        np.arange(len(spline.t_c)) if rows is None else np.ascontiguousarray(rows, dtype=np.int64),
    )
    return RolloutResult(*out)
