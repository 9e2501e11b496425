"""Tip references of stage 1 (intercept) and stage 2 (decelerate), batched over B.

Stage 1: the tip follows a degree-7 polynomial from rest at the start pose to
the intercept point ``p_c`` with the ball's velocity ``v_c``, its acceleration
``a_c`` and, as jerk, the jerk ``j_c`` with which stage 2 starts pushing the
ball (along the contact normal). With position, velocity and acceleration
matched, the gap to the ball before contact is (1/6) |j_c| |t - t_c|^3 > 0:
the paddle closes in from behind and touches at t_c with zero relative
velocity, and the motion is continuous up to jerk across the switch. Meanwhile
the face normal turns about ``n0 x n_c`` from its start direction ``n0`` to
``n_c`` along a degree-7 smooth step (zero rate, angular acceleration and jerk
at both ends).

Stage 2: the ball itself gets a reference - a velocity cubic that brings its
velocity from ``v_c`` (acceleration ``a_c``) to rest over the slowdown time
``T_s`` - plus PD feedback on the ball's measured state:

    a_cmd = a_ref + k_bp (p_ref - p_ball) + k_bd (v_ref - v_ball)

A frictionless face pushes only along its normal, so the normal must point
along the force per unit mass the ball needs, ``f = a_cmd - g``; the tip sits
under the ball at ``p_ball - n c`` (c = ball radius + half the paddle
thickness: the ball touches the face centre), and moves with the ball plus the
push ``a_cmd dt`` that gives the ball its commanded normal acceleration.
When f is nearly zero (just after contact) the normal is held near the planned
contact normal ``n_c``: ``n = normalize(f + max(0, f_min - |f|) n_c)``.
After ``T_s`` the reference is at rest, f -> -g, and the paddle comes level
with the ball on it.
"""

from __future__ import annotations

from typing import NamedTuple

import numpy as np

from paddlecatch.control.splines import (
    polynomial_eval,
    septic_coefficients,
    smoothstep7,
    stop_initial_jerk,
    stop_profile,
)


class TipReference(NamedTuple):
    """Desired tip motion (B-batched, world frame).

    Attributes:
        p_d: tip position [m]; v_d: tip velocity [m/s];
        n_d: face normal (unit); w_d: angular velocity of the normal [rad/s].
    """

    p_d: np.ndarray
    v_d: np.ndarray
    n_d: np.ndarray
    w_d: np.ndarray


def normalize(x: np.ndarray) -> np.ndarray:
    """Unit vectors along the last axis (zeros stay zeros)."""
    norm = np.sqrt(np.einsum("...i,...i->...", x, x))[..., None]
    return np.divide(x, norm, out=np.zeros_like(x), where=norm > 0)


def at_midstep(reference_at, t: float, dt: float) -> TipReference:
    """A time-indexed reference sampled for one Euler tick starting at ``t``.

    The tick moves the tip from t to t + dt, so its feedforward velocity is the
    reference's velocity at the middle of the tick, t + dt/2, while positions
    are compared at t. Sampling velocities at t instead would leave a lag of
    a dt / (2 k_p) behind an accelerating reference.
    """
    mid = reference_at(t + 0.5 * dt)
    p_d = mid.p_d - 0.5 * dt * mid.v_d
    n_d = normalize(mid.n_d - 0.5 * dt * np.cross(mid.w_d, mid.n_d))
    return TipReference(p_d, mid.v_d, n_d, mid.w_d)


def rotation_between(n0: np.ndarray, n_c: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Unit axis (B, 3) and angle (B,) [rad] of the shortest rotation taking the
    unit vectors ``n0`` to ``n_c`` (any axis perpendicular to ``n0`` when they are
    parallel or opposite)."""
    n0, n_c = np.asarray(n0, float), np.asarray(n_c, float)
    cross = _cross(n0, n_c)
    sin = np.sqrt(np.einsum("bi,bi->b", cross, cross))
    cos = np.einsum("bi,bi->b", n0, n_c)
    angle = np.arctan2(sin, cos)
    axis = cross / np.maximum(sin, 1e-300)[:, None]
    parallel = sin <= 1e-9
    if parallel.any():
        m = n0[parallel]
        axis[parallel] = normalize(_cross(m, np.where(np.abs(m[:, :1]) < 0.9, [[1.0, 0, 0]], [[0, 1.0, 0]])))
    return axis, angle


def _cross(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Row-wise cross product of (B, 3) arrays (np.cross without its axis handling)."""
    out = np.empty(np.broadcast_shapes(a.shape, b.shape))
    out[:, 0] = a[:, 1] * b[:, 2] - a[:, 2] * b[:, 1]
    out[:, 1] = a[:, 2] * b[:, 0] - a[:, 0] * b[:, 2]
    out[:, 2] = a[:, 0] * b[:, 1] - a[:, 1] * b[:, 0]
    return out


class InterceptSpline(NamedTuple):
    """Stage-1 reference parameters for B candidates.

    Attributes:
        t0: (B,) start time [s]; t_c: (B,) intercept time [s].
        coeffs: (B, 8, 3) degree-7 coefficients of the tip position.
        n0: (B, 3) start normal; axis: (B, 3) unit rotation axis;
        angle: (B,) total rotation of the normal [rad].
    """

    t0: np.ndarray
    t_c: np.ndarray
    coeffs: np.ndarray
    n0: np.ndarray
    axis: np.ndarray
    angle: np.ndarray

    @classmethod
    def build(
        cls, t0, t_c, p0, p_c, v_c, a_c, j_c, n0, n_c, v0=None, a0=None
    ) -> InterceptSpline:
        """From (t0, p0, v0, a0, n0) - rest by default - to (t_c, p_c, v_c, a_c, j_c, n_c).

        Arrays are (B,) for times and (B, 3) for vectors, SI units; the start
        jerk is zero.
        """
        t0, t_c = np.asarray(t0, float), np.asarray(t_c, float)
        zeros = np.zeros_like(p_c)
        v0 = zeros if v0 is None else v0
        a0 = zeros if a0 is None else a0
        coeffs = septic_coefficients(p0, v0, a0, zeros, p_c, v_c, a_c, j_c, t_c - t0)
        return cls(t0, t_c, coeffs, np.asarray(n0, float), *rotation_between(n0, n_c))

    def at(self, t: np.ndarray | float) -> TipReference:
        """Reference at time(s) t [s] (clamped to [t0, t_c])."""
        duration = self.t_c - self.t0
        s = (np.broadcast_to(t, self.t0.shape) - self.t0) / duration
        p, v, _ = polynomial_eval(self.coeffs, s, duration)
        step, dstep = smoothstep7(s)
        alpha = self.angle * step
        alpha_dot = self.angle * dstep / duration
        u_x_n0 = np.cross(self.axis, self.n0)
        n = self.n0 * np.cos(alpha)[:, None] + u_x_n0 * np.sin(alpha)[:, None]
        return TipReference(p, v, n, self.axis * alpha_dot[:, None])


class BallStopReference(NamedTuple):
    """Stage-2 reference of the ball for B candidates.

    Attributes:
        t_c: (B,) contact time [s]; slowdown: (B,) T_s [s];
        p_c, v_c, a_c: (B, 3) ball state at contact [m, m/s, m/s^2];
        n_c: (B, 3) planned contact normal.
    """

    t_c: np.ndarray
    slowdown: np.ndarray
    p_c: np.ndarray
    v_c: np.ndarray
    a_c: np.ndarray
    n_c: np.ndarray

    def at(self, t: np.ndarray | float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Ball reference position, velocity, acceleration at t [s]."""
        tau = np.maximum(np.broadcast_to(t, self.t_c.shape) - self.t_c, 0.0)
        disp, v, a = stop_profile(self.v_c, self.a_c, tau, self.slowdown)
        return self.p_c + disp, v, a


def contact_normal(v_c: np.ndarray, a_c: np.ndarray, slowdown: np.ndarray) -> np.ndarray:
    """Face normal at first contact: the direction the contact force takes first.

    Just after contact the needed force per unit mass is
    f(tau) = a_ref(tau) - g ~ (a_c - g) + j_0 tau with j_0 the stop profile's
    initial jerk, -(12 v_c + 6 T_s a_c) / T_s^2 (a_c = g without drag), so the
    normal is along ``-(2 v_c + T_s a_c)``: opposing the ball's velocity, tilted
    by gravity (for short slowdowns it tends to -v_c). Falls back to +z when
    that vector vanishes.
    """
    d = stop_initial_jerk(v_c, a_c, slowdown)
    norm = np.sqrt(np.einsum("...i,...i->...", d, d))[..., None]
    up = np.broadcast_to([0.0, 0.0, 1.0], d.shape)
    return np.where(norm > 1e-6, d / np.maximum(norm, 1e-300), up)


def slew_limit(n_prev: np.ndarray, n_target: np.ndarray, max_angle: float) -> np.ndarray:
    """Turn unit vectors ``n_prev`` toward ``n_target`` by at most ``max_angle`` [rad]."""
    cos = np.clip(np.sum(n_prev * n_target, axis=-1), -1.0, 1.0)
    angle = np.arccos(cos)
    over = angle > max_angle
    if not over.any():
        return n_target
    axis = normalize(n_target - cos[:, None] * n_prev)  # in-plane direction toward the target
    limited = n_prev * np.cos(max_angle) + axis * np.sin(max_angle)
    return np.where(over[:, None], limited, n_target)


def decelerate_reference(
    p_ball: np.ndarray,
    v_ball: np.ndarray,
    ball_ref: tuple[np.ndarray, np.ndarray, np.ndarray],
    n_c: np.ndarray,
    n_prev: np.ndarray,
    g_world: np.ndarray,
    standoff: float,
    dt: float,
    k_bp: float,
    k_bd: float,
    f_min: float,
    feedback_weight: float | np.ndarray = 1.0,
    max_normal_rate: float = np.inf,
) -> TipReference:
    """Stage-2 tip reference from the ball's state (see the module docstring).

    Args:
        p_ball, v_ball: (B, 3) measured ball state [m, m/s].
        ball_ref: (p_ref, v_ref, a_ref) from :class:`BallStopReference`.
        n_c: (B, 3) planned contact normal; n_prev: (B, 3) last normal command.
        g_world: (3,) gravity [m/s^2]; standoff: c [m]; dt: step [s].
        k_bp [1/s^2], k_bd [1/s]: ball feedback gains; f_min: [m/s^2].
        feedback_weight: (B,) or scalar in [0, 1] scaling the feedback (ramped
            in after contact, when the planned force is still small).
        max_normal_rate: the normal command turns at most this fast [rad/s].
    """
    p_ref, v_ref, a_ref = ball_ref
    w = np.reshape(feedback_weight, (-1, 1))
    a_cmd = a_ref + w * (k_bp * (p_ref - p_ball) + k_bd * (v_ref - v_ball))
    f = a_cmd - g_world
    f_norm = np.linalg.norm(f, axis=-1, keepdims=True)
    n_target = normalize(f + np.maximum(0.0, f_min - f_norm) * n_c)
    n_d = slew_limit(n_prev, n_target, max_normal_rate * dt)
    n_dot = (n_d - n_prev) / dt
    p_d = p_ball - standoff * n_d
    v_d = v_ball + a_cmd * dt - standoff * n_dot
    return TipReference(p_d, v_d, n_d, np.cross(n_d, n_dot))
