"""Stage 0: choose where and when to intercept the ball.

1. Predict the ball's path (the simple engine without the paddle).
2. Candidates every step (1 ms) where the path is inside the workspace
   hemisphere and above the ground (:mod:`paddlecatch.planning.candidates`);
   those whose stopping path cannot fit for any slowdown are set aside.
3. Unroll stage 1 and stage 2 for all candidates at once
   (:mod:`paddlecatch.planning.rollout`) and keep those whose *whole* motion
   tracks its reference, meets the ball at the intercept with the planned
   position, velocity and normal, and keeps the disc above the ground.
4. Pick the survivor whose task Jacobian at the intercept, with its position
   rows divided by the characteristic length, has the lowest condition number.

When nothing survives the result is ``unreachable`` with the reason.
"""

from __future__ import annotations

import functools
import time
from collections.abc import Callable
from dataclasses import dataclass, field

import numpy as np

from paddlecatch.ball.physics import predict_flight
from paddlecatch.ball.state import BallState
from paddlecatch.control.references import BallStopReference, InterceptSpline
from paddlecatch.identity_cache import by_identity
from paddlecatch.planning.candidates import Candidates, make_candidates, references
from paddlecatch.planning.check_kernel import count_failures
from paddlecatch.planning.rollout import RolloutResult, rollout
from paddlecatch.planning.system import CatchSystem
from paddlecatch.robot.kinematics import condition_numbers


@dataclass(frozen=True)
class InterceptPlan:
    """The chosen intercept (SI, world frame).

    Attributes:
        t_start: start of the motion [s]; t_c: intercept time [s].
        p_ball, v_ball, a_ball: predicted ball state at t_c.
        p_tip: tip intercept point [m]; n_c: contact normal; face: +1 / -1.
        slowdown: T_s [s]; condition_number: of the scaled task Jacobian at t_c.
        q_contact: rolled-out configuration at t_c [rad].
        spline, ball_ref: the references to follow (batch of one).
        match: the paddle meets the ball with ``match`` times its velocity (1:
            full velocity matching; less: the best partial match within the
            robot's limits).
        joint_dq: stage 1 in joint space (``PlannerConfig.stage1 = "joint"``):
            (K, 7) joint-velocity commands [rad/s] of the ticks from ``t_start``
            to ``t_c`` (the spline then only states the planned contact); None:
            the spline is tracked.
    """

    t_start: float
    t_c: float
    p_ball: np.ndarray
    v_ball: np.ndarray
    a_ball: np.ndarray
    p_tip: np.ndarray
    n_c: np.ndarray
    face: int
    slowdown: float
    condition_number: float
    q_contact: np.ndarray
    spline: InterceptSpline = field(repr=False)
    ball_ref: BallStopReference = field(repr=False)
    match: float = 1.0
    joint_dq: np.ndarray | None = field(default=None, repr=False)

    @property
    def mismatch(self) -> float:
        """Relative speed the plan leaves at contact, (1 - match) |v_ball| [m/s]."""
        return float((1.0 - self.match) * np.linalg.norm(self.v_ball))

    def as_dict(self) -> dict:
        return {
            "t_start": self.t_start, "match": self.match, "planned_mismatch": self.mismatch,
            "t": self.t_c, "p": self.p_ball.tolist(), "v": self.v_ball.tolist(),
            "p_tip": self.p_tip.tolist(), "normal": self.n_c.tolist(),
            "face": "front" if self.face > 0 else "back", "slowdown": self.slowdown,
            "condition_number": self.condition_number,
            "stage1": "cartesian" if self.joint_dq is None else "joint",
        }


@dataclass(frozen=True)
class PlanResult:
    """Outcome of stage 0.

    Attributes:
        plan: the chosen intercept, or None when unreachable.
        reason: why nothing was chosen ("" when a plan exists).
        counts: how many candidates each check kept or rejected.
        planning_ms: wall time of the planner's decision [ms].
        path: (N, 9) predicted ball path [p, v, a] from ``t_now``.
        infeasible: no plan because of the robot's limits: the ideal arm could
            catch this ball (the reason names the binding limit).
        realtime: the plan ran at a real-time priority
            (:mod:`paddlecatch.planner_priority`; False: the normal priority).
        explain: when set, ``reason`` and ``infeasible`` are worked out by it when
            first read (``panda``: which limit binds takes a search of the ideal
            arm - words for the report, not part of the real-time decision, so
            not in ``planning_ms``); the constructor's values are then provisional.
    """

    plan: InterceptPlan | None
    _reason: str
    counts: dict[str, int]
    planning_ms: float
    path: np.ndarray = field(repr=False)
    _infeasible: bool = False
    realtime: bool = False
    explain: Callable[[], tuple[str, bool]] | None = field(default=None, repr=False,
                                                          compare=False)

    @functools.cached_property
    def _explained(self) -> tuple[str, bool]:
        return (self._reason, self._infeasible) if self.explain is None else self.explain()

    @property
    def reason(self) -> str:
        return self._explained[0]

    @property
    def infeasible(self) -> bool:
        return self._explained[1]

    @property
    def reachable(self) -> bool:
        return self.plan is not None


def accept(system: CatchSystem, result: RolloutResult, stage1_only: bool = False
           ) -> dict[str, np.ndarray]:
    """Masks (B,) of the checks each rolled-out candidate passes (with
    ``stage1_only``, the checks a rollout that stopped at the intercept can make)."""
    cfg = system.planner
    checks = {
        "tracks_whole_path": (result.max_position_error <= cfg.max_track_error)
        & (result.max_normal_error <= cfg.max_normal_error),
        "meets_ball": (result.contact_position_error <= cfg.contact_position_error)
        & (result.contact_velocity_error <= cfg.contact_velocity_error)
        & (result.contact_normal_error <= cfg.contact_normal_error),
        "disc_above_ground": result.min_disc_height >= cfg.min_disc_clearance,
        "keeps_ball_on_paddle": result.max_normal_speed_error
        <= cfg.normal_speed_margin * system.physics.stickiness,
    }
    lim = system.profile.limits
    checks["within_joint_range"] = result.min_joint_margin >= cfg.min_joint_margin
    checks["no_whip"] = np.all(result.max_joint_speed <= cfg.max_speed_ratio * lim.dq_max, axis=1)
    checks["clear_of_ball_path"] = result.min_ball_clearance >= cfg.ball_clearance
    checks["no_self_collision"] = result.min_self_clearance >= cfg.self_clearance
    checks["no_arm_collision"] = result.min_arm_clearance >= cfg.arm_clearance
    checks["robot_above_ground"] = result.min_robot_height >= cfg.min_robot_height
    checks["robust_to_contact_lag"] = (cfg.contact_lag * result.turning_deceleration
                                       <= cfg.max_compliance_slip)
    if stage1_only:
        del checks["keeps_ball_on_paddle"]
        del checks["robust_to_contact_lag"]
    if system.profile.enforce_limits:
        checks["within_limits"] = within_limits(system, result)
    return checks


def passes(system: CatchSystem, result: RolloutResult, stage1_only: bool = False,
           follow_through: bool = False, failures: dict | None = None) -> np.ndarray:
    """(B,) the candidates that pass every check of :func:`accept` (a partial match's
    ``follow_through`` lets the ball bounce: no check that it stays on the paddle).

    ``failures``: a dict that counts, per check, the candidates that fail it
    (a candidate counts for every check it fails).

    The same masks as :func:`accept` (``tests/test_planner.py`` compares them,
    NaN and infinities included), in one compiled pass
    (:func:`paddlecatch.planning.check_kernel.bad_checks`): the planner asks this
    after every batch of rollouts, and accept's dozen small-array expressions
    per call added up."""
    table = _check_table(system)
    B = len(result.max_position_error)
    limits_ok = within_limits(system, result) if system.profile.enforce_limits else _NO_ROWS
    active = table.active[2 * bool(stage1_only) + bool(follow_through)]
    counts = np.zeros(len(table.names), dtype=np.int64)
    ok = count_failures(tuple(getattr(result, name) for name in table.fields), table.scale,
                        table.sign, table.threshold, table.check_of, result.max_joint_speed,
                        table.whip_limit, table.whip, limits_ok, table.limits, active, counts,
                        np.empty(B, dtype=bool))
    if failures is not None:
        for name, on, n in zip(table.names, active, counts.tolist()):
            if on:
                failures[name] = failures.get(name, 0) + n
    return ok


_NO_ROWS = np.zeros(0, dtype=bool)
_STAGE2_CHECKS = ("keeps_ball_on_paddle", "robust_to_contact_lag")  # not in a stage-1 rollout


@dataclass(frozen=True)
class _CheckTable:
    """:func:`accept`'s checks of one system as arrays: record ``fields[m]`` (times
    ``scale[m]``, then ``sign[m]``) must be at most ``threshold[m]``, else check
    ``check_of[m]`` of ``names`` fails; ``whip`` is the check on the joint speeds,
    against ``whip_limit`` (7,) [rad/s]; ``limits``: the index of within_limits
    (``panda``; -1: none); ``active[2 stage1_only + follow_through]``: the mask of
    the checks of that mode (see :func:`count_failures`)."""

    fields: tuple[str, ...]
    scale: np.ndarray
    sign: np.ndarray
    threshold: np.ndarray
    check_of: np.ndarray
    names: tuple[str, ...]
    whip: int
    whip_limit: np.ndarray
    limits: int
    active: tuple[np.ndarray, ...]


@by_identity
def _check_table(system: CatchSystem) -> _CheckTable:
    cfg = system.planner
    under, over = 1.0, -1.0  # at most the bound / at least it
    rows = [  # (check, record, sense, bound), in accept's order
        ("tracks_whole_path", "max_position_error", under, cfg.max_track_error),
        ("tracks_whole_path", "max_normal_error", under, cfg.max_normal_error),
        ("meets_ball", "contact_position_error", under, cfg.contact_position_error),
        ("meets_ball", "contact_velocity_error", under, cfg.contact_velocity_error),
        ("meets_ball", "contact_normal_error", under, cfg.contact_normal_error),
        ("disc_above_ground", "min_disc_height", over, cfg.min_disc_clearance),
        ("keeps_ball_on_paddle", "max_normal_speed_error", under,
         cfg.normal_speed_margin * system.physics.stickiness),
        ("within_joint_range", "min_joint_margin", over, cfg.min_joint_margin),
        ("no_whip", None, under, 0.0),
        ("clear_of_ball_path", "min_ball_clearance", over, cfg.ball_clearance),
        ("no_self_collision", "min_self_clearance", over, cfg.self_clearance),
        ("no_arm_collision", "min_arm_clearance", over, cfg.arm_clearance),
        ("robot_above_ground", "min_robot_height", over, cfg.min_robot_height),
        ("robust_to_contact_lag", "turning_deceleration", under, cfg.max_compliance_slip),
    ]
    names = tuple(dict.fromkeys(name for name, *_ in rows))
    if system.profile.enforce_limits:
        names = (*names, "within_limits")
    active = tuple(
        np.array([not ((stage1_only and name in _STAGE2_CHECKS)
                       or (follow_through and name == "keeps_ball_on_paddle"))
                  for name in names])
        for stage1_only in (False, True) for follow_through in (False, True))
    scalar = [r for r in rows if r[1] is not None]
    sign = np.array([r[2] for r in scalar])
    return _CheckTable(
        fields=tuple(r[1] for r in scalar),
        # the turning as the slip it leaves, as accept scales it
        scale=np.array([cfg.contact_lag if r[1] == "turning_deceleration" else 1.0
                        for r in scalar]),
        sign=sign, threshold=sign * np.array([r[3] for r in scalar], dtype=float),
        check_of=np.array([names.index(r[0]) for r in scalar], dtype=np.int64), names=names,
        whip=names.index("no_whip"),
        whip_limit=cfg.max_speed_ratio * system.profile.limits.dq_max,
        limits=names.index("within_limits") if "within_limits" in names else -1, active=active)


def limit_ratios(system: CatchSystem, result: RolloutResult) -> np.ndarray:
    """(B, 3) worst ratio over the joints of each candidate's peak joint speed,
    acceleration and jerk to Franka's limits."""
    lim = system.profile.limits
    return np.stack([
        (result.max_joint_speed / lim.dq_max).max(axis=1),
        (result.max_joint_accel / lim.ddq_max).max(axis=1),
        (result.max_joint_jerk / lim.dddq_max).max(axis=1),
    ], axis=1)


def within_limits(system: CatchSystem, result: RolloutResult) -> np.ndarray:
    """(B,) whether the rolled-out (unfiltered) motion keeps every joint's speed,
    acceleration and jerk within ``limit_margin`` of Franka's limits - then the
    episode's joint-limit filter has nothing to change."""
    return np.all(limit_ratios(system, result) <= system.planner.limit_margin, axis=1)


CHECK_WORDS = {  # why a candidate fails each check
    "tracks_whole_path": "the arm cannot track the path to it (singular or too fast)",
    "meets_ball": "the arm cannot meet the ball there with its velocity",
    "disc_above_ground": "the paddle would go into the ground",
    "keeps_ball_on_paddle":
        "the arm cannot follow the decelerating ball closely enough to keep it on the paddle",
    "within_joint_range": "a joint would leave Franka's position range",
    "no_whip": "a joint would turn faster than 10x Franka's velocity limit (a whip through "
               "a singularity)",
    "within_limits": "Franka's joint speed, acceleration or jerk limits would be exceeded",
    "clear_of_ball_path": "a part of the robot would be in the ball's path before the paddle "
                          "meets it (or in its way on the paddle)",
    "no_self_collision": "the paddle or the hand would strike the arm's own links",
    "no_arm_collision": "the arm would fold onto itself (the forearm into the links near "
                        "its base)",
    "robot_above_ground": "a part of the robot would go below the ground",
    "robust_to_contact_lag": "the face would turn too fast while it slows the ball: a real "
                             "ball's contact lag would leave it sliding on the face",
}


def _reason(counts: dict[str, int]) -> str:
    if counts["in_workspace"] == 0:
        return "the ball's path never enters the workspace (0.855 m hemisphere) above the ground"
    if counts["candidates"] == 0:
        return "no intercept leaves room to stop the ball inside the workspace and above the ground"
    for check, text in CHECK_WORDS.items():
        if check in counts and counts[check] == 0:
            return f"no intercept passes every check; at the last that pass the others, {text}"
    return "no candidate passed every check"


def failure_words(failures: dict[str, int]) -> str:
    """The reason of an ``unreachable`` plan from the checks its rollouts failed: the
    check that rejected the most candidates, then the others that rejected any."""
    failed = sorted(((n, name) for name, n in failures.items() if n > 0), reverse=True)
    if not failed:
        return "no candidate passed every check"
    main = CHECK_WORDS.get(failed[0][1], failed[0][1])
    rest = [name for _, name in failed[1:]]
    return (f"no intercept passes every check: at most of them {main}"
            + (f" (checks also failed: {', '.join(rest)})" if rest else ""))


def plan_intercept(
    system: CatchSystem, ball: BallState, t_now: float = 0.0, q_now: np.ndarray | None = None,
    rollout_fn=rollout,
) -> PlanResult:
    """Plan an intercept for a ball in state ``ball`` at time ``t_now`` [s]: the
    exhaustive search (every 1 ms candidate unrolled whole), the reference for
    the real-time planner :func:`paddlecatch.planning.realtime.plan_realtime`.

    The arm is assumed at rest at ``q_now`` (default: the start pose).
    ``rollout_fn`` is the numpy :func:`rollout` or its compiled twin
    :func:`paddlecatch.planning.fast_rollout.fast_rollout` (same results).
    """
    tic = time.perf_counter()
    q0 = system.q_start if q_now is None else np.asarray(q_now, float)
    path = predict_flight(ball, system.planner.horizon, system.physics)
    cset = make_candidates(system, path, t_now, t_now)
    counts = {"on_path": cset.n_on_path, "in_workspace": cset.n_in_workspace,
              "stop_path_rejected": cset.n_stop_path_rejected,
              "candidates": len(cset.candidates)}
    plan = None
    if len(cset.candidates):
        plan, more = _select(system, cset.candidates, q0, t_now, rollout_fn, path)
        counts.update(more)
    reason = "" if plan is not None else _reason(counts)
    return PlanResult(plan, reason, counts, 1e3 * (time.perf_counter() - tic), path)


def _select(system: CatchSystem, cands: Candidates, q0: np.ndarray, t0: float, rollout_fn,
            path: np.ndarray):
    tip0 = system.robot.tip_pose(q0)
    spline, ball_ref = references(system, cands, t0, tip0.p_world_tip, tip0.n_world)
    result = rollout_fn(system, q0, t0, cands.face, spline, ball_ref, ball_path=path,
                        path_t0=t0, path_dt=system.physics.dt)
    checks = accept(system, result)
    ok = np.ones(len(cands), dtype=bool)
    counts = {}
    for name, mask in checks.items():
        ok &= mask
        counts[name] = int(ok.sum())
    if not ok.any():
        return None, counts
    kappa = np.full(len(cands), np.inf)
    kappa[ok] = condition_numbers(result.J_task_contact[ok], system.length_scale)
    best = int(np.argmin(kappa))
    return make_plan(cands, spline, ball_ref, best, float(kappa[best]), result.q_contact[best]), counts


def make_plan(cands: Candidates, spline: InterceptSpline, ball_ref: BallStopReference, best: int,
              kappa: float, q_contact: np.ndarray, match: float = 1.0) -> InterceptPlan:
    """The :class:`InterceptPlan` of candidate ``best``."""
    one = slice(best, best + 1)
    chosen = InterceptSpline(*(x[one].copy() for x in spline))
    return InterceptPlan(
        t_start=float(spline.t0[best]), t_c=float(cands.t_c[best]),
        p_ball=cands.p_ball[best].copy(), v_ball=cands.v_ball[best].copy(),
        a_ball=cands.a_ball[best].copy(),
        p_tip=chosen.coeffs[0].sum(axis=0),  # the spline at s = 1: its end point
        n_c=ball_ref.n_c[best].copy(), face=int(cands.face[best]),
        slowdown=float(cands.slowdown[best]), condition_number=kappa,
        q_contact=np.array(q_contact, dtype=float), spline=chosen,
        ball_ref=BallStopReference(*(x[one].copy() for x in ball_ref)), match=float(match),
    )
