"""Compiled (numba) ball flight with ground contact: the fast path of
:func:`paddlecatch.ball.physics.predict_flight` (same steps, same result to
1e-12; ``tests/test_kernels.py``)."""

from __future__ import annotations

import numpy as np
from numba import njit

from paddlecatch.ball.params import PhysicsConfig
from paddlecatch.ball.physics import EVENTS, NO_PART, Body, StepResult
from paddlecatch.ball.restitution import knots_of, restitution_kernel
from paddlecatch.ball.state import BallState
from paddlecatch.identity_cache import by_identity


@njit(cache=True, nogil=True, error_model="numpy")
def _flight(p, v, w, steps, dt, g, k_drag, r, e_ground, mu_ground, rest_speed, k_inertia):
    out = np.empty((steps + 1, 9))
    # scalars, not (3,) arrays: an array expression per step allocated (half the time)
    p0, p1, p2 = p[0], p[1], p[2]
    v0, v1, v2 = v[0], v[1], v[2]
    w0, w1 = w[0], w[1]
    for i in range(steps + 1):
        speed = np.sqrt(v0 ** 2 + v1 ** 2 + v2 ** 2)
        out[i, 0], out[i, 1], out[i, 2] = p0, p1, p2
        out[i, 3], out[i, 4], out[i, 5] = v0, v1, v2
        out[i, 6] = -k_drag * speed * v0
        out[i, 7] = -k_drag * speed * v1
        out[i, 8] = -g - k_drag * speed * v2
        if i == steps:
            break
        # flight (semi-implicit Euler), drag from the velocity at the start of the step
        v0 += -k_drag * speed * v0 * dt
        v1 += -k_drag * speed * v1 * dt
        v2 += (-g - k_drag * speed * v2) * dt
        p0 += v0 * dt
        p1 += v1 * dt
        p2 += v2 * dt
        if p2 - r <= 0.0:
            # contact point velocity u = v + w x (-r n), n = +z
            u0, u1, u2 = v0 - r * w1, v1 + r * w0, v2
            if u2 < 0.0:
                dv_n = -u2 if -u2 < rest_speed else -(1.0 + e_ground) * u2
                v2 += dv_n
                j0, j1 = -u0 / (1.0 + 1.0 / k_inertia), -u1 / (1.0 + 1.0 / k_inertia)
                j_norm = np.sqrt(j0 * j0 + j1 * j1)
                j_max = mu_ground * dv_n
                if j_norm > j_max:
                    j0, j1 = j0 * j_max / j_norm, j1 * j_max / j_norm
                v0 += j0
                v1 += j1
                # w -= (n x j) / (k r), n x j = (-j1, j0, 0)
                w0 += j1 / (k_inertia * r)
                w1 -= j0 / (k_inertia * r)
            p2 = r
    return out


def predict_flight_fast(state: BallState, duration: float, cfg: PhysicsConfig) -> np.ndarray:
    """(N + 1, 9) rows [p, v, a] as :func:`paddlecatch.ball.physics.predict_flight`."""
    steps = int(round(duration / cfg.dt))
    return _flight(
        np.asarray(state.p_world, float), np.asarray(state.v_world, float),
        np.asarray(state.w_world, float), steps, cfg.dt, cfg.gravity, cfg.drag_per_mass,
        cfg.ball_radius, cfg.ground_restitution, cfg.ground_friction, cfg.rest_speed,
        cfg.ball_inertia_factor,
    )


@njit(cache=True, nogil=True, error_model="numpy")
def _contact_velocity(v, w, n, v_s, r):
    """Velocity of the ball's contact point relative to the surface's, u = v + w x (-r n) - v_s."""
    u = np.empty(3)
    u[0] = v[0] + (w[1] * (-r * n[2]) - w[2] * (-r * n[1])) - v_s[0]
    u[1] = v[1] + (w[2] * (-r * n[0]) - w[0] * (-r * n[2])) - v_s[1]
    u[2] = v[2] + (w[0] * (-r * n[1]) - w[1] * (-r * n[0])) - v_s[2]
    return u


@njit(cache=True, nogil=True, error_model="numpy")
def _face_restitution(v, w, n, v_s, r, e_v, e_e):
    """The face's e [-] at this contact's normal approach speed, from the knots
    ``e_v`` [m/s], ``e_e`` [-] (its value when the ball does not approach is unused)."""
    u = _contact_velocity(v, w, n, v_s, r)
    return restitution_kernel(-(u[0] * n[0] + u[1] * n[1] + u[2] * n[2]), e_v, e_e)


@njit(cache=True, nogil=True, error_model="numpy")
def _impact(v, w, n, v_s, e, mu, absorb, r, k_inertia):
    """resolve_impact (see paddlecatch.ball.physics): new v, w, event, u before."""
    u = _contact_velocity(v, w, n, v_s, r)
    u_n = u[0] * n[0] + u[1] * n[1] + u[2] * n[2]
    if u_n >= 0.0:
        return v.copy(), w.copy(), 0, u
    if -u_n < absorb:
        event, dv_n = 1, -u_n
    else:
        event, dv_n = 2, -(1.0 + e) * u_n
    slip = u - u_n * n
    j_t = -slip / (1.0 + 1.0 / k_inertia) if k_inertia > 0 else -slip
    j_max = mu * dv_n
    j_norm = np.sqrt(j_t[0] ** 2 + j_t[1] ** 2 + j_t[2] ** 2)
    if j_norm > j_max:
        j_t = j_t * (j_max / j_norm)
    v_new = v + dv_n * n + j_t
    w_new = w.copy()
    if k_inertia > 0:
        w_new[0] -= (n[1] * j_t[2] - n[2] * j_t[1]) / (k_inertia * r)
        w_new[1] -= (n[2] * j_t[0] - n[0] * j_t[2]) / (k_inertia * r)
        w_new[2] -= (n[0] * j_t[1] - n[1] * j_t[0]) / (k_inertia * r)
    return v_new, w_new, event, u


@njit(cache=True, nogil=True, error_model="numpy")
def _rotate(R, x):
    """R @ x for a 3x3 R, written out (numba's @ on tiny arrays calls BLAS)."""
    return np.array([R[0, 0] * x[0] + R[0, 1] * x[1] + R[0, 2] * x[2],
                     R[1, 0] * x[0] + R[1, 1] * x[1] + R[1, 2] * x[2],
                     R[2, 0] * x[0] + R[2, 1] * x[1] + R[2, 2] * x[2]])


@njit(cache=True, nogil=True, error_model="numpy")
def _rotate_t(R, x):
    """R.T @ x for a 3x3 R, written out."""
    return np.array([R[0, 0] * x[0] + R[1, 0] * x[1] + R[2, 0] * x[2],
                     R[0, 1] * x[0] + R[1, 1] * x[1] + R[2, 1] * x[2],
                     R[0, 2] * x[0] + R[1, 2] * x[1] + R[2, 2] * x[2]])


@njit(cache=True, nogil=True, error_model="numpy")
def step_ball_kernel(p, v, w, has_disc, d_p, d_R, d_v, d_w, d_radius, d_thickness, d_ev, d_ee,
                     d_mu, b_a, b_b, b_radius, b_va, b_vb, b_w, b_e, b_mu,
                     dt, g, k_drag, r, e_ground, mu_ground, rest_speed, stickiness, k_inertia):
    """One step of :func:`paddlecatch.ball.physics.step_ball` (same order, same result).

    The paddle's restitution is its e(v_n) as knots: ``d_ev`` speeds [m/s], ``d_ee``
    values [-] (:func:`paddlecatch.ball.restitution.knots_of`); the body's and the
    ground's are constants (``b_e``, ``e_ground``).

    The body is C capsules (``b_a``, ``b_b`` (C, 3) ends, ``b_radius`` (C,), end
    velocities ``b_va``, ``b_vb`` and link angular velocities ``b_w`` (C, 3));
    C = 0 for none.

    Returns p, v, w, paddle_event, ground_event, gap_raw, u_paddle, n_paddle,
    body_event, body_part, body_gap_raw.
    """
    speed = np.sqrt(v[0] ** 2 + v[1] ** 2 + v[2] ** 2)
    v = v.copy()
    v[0] += -k_drag * speed * v[0] * dt if k_drag > 0.0 else 0.0
    v[1] += -k_drag * speed * v[1] * dt if k_drag > 0.0 else 0.0
    v[2] += -g * dt - (k_drag * speed * v[2] * dt if k_drag > 0.0 else 0.0)
    p = p + v * dt
    w = w.copy()
    paddle_event = 0
    gap_raw = np.inf
    u_out = np.zeros(3)
    n_out = np.zeros(3)
    if has_disc:
        rel = p - d_p
        local = _rotate_t(d_R, rel)
        half = 0.5 * d_thickness
        rho = np.hypot(local[0], local[1])
        if rho <= d_radius and abs(local[2]) <= half:
            side = 1.0 if local[2] >= 0.0 else -1.0
            closest = np.array([local[0], local[1], side * half])
            n_local = np.array([0.0, 0.0, side])
            distance = -(half - abs(local[2]))
        else:
            scale = min(1.0, d_radius / rho) if rho > 0.0 else 1.0
            closest = np.array([local[0] * scale, local[1] * scale, min(max(local[2], -half), half)])
            off = local - closest
            distance = np.sqrt(off[0] ** 2 + off[1] ** 2 + off[2] ** 2)
            n_local = off / distance
        c = d_p + _rotate(d_R, closest)
        n = _rotate(d_R, n_local)
        gap_raw = distance - r
        if gap_raw <= 0.0:
            arm = c - d_p
            v_s = d_v + np.array([d_w[1] * arm[2] - d_w[2] * arm[1], d_w[2] * arm[0] - d_w[0] * arm[2],
                                  d_w[0] * arm[1] - d_w[1] * arm[0]])
            d_e = _face_restitution(v, w, n, v_s, r, d_ev, d_ee)
            v, w, paddle_event, u_out = _impact(v, w, n, v_s, d_e, d_mu, stickiness, r, k_inertia)
            n_out = n
            p = c + r * n
    body_event, body_part, body_gap, deepest = 0, -1, np.inf, np.inf
    for i in range(b_radius.shape[0]):
        ab0, ab1, ab2 = b_b[i, 0] - b_a[i, 0], b_b[i, 1] - b_a[i, 1], b_b[i, 2] - b_a[i, 2]
        ap0, ap1, ap2 = p[0] - b_a[i, 0], p[1] - b_a[i, 1], p[2] - b_a[i, 2]
        length2 = ab0 * ab0 + ab1 * ab1 + ab2 * ab2
        s = 0.0 if length2 <= 0.0 else min(max((ap0 * ab0 + ap1 * ab1 + ap2 * ab2) / length2,
                                                0.0), 1.0)
        sp = np.array([b_a[i, 0] + s * ab0, b_a[i, 1] + s * ab1, b_a[i, 2] + s * ab2])
        off = p - sp
        distance = np.sqrt(off[0] ** 2 + off[1] ** 2 + off[2] ** 2)
        gap_i = distance - b_radius[i] - r
        body_gap = min(body_gap, gap_i)
        if gap_i > 0.0 or distance <= 0.0:
            continue
        n = off / distance
        arm = b_radius[i] * n
        c = sp + arm
        wi = b_w[i]
        v_s = np.array([(1.0 - s) * b_va[i, 0] + s * b_vb[i, 0] + wi[1] * arm[2] - wi[2] * arm[1],
                        (1.0 - s) * b_va[i, 1] + s * b_vb[i, 1] + wi[2] * arm[0] - wi[0] * arm[2],
                        (1.0 - s) * b_va[i, 2] + s * b_vb[i, 2] + wi[0] * arm[1] - wi[1] * arm[0]])
        v, w, ev, _ = _impact(v, w, n, v_s, b_e, b_mu, stickiness, r, k_inertia)
        body_event = max(body_event, ev)
        if gap_i < deepest:
            deepest, body_part = gap_i, i
        p = c + r * n
    ground_event = 0
    if p[2] - r <= 0.0:
        n_g = np.array([0.0, 0.0, 1.0])
        v, w, ground_event, _ = _impact(v, w, n_g, np.zeros(3), e_ground, mu_ground, rest_speed,
                                        r, k_inertia)
        p = np.array([p[0], p[1], r])
    return (p, v, w, paddle_event, ground_event, gap_raw, u_out, n_out, body_event, body_part,
            body_gap)


@by_identity
def physics_args(cfg: PhysicsConfig) -> tuple:
    """The kernel's physics arguments of ``cfg`` (frozen: computed once per object)."""
    return (cfg.dt, cfg.gravity, cfg.drag_per_mass, cfg.ball_radius, cfg.ground_restitution,
            cfg.ground_friction, cfg.rest_speed, cfg.stickiness, cfg.ball_inertia_factor)


_NO_DISC = (False, np.zeros(3), np.eye(3), np.zeros(3), np.zeros(3), 0.0, 0.0, np.zeros(1),
            np.zeros(1), 0.0)
_NO_BODY = (np.zeros((0, 3)), np.zeros((0, 3)), np.zeros(0), np.zeros((0, 3)), np.zeros((0, 3)),
            np.zeros((0, 3)), 0.0, 0.0)


def body_args(body: Body | None) -> tuple:
    """The kernel's body arguments of ``body`` (or of no body)."""
    if body is None:
        return _NO_BODY
    return tuple(np.ascontiguousarray(x, dtype=float) for x in body[:6]) + (
        float(body.restitution), float(body.friction))


def step_ball_fast(state: BallState, disc, cfg: PhysicsConfig, body: Body | None = None):
    """:func:`paddlecatch.ball.physics.step_ball`, compiled (returns a ``StepResult``)."""
    if disc is None:
        args = _NO_DISC
    else:
        args = (True, disc.p_world, disc.R_world, disc.v_world, disc.w_world, disc.radius,
                disc.thickness, *knots_of(disc.restitution), disc.friction)
    out = step_ball_kernel(state.p_world, state.v_world, state.w_world, *args, *body_args(body),
                           *physics_args(cfg))
    return step_result(*out)


def step_result(p, v, w, paddle_event, ground_event, gap_raw, u, n, body_event=0,
                body_part=NO_PART, body_gap=np.inf):
    """The ``StepResult`` of the kernel's outputs (events as codes, the raw gap)."""
    return StepResult(BallState(p, v, w), EVENTS[paddle_event], EVENTS[ground_event],
                      max(gap_raw, 0.0), gap_raw, u, n, EVENTS[body_event], int(body_part),
                      body_gap)
