"""Cheap tests that prune candidates before the 1 ms rollouts decide.

* :class:`Prescreen` - analytic: a candidate's stage-1 reference mapped to joint
  speed and acceleration with the solver's pseudo-inverse at the start
  configuration (``panda`` profile: a candidate far past Franka's limits is not
  unrolled at all);
* :func:`screen_system` - the same closed loop unrolled at a coarse step (5 or
  10 ms), which gives a candidate's condition number and its peak joint speed
  and acceleration closely at a fraction of the ticks.

Both are tested against the 1 ms rollout (``tests/test_realtime.py``); the
real-time planner (:mod:`paddlecatch.planning.realtime`) verifies its choice
with the 1 ms rollout itself.
"""

from __future__ import annotations

import dataclasses

import numpy as np
from numba import njit, prange

from paddlecatch.control import kernels as K
from paddlecatch.control.references import InterceptSpline
from paddlecatch.identity_cache import by_identity
from paddlecatch.planning.candidates import (
    END_BASIS,
    END_POINT_WEIGHT,
    START_BASIS,
    ReferenceFamily,
)
from paddlecatch.planning.system import CatchSystem

SCREEN_DT = 0.005  # s: the screen's control step (5 ticks in one)
PARTIAL_SCREEN_DT = 0.01  # s: the partial match's screen (peaks within 1.5 % above, 10 % below)
SCREEN_LIMIT_SLACK = 1.03  # the screen aborts past this times the margin (its peaks: +1.5 % / -5 % of the 1 ms rollout's where the limits decide, tested)
# The partial match's screen aborts at the margin itself: over 200 random gentle lobs, none of
# the 200 candidates it put within its slack past the margin passed the 1 ms rollout.
PARTIAL_SCREEN_LIMIT_SLACK = 1.0
# ... and unrolls the first 0.2 s of the follow-through: over 120 random gentle lobs (16,719
# screened candidates at the levels 0.5, 0.4, 0.3) no pass or fail changes against the whole
# follow-through (10 do at 0.1 s); the 1 ms rollout that verifies the choice unrolls all of it.
PARTIAL_SCREEN_FOLLOW = 0.2  # s
SCREEN_SPEED_SLACK = 1.1  # the screen's joint speed bound, in the planner's
SCREEN_COLLISION_STEPS = 4  # the screen checks the body every this many of its steps
# (20 ms at 5 ms: 14 % less planning time than every other step, the same choices on 100
# throws of each family in both profiles; the exact rollout that verifies a choice checks every
# 4 ms)
SCREEN_HOLD_TIME = 0.0  # s the screen's stage 2 goes on past the slowdown (the exact
# rollout: planner.hold_time); the ball is at rest then, nothing turns and the arm settles
SCREEN_CLEARANCE_SLACK = 0.002  # m the screen's clearances may fall below the planner's (to 0)
# the face's turning in stage 2 (the contact-lag check) as the screen reads it, times this:
# the screen reads it low (the exact rollout's / the screen's: median 1.02, 1.09 at most, on
# the rows verified over 300 throws of the ideal arm), and a row it put within 2.5 % of the
# bound failed the exact check every time there (50 of 50)
SCREEN_TURNING_FACTOR = 1.025
SCREEN_TRACK_SLACK = 5.0  # the screen's tracking and contact tolerances, in the planner's


@by_identity
def screen_system(system: CatchSystem, dt: float = SCREEN_DT,
                  slack: float = SCREEN_LIMIT_SLACK) -> CatchSystem:
    """The closed loop the screen unrolls: the same controller at ``dt`` [s]
    (its error gains scaled by the 1 ms dt / dt so a step corrects the same share
    of the error), with tolerances that only reject gross failures, aborting a
    candidate past ``slack`` times the limit margin.

    Its contact configuration gives the condition number to 0.3 % (median; 2 %
    at worst) and its peak joint speed and acceleration to about 1 % of the 1 ms
    rollout's, at a fifth of the ticks; tracking errors are a few mm (against
    tenths), so the tracking and contact checks are left to the exact rollouts
    that verify the choice. Jerk at 5 ms is smoothed, so the screen
    underestimates it - it never rejects on jerk that the exact rollout allows.
    """
    scale = system.physics.dt / dt
    gains = system.controller.gains
    gains = dataclasses.replace(gains, k_position=gains.k_position * scale,
                                k_normal=gains.k_normal * scale)
    p = system.planner
    planner = dataclasses.replace(
        p, limit_margin=p.limit_margin * slack,
        max_track_error=p.max_track_error * SCREEN_TRACK_SLACK,
        max_normal_error=p.max_normal_error * SCREEN_TRACK_SLACK,
        contact_position_error=p.contact_position_error * SCREEN_TRACK_SLACK**2,
        contact_velocity_error=p.contact_velocity_error * SCREEN_TRACK_SLACK**2,
        contact_normal_error=p.contact_normal_error * SCREEN_TRACK_SLACK,
        min_disc_clearance=p.min_disc_clearance - 0.005,
        # a screen of stage 2 only rejects gross failures too: speed 10 % over, clearances
        # 2 mm under (it samples the same motion, coarser), and it leaves the
        # ball's stickiness to the exact rollout
        max_speed_ratio=p.max_speed_ratio * SCREEN_SPEED_SLACK,
        ball_clearance=max(0.0, p.ball_clearance - SCREEN_CLEARANCE_SLACK),
        self_clearance=max(0.0, p.self_clearance - SCREEN_CLEARANCE_SLACK),
        arm_clearance=max(0.0, p.arm_clearance - SCREEN_CLEARANCE_SLACK),
        min_robot_height=max(0.0, p.min_robot_height - SCREEN_CLEARANCE_SLACK),
        normal_speed_margin=1e9,
        max_compliance_slip=p.max_compliance_slip / SCREEN_TURNING_FACTOR,
        # and checks the body every SCREEN_COLLISION_STEPS coarse steps (the exact
        # rollout, every 4 ms)
        collision_dt=max(p.collision_dt, SCREEN_COLLISION_STEPS * dt),
        hold_time=min(p.hold_time, SCREEN_HOLD_TIME))
    screen = dataclasses.replace(
        system, physics=dataclasses.replace(system.physics, dt=dt), planner=planner,
        controller=dataclasses.replace(system.controller, gains=gains))
    # the same robot: share its kinematics and length scale (cached properties)
    screen.__dict__.update(kinematics=system.kinematics, length_scale=system.length_scale)
    return screen


PRESCREEN_SLACK = 1.25  # a candidate is unrolled unless its estimate is this far past the margin (measured: what fits is at most 1.17x at the levels that decide)
PRESCREEN_SAMPLES = 12  # samples of the stage-1 reference in the pruning test


def prescreen_map(system: CatchSystem, q0: np.ndarray) -> np.ndarray:
    """(7, 3) ``P = D (J_v D)^+`` at ``q0``: tip velocity to the solver's joint velocity."""
    J = system.arm_at(q0).J_world_tip[0]
    d = np.asarray(system.controller.gains.joint_scale, dtype=float)
    A = J[:3] * d  # full row rank away from singularities: A^+ = A^T (A A^T)^-1
    return d[:, None] * np.linalg.solve(A @ A.T, A).T


def _derivative_rows(n_coeffs: int) -> tuple[np.ndarray, np.ndarray]:
    """(S, K) rows that map polynomial coefficients c_k (of s^k) to the first and
    second derivatives in s at the ``PRESCREEN_SAMPLES`` samples of s in [0, 1]."""
    s = np.linspace(0.0, 1.0, PRESCREEN_SAMPLES)[:, None]
    k = np.arange(n_coeffs)[None, :]
    d1 = k * s ** np.maximum(k - 1, 0)
    d2 = k * (k - 1) * s ** np.maximum(k - 2, 0)
    return d1, d2


def prescreen_at(system: CatchSystem, q0: np.ndarray) -> Prescreen:
    """The :class:`Prescreen` of ``system`` at ``q0`` (kept: a plan from the start
    pose, the usual one, finds it made)."""
    return _prescreen_at(system, np.ascontiguousarray(q0, dtype=float).tobytes())


@by_identity
def _prescreen_at(system: CatchSystem, q0_bytes: bytes) -> Prescreen:
    return Prescreen(system, np.frombuffer(q0_bytes))


def prescreen(system: CatchSystem, q0: np.ndarray, spline: InterceptSpline) -> np.ndarray:
    """(B,) candidates worth unrolling under the limits: :meth:`Prescreen.keep`."""
    return Prescreen(system, q0).keep(spline)


@njit(cache=True, nogil=True, error_model="numpy", fastmath=True)
def _worst_ratio(start, slope_t, end, T, p_ball, n_c, n_start, standoff, match, out):
    """out[b] = max over the samples and joints of |start(T) + match slope + p_tip end| of
    candidate b, the first half of the columns (speeds) / T and the second
    (accelerations) / T^2, with start(T) = start[0] + T start[1] + T^2 start[2] and
    p_tip the tip intercept point at ``match``: :meth:`ReferenceFamily.end` (the
    blended normal; at full match the contact normal itself) computed in place.
    Column by column over all candidates (``slope_t`` is (columns, B)), a loop the
    compiler vectorises."""
    B = len(T)
    px, py, pz = np.empty(B), np.empty(B), np.empty(B)
    speed, accel = np.zeros(B), np.zeros(B)
    for b in range(B):
        if match >= 1.0:
            m0, m1, m2 = n_c[b, 0], n_c[b, 1], n_c[b, 2]
        else:
            m0 = match * n_c[b, 0] + (1.0 - match) * n_start[b, 0]
            m1 = match * n_c[b, 1] + (1.0 - match) * n_start[b, 1]
            m2 = match * n_c[b, 2] + (1.0 - match) * n_start[b, 2]
            norm = np.sqrt(m0 * m0 + m1 * m1 + m2 * m2)
            inv = 1.0 / norm if norm > 0.0 else 0.0
            m0, m1, m2 = m0 * inv, m1 * inv, m2 * inv
        px[b] = p_ball[b, 0] - standoff * m0
        py[b] = p_ball[b, 1] - standoff * m1
        pz[b] = p_ball[b, 2] - standoff * m2
    half = slope_t.shape[0] // 2
    for c in range(2 * half):
        s0, s1, s2 = start[0, c], start[1, c], start[2, c]
        e0, e1, e2 = end[0, c], end[1, c], end[2, c]
        peak = speed if c < half else accel
        for b in range(B):
            Tb = T[b]
            v = (s0 + Tb * (s1 + Tb * s2) + match * slope_t[c, b]
                 + px[b] * e0 + py[b] * e1 + pz[b] * e2)
            peak[b] = max(peak[b], abs(v))
    for b in range(B):
        out[b] = max(speed[b] / T[b], accel[b] / (T[b] * T[b]))


class FamilyEstimate:
    """The prescreen's estimate for every reference of a :class:`ReferenceFamily`:
    :meth:`Prescreen.ratios` of its spline at any match. The coefficients are
    linear in the match, the end point and the boundary values
    (:meth:`ReferenceFamily.linear_parts`), so the products with the prescreen's
    maps are done once per plan (and once per start pose for the unit parts). A
    candidate is kept where ``ratio <= bound``."""

    def __init__(self, prescreen: Prescreen, family: ReferenceFamily):
        X, U = family.linear_parts()
        start = np.einsum("dx,dxc->dc", X, prescreen.start_maps)  # start(T): sum_d T^d start[d]
        slope_t = prescreen.end_maps.T @ U.reshape(len(U), -1).T  # (columns, B)
        T = np.ascontiguousarray(family.cands.t_c - family.t_start)
        cands = family.cands
        self._set(prescreen.bound, (start, slope_t, prescreen.point_maps, T),
                  (cands.p_ball, cands.n_c, np.ascontiguousarray(family.n_start), family.standoff))

    def _set(self, bound: float, args: tuple, ends: tuple) -> None:
        self.bound, self._args, self._ends = bound, args, ends
        self._memo: dict[float, np.ndarray] = {}

    def subset(self, rows: np.ndarray) -> FamilyEstimate:
        """The estimate of the candidates ``rows`` only (its ``ratio`` has one entry per row)."""
        start, slope_t, point, T = self._args
        p_ball, n_c, n_start, standoff = self._ends
        out = FamilyEstimate.__new__(FamilyEstimate)
        out._set(self.bound, (start, np.ascontiguousarray(slope_t[:, rows]), point, T[rows]),
                 (p_ball[rows], n_c[rows], n_start[rows], standoff))
        return out

    def ratio(self, match: float) -> np.ndarray:
        """(B,) the estimated worst ratio of every candidate at ``match`` (memoised)."""
        if match not in self._memo:
            out = np.empty(len(self._args[3]))
            _worst_ratio(*self._args, *self._ends, float(match), out)
            self._memo[match] = out
        return self._memo[match]


class Prescreen:
    """A cheap pruning test: the candidates worth unrolling under the limits.

    The stage-1 reference's tip velocity and acceleration, sampled at
    ``PRESCREEN_SAMPLES`` times, are mapped to joint space with the solver's
    weighted pseudo-inverse at the start configuration (:func:`prescreen_map`) -
    the turn of the normal left out, so this underestimates. A candidate is
    pruned when the estimated peak joint speed or acceleration exceeds
    ``PRESCREEN_SLACK`` times the acceptance bound (``limit_margin`` of Franka's
    limits); the slack covers the Jacobian's change on the way
    (``tests/test_realtime.py`` checks that no candidate within the limits is
    pruned, and the planner's agreement with the exhaustive search).
    """

    def __init__(self, system: CatchSystem, q0: np.ndarray):
        lim = system.profile.limits
        self.bound = PRESCREEN_SLACK * system.planner.limit_margin
        P = prescreen_map(system, q0)
        # (3K, 2 x S x 7) maps from a spline's coefficients (in s) to the joint velocity
        # (first half of the columns) and acceleration (second half) at the samples,
        # over the limits (then / T, T^2 to seconds)
        K = 8  # the septic
        D1, D2 = _derivative_rows(K)
        self.maps = np.concatenate(
            [np.einsum("sk,xj->kxsj", D, P.T / limit).reshape(3 * K, -1)
             for D, limit in ((D1, lim.dq_max), (D2, lim.ddq_max))], axis=1)

        # the same for the unit parts of ReferenceFamily.linear_parts, and the end point's
        self.start_maps = START_BASIS.reshape(3, 3, -1) @ self.maps
        self.end_maps = END_BASIS.reshape(9, -1) @ self.maps
        point = np.zeros((3, 3 * K))  # p_tip (3,) -> its part of the flat coefficients
        for x in range(3):
            point[x, x::3] = END_POINT_WEIGHT
        self.point_maps = point @ self.maps

    def ratios(self, spline: InterceptSpline) -> np.ndarray:
        """(2, B) estimated peak joint speed and acceleration of each candidate's
        stage 1 over Franka's limits."""
        c = spline.coeffs  # (B, K, 3)
        T = spline.t_c - spline.t0
        est = np.abs(c.reshape(len(c), -1) @ self.maps)
        half = est.shape[1] // 2
        return np.stack([np.max(est[:, :half], axis=1) / T, np.max(est[:, half:], axis=1) / T**2])

    def family(self, family: ReferenceFamily) -> FamilyEstimate:
        """The estimate for every match of ``family``'s references."""
        return FamilyEstimate(self, family)

    def keep(self, spline: InterceptSpline) -> np.ndarray:
        """(B,) the candidates whose estimates are within ``PRESCREEN_SLACK`` of the bound."""
        return np.max(self.ratios(spline), axis=0) <= self.bound


LAG_SCREEN_DT = 0.004  # s: the step of the contact-lag estimate (its sum within ~5 % of 1 ms)
LAG_SCREEN_SLACK = 1.3  # a candidate is unrolled unless its estimate is this far past the bound


@njit(cache=True, nogil=True, parallel=True, error_model="numpy", fastmath=True)
def _turning(t_c, slowdown, p_c, v_c, a_c, n_c, g_world, standoff, dt, f_min, max_rate, out):
    """out (B,): the stage-2 sum |a_ref| * angle of the commanded normal, for a ball
    on its planned stopping path (the feedback is then zero: the normal follows the
    needed force, turning at most ``max_rate``), at step ``dt`` [s]."""
    for b in prange(len(t_c)):
        p_ref, v_ref, a_ref = np.empty(3), np.empty(3), np.empty(3)
        p_d, v_d, n_d, w_d = np.empty(3), np.empty(3), np.empty(3), np.empty(3)
        n_prev = n_c[b].copy()
        total = 0.0
        steps = int(np.ceil(slowdown[b] / dt))
        for k in range(1, steps + 1):
            t = t_c[b] + k * dt
            K.stop_into(t, t_c[b], slowdown[b], p_c[b], v_c[b], a_c[b], p_ref, v_ref, a_ref)
            K.decelerate_into(p_ref, v_ref, p_ref, v_ref, a_ref, n_c[b], n_prev, g_world,
                              standoff, dt, 0.0, 0.0, f_min, 0.0, max_rate, p_d, v_d, n_d, w_d)
            cos = n_d[0] * n_prev[0] + n_d[1] * n_prev[1] + n_d[2] * n_prev[2]
            total += np.sqrt(a_ref[0] ** 2 + a_ref[1] ** 2 + a_ref[2] ** 2) * np.arccos(
                min(max(cos, -1.0), 1.0))
            n_prev[:] = n_d
        out[b] = total


def lag_estimate(system: CatchSystem, ball_ref) -> np.ndarray:
    """(B,) the contact-lag slip [m/s] each candidate's stage 2 is expected to leave:
    ``planner.contact_lag`` times its turning deceleration, estimated from the
    stopping reference alone (``ball_ref``: a
    :class:`paddlecatch.control.references.BallStopReference` batch), without
    unrolling the arm. Within ~10 % of the rollouts' ``turning_deceleration``
    (``tests/test_realtime.py``)."""
    ctrl = system.controller
    out = np.empty(len(ball_ref.t_c))
    _turning(*(np.ascontiguousarray(x, dtype=float) for x in (
        ball_ref.t_c, ball_ref.slowdown, ball_ref.p_c, ball_ref.v_c, ball_ref.a_c, ball_ref.n_c)),
        np.ascontiguousarray(system.physics.g_world), system.standoff, LAG_SCREEN_DT,
        ctrl.force_floor, ctrl.max_normal_rate, out)
    return system.planner.contact_lag * out
