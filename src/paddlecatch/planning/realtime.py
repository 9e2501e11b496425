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
   so ``unreachable`` is never a shortcut's artefact.

The agreement with the exhaustive search is a unit test
(``tests/test_realtime.py``); the timing is a benchmark (``benchmarks/run.py``).
"""

from __future__ import annotations

import dataclasses
import time

import numpy as np

from paddlecatch.ball.kernels import predict_flight_fast
from paddlecatch.ball.state import BallState
from paddlecatch.control.references import BallStopReference, InterceptSpline
from paddlecatch.planning.candidates import make_candidates, references
from paddlecatch.planning.fast_rollout import fast_rollout
from paddlecatch.planning.intercept import PlanResult, _reason, accept, make_plan
from paddlecatch.planning.system import CatchSystem
from paddlecatch.robot.kinematics import condition_numbers
from paddlecatch.robot.limits import FRANKA_CARTESIAN_LIMITS, JOINT_NAMES
from paddlecatch.robot.profiles import get_profile

LAZY_BATCH = 2  # whole rollouts per round of the lazy stage 2 (one per core)


def _subset(spline: InterceptSpline, ball_ref: BallStopReference, rows: np.ndarray):
    return InterceptSpline(*(x[rows] for x in spline)), BallStopReference(*(x[rows] for x in ball_ref))


def _stage1_kappa(system, q0, t0, cands, spline, ball_ref, rows) -> np.ndarray:
    """Condition numbers at the intercept of candidates ``rows`` (inf where stage 1 fails)."""
    sp, br = _subset(spline, ball_ref, rows)
    result = fast_rollout(system, q0, t0, cands.face[rows], sp, br, stage1_only=True)
    ok = np.ones(len(rows), dtype=bool)
    for mask in accept(system, result, stage1_only=True).values():
        ok &= mask
    kappa = np.full(len(rows), np.inf)
    if ok.any():
        kappa[ok] = condition_numbers(result.J_task_contact[ok], system.length_scale)
    return kappa


def plan_realtime(
    system: CatchSystem, ball: BallState, t_now: float = 0.0, q_now: np.ndarray | None = None,
    strides: tuple[int, ...] = (6, 1), keep: tuple[int, ...] = (3,),
) -> PlanResult:
    """Plan an intercept for ``ball`` at ``t_now`` [s] (arm at rest at ``q_now``).

    Args:
        strides: candidate spacing of each search level (the first is the
            coarse pass, the last must be 1).
        keep: how many of the best candidates of each level seed the next,
            whose window spans +- (previous stride - current stride).
    """
    tic = time.perf_counter()
    q0 = system.q_start if q_now is None else np.asarray(q_now, float)
    path = predict_flight_fast(ball, system.planner.horizon, system.physics)
    cset = make_candidates(system, path, t_now, t_now)
    cands = cset.candidates
    n = len(cands)
    counts = {"on_path": cset.n_on_path, "in_workspace": cset.n_in_workspace,
              "stop_path_rejected": cset.n_stop_path_rejected, "candidates": n}
    plan = None
    if n:
        tip0 = system.robot.tip_pose(q0)
        spline, ball_ref = references(system, cands, t_now, tip0.p_world_tip, tip0.n_world)
        kappa = np.full(n, np.nan)  # nan: not evaluated yet

        def evaluate(rows: np.ndarray) -> None:
            rows = rows[np.isnan(kappa[rows])]
            if len(rows):
                kappa[rows] = _stage1_kappa(system, q0, t_now, cands, spline, ball_ref, rows)

        evaluate(np.unique(np.r_[np.arange(0, n, strides[0]), n - 1]))
        for level, stride in enumerate(strides[1:]):
            finite = np.flatnonzero(np.isfinite(kappa))
            if not len(finite):
                break
            best = finite[np.argsort(kappa[finite], kind="stable")[:keep[min(level, len(keep) - 1)]]]
            radius = strides[level] - stride
            offsets = np.arange(-radius, radius + 1, stride)
            evaluate(np.unique(np.clip(best[:, None] + offsets[None, :], 0, n - 1)))
        plan, tried = _lazy_stage2(system, q0, t_now, cands, spline, ball_ref, kappa)
        if plan is None and np.isnan(kappa).any():  # never call unreachable on a shortcut
            evaluate(np.flatnonzero(np.isnan(kappa)))
            plan, more = _lazy_stage2(system, q0, t_now, cands, spline, ball_ref, kappa, tried)
            tried += more
        counts["stage1_rollouts"] = int(np.sum(~np.isnan(kappa)))
        counts["stage1_passed"] = int(np.sum(np.isfinite(kappa)))
        counts["whole_rollouts"] = tried
    reason, infeasible = _why(plan, counts), False
    if plan is None and n and system.profile.enforce_limits:
        binding = binding_limit(system, ball, t_now, q0)
        if binding:
            reason, infeasible = binding, True
    return PlanResult(plan, reason, counts, 1e3 * (time.perf_counter() - tic), path, infeasible)


def binding_limit(system: CatchSystem, ball: BallState, t_now: float, q0: np.ndarray) -> str:
    """Why a limited arm cannot catch a ball the ideal arm can: the limit it would
    break, in words ("" when the ideal arm cannot catch it either)."""
    ideal = dataclasses.replace(system, profile=get_profile("ideal"))
    result = plan_realtime(ideal, ball, t_now, q0)
    plan = result.plan
    if plan is None:
        return ""
    rollout = fast_rollout(ideal, q0, t_now, np.array([float(plan.face)]), plan.spline, plan.ball_ref)
    ratios = rollout.max_joint_speed[0] / system.profile.limits.dq_max
    j = int(np.argmax(ratios))
    speed = float(np.linalg.norm(plan.v_ball))
    direction = plan.v_ball / max(speed, 1e-9)
    cart = FRANKA_CARTESIAN_LIMITS.v_trans
    return (f"infeasible within Franka's limits: the best intercept (t = {plan.t_c:.3f} s) needs "
            f"the paddle at {speed:.2f} m/s along ({direction[0]:+.2f}, {direction[1]:+.2f}, "
            f"{direction[2]:+.2f}) (Cartesian limit {cart} m/s), and {JOINT_NAMES[j]} at "
            f"{rollout.max_joint_speed[0, j]:.2f} rad/s, {ratios[j]:.1f}x its "
            f"{system.profile.limits.dq_max[j]} rad/s velocity limit")


def _why(plan, counts: dict) -> str:
    if plan is not None:
        return ""
    if not counts["candidates"]:
        return _reason(counts)
    if not counts["stage1_passed"]:
        return "the arm cannot track the path to any intercept, or meet the ball with its velocity"
    return "the arm cannot follow the decelerating ball closely enough to keep it on the paddle"


def _lazy_stage2(system, q0, t0, cands, spline, ball_ref, kappa, skip: int = 0):
    """Whole rollouts in order of condition number until one passes every check."""
    order = np.flatnonzero(np.isfinite(kappa))
    order = order[np.argsort(kappa[order], kind="stable")][skip:]
    tried = 0
    for start in range(0, len(order), LAZY_BATCH):
        rows = order[start:start + LAZY_BATCH]
        sp, br = _subset(spline, ball_ref, rows)
        result = fast_rollout(system, q0, t0, cands.face[rows], sp, br)
        tried += len(rows)
        ok = np.ones(len(rows), dtype=bool)
        for mask in accept(system, result).values():
            ok &= mask
        if ok.any():
            i = int(np.flatnonzero(ok)[0])
            best = int(rows[i])
            return make_plan(cands, spline, ball_ref, best, float(kappa[best]),
                             result.q_contact[i]), tried
    return None, tried
