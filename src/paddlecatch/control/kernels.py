"""Compiled (numba) versions of the per-tick math, for one configuration at a time.

Each function mirrors a batched numpy function elsewhere - the numpy code is
the reference, these are the fast path - and ``tests/test_kernels.py`` checks
that they agree to 1e-9:

* :func:`fk_into` - :meth:`paddlecatch.robot.kinematics.BatchKinematics.forward`
  with the face applied (:func:`paddlecatch.control.tracking.apply_face`);
* :func:`track_into` - :func:`paddlecatch.control.tracking.track_step` (5-DOF task,
  damped weighted pseudo-inverse, null-space pull);
* :func:`spline_into` - :func:`paddlecatch.control.references.at_midstep` of
  :meth:`InterceptSpline.at`;
* :func:`stop_into` - :meth:`paddlecatch.control.references.BallStopReference.at`;
* :func:`decelerate_into` - :func:`paddlecatch.control.references.decelerate_reference`;
* :func:`septic_rows` - :func:`paddlecatch.control.splines.septic_coefficients`
  (for a batch: the planner builds hundreds at a time).

The ``*_into`` functions write into buffers the caller owns (a :class:`Work`
array set) and allocate nothing: at a microsecond per tick, allocation and
numba's BLAS calls for 3x3 products would otherwise dominate. Vectors are (3,)
float64, SI units, world frame.
"""

from __future__ import annotations

import numpy as np
from numba import njit

JIT = {"cache": True, "nogil": True, "error_model": "numpy", "fastmath": True}


@njit(**JIT)
def new_work():
    """Scratch buffers for one rollout (a tuple of arrays)."""
    return (
        np.empty((3, 3)), np.empty((3, 3)), np.empty(3), np.empty((7, 3)), np.empty((7, 3)),
        np.empty((5, 7)), np.empty((5, 5)), np.empty((5, 5)), np.empty(5), np.empty(5),
        np.empty(5), np.empty(7), np.empty(7),
    )


@njit(**JIT)
def fk_into(q, Rp, pp, R7, p7, face, work, p_tip, R_face, J):
    """Tip position, face frame (z the face normal) and tip Jacobian [v; w] (6, 7)."""
    R, Rn, p, origins, axes = work[0], work[1], work[2], work[3], work[4]
    for r in range(3):
        p[r] = 0.0
        for c in range(3):
            R[r, c] = 1.0 if r == c else 0.0
    for i in range(7):
        for r in range(3):
            p[r] += R[r, 0] * pp[i, 0] + R[r, 1] * pp[i, 1] + R[r, 2] * pp[i, 2]
        for r in range(3):
            for c in range(3):
                Rn[r, c] = R[r, 0] * Rp[i, 0, c] + R[r, 1] * Rp[i, 1, c] + R[r, 2] * Rp[i, 2, c]
        cq, sq = np.cos(q[i]), np.sin(q[i])
        for r in range(3):
            x, y = Rn[r, 0], Rn[r, 1]
            R[r, 0] = cq * x + sq * y
            R[r, 1] = cq * y - sq * x
            R[r, 2] = Rn[r, 2]
            origins[i, r] = p[r]
            axes[i, r] = R[r, 2]
    for r in range(3):
        p_tip[r] = p[r] + R[r, 0] * p7[0] + R[r, 1] * p7[1] + R[r, 2] * p7[2]
        for c in range(3):
            R_face[r, c] = R[r, 0] * R7[0, c] + R[r, 1] * R7[1, c] + R[r, 2] * R7[2, c]
        R_face[r, 1] *= face
        R_face[r, 2] *= face
    for i in range(7):
        a0, a1, a2 = axes[i, 0], axes[i, 1], axes[i, 2]
        d0, d1, d2 = p_tip[0] - origins[i, 0], p_tip[1] - origins[i, 1], p_tip[2] - origins[i, 2]
        J[0, i] = a1 * d2 - a2 * d1
        J[1, i] = a2 * d0 - a0 * d2
        J[2, i] = a0 * d1 - a1 * d0
        J[3, i], J[4, i], J[5, i] = a0, a1, a2


@njit(**JIT)
def track_into(p_tip, R_face, J, q, p_d, v_d, n_d, w_d, q_rest, length_scale,
               k_p, k_n, k_0, mu, d_joint, q_range, zone, work, J5, dq, e_p, e_n):
    """Fill the task Jacobian J5 (5, 7), the command dq (7,) and the errors
    e_p = p_d - p, e_n = n x n_d; see :mod:`paddlecatch.control.solve` (d_joint: (7,)
    joint scale, shrunk within ``zone`` [rad] of the bounds ``q_range`` (2, 7))."""
    Js, A, Lc, x, rhs, y, z0 = work[5], work[6], work[7], work[8], work[9], work[10], work[11]
    d = work[12]
    for k in range(7):
        w = 1.0
        if zone > 0.0:
            s = min(max(min(q[k] - q_range[0, k], q_range[1, k] - q[k]) / zone, 0.0), 1.0)
            w = max(s * s * (3.0 - 2.0 * s), 1e-3)  # solve.MIN_LIMIT_WEIGHT
        d[k] = d_joint[k] * w
    for k in range(7):
        for r in range(3):
            J5[r, k] = J[r, k]
        for r in range(2):
            J5[3 + r, k] = R_face[0, r] * J[3, k] + R_face[1, r] * J[4, k] + R_face[2, r] * J[5, k]
    n0, n1, n2 = R_face[0, 2], R_face[1, 2], R_face[2, 2]
    e_n[0] = n1 * n_d[2] - n2 * n_d[1]
    e_n[1] = n2 * n_d[0] - n0 * n_d[2]
    e_n[2] = n0 * n_d[1] - n1 * n_d[0]
    w0, w1, w2 = w_d[0] + k_n * e_n[0], w_d[1] + k_n * e_n[1], w_d[2] + k_n * e_n[2]
    for r in range(3):
        e_p[r] = p_d[r] - p_tip[r]
        x[r] = (v_d[r] + k_p * e_p[r]) / length_scale
    for r in range(2):
        x[3 + r] = R_face[0, r] * w0 + R_face[1, r] * w1 + R_face[2, r] * w2
    for r in range(5):
        scale = 1.0 / length_scale if r < 3 else 1.0
        for k in range(7):
            Js[r, k] = J5[r, k] * scale
    for k in range(7):
        z0[k] = k_0 * (q_rest[k] - q[k])
    for i in range(5):
        acc = 0.0
        for k in range(7):
            acc += Js[i, k] * z0[k]
        rhs[i] = x[i] - acc
        for j in range(i + 1):
            acc = 0.0
            for k in range(7):
                acc += Js[i, k] * Js[j, k] * d[k] * d[k]
            A[i, j] = acc
        A[i, i] += mu * mu
    # Cholesky of the symmetric positive-definite A (lower triangle), then two solves
    for i in range(5):
        for j in range(i + 1):
            s = A[i, j]
            for k in range(j):
                s -= Lc[i, k] * Lc[j, k]
            Lc[i, j] = np.sqrt(s) if i == j else s / Lc[j, j]
    for i in range(5):
        s = rhs[i]
        for k in range(i):
            s -= Lc[i, k] * y[k]
        y[i] = s / Lc[i, i]
    for i in range(4, -1, -1):
        s = y[i]
        for k in range(i + 1, 5):
            s -= Lc[k, i] * y[k]
        y[i] = s / Lc[i, i]
    for k in range(7):
        acc = 0.0
        for i in range(5):
            acc += Js[i, k] * y[i]
        dq[k] = z0[k] + d[k] * d[k] * acc


@njit(**JIT)
def linear_velocity(J, dq):
    """(3,) the tip velocity J[:3] dq [m/s] of the joint velocity ``dq`` (7,) [rad/s] from
    the tip Jacobian ``J`` (6, 7): numpy's matmul hands a product this small to BLAS,
    whose threads cost 10-15 us a controller tick to wake."""
    out = np.empty(3)
    for r in range(3):
        acc = 0.0
        for k in range(7):
            acc += J[r, k] * dq[k]
        out[r] = acc
    return out


@njit(**JIT)
def smoothstep7(s):
    s = min(max(s, 0.0), 1.0)
    return s**4 * (35 - 84 * s + 70 * s**2 - 20 * s**3), 140 * s**3 * (1 - s) ** 3


@njit(**JIT)
def smoothstep5(s):
    s = min(max(s, 0.0), 1.0)
    return s**3 * (10 - 15 * s + 6 * s**2), 30 * s**2 * (1 - s) ** 2


@njit(**JIT)
def septic_rows(p0, v0, a0, j0, p1, v1, a1, j1, duration, end_inverse, out):
    """out (B, 8, 3): the degree-7 polynomials in s = t / T with the given position,
    velocity, acceleration and jerk (B, 3) at both ends over ``duration`` (B,) [s];
    ``end_inverse``: the inverse of the end-derivative matrix of s^4..s^7."""
    for b in range(out.shape[0]):
        T = duration[b]
        T2 = T * T
        T3 = T2 * T
        for r in range(3):
            c0, c1, c2, c3 = p0[b, r], v0[b, r] * T, 0.5 * a0[b, r] * T2, j0[b, r] * T3 / 6.0
            e0 = p1[b, r] - (c0 + c1 + c2 + c3)
            e1 = v1[b, r] * T - (c1 + 2.0 * c2 + 3.0 * c3)
            e2 = a1[b, r] * T2 - (2.0 * c2 + 6.0 * c3)
            e3 = j1[b, r] * T3 - 6.0 * c3
            out[b, 0, r], out[b, 1, r], out[b, 2, r], out[b, 3, r] = c0, c1, c2, c3
            for i in range(4):
                out[b, 4 + i, r] = (end_inverse[i, 0] * e0 + end_inverse[i, 1] * e1
                                    + end_inverse[i, 2] * e2 + end_inverse[i, 3] * e3)


@njit(**JIT)
def spline_at_into(t, t0, t_c, coeffs, n0, axis, angle, p, v, n, w):
    """:meth:`InterceptSpline.at` at t: position, velocity, normal, its angular velocity."""
    duration = t_c - t0
    s = min(max((t - t0) / duration, 0.0), 1.0)
    K = coeffs.shape[0]
    for r in range(3):
        pr = coeffs[K - 1, r]
        dr = (K - 1) * coeffs[K - 1, r]
        for k in range(K - 2, -1, -1):
            pr = pr * s + coeffs[k, r]
            if k >= 1:
                dr = dr * s + k * coeffs[k, r]
        p[r] = pr
        v[r] = dr / duration
    step, dstep = smoothstep7((t - t0) / duration)
    alpha = angle * step
    alpha_dot = angle * dstep / duration
    ca, sa = np.cos(alpha), np.sin(alpha)
    u0, u1, u2 = axis[0], axis[1], axis[2]
    m0, m1, m2 = n0[0], n0[1], n0[2]
    n[0] = m0 * ca + (u1 * m2 - u2 * m1) * sa
    n[1] = m1 * ca + (u2 * m0 - u0 * m2) * sa
    n[2] = m2 * ca + (u0 * m1 - u1 * m0) * sa
    w[0], w[1], w[2] = u0 * alpha_dot, u1 * alpha_dot, u2 * alpha_dot


@njit(**JIT)
def spline_into(t, dt, t0, t_c, coeffs, n0, axis, angle, p_d, v_d, n_d, w_d):
    """Stage-1 tip reference for the tick starting at t (sampled mid-step)."""
    spline_at_into(t + 0.5 * dt, t0, t_c, coeffs, n0, axis, angle, p_d, v_d, n_d, w_d)
    h = 0.5 * dt
    c0 = w_d[1] * n_d[2] - w_d[2] * n_d[1]
    c1 = w_d[2] * n_d[0] - w_d[0] * n_d[2]
    c2 = w_d[0] * n_d[1] - w_d[1] * n_d[0]
    m0, m1, m2 = n_d[0] - h * c0, n_d[1] - h * c1, n_d[2] - h * c2
    inv = np.sqrt(m0 * m0 + m1 * m1 + m2 * m2)
    inv = 1.0 / inv if inv > 0.0 else 0.0
    n_d[0], n_d[1], n_d[2] = m0 * inv, m1 * inv, m2 * inv
    for r in range(3):
        p_d[r] -= h * v_d[r]


@njit(**JIT)
def stop_position(w, T, p_c, v_c, a_c, r):
    """Axis r of the stage-2 ball reference's position, w = 1 - s (s = tau / T in [0, 1])."""
    w4 = w**4
    b = 3.0 * v_c[r] + T * a_c[r]
    return p_c[r] + T * (v_c[r] * (1.0 - w4) / 4.0 + b * (1.0 / 20.0 - w4 / 4.0 + w4 * w / 5.0))


@njit(**JIT)
def stop_into(t, t_c, slowdown, p_c, v_c, a_c, p_ref, v_ref, a_ref):
    """Stage-2 ball reference (position, velocity, acceleration) at t."""
    T = slowdown
    s = min(max(max(t - t_c, 0.0) / T, 0.0), 1.0)
    w = 1.0 - s
    for r in range(3):
        b = 3.0 * v_c[r] + T * a_c[r]
        p_ref[r] = stop_position(w, T, p_c, v_c, a_c, r)
        v_ref[r] = w**3 * (v_c[r] + b * s)
        a_ref[r] = w**2 * (b - 3.0 * v_c[r] - 4.0 * b * s) / T


@njit(**JIT)
def follow_through_into(t, dt, t_c, slowdown, p_c, v_c, a_c, n_c, standoff, p_d, v_d, n_d, w_d):
    """After a partial match: the tip moves along the stopping path of (p_c, v_c, a_c)
    offset by the standoff under the contact normal ``n_c``, which it holds (the
    tick's reference sampled mid-step, as :func:`spline_into`)."""
    stop_into(t + 0.5 * dt, t_c, slowdown, p_c, v_c, a_c, p_d, v_d, w_d)
    for r in range(3):
        p_d[r] = p_d[r] - standoff * n_c[r] - 0.5 * dt * v_d[r]
        n_d[r] = n_c[r]
        w_d[r] = 0.0


@njit(**JIT)
def face_offsets(p_ball, p_tip, R_face):
    """The ball centre against the face: its height above the face plane along the
    normal (R_face's z column) and its distance from the normal axis [m]."""
    r0, r1, r2 = p_ball[0] - p_tip[0], p_ball[1] - p_tip[1], p_ball[2] - p_tip[2]
    n0, n1, n2 = R_face[0, 2], R_face[1, 2], R_face[2, 2]
    h = r0 * n0 + r1 * n1 + r2 * n2
    l0, l1, l2 = r0 - h * n0, r1 - h * n1, r2 - h * n2
    return h, np.sqrt(l0 * l0 + l1 * l1 + l2 * l2)


@njit(**JIT)
def settle_into(p_ball, v_ball, z_face, standoff, g, k_tilt, p_d, v_d, n_d, w_d):
    """While a ball bounces itself out on a still face: the tip at height ``z_face``
    under the point where the ball next comes down to the face (now, when it is
    on it), moving with the ball's sideways velocity, the normal tilted against
    it, ``n ~ (-k v_x, -k v_y, 1)`` (see ``Catcher._settle``)."""
    vx, vy, vz = v_ball[0], v_ball[1], v_ball[2]
    dz = p_ball[2] - (z_face + standoff)
    t_land = 0.0 if dz <= 0.0 else (vz + np.sqrt(vz * vz + 2.0 * g * dz)) / g
    p_d[0] = p_ball[0] + t_land * vx
    p_d[1] = p_ball[1] + t_land * vy
    p_d[2] = z_face
    v_d[0], v_d[1], v_d[2] = vx, vy, 0.0
    m = np.sqrt(1.0 + k_tilt * k_tilt * (vx * vx + vy * vy))
    n_d[0], n_d[1], n_d[2] = -k_tilt * vx / m, -k_tilt * vy / m, 1.0 / m
    w_d[0] = w_d[1] = w_d[2] = 0.0


@njit(**JIT)
def feedback_weight(tau, ramp):
    s = min(max(tau / max(ramp, 1e-9), 0.0), 1.0)
    return s**3 * (10 - 15 * s + 6 * s**2)


@njit(**JIT)
def decelerate_into(p_ball, v_ball, p_ref, v_ref, a_ref, n_c, n_prev, g_world, standoff, dt,
                    k_bp, k_bd, f_min, weight, max_normal_rate, p_d, v_d, n_d, w_d):
    """Stage-2 tip reference from the ball's state (``n_prev`` may alias ``n_d``)."""
    a0 = a_ref[0] + weight * (k_bp * (p_ref[0] - p_ball[0]) + k_bd * (v_ref[0] - v_ball[0]))
    a1 = a_ref[1] + weight * (k_bp * (p_ref[1] - p_ball[1]) + k_bd * (v_ref[1] - v_ball[1]))
    a2 = a_ref[2] + weight * (k_bp * (p_ref[2] - p_ball[2]) + k_bd * (v_ref[2] - v_ball[2]))
    f0, f1, f2 = a0 - g_world[0], a1 - g_world[1], a2 - g_world[2]
    floor = max(0.0, f_min - np.sqrt(f0 * f0 + f1 * f1 + f2 * f2))
    t0, t1, t2 = f0 + floor * n_c[0], f1 + floor * n_c[1], f2 + floor * n_c[2]
    m = np.sqrt(t0 * t0 + t1 * t1 + t2 * t2)
    if m > 0.0:
        t0, t1, t2 = t0 / m, t1 / m, t2 / m
    q0, q1, q2 = n_prev[0], n_prev[1], n_prev[2]
    cos = min(max(q0 * t0 + q1 * t1 + q2 * t2, -1.0), 1.0)
    max_angle = max_normal_rate * dt
    if cos < np.cos(max_angle):  # turning more than max_angle (arccos is decreasing)
        d0, d1, d2 = t0 - cos * q0, t1 - cos * q1, t2 - cos * q2
        m = np.sqrt(d0 * d0 + d1 * d1 + d2 * d2)
        if m > 0.0:
            d0, d1, d2 = d0 / m, d1 / m, d2 / m
        ca, sa = np.cos(max_angle), np.sin(max_angle)
        t0, t1, t2 = q0 * ca + d0 * sa, q1 * ca + d1 * sa, q2 * ca + d2 * sa
    nd0, nd1, nd2 = (t0 - q0) / dt, (t1 - q1) / dt, (t2 - q2) / dt
    w_d[0] = t1 * nd2 - t2 * nd1
    w_d[1] = t2 * nd0 - t0 * nd2
    w_d[2] = t0 * nd1 - t1 * nd0
    p_d[0], p_d[1], p_d[2] = (p_ball[0] - standoff * t0, p_ball[1] - standoff * t1,
                              p_ball[2] - standoff * t2)
    v_d[0] = v_ball[0] + a0 * dt - standoff * nd0
    v_d[1] = v_ball[1] + a1 * dt - standoff * nd1
    v_d[2] = v_ball[2] + a2 * dt - standoff * nd2
    n_d[0], n_d[1], n_d[2] = t0, t1, t2
