"""Stage 0 in real time: the exhaustive search's choice, in milliseconds.

:func:`paddlecatch.planning.intercept.plan_intercept` unrolls every 1 ms
candidate whole. This planner gets (almost always) the same answer with far
fewer ticks:

1. the compiled ball path and the same candidates and references;
2. **coarse**: stage 1 only (the intercept's checks and its condition number
   need nothing later) for every 6th candidate, in parallel;
3. **fine**: stage 1 for every candidate within 5 of the 3 best coarse ones
   (the condition number varies smoothly along the path; more levels cost more
   in thread launches than they save in ticks);
4. **lazy stage 2**: whole rollouts of the evaluated candidates in order of
   condition number, two at a time, until one passes every check - exact, since
   the condition number depends on stage 1 alone;
5. if nothing evaluated passes, every remaining candidate is tried the same way,
   so ``unreachable`` is never a shortcut's artefact;
6. ``panda`` profile, when no candidate can match the ball's velocity within
   Franka's limits: the **best partial match** - the paddle meets the ball with
   a fraction ``match`` of its velocity, for the largest fraction in
   :data:`MATCH_LEVELS` for which some candidate's whole motion - stage 1 and
   the paddle's follow-through after contact - stays within the limits, and among
   those the candidate that leaves the least relative speed (then the lowest
   condition number). The ball will bounce; the catcher replans from the
   ball's new state (:mod:`paddlecatch.control.catcher`).

A replan starts from a moving arm (``dq_now``, ``ddq_now``): stage 1 then
starts at once from the tip's current velocity and acceleration, with the
current face, and the rollouts continue the joint-limit filter from that state.

The agreement with the exhaustive search is a unit test
(``tests/test_realtime.py``); the timing is a benchmark (``benchmarks/run.py``).
"""

from __future__ import annotations

import dataclasses
import time

import numpy as np
from numba import njit

from paddlecatch.ball.kernels import predict_flight_fast
from paddlecatch.ball.state import BallState
from paddlecatch.control import kernels as K
from paddlecatch.control.references import BallStopReference, InterceptSpline
from paddlecatch.control.solve import SolverGains
from paddlecatch.planning.candidates import ReferenceFamily, make_candidates, references
from paddlecatch.planning.config import PlannerConfig
from paddlecatch.planning.fast_rollout import fast_rollout
from paddlecatch.planning.intercept import PlanResult, _reason, accept, limit_ratios, make_plan
from paddlecatch.planning.system import CatchSystem
from paddlecatch.robot.kinematics import condition_numbers
from paddlecatch.robot.limits import FRANKA_CARTESIAN_LIMITS, JOINT_NAMES
from paddlecatch.robot.model import TipPose
from paddlecatch.robot.profiles import get_profile

LAZY_BATCH = 2  # whole rollouts per round of the lazy stage 2 (one per core)
MATCH_LEVELS = (0.9, 0.8, 0.7, 0.6, 0.5, 0.4, 0.3, 0.2, 0.1, 0.0)  # partial matches, best first
REPLAN_MIN_LEAD = 0.02  # s: earliest intercept after a replan


def _subset(spline: InterceptSpline, ball_ref: BallStopReference, rows: np.ndarray):
    return InterceptSpline(*(x[rows] for x in spline)), BallStopReference(*(x[rows] for x in ball_ref))


class _Problem:
    """What every search of one plan shares: the arm's state, the candidates, their
    reference family, the screen's closed loop and the pruning test's map."""

    def __init__(self, system, q0, t0, cands, family, dq0, ddq0):
        self.system, self.q0, self.t0, self.cands, self.family = system, q0, t0, cands, family
        self.dq0, self.ddq0 = dq0, ddq0
        self.screen = screen_system(system)
        self.screen_partial = screen_system(system, PARTIAL_SCREEN_DT)
        self.prescreen = Prescreen(system, q0) if system.profile.enforce_limits else None
        # the prescreen's estimate at any match, its products done once for the plan
        self.ratio = None if self.prescreen is None else self.prescreen.family(family)


class _Search:
    """Rollouts of one planning problem at one match level."""

    def __init__(self, problem: _Problem, match: float = 1.0, follow_through: bool = False,
                 keep: np.ndarray | None = None):
        """``follow_through``: a partial match - evaluate stage 1 together with the
        paddle's follow-through (stage 2 of the scaled reference, which the
        catcher follows until the ball settles or a replan takes over), without
        the stage-2 check that the ball stays on the paddle. ``keep``: the
        prescreen's mask when it is already known."""
        self.follow_through, self.match = follow_through, match
        self.system, self.q0, self.t0 = problem.system, problem.q0, problem.t0
        self.cands, self.dq0, self.ddq0 = problem.cands, problem.dq0, problem.ddq0
        # a partial match ranks by relative speed (exact), the screen only decides the limits
        self.screen = problem.screen_partial if follow_through else problem.screen
        self.kappa = np.full(len(self.cands), np.nan)  # screened condition number; nan: not yet
        self.edge = np.zeros(len(self.cands), dtype=bool)  # screened within the limits' slack only
        self.peak = np.full(len(self.cands), np.nan)  # screened peak speed / acceleration ratio
        self.over = np.zeros(len(self.cands), dtype=bool)  # the screen stopped it at the limits
        self.tried = np.zeros(len(self.cands), dtype=bool)  # verified by a whole 1 ms rollout
        if problem.prescreen is not None:  # candidates no motion within the limits can reach
            keep = problem.ratio(match) <= problem.prescreen.bound if keep is None else keep
            self.kappa[~keep] = np.inf
        self._family = problem.family
        self._references = None

    @property
    def spline(self) -> InterceptSpline:
        """The candidates' stage-1 splines at this match (built when first needed:
        a level the prescreen empties needs none)."""
        if self._references is None:
            self._references = self._family.at(self.match)
        return self._references[0]

    @property
    def ball_ref(self) -> BallStopReference:
        self.spline  # noqa: B018 (builds both)
        return self._references[1]

    def rollout(self, rows, stage1_only, system=None):
        system = self.system if system is None else system
        result = fast_rollout(system, self.q0, self.t0, self.cands.face, self.spline,
                              self.ball_ref, stage1_only=stage1_only, dq0=self.dq0,
                              ddq0=self.ddq0, follow_through=self.follow_through, rows=rows)
        ok = np.ones(len(rows), dtype=bool)
        checks = accept(system, result, stage1_only=stage1_only)
        if self.follow_through:
            checks.pop("keeps_ball_on_paddle", None)
        for mask in checks.values():
            ok &= mask
        return result, ok

    def evaluate(self, rows: np.ndarray) -> None:
        """Screened stage-1 condition numbers of ``rows`` (inf where the screen rejects)."""
        rows = rows[np.isnan(self.kappa[rows])]
        if not len(rows):
            return
        # a partial match screens its follow-through too (its limits bind as often)
        result, ok = self.rollout(rows, stage1_only=not self.follow_through, system=self.screen)
        kappa = np.full(len(rows), np.inf)
        if ok.any():
            kappa[ok] = condition_numbers(result.J_task_contact[ok], self.system.length_scale)
        self.kappa[rows] = kappa
        if self.system.profile.enforce_limits:
            peak = np.max(limit_ratios(self.system, result)[:, :2], axis=1)
            self.peak[rows] = peak
            self.over[rows] = ~np.isfinite(result.contact_position_error)  # stopped early
            # past the limit margin itself (within the screen's slack): verified last
            self.edge[rows] = peak > self.system.planner.limit_margin

    def coarse_to_fine(self, strides, keep, score) -> None:
        n = len(self.cands)
        self.evaluate(np.unique(np.r_[np.arange(0, n, strides[0]), n - 1]))
        for level, stride in enumerate(strides[1:]):
            finite = np.flatnonzero(np.isfinite(self.kappa))
            if not len(finite):
                break
            best = finite[np.lexsort((self.kappa[finite], score[finite]))[:keep[min(level, len(keep) - 1)]]]
            radius = strides[level] - stride
            offsets = np.arange(-radius, radius + 1, stride)
            self.evaluate(np.unique(np.clip(best[:, None] + offsets[None, :], 0, n - 1)))

    def lazy_stage2(self, score: np.ndarray | None = None):
        """Whole 1 ms rollouts of the screened candidates not verified yet, in order
        of (``score``, then) screened condition number - those the screen puts
        past the limit margin (only within its slack) last - until one passes
        every check. Returns the plan (or None) and the number of rollouts."""
        order = np.flatnonzero(np.isfinite(self.kappa) & ~self.tried)
        keys = (self.kappa[order],) + (() if score is None else (score[order],))
        order = order[np.lexsort(keys + (self.edge[order],))]
        tried = 0
        for start in range(0, len(order), LAZY_BATCH):
            rows = order[start:start + LAZY_BATCH]
            result, ok = self.rollout(rows, stage1_only=False)
            self.tried[rows] = True
            tried += len(rows)
            if ok.any():
                i = int(np.flatnonzero(ok)[0])
                best = int(rows[i])
                exact = float(condition_numbers(result.J_task_contact[i:i + 1],
                                                self.system.length_scale)[0])
                return make_plan(self.cands, self.spline, self.ball_ref, best, exact,
                                 result.q_contact[i], match=self.match), tried
        return None, tried


SCREEN_DT = 0.005  # s: the screen's control step (5 ticks in one)
PARTIAL_SCREEN_DT = 0.01  # s: the partial match's screen (peaks within 1.5 % above, 10 % below)
SCREEN_LIMIT_SLACK = 1.03  # screened peak joint speed and acceleration: within 1.2 % of the 1 ms rollout's (measured)
SCREEN_TRACK_SLACK = 5.0  # the screen's tracking and contact tolerances, in the planner's


_SCREENS: dict[tuple[int, float], tuple] = {}  # (id(system), dt) -> (system, its screen)


def screen_system(system: CatchSystem, dt: float = SCREEN_DT) -> CatchSystem:
    """The closed loop the screen unrolls: the same controller at ``dt`` [s]
    (its error gains scaled by the 1 ms dt / dt so a step corrects the same share
    of the error), with tolerances that only reject gross failures.

    Its contact configuration gives the condition number to 0.3 % (median; 2 %
    at worst) and its peak joint speed and acceleration to about 1 % of the 1 ms
    rollout's, at a fifth of the ticks; tracking errors are a few mm (against
    tenths), so the tracking and contact checks are left to the exact rollouts
    that verify the choice. Jerk at 5 ms is smoothed, so the screen
    underestimates it - it never rejects on jerk that the exact rollout allows.
    """
    entry = _SCREENS.get((id(system), dt))
    if entry is not None and entry[0] is system:
        return entry[1]
    if len(_SCREENS) > 64:
        _SCREENS.clear()
    scale = system.physics.dt / dt
    gains = system.controller.gains
    gains = dataclasses.replace(gains, k_position=gains.k_position * scale,
                                k_normal=gains.k_normal * scale)
    p = system.planner
    planner = dataclasses.replace(
        p, limit_margin=p.limit_margin * SCREEN_LIMIT_SLACK,
        max_track_error=p.max_track_error * SCREEN_TRACK_SLACK,
        max_normal_error=p.max_normal_error * SCREEN_TRACK_SLACK,
        contact_position_error=p.contact_position_error * SCREEN_TRACK_SLACK**2,
        contact_velocity_error=p.contact_velocity_error * SCREEN_TRACK_SLACK**2,
        contact_normal_error=p.contact_normal_error * SCREEN_TRACK_SLACK,
        min_disc_clearance=p.min_disc_clearance - 0.005)
    screen = dataclasses.replace(
        system, physics=dataclasses.replace(system.physics, dt=dt), planner=planner,
        controller=dataclasses.replace(system.controller, gains=gains))
    # the same robot: share its kinematics and length scale (cached properties)
    screen.__dict__.update(kinematics=system.kinematics, length_scale=system.length_scale)
    _SCREENS[(id(system), dt)] = (system, screen)
    return screen


PRESCREEN_SLACK = 1.25  # a candidate is unrolled unless its estimate is this far past the margin (measured: what fits is at most 1.17x at the levels that decide)
PRESCREEN_SAMPLES = 12  # samples of the stage-1 reference in the pruning test


def _tip_pose(system: CatchSystem, q: np.ndarray) -> TipPose:
    """The front face's pose at ``q`` from the compiled kinematics (as ``robot.tip_pose``)."""
    kin = system.kinematics
    p, R, J = np.empty(3), np.empty((3, 3)), np.empty((6, 7))
    K.fk_into(np.asarray(q, float), kin.R_parent_joint, kin.p_parent_joint, kin.R_link7_tip,
              kin.p_link7_tip, 1.0, K.new_work(), p, R, J)
    return TipPose(p, R)


def prescreen_map(system: CatchSystem, q0: np.ndarray) -> np.ndarray:
    """(7, 3) ``P = D (J_v D)^+`` at ``q0``: tip velocity to the solver's joint velocity."""
    kin = system.kinematics
    p, R, J = np.empty(3), np.empty((3, 3)), np.empty((6, 7))
    K.fk_into(np.asarray(q0, float), kin.R_parent_joint, kin.p_parent_joint, kin.R_link7_tip,
              kin.p_link7_tip, 1.0, K.new_work(), p, R, J)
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


def prescreen(system: CatchSystem, q0: np.ndarray, spline: InterceptSpline) -> np.ndarray:
    """(B,) candidates worth unrolling under the limits: :meth:`Prescreen.keep`."""
    return Prescreen(system, q0).keep(spline)


def prescreen_ratios(system: CatchSystem, q0: np.ndarray, spline: InterceptSpline) -> np.ndarray:
    """(2, B) estimated peak joint speed and acceleration over the limits: :meth:`Prescreen.ratios`."""
    return Prescreen(system, q0).ratios(spline)


@njit(cache=True, nogil=True, error_model="numpy", fastmath=True)
def _worst_ratio(base1, slope1, end1, scale1, base2, slope2, end2, scale2, p_tip, match, out):
    """out[b] = max over the samples and joints of |base + match slope + p_tip end| / scale,
    for both kinds (speed, acceleration): :meth:`Prescreen.family` without temporaries."""
    for b in range(base1.shape[0]):
        p0, p1, p2 = p_tip[b, 0], p_tip[b, 1], p_tip[b, 2]
        worst = 0.0
        for base, slope, end, scale in ((base1, slope1, end1, scale1),
                                        (base2, slope2, end2, scale2)):
            m = 0.0
            for c in range(base.shape[1]):
                v = base[b, c] + match * slope[b, c] + p0 * end[0, c] + p1 * end[1, c] + p2 * end[2, c]
                m = max(m, abs(v))
            worst = max(worst, m / scale[b])
        out[b] = worst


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
        # (K*3, S*7) maps from a spline's coefficients (in s) to the joint velocity and
        # acceleration at the samples, over the limits (then / T, T^2 to seconds)
        K = 8  # the septic
        D1, D2 = _derivative_rows(K)
        self._M1 = np.einsum("sk,xj->kxsj", D1, P.T / lim.dq_max).reshape(3 * K, -1)
        self._M2 = np.einsum("sk,xj->kxsj", D2, P.T / lim.ddq_max).reshape(3 * K, -1)

    def ratios(self, spline: InterceptSpline) -> np.ndarray:
        """(2, B) estimated peak joint speed and acceleration of each candidate's
        stage 1 over Franka's limits."""
        c = spline.coeffs  # (B, K, 3)
        T = spline.t_c - spline.t0
        flat = c.reshape(len(c), -1)
        return np.stack([np.max(np.abs(flat @ self._M1), axis=1) / T,
                         np.max(np.abs(flat @ self._M2), axis=1) / T**2])

    def family(self, family: ReferenceFamily, rows: np.ndarray | None = None):
        """``ratio(match)``: the worst of :meth:`ratios` for the family's spline at any
        match (of the candidates ``rows``, default all), with the products done once
        (the coefficients are linear in the match and the end point;
        :class:`paddlecatch.planning.candidates.ReferenceFamily`). A candidate is
        kept where ``ratio <= bound``."""
        rows = slice(None) if rows is None else rows
        start, motion, weight = family.coefficient_parts()
        start, motion = start[rows], motion[rows]
        B, K, _ = start.shape
        T = (family.cands.t_c - family.t_start)[rows]
        w_flat = np.zeros((3, 3 * K))  # p_tip (B, 3) -> its part of the flat coefficients
        for x in range(3):
            w_flat[x, x::3] = weight
        parts = [(start.reshape(B, -1) @ M, motion.reshape(B, -1) @ M, w_flat @ M, T**power)
                 for M, power in ((self._M1, 1), (self._M2, 2))]

        (b1, s1, e1, t1), (b2, s2, e2, t2) = parts
        memo: dict[float, np.ndarray] = {}

        def ratio(match: float) -> np.ndarray:
            if match not in memo:
                p_tip = np.ascontiguousarray(family.end(match)[1][rows])
                out = np.empty(B)
                _worst_ratio(b1, s1, e1, t1, b2, s2, e2, t2, p_tip, float(match), out)
                memo[match] = out
            return memo[match]

        return ratio

    def keep(self, spline: InterceptSpline) -> np.ndarray:
        """(B,) the candidates whose estimates are within ``PRESCREEN_SLACK`` of the bound."""
        return np.max(self.ratios(spline), axis=0) <= self.bound


def tip_motion(system: CatchSystem, q: np.ndarray, dq: np.ndarray, ddq: np.ndarray):
    """Tip velocity [m/s] and acceleration [m/s^2] (3,) of the arm moving at (q, dq, ddq):
    v = J dq, a = J ddq + (dJ/dt) dq, the last term by a forward difference of J along dq."""
    kin = system.kinematics
    h = 1e-6
    _, _, J = kin.forward(np.stack([q, q + h * dq]))
    Jv, Jv_next = J[0, :3], J[1, :3]
    return Jv @ dq, Jv @ ddq + (Jv_next - Jv) @ dq / h


def default_strides(n: int) -> tuple[int, ...]:
    """Search levels for ``n`` candidates: every 6th then every one for up to 160
    candidates (a throw that crosses the workspace in a fraction of a second);
    every 12th, 3rd, then every one for a slow ball that stays in it longer."""
    return (6, 1) if n <= 160 else (12, 3, 1)


def plan_realtime(
    system: CatchSystem, ball: BallState, t_now: float = 0.0, q_now: np.ndarray | None = None,
    strides: tuple[int, ...] | None = None, keep: tuple[int, ...] = (3,),
    dq_now: np.ndarray | None = None, ddq_now: np.ndarray | None = None, face: int | None = None,
) -> PlanResult:
    """Plan an intercept for ``ball`` at ``t_now`` [s] with the arm at ``q_now``.

    Args:
        strides: candidate spacing of each search level (the first is the
            coarse pass, the last must be 1); default :func:`default_strides`.
        keep: how many of the best candidates of each level seed the next,
            whose window spans +- (previous stride - current stride).
        dq_now, ddq_now: (7,) joint velocity [rad/s] and acceleration
            [rad/s^2] of a moving arm (a replan; default at rest).
        face: keep this face (+1 / -1) - a replan keeps the face it holds.
    """
    tic = time.perf_counter()
    q0 = system.q_start if q_now is None else np.asarray(q_now, float)
    moving = dq_now is not None
    path = predict_flight_fast(ball, system.planner.horizon, system.physics)
    tip0 = _tip_pose(system, q0)
    cset = make_candidates(system, path, t_now, t_now, n0=tip0.n_world, face=face,
                           min_lead_time=REPLAN_MIN_LEAD if moving else None)
    cands = cset.candidates
    n = len(cands)
    strides = default_strides(n) if strides is None else strides
    counts = {"on_path": cset.n_on_path, "in_workspace": cset.n_in_workspace,
              "stop_path_rejected": cset.n_stop_path_rejected, "candidates": n}
    plan = None
    v0_tip = a0_tip = None
    dq0 = ddq0 = None
    if moving:
        dq0 = np.asarray(dq_now, float)
        ddq0 = np.zeros(7) if ddq_now is None else np.asarray(ddq_now, float)
        v0_tip, a0_tip = tip_motion(system, q0, dq0, ddq0)
    if n:
        family = ReferenceFamily(system, cands, t_now, tip0.p_world_tip, tip0.n_world,
                                 v0_tip=v0_tip, a0_tip=a0_tip)
        problem = _Problem(system, q0, t_now, cands, family, dq0, ddq0)
        search = _Search(problem)
        search.coarse_to_fine(strides, keep, np.zeros(n))
        counts["prescreened"] = int(np.sum(np.isinf(search.kappa)))
        plan, tried = search.lazy_stage2()
        if plan is None and np.isnan(search.kappa).any():  # never call unreachable on a shortcut
            search.evaluate(np.flatnonzero(np.isnan(search.kappa)))
            plan, more = search.lazy_stage2()
            tried += more
        counts["stage1_rollouts"] = int(np.sum(~np.isnan(search.kappa)))
        counts["stage1_passed"] = int(np.sum(np.isfinite(search.kappa)))
        counts["whole_rollouts"] = tried
        if plan is None and system.profile.enforce_limits:
            plan = _partial_match(problem, strides, keep, counts)
    reason, infeasible = _why(plan, counts), False
    if plan is None and n and system.profile.enforce_limits and not moving:
        binding = binding_limit(system, ball, t_now, q0, search)
        if binding:
            binding += (f"; within the limits no intercept leaves less than "
                        f"{system.planner.max_partial_mismatch} m/s of relative speed at contact "
                        f"(what a bounce can leave for a second catch)")
            reason, infeasible = binding, True
    return PlanResult(plan, reason, counts, 1e3 * (time.perf_counter() - tic), path, infeasible)


PREDICT_EVERY = 4  # candidates sampled for the partial match's first guess of its level
CLIMB_SLACK = 1.15  # a climb screens what its corrected estimate puts within this of the margin


def _partial_match(problem: _Problem, strides, keep, counts):
    """The best partial match within the limits (see the module docstring), or None.

    Only candidates that leave at most ``planner.max_partial_mismatch`` of
    relative speed are considered.

    The answer is the highest level of :data:`MATCH_LEVELS` with a candidate
    that fits, and fitting gets easier as the match drops. The search starts at
    a guess - the highest level at which some candidate's estimate
    (:class:`Prescreen`, on every ``PREDICT_EVERY``-th candidate) is within the
    margin itself - and climbs while the next level up has a plan, or descends
    until one has: typically one level that fits and the one above that does
    not. A level that no candidate survives the prescreen and the catch-again
    cap at costs no rollout.
    """
    speed = np.linalg.norm(problem.cands.v_ball, axis=1)
    cap = problem.system.planner.max_partial_mismatch
    margin = problem.system.planner.limit_margin
    ratio = problem.ratio
    bound = problem.prescreen.bound
    n = len(speed)

    def kept(match: float) -> np.ndarray:
        # what would leave more relative speed than can be caught again is no option
        ok = (1.0 - match) * speed <= cap
        if ok.any():
            ok &= ratio(match) <= bound
        return ok

    def search_level(i: int, below: _Search | None = None):
        """The plan at level ``i`` (or None) and its search. ``below``: the search of
        the level under it, which had a plan - a climb: what the screen stopped at
        the limits there cannot fit here (more velocity to match asks more of every
        joint), and the rest is screened only if its estimate, corrected by the
        screen's own ratio to the estimate below (interpolated along the path),
        is within ``CLIMB_SLACK`` of the margin."""
        match = MATCH_LEVELS[i]
        mask = kept(match)
        if below is not None and mask.any():
            mask &= ~below.over
            done = np.flatnonzero(np.isfinite(below.peak) & ~below.over)
            if len(done) >= 2:
                factor = np.interp(np.arange(n), done, below.peak[done] / ratio(below.match)[done])
                mask &= factor * ratio(match) <= CLIMB_SLACK * margin
        if not mask.any():
            return None, None
        search = _Search(problem, match, follow_through=True, keep=mask)
        search.coarse_to_fine(strides, keep, speed)  # stage 1 alone
        counts[f"partial_{search.match:.1f}_passed"] = int(np.sum(np.isfinite(search.kappa)))
        # then stage 1 with the follow-through, least relative speed first
        plan, tried = search.lazy_stage2(score=speed)
        if plan is None and np.isnan(search.kappa).any():  # no level dismissed on a shortcut
            search.evaluate(np.flatnonzero(np.isnan(search.kappa)))
            plan, _ = search.lazy_stage2(score=speed)
        return plan, search

    sample = np.arange(0, n, PREDICT_EVERY)
    sample_ratio = problem.prescreen.family(problem.family, sample)
    guess = len(MATCH_LEVELS) - 1
    for i, match in enumerate(MATCH_LEVELS):  # best first
        capped = (1.0 - match) * speed[sample] <= cap
        if capped.any() and np.min(sample_ratio(match)[capped]) <= margin:
            guess = i
            break
    plan, search = search_level(guess)
    if plan is not None:  # climb while the level above has a plan too
        for i in range(guess - 1, -1, -1):
            better, above = search_level(i, below=search)
            if better is None:
                break
            plan, search = better, above
        return plan
    for i in range(guess + 1, len(MATCH_LEVELS)):  # descend until a level has one
        plan, _ = search_level(i)
        if plan is not None:
            return plan
    return None


def exhaustive_partial_match(system: CatchSystem, ball: BallState, t_now: float = 0.0,
                             q_now: np.ndarray | None = None):
    """The reference for :func:`_partial_match`: every candidate at every level of
    :data:`MATCH_LEVELS` unrolled whole (stage 1 and follow-through), no pruning;
    the best level with a candidate that passes and leaves at most
    ``max_partial_mismatch``, then the least relative speed, then the lowest
    condition number. The arm starts at rest. (Seconds, not
    milliseconds: for tests.)"""
    q0 = system.q_start if q_now is None else np.asarray(q_now, float)
    path = predict_flight_fast(ball, system.planner.horizon, system.physics)
    tip0 = system.robot.tip_pose(q0)
    cands = make_candidates(system, path, t_now, t_now, n0=tip0.n_world).candidates
    if not len(cands):
        return None
    speed = np.linalg.norm(cands.v_ball, axis=1)
    for match in MATCH_LEVELS:
        spline, ball_ref = references(system, cands, t_now, tip0.p_world_tip, tip0.n_world,
                                      match=match)
        result = fast_rollout(system, q0, t_now, cands.face, spline, ball_ref, follow_through=True)
        checks = accept(system, result)
        checks.pop("keeps_ball_on_paddle")
        ok = np.logical_and.reduce(list(checks.values()))
        ok &= (1.0 - match) * speed <= system.planner.max_partial_mismatch
        if ok.any():
            rows = np.flatnonzero(ok)
            kappa = condition_numbers(result.J_task_contact[rows], system.length_scale)
            i = int(np.lexsort((kappa, speed[rows]))[0])
            best = int(rows[i])
            return make_plan(cands, spline, ball_ref, best, float(kappa[i]),
                             result.q_contact[best], match=match)
    return None


def ideal_counterpart(system: CatchSystem) -> CatchSystem:
    """The same system with the ``ideal`` profile and its defaults (plain least-norm
    solver, timed approach): what the arm could do without Franka's limits."""
    ctrl = system.controller
    gains = dataclasses.replace(ctrl.gains, joint_scale=SolverGains().joint_scale)
    planner = dataclasses.replace(system.planner,
                                  approach_time_factor=PlannerConfig().approach_time_factor)
    return dataclasses.replace(system, profile=get_profile("ideal"), planner=planner,
                               controller=dataclasses.replace(ctrl, gains=gains))


def binding_limit(system: CatchSystem, ball: BallState, t_now: float, q0: np.ndarray,
                  search: _Search | None = None) -> str:
    """Why a limited arm cannot catch a ball the ideal arm can: the limit it would
    break, in words ("" when the arm cannot catch it even without the limits).

    With ``search`` (the full-match search that found nothing within the limits)
    the words come from its gentlest candidate - the least estimated joint speed
    and acceleration (:func:`prescreen_ratios`) - unrolled whole by the same
    controller with the limits not enforced: one rollout. When that candidate
    fails for another reason, the ideal arm's own plan decides (a whole search).
    """
    if search is not None:
        free = dataclasses.replace(system, profile=get_profile("ideal"))  # same controller, no limits
        pre = Prescreen(system, q0)
        i = int(np.argmin(np.max(pre.ratios(search.spline), axis=0)))
        sp, br = _subset(search.spline, search.ball_ref, np.array([i]))
        rollout = fast_rollout(free, q0, t_now, search.cands.face[[i]], sp, br)
        if np.logical_and.reduce(list(accept(free, rollout).values()))[0]:
            return _limit_words(system, "the gentlest", float(search.cands.t_c[i]),
                                search.cands.v_ball[i], rollout)
    ideal = ideal_counterpart(system)
    plan = plan_realtime(ideal, ball, t_now, q0).plan
    if plan is None:
        return ""
    rollout = fast_rollout(ideal, q0, t_now, np.array([float(plan.face)]), plan.spline, plan.ball_ref)
    return _limit_words(system, "the ideal arm's", plan.t_c, plan.v_ball, rollout)


def _limit_words(system: CatchSystem, which: str, t_c: float, v_ball: np.ndarray, rollout) -> str:
    """The binding limit of a one-candidate ``rollout`` in words: the paddle's speed
    against Franka's Cartesian limit, the joint furthest past its velocity limit,
    and the furthest past its limit of any kind when that is not the velocity."""
    lim = system.profile.limits
    kinds = (("velocity", rollout.max_joint_speed[0], lim.dq_max, "rad/s"),
             ("acceleration", rollout.max_joint_accel[0], lim.ddq_max, "rad/s^2"),
             ("jerk", rollout.max_joint_jerk[0], lim.dddq_max, "rad/s^3"))
    worst = []
    for kind, peak, limit, unit in kinds:
        j = int(np.argmax(peak / limit))
        worst.append((float(peak[j] / limit[j]), kind, j, float(peak[j]), float(limit[j]), unit))
    speed = float(np.linalg.norm(v_ball))
    d = v_ball / max(speed, 1e-9)
    ratio, _, j, peak, limit, _ = worst[0]
    words = (f"infeasible within Franka's limits: {which} intercept (t = {t_c:.3f} s) needs the "
             f"paddle at {speed:.2f} m/s along ({d[0]:+.2f}, {d[1]:+.2f}, {d[2]:+.2f}) (Cartesian "
             f"limit {FRANKA_CARTESIAN_LIMITS.v_trans} m/s), and {JOINT_NAMES[j]} at "
             f"{peak:.2f} rad/s, {ratio:.1f}x its {limit} rad/s velocity limit")
    top = max(worst)
    if top[1] != "velocity":
        words += (f" ({top[1]}: {JOINT_NAMES[top[2]]} at {top[0]:.1f}x its {top[4]:g} "
                  f"{top[5]} limit)")
    return words


def _why(plan, counts: dict) -> str:
    if plan is not None:
        return ""
    if not counts["candidates"]:
        return _reason(counts)
    if not counts["stage1_passed"]:
        return "the arm cannot track the path to any intercept, or meet the ball with its velocity"
    return "the arm cannot follow the decelerating ball closely enough to keep it on the paddle"
