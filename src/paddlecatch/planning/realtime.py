"""Stage 0 in real time: the exhaustive search's choice, in milliseconds.

:func:`paddlecatch.planning.intercept.plan_intercept` unrolls every 1 ms
candidate whole. This planner gets (almost always) the same answer with far
fewer ticks:

1. the compiled ball path and the same candidates; their references for every
   match level from one :class:`paddlecatch.planning.candidates.ReferenceFamily`;
2. ``panda`` profile: the analytic :class:`paddlecatch.planning.screen.Prescreen`
   drops what no motion within Franka's limits can reach;
3. **coarse to fine** on the *screen* - stage 1 unrolled at 5 ms
   (:func:`paddlecatch.planning.screen.screen_system`), which gives the
   condition number and the peak joint motion closely - for every 6th candidate
   (12th, 3rd for many), then for every candidate near the 2 best;
4. **verification**: whole 1 ms rollouts of the screened candidates in order of
   condition number, one per rollout thread at a time, until one passes every check;
   the plan carries that rollout's own condition number. Each is first screened
   whole (stage 2 at 5 ms, resumed from its stage-1 screen's end state:
   :class:`paddlecatch.planning.fast_rollout.ContactState`), a chunk at a time,
   only as far as the next ones to verify. After two failures (the forearm
   folds onto the base, the arm whips or dips below the ground in stage 2)
   feasibility is **mapped** along the path (:meth:`_Search.map_feasibility`):
   the coarse level's candidates are screened whole, those between two that
   fail are set aside, and the neighbourhoods of the best that pass refined.
   Each exact rollout also **calibrates** the screen near it
   (:meth:`_Search.calibrate`): a candidate whose screened records, corrected by
   the nearest exact rollout's, fail a check is set aside as well;
4b. **polish**: when the plan was found where the search was coarse (the best
   screened candidates failed after the intercept), its own neighbourhood is
   refined level by level and any better candidate there verified
   (:meth:`_Search.polish`);
5. if nothing screened passes, every remaining candidate (those set aside
   too) is screened and verified the same way, so ``unreachable`` is never a
   shortcut's artefact;
6. ``panda`` profile, when no candidate can match the ball's velocity within
   Franka's limits: the **best partial match** - the paddle meets the ball with
   a fraction ``match`` of its velocity, for the largest fraction in
   :data:`MATCH_LEVELS` for which some candidate's whole motion - stage 1 and
   the paddle's follow-through after contact - stays within the limits, and among
   those the candidate that leaves the least relative speed (then the lowest
   condition number); see :func:`_partial_match` for how the levels are searched.
   Its screen runs at 10 ms and includes the follow-through. The ball will
   bounce; the catcher replans from the ball's new state
   (:mod:`paddlecatch.control.catcher`);
7. ``panda`` profile, when not even a partial match fits: ``infeasible``, in
   words that name the binding limit (:func:`binding_limit`), or ``unreachable``
   when the ideal arm cannot catch it either - worked out when the result's
   ``reason`` is first read (a search of the ideal arm: words for the report,
   not part of the decision, and not in ``planning_ms``).

The whole plan runs with one BLAS thread (:mod:`paddlecatch.blas_threads`): the
rollouts have the cores - those no other task is running on at the plan's start
(:mod:`paddlecatch.planner_threads`): two threads that wait for each other at
every batch, one of them descheduled for another process's time slice, took
10-30x longer.

``panda`` with ``PlannerConfig.stage1 = "joint"``: stage 1 is Ruckig's time-optimal
joint motion instead, searched by :mod:`paddlecatch.planning.joint_search` (steps 2-7
above are the Cartesian stage 1's; a replan from a moving arm that the joint search
finds nothing for goes on to them).

A replan starts from a moving arm (``dq_now``, ``ddq_now``): stage 1 then
starts at once from the tip's current velocity and acceleration, with the
current face, and the rollouts continue the joint-limit filter from that state.

The agreement with the exhaustive search is a unit test
(``tests/test_realtime.py``); the timing is a benchmark (``benchmarks/run.py``).
"""

from __future__ import annotations

import dataclasses
import time

import numba
import numpy as np

from paddlecatch.ball.kernels import predict_flight_fast
from paddlecatch.ball.state import BallState
from paddlecatch.blas_threads import one_blas_thread
from paddlecatch.control.references import BallStopReference, InterceptSpline
from paddlecatch.control.solve import SolverGains
from paddlecatch.identity_cache import by_identity
from paddlecatch.planner_priority import realtime_priority
from paddlecatch.planner_threads import pool_thread_ids, rollout_threads
from paddlecatch.planning.candidates import ReferenceFamily, make_candidates, references
from paddlecatch.planning.config import PlannerConfig
from paddlecatch.planning.fast_rollout import ContactState, fast_rollout
from paddlecatch.planning.intercept import (
    PlanResult,
    _reason,
    failure_words,
    limit_ratios,
    make_plan,
    passes,
)
from paddlecatch.planning.joint_search import JointProblem, load_kernels, plan_joint
from paddlecatch.planning.rollout import RolloutResult
from paddlecatch.planning.screen import (
    LAG_SCREEN_SLACK,
    PARTIAL_SCREEN_DT,
    PARTIAL_SCREEN_FOLLOW,
    PARTIAL_SCREEN_LIMIT_SLACK,
    SCREEN_DT,
    lag_estimate,
    prescreen_at,
    screen_system,
)
from paddlecatch.planning.system import CatchSystem
from paddlecatch.robot.kinematics import condition_numbers
from paddlecatch.robot.limits import FRANKA_CARTESIAN_LIMITS, JOINT_NAMES
from paddlecatch.robot.model import TipPose
from paddlecatch.robot.profiles import get_profile

LAZY_BATCH = 2  # whole rollouts per round of the lazy stage 2 at most (one per rollout thread)
EAGER_LAG_CANDIDATES = 160  # up to this many candidates (a fast throw) the lag prune comes first
WHOLE_SCREEN_DT = 0.005  # s: the step of that whole-motion screen
SCREEN_STAGE2_AFTER = 2  # failed whole rollouts after which the rest are screened whole first
POLISH_GAIN = 0.02  # polish verifies a candidate only if its condition number is this much lower
POLISH_ROUNDS = 4  # refinements around a plan found where the search was coarse, at most
WHOLE_SCREEN_CHUNK = 4  # candidates per round of that screen (in the order they are verified)
MAP_SCREEN_CHUNK = 8  # candidates per round of the feasibility map's whole-motion screens
MATCH_LEVELS = (0.9, 0.8, 0.7, 0.6, 0.5, 0.4, 0.3, 0.2, 0.1, 0.0)  # partial matches, best first
REPLAN_MIN_LEAD = 0.02  # s: earliest intercept after a replan
BINDING_PICKS = 8  # stretches of the path whose gentlest candidates may word an infeasible plan
CALIBRATE_WINDOW = 12  # candidates: a verified one corrects the whole screen this far (0: off)
# the records the whole-motion screen and the exact rollout are compared on, their bound
# (PlannerConfig field) and its sense: +1 the record must stay under it, -1 above it
_CALIBRATED = (("turning_deceleration", "max_compliance_slip", 1),
               ("min_self_clearance", "self_clearance", -1),
               ("min_arm_clearance", "arm_clearance", -1),
               ("min_ball_clearance", "ball_clearance", -1),
               ("min_robot_height", "min_robot_height", -1))
# the stage-1 screen's records a whole-motion screen joins with its stage 2's (the
# clearances of _CALIBRATED) and their columns there
_STAGE1_KEPT = tuple(name for name, _, sense in _CALIBRATED if sense < 0)
_KEPT_COLUMNS = np.array([c for c, (_, _, sense) in enumerate(_CALIBRATED) if sense < 0])


class _Problem:
    """What every search of one plan shares: the arm's state, the candidates, their
    reference family, the screen's closed loop and the pruning test's map."""

    def __init__(self, system, q0, t0, cands, family, dq0, ddq0, path):
        self.system, self.q0, self.t0, self.cands, self.family = system, q0, t0, cands, family
        # the ball's predicted path (rows every physics.dt from t0): the body keeps clear of it
        # (positions only, contiguous: every rollout reads it as it is)
        self.path = {"ball_path": np.ascontiguousarray(path[:, :3], dtype=float), "path_t0": t0,
                     "path_dt": system.physics.dt}
        self.dq0, self.ddq0 = dq0, ddq0
        self.screen = screen_system(system)
        self.screen_partial = screen_system(system, PARTIAL_SCREEN_DT, PARTIAL_SCREEN_LIMIT_SLACK)
        # the whole-motion screen: the stage-1 screen's loop (then it resumes that screen's
        # stage 1) unless its step differs
        self.screen_whole = (self.screen if WHOLE_SCREEN_DT == SCREEN_DT
                             else screen_system(system, WHOLE_SCREEN_DT))
        self.prescreen = prescreen_at(system, q0) if system.profile.enforce_limits else None
        # the prescreen's estimate at any match, its products done once for the plan
        self.estimate = None if self.prescreen is None else self.prescreen.family(family)
        self.ratio = None if self.estimate is None else self.estimate.ratio
        self.failures: dict[str, int] = {}  # candidates each check rejected (full matches)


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
        self.chosen = -1  # the candidate of the last plan lazy_stage2 found
        self.whole_ok = np.zeros(len(self.cands), dtype=bool)  # passed the whole-motion screen
        self.whole_first = False  # screen each whole motion before verifying it (see lazy_stage2)
        self.mapped = False  # lazy_stage2 has switched after its failures
        # verified at once: one per rollout thread of this plan (on one thread, a second
        # rollout beside the first would only add its time when the first passes)
        self.batch = max(1, min(LAZY_BATCH, numba.get_num_threads()))
        # set aside by map_feasibility: between coarse candidates that both fail whole
        self.presumed_out = np.zeros(len(self.cands), dtype=bool)
        # the whole-motion screen's records (_CALIBRATED) and the exact rollouts' (nan: not
        # yet); set aside by their comparison (see calibrate)
        self.screened_records = np.full((len(self.cands), len(_CALIBRATED)), np.nan)
        self.exact_records = np.full((len(self.cands), len(_CALIBRATED)), np.nan)
        self.deferred = np.zeros(len(self.cands), dtype=bool)
        self._exact_known = False  # some exact rollout has recorded exact_records
        if problem.prescreen is not None:  # candidates no motion within the limits can reach
            keep = problem.ratio(match) <= problem.prescreen.bound if keep is None else keep
            self.kappa[~keep] = np.inf
        self.problem = problem
        self._references = None
        # the stage-1 screen's clearances (_STAGE1_KEPT) and end states (full matches), by
        # candidate
        self._stage1 = self._state = self._has_stage1 = None
        # the contact-lag prescreen (full matches only): the candidates it has seen
        self._lag_seen = np.full(len(self.cands), follow_through)
        self.eager_lag = False  # prune each row for lag before its screen (a fast throw's few)

    def prune_lagging(self, rows: np.ndarray | None = None) -> None:
        """Set aside the candidates of ``rows`` (default all) whose stage 2 turns the
        face too fast while it brakes the ball
        (:func:`paddlecatch.planning.screen.lag_estimate`, at ``LAG_SCREEN_SLACK``
        past the bound; it never prunes one the rollout accepts), each candidate
        once: done when the first whole rollouts fail, which is when it pays, and
        only for those still to be tried."""
        rows = np.arange(len(self.cands)) if rows is None else np.asarray(rows)
        rows = rows[~self._lag_seen[rows]]
        if not len(rows):
            return
        self._lag_seen[rows] = True
        bound = LAG_SCREEN_SLACK * self.system.planner.max_compliance_slip
        ref = self.ball_ref
        lagging = rows[lag_estimate(self.system, BallStopReference(*(x[rows] for x in ref)))
                       > bound]
        fails = self.problem.failures
        fails["robust_to_contact_lag"] = (fails.get("robust_to_contact_lag", 0)
                                          + int(np.sum(~np.isinf(self.kappa[lagging]))))
        self.kappa[lagging] = np.inf

    @property
    def spline(self) -> InterceptSpline:
        """The candidates' stage-1 splines at this match (built when first needed:
        a level the prescreen empties needs none)."""
        if self._references is None:
            self._references = self.problem.family.at(self.match)
        return self._references[0]

    @property
    def ball_ref(self) -> BallStopReference:
        self.spline  # noqa: B018 (builds both)
        return self._references[1]

    def rollout(self, rows, stage1_only, system=None):
        """``system``: the screen's (default: the exact 1 ms rollout)."""
        screen = system is not None
        system = self.system if system is None else system
        keep_state = screen and stage1_only and not self.follow_through
        result = fast_rollout(system, self.q0, self.t0, self.cands.face, self.spline,
                              self.ball_ref, stage1_only=stage1_only, dq0=self.dq0,
                              ddq0=self.ddq0, follow_through=self.follow_through, rows=rows,
                              follow_for=PARTIAL_SCREEN_FOLLOW if screen else np.inf,
                              stop_at_collision=True, with_state=keep_state, **self.problem.path)
        if keep_state:  # the screen's stage 1, kept for a whole-motion screen to resume
            result, state = result
            self._keep_stage1(rows, result, state)
        return result, self._passes(system, result, stage1_only)

    def _passes(self, system, result, stage1_only):
        failures = self.problem.failures if not self.follow_through else None
        return passes(system, result, stage1_only, self.follow_through, failures)

    def _keep_stage1(self, rows, result: RolloutResult, state: ContactState) -> None:
        """Keep what a whole-motion screen resumes from: the end states of ``rows`` and
        their stage-1 clearances (the records :meth:`_whole_from_stage2` joins)."""
        if self._stage1 is None:
            n = len(self.cands)
            self._stage1 = np.zeros((n, len(_STAGE1_KEPT)))
            self._state = ContactState(*(np.zeros((n, 7)) for _ in range(3)))
            self._has_stage1 = np.zeros(n, dtype=bool)
        self._stage1[rows] = np.stack([getattr(result, name) for name in _STAGE1_KEPT], axis=1)
        for whole, part in zip(self._state, state):
            whole[rows] = part
        self._has_stage1[rows] = True

    def _screen_rollout(self, rows):
        """The whole-motion screen of ``rows``: stage 2 resumed from the screen's own
        stage 1 where it was kept (the same records as unrolling both, at half the
        ticks), else both stages unrolled."""
        screen = self.problem.screen_whole
        if (self._stage1 is None or screen is not self.screen
                or not self._has_stage1[rows].all()):
            result, ok = self.rollout(rows, stage1_only=False, system=screen)
        else:
            stage2 = fast_rollout(screen, self.q0, self.t0, self.cands.face, self.spline,
                                  self.ball_ref, dq0=self.dq0, ddq0=self.ddq0, rows=rows,
                                  stop_at_collision=True, resume=self._state.take(rows),
                                  **self.problem.path)
            ok, records = self._whole_from_stage2(screen, rows, stage2)
            self.screened_records[rows] = records
            return ok
        self.screened_records[rows] = _records(result)
        return ok

    def _whole_from_stage2(self, screen, rows, stage2: RolloutResult):
        """(ok, records) of the whole motions of ``rows`` from their resumed stage 2
        alone - what :func:`join_stages` and :func:`passes` give on both stages, without
        joining them: these rows passed every stage-1 check of the same screen (their
        condition number is finite), and each joined record is the worse of the two
        stages' but the contact records, stage 1's unless stage 2 stopped at a limit
        (``tests/test_realtime.py`` compares the two)."""
        aborted = np.where(np.isfinite(stage2.contact_position_error), 0.0, np.inf)
        stage2 = stage2._replace(contact_position_error=aborted, contact_velocity_error=aborted,
                                 contact_normal_error=aborted)
        records = _records(stage2)
        # the turning is stage 2's alone; a clearance the lower of the two stages'
        records[:, _KEPT_COLUMNS] = np.minimum(records[:, _KEPT_COLUMNS], self._stage1[rows])
        return self._passes(screen, stage2, False), records

    def calibrate(self) -> None:
        """Set aside (``deferred``: verified only when nothing else passes) the
        candidates that passed the whole-motion screen but whose records, corrected
        by the nearest exact rollout within ``CALIBRATE_WINDOW`` candidates, fail a
        check. The screen's error varies smoothly along the path: it reads the
        face's turning 2-9 % low and the clearances a few millimetres off where
        they bind, so a stretch whose first exact rollout fails a check by a little
        passes the screen and failed the exact rollout candidate after candidate.
        The correction: the exact rollout's ratio to the screen for the turning,
        their difference for a clearance."""
        if self.follow_through or not CALIBRATE_WINDOW or not self._exact_known:
            return
        known = np.flatnonzero(~np.isnan(self.exact_records[:, 0])
                               & ~np.isnan(self.screened_records[:, 0]))
        todo = np.flatnonzero(self.whole_ok & ~self.tried & ~self.deferred)
        if not len(known) or not len(todo):
            return
        # each candidate's nearest exact rollout
        at = np.clip(np.searchsorted(known, todo), 1, len(known)) if len(known) > 1 else None
        if at is None:
            near = np.full(len(todo), known[0])
        else:
            left, right = known[at - 1], known[np.minimum(at, len(known) - 1)]
            near = np.where(np.abs(todo - left) <= np.abs(right - todo), left, right)
        close = np.abs(todo - near) <= CALIBRATE_WINDOW
        todo, near = todo[close], near[close]
        if not len(todo):
            return
        cfg = self.system.planner
        fails = np.zeros(len(todo), dtype=bool)
        for c, (_, bound_name, sense) in enumerate(_CALIBRATED):
            bound = getattr(cfg, bound_name)
            if bound_name == "max_compliance_slip":  # the check's slip is contact_lag times it
                bound = bound / cfg.contact_lag
            screened, exact = self.screened_records[todo, c], self.exact_records[near, c]
            ref = self.screened_records[near, c]
            if sense > 0:  # the turning: scaled by the exact / screened ratio
                with np.errstate(divide="ignore", invalid="ignore"):
                    predicted = screened * np.where(ref > 0, exact / ref, 1.0)
                fails |= predicted > bound
            else:  # a clearance: shifted by the exact - screened difference
                fails |= np.isfinite(exact) & np.isfinite(ref) & (screened + exact - ref < bound)
        self.deferred[todo[fails]] = True

    def evaluate(self, rows: np.ndarray) -> None:
        """Screened stage-1 condition numbers of ``rows`` (inf where the screen rejects;
        0 where a partial match passes it)."""
        rows = rows[np.isnan(self.kappa[rows])]
        if self.eager_lag and len(rows):  # a fast throw: the lag prune first, for these rows
            self.prune_lagging(rows)
            rows = rows[np.isnan(self.kappa[rows])]
        if not len(rows):
            return
        # a partial match screens the start of its follow-through too (its limits bind as often)
        result, ok = self.rollout(rows, stage1_only=not self.follow_through, system=self.screen)
        kappa = np.full(len(rows), np.inf)
        if ok.any() and self.follow_through:
            # a partial match ranks by relative speed, which distinct path times never tie:
            # the condition number would only break ties (the plan carries its exact one)
            kappa[ok] = 0.0
        elif ok.any():
            kappa[ok] = condition_numbers(result.J_task_contact[ok], self.system.length_scale)
        self.kappa[rows] = kappa
        if self.system.profile.enforce_limits:
            peak = np.max(limit_ratios(self.system, result)[:, :2], axis=1)
            self.peak[rows] = peak
            self.over[rows] = ~np.isfinite(result.contact_position_error)  # stopped early
            # past the limit margin itself (within the screen's slack): verified last
            self.edge[rows] = peak > self.system.planner.limit_margin

    def coarse_to_fine(self, strides, keep, score) -> None:
        """Screen every ``strides[0]``-th candidate, then the neighbourhoods of the
        best ``keep`` (by ``score``, then condition number) at each finer level
        (refining only around those that also pass the whole-motion screen was
        measured slower: most plans pass their first verification)."""
        n = len(self.cands)
        self.evaluate(coarse_grid(n, strides))
        for level in range(len(strides) - 1):
            finite = np.flatnonzero(np.isfinite(self.kappa))
            if not len(finite):
                break
            count = keep[min(level, len(keep) - 1)]
            best = finite[np.lexsort((self.kappa[finite], score[finite]))[:count]]
            self.evaluate(level_window(best, strides, level, n))

    def pending(self, score: np.ndarray | None = None, below: float = np.inf) -> np.ndarray:
        """The candidates still to verify, in the order :meth:`lazy_stage2` takes them:
        screened, not verified, not set aside by the feasibility map, a screened
        condition number under ``below``; by (``score``, then) condition number, those
        the screen puts past the limit margin (only within its slack) last."""
        order = np.flatnonzero(np.isfinite(self.kappa) & ~self.tried & ~self.presumed_out
                               & ~self.deferred & (self.kappa < below))
        keys = (self.kappa[order],) + (() if score is None else (score[order],))
        return order[np.lexsort(keys + (self.edge[order],))]

    def screen_whole(self, rows: np.ndarray) -> np.ndarray:
        """Screen the whole motion (stage 1 and 2 at ``WHOLE_SCREEN_DT``) of the
        ``rows`` not screened whole yet; those it rejects are out (as in
        :meth:`evaluate`). Returns the mask of ``rows`` that passed it and that
        :meth:`calibrate` has not set aside."""
        rows = np.asarray(rows, dtype=np.int64)
        todo = rows[~self.whole_ok[rows] & ~self.tried[rows] & np.isfinite(self.kappa[rows])]
        if len(todo):
            ok = self._screen_rollout(todo)
            self.kappa[todo[~ok]] = np.inf
            self.whole_ok[todo[ok]] = True
            self.calibrate()
        return self.whole_ok[rows] & np.isfinite(self.kappa[rows]) & ~self.deferred[rows]

    def _screened_first(self, order: np.ndarray, give_up: float = np.inf
                        ) -> tuple[np.ndarray, int]:
        """``order`` less what the whole-motion screen rejects, screened in order a
        chunk at a time only as far as the next ``self.batch`` rows to verify (the
        same rows are verified as when every one is screened first): the first
        chunk as many as are verified at once, then ``WHOLE_SCREEN_CHUNK``; it
        stops early once it has rejected ``give_up``. Also returns how many the
        screen rejected."""
        done = 0  # order[:done] has passed the whole-motion screen
        rejected = 0
        size = self.batch
        while done < min(self.batch, len(order)) and rejected < give_up:
            chunk = order[done:done + size]
            ok = self.screen_whole(chunk)
            order = np.r_[order[:done], chunk[ok], order[done + len(chunk):]]
            done += int(np.sum(ok))
            rejected += int(np.sum(~ok))
            size = WHOLE_SCREEN_CHUNK
        return order, rejected

    def lazy_stage2(self, score: np.ndarray | None = None, below: float = np.inf,
                    map_feasibility=None, screen_first: bool = False):
        """Whole 1 ms rollouts of :meth:`pending`, ``self.batch`` at a time, until one
        passes every check. Returns the plan (or None) and the number of rollouts;
        ``self.chosen`` is the plan's candidate.

        After ``SCREEN_STAGE2_AFTER`` failures (verified, or rejected by the
        whole-motion screen) the rest likely fail after the intercept too (stage 2
        folds the wrist into the arm, whips, dips below the ground, turns the face
        too fast): from then on (for the rest of the plan) the contact lag is
        estimated and each candidate's whole motion is screened at the coarse step
        before it is verified, and ``map_feasibility`` (a callable, or None) is
        called once: :meth:`map_feasibility`. ``screen_first``: screen each whole
        motion before it is verified from the start (a full match's whole-motion
        screen resumes its stage-1 screen: a tenth of a verification)."""
        tried = 0
        failed = 0
        self.whole_first |= screen_first
        while True:
            order = self.pending(score, below)
            if self.whole_first:
                give_up = np.inf if self.mapped else SCREEN_STAGE2_AFTER - failed
                order, rejected = self._screened_first(order, give_up)
                failed += rejected
                if failed >= SCREEN_STAGE2_AFTER and not self.mapped:
                    self._map(score, below, map_feasibility)
                    continue
            rows = order[:self.batch]
            if not len(rows):
                return None, tried
            result, ok = self.rollout(rows, stage1_only=False)
            self.tried[rows] = True
            tried += len(rows)
            self.exact_records[rows] = _records(result)
            self._exact_known = True
            if ok.any():
                i = int(np.flatnonzero(ok)[0])
                best = int(rows[i])
                self.chosen = best
                exact = float(condition_numbers(result.J_task_contact[i:i + 1],
                                                self.system.length_scale)[0])
                return make_plan(self.cands, self.spline, self.ball_ref, best, exact,
                                 result.q_contact[i], match=self.match), tried
            failed += len(rows)
            self.calibrate()
            if failed >= SCREEN_STAGE2_AFTER and not self.mapped:
                self.whole_first = True
                self._map(score, below, map_feasibility)

    def _map(self, score, below, map_feasibility) -> np.ndarray:
        """The switch of :meth:`lazy_stage2` after its failures: the lag prune of the
        pending candidates and ``map_feasibility``, once. Returns the new pending order."""
        self.mapped = True
        self.prune_lagging(self.pending(score, below))
        if map_feasibility is not None:
            map_feasibility()
        return self.pending(score, below)

    def map_feasibility(self, strides, keep) -> None:
        """Where along the path whole motions pass, from the coarse level: when the
        best-conditioned candidates fail after the intercept, feasibility is a
        property of stretches of the path (the forearm folds onto the base for
        every intercept below some height), not of the condition number. The
        coarse level's candidates are screened whole in order of condition number
        until ``keep`` pass; a candidate between two coarse ones that have failed
        is set aside (``presumed_out``: verified only when nothing else passes);
        the neighbourhoods of those that pass are refined level by level as
        :meth:`coarse_to_fine` does."""
        n = len(self.cands)
        grid = coarse_grid(n, strides)
        self.evaluate(grid)
        seeds = self._best_passing(grid, keep[0])
        failed = ~np.isfinite(self.kappa[grid]) | self.tried[grid]  # the rest: passed or unknown
        below = np.clip(np.searchsorted(grid, np.arange(n), side="right") - 1, 0, len(grid) - 1)
        above = np.clip(np.searchsorted(grid, np.arange(n), side="left"), 0, len(grid) - 1)
        off_grid = np.ones(n, dtype=bool)
        off_grid[grid] = False
        self.presumed_out |= off_grid & failed[below] & failed[above]
        for level in range(len(strides) - 1):
            if not len(seeds):
                break
            window = level_window(seeds, strides, level, n)
            self.presumed_out[window] = False
            self.evaluate(window)
            if level + 2 < len(strides):  # an intermediate level: its seeds pass whole
                seeds = self._best_passing(window, keep[min(level + 1, len(keep) - 1)])

    def _best_passing(self, rows: np.ndarray, count: int) -> np.ndarray:
        """The ``count`` best-conditioned of ``rows`` (screened, not verified) that pass
        the whole-motion screen, screened in that order ``MAP_SCREEN_CHUNK`` at a time
        only as far as needed (chunks of 8, not 4: the same choices on 100 tosses of
        each profile, 7 % off the 90th percentile of the ideal arm's: two threads share
        a chunk, and rows a check stops early leave one waiting less often)."""
        order = rows[np.isfinite(self.kappa[rows]) & ~self.tried[rows]]
        order = order[np.argsort(self.kappa[order], kind="stable")]
        found = np.zeros(0, dtype=np.int64)
        for start in range(0, len(order), MAP_SCREEN_CHUNK):
            chunk = order[start:start + MAP_SCREEN_CHUNK]
            found = np.r_[found, chunk[self.screen_whole(chunk)]]
            if len(found) >= count:
                break
        return found[:count]

    def polish(self, plan, strides, tried: int, rounds: int = POLISH_ROUNDS):
        """The plan's own neighbourhood, refined as :meth:`coarse_to_fine` refines the
        best of each level: when the candidates of the lowest screened condition
        number fail after the intercept, the plan lies where the search was coarse,
        and a neighbour may be better (the exhaustive search would take it). Each
        round screens around the chosen candidate, level by level, and verifies
        the screened ones better than it by more than ``POLISH_GAIN`` (the exhaustive
        search's choice within that share); it stops when none is. Returns the plan
        and the number of whole rollouts so far (``tried`` plus this method's).

        Only where the search has seen better: some candidate within the coarse
        stride of the plan's passed the screens with a condition number more than
        ``POLISH_GAIN`` lower (and failed its exact rollout, or was set aside). Where
        none has, the plan's neighbours are worse conditioned or fail (it sits at the
        edge of a stretch that fails after the intercept): over 200 tosses of the
        ideal arm this skipped 191 of 199 polishes (124 of their 135 ms) and kept the
        one that found a better plan; over 200 lobs, all 200 (none found one)."""
        n = len(self.cands)
        chosen = self.chosen
        near = self.kappa[max(0, chosen - strides[0]):chosen + strides[0] + 1]
        if not np.any(np.isfinite(near) & (near < self.kappa[chosen] / (1.0 + POLISH_GAIN))):
            return plan, tried
        for _ in range(rounds):
            best = np.array([self.chosen])
            for level in range(len(strides) - 1):
                window = level_window(best, strides, level, n)
                self.presumed_out[window] = False  # a feasible plan's own neighbourhood
                self.evaluate(window)
                finite = window[np.isfinite(self.kappa[window])]
                if not len(finite):
                    break
                best = finite[np.argsort(self.kappa[finite], kind="stable")[:1]]
            better, more = self.lazy_stage2(below=self.kappa[self.chosen] / (1.0 + POLISH_GAIN))
            tried += more
            if better is None:
                break
            plan = better
        return plan, tried


def _records(result: RolloutResult) -> np.ndarray:
    """(B, len(_CALIBRATED)) the records :meth:`_Search.calibrate` compares."""
    return np.stack([getattr(result, name) for name, _, _ in _CALIBRATED], axis=1)


def coarse_grid(n: int, strides) -> np.ndarray:
    """The coarse level's candidates: every ``strides[0]``-th of ``n``, and the last."""
    return np.unique(np.r_[np.arange(0, n, strides[0]), n - 1])


def level_window(seeds: np.ndarray, strides, level: int, n: int) -> np.ndarray:
    """The candidates level ``level + 1`` screens around ``seeds``: within +-
    (previous stride - this stride), at this stride, clipped to the ``n`` candidates."""
    stride = strides[level + 1]
    radius = strides[level] - stride
    return np.unique(np.clip(seeds[:, None] + np.arange(-radius, radius + 1, stride), 0, n - 1))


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
    strides: tuple[int, ...] | None = None, keep: tuple[int, ...] = (2,),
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
    # BLAS threads would take the cores from the rollouts; the rollouts take the free ones
    # and, where allowed, the planning thread a real-time priority (a robot's cores are shared)
    priority = int(system.planner.realtime_priority)
    if priority > 0 and numba.get_num_threads() > 1:
        pool_thread_ids()  # numba's pool started first: its threads would inherit the raise
    with realtime_priority(priority) as raised, one_blas_thread(), \
            rollout_threads(int(system.planner.rollout_threads), priority if raised else 0):
        plan, reason, counts, path, explain = _plan(system, ball, t_now, q_now, strides, keep,
                                                    dq_now, ddq_now, face)
    return PlanResult(plan, reason, counts, 1e3 * (time.perf_counter() - tic), path,
                      explain=explain, realtime=raised)


def _plan(system, ball, t_now, q_now, strides, keep, dq_now, ddq_now, face):
    """:func:`plan_realtime`'s work: (plan, reason, counts, path, explain) - ``explain``
    words an infeasible plan when its reason is first read (or None)."""
    q0 = system.q_start if q_now is None else np.asarray(q_now, float)
    moving = dq_now is not None
    path = predict_flight_fast(ball, system.planner.horizon, system.physics)
    arm0 = system.arm_at(q0)
    tip0 = TipPose(arm0.p_world_tip[0], arm0.R_world_face[0])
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
    family = None if not n else ReferenceFamily(system, cands, t_now, tip0.p_world_tip,
                                                tip0.n_world, v0_tip=v0_tip, a0_tip=a0_tip)
    if n and uses_joint_stage1(system):
        # stage 1 in joint space; a replan from a moving arm where it finds nothing goes
        # on to the Cartesian search (both are checked by the same rollouts). From rest
        # that search found no plan the joint one had not, on 200 tosses from the ready
        # and the paddle-up pose: it is left out there
        joint = JointProblem(system, q0, np.zeros(7) if dq0 is None else dq0,
                             np.zeros(7) if ddq0 is None else ddq0, t_now, cands, family,
                             {"ball_path": path, "path_t0": t_now, "path_dt": system.physics.dt})
        plan = plan_joint(joint, MATCH_LEVELS, counts)
        if plan is not None:
            return plan, "", counts, path, None
        if not moving:  # from rest the Cartesian search finds none either (measured)
            reason = _joint_reason(joint.failures)

            def explain() -> tuple[str, bool]:
                """``infeasible`` when the ideal arm catches it (its limit in words)."""
                binding = binding_limit(system, ball, t_now, q0)
                return (binding + "; " + reason, True) if binding else (reason, False)
            return None, reason, counts, path, explain
    if n:
        problem = _Problem(system, q0, t_now, cands, family, dq0, ddq0, path)
        search = _Search(problem)
        search.eager_lag = n <= EAGER_LAG_CANDIDATES
        search.coarse_to_fine(strides, keep, np.zeros(n))
        counts["prescreened"] = int(np.sum(np.isinf(search.kappa)))
        plan, tried = search.lazy_stage2(
            map_feasibility=lambda: search.map_feasibility(strides, keep), screen_first=True)
        if plan is not None:
            plan, tried = search.polish(plan, strides, tried)
        elif (np.isnan(search.kappa).any() or search.presumed_out.any()
              or search.deferred.any()):
            # never call unreachable on a shortcut: every candidate screened and verified
            search.presumed_out[:] = False
            search.deferred[:] = False
            search.prune_lagging(np.flatnonzero(np.isnan(search.kappa)))
            search.evaluate(np.flatnonzero(np.isnan(search.kappa)))
            plan, more = search.lazy_stage2()
            tried += more
        counts["stage1_rollouts"] = int(np.sum(~np.isnan(search.kappa)))
        counts["stage1_passed"] = int(np.sum(np.isfinite(search.kappa)))
        counts["whole_rollouts"] = tried
        if plan is None and system.profile.enforce_limits:
            plan = _partial_match(problem, strides, keep, counts)
    reason = _why(plan, counts, problem.failures if n else {})
    explain = None
    if plan is None and n and system.profile.enforce_limits and not moving:

        def explain() -> tuple[str, bool]:
            """``infeasible`` in words naming the binding limit, or ``unreachable``."""
            binding = binding_limit(system, ball, t_now, q0, search)
            if not binding:
                return reason, False
            return (binding + f"; within the limits no intercept leaves less than "
                    f"{system.planner.max_partial_mismatch} m/s of relative speed at contact "
                    f"(what a bounce can leave for a second catch)"), True
    return plan, reason, counts, path, explain


def warm_up(system: CatchSystem, balls) -> None:
    """Plan for each of ``balls`` once (the compiled kernels loaded, the arm's caches
    built) - what a controller does before the throw, so a plan's time is its own."""
    for ball in balls:
        plan_realtime(system, ball)
    if uses_joint_stage1(system) and balls:
        load_kernels(system, balls[0])


def uses_joint_stage1(system: CatchSystem) -> bool:
    """Whether stage 1 is planned in joint space (``panda`` with ``stage1 = "joint"``)."""
    return system.profile.enforce_limits and system.planner.stage1 == "joint"


def _joint_reason(failures: dict) -> str:
    """Why the joint-space search found nothing: the checks its rollouts failed, or no
    intercept state reachable in time."""
    if any(failures.values()):
        return failure_words(failures)
    return ("within Franka's limits no time-optimal joint motion reaches an intercept state "
            "before the ball does (a relative speed at contact of at most "
            "planner.max_partial_mismatch)")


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
        plan, _ = search.lazy_stage2(score=speed)
        if plan is None and np.isnan(search.kappa).any():  # no level dismissed on a shortcut
            search.evaluate(np.flatnonzero(np.isnan(search.kappa)))
            plan, _ = search.lazy_stage2(score=speed)
        return plan, search

    sample = np.arange(0, n, PREDICT_EVERY)
    sampled = problem.estimate.subset(sample)
    guess = len(MATCH_LEVELS) - 1
    for i, match in enumerate(MATCH_LEVELS):  # best first
        capped = (1.0 - match) * speed[sample] <= cap
        if capped.any() and np.min(sampled.ratio(match)[capped]) <= margin:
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
        result = fast_rollout(system, q0, t_now, cands.face, spline, ball_ref, follow_through=True,
                              ball_path=path, path_t0=t_now, path_dt=system.physics.dt)
        ok = passes(system, result, follow_through=True)
        ok &= (1.0 - match) * speed <= system.planner.max_partial_mismatch
        if ok.any():
            rows = np.flatnonzero(ok)
            kappa = condition_numbers(result.J_task_contact[rows], system.length_scale)
            i = int(np.lexsort((kappa, speed[rows]))[0])
            best = int(rows[i])
            return make_plan(cands, spline, ball_ref, best, float(kappa[i]),
                             result.q_contact[best], match=match)
    return None


@by_identity
def ideal_counterpart(system: CatchSystem) -> CatchSystem:
    """The same system with the ``ideal`` profile and its defaults (plain least-norm
    solver, timed approach): what the arm could do without Franka's limits (built
    once per system, so its screens and caches are too)."""
    ctrl = system.controller
    gains = dataclasses.replace(ctrl.gains, joint_scale=SolverGains().joint_scale)
    planner = dataclasses.replace(system.planner,
                                  approach_time_factor=PlannerConfig().approach_time_factor)
    return dataclasses.replace(system, profile=get_profile("ideal"), planner=planner,
                               controller=dataclasses.replace(ctrl, gains=gains))


@by_identity
def _without_limits(system: CatchSystem) -> CatchSystem:
    """The same system and controller with the ``ideal`` profile: no limits enforced."""
    return dataclasses.replace(system, profile=get_profile("ideal"))


def binding_limit(system: CatchSystem, ball: BallState, t_now: float, q0: np.ndarray,
                  search: _Search | None = None) -> str:
    """Why a limited arm cannot catch a ball the ideal arm can: the limit it would
    break, in words ("" when the arm cannot catch it even without the limits).

    With ``search`` (the full-match search that found nothing within the limits)
    the words come from its gentlest candidate that the same controller, with the
    limits not enforced, catches. The gentlest - the least estimated joint speed
    and acceleration (the plan's :class:`paddlecatch.planning.screen.Prescreen`) -
    of each of ``BINDING_PICKS`` stretches of the path are screened (the gentlest
    of all often lies where the arm is stretched or the disc low, and fails there
    for another reason) up to the intercept, and those the screen passes unrolled
    whole, gentlest first, ``LAZY_BATCH`` at a time. When none is caught, the ideal
    arm's own plan decides (a whole search).
    """
    if search is not None:
        free = _without_limits(system)  # the same controller
        cands = search.cands
        estimate = search.problem.ratio(1.0)
        stretches = np.array_split(np.arange(len(estimate)), min(BINDING_PICKS, len(estimate)))
        picks = np.array([part[np.argmin(estimate[part])] for part in stretches])
        picks = picks[np.argsort(estimate[picks], kind="stable")]
        screen = screen_system(free)
        screened = fast_rollout(screen, q0, t_now, cands.face, search.spline, search.ball_ref,
                                stage1_only=True, rows=picks, **search.problem.path)
        picks = picks[passes(screen, screened, stage1_only=True)]
        for start in range(0, len(picks), LAZY_BATCH):
            if start == LAZY_BATCH:  # the first failed: screen the others' stage 2 first
                rest = picks[start:]
                ref = BallStopReference(*(x[rest] for x in search.ball_ref))
                rest = rest[lag_estimate(free, ref)
                            <= LAG_SCREEN_SLACK * free.planner.max_compliance_slip]
                if len(rest):
                    whole = fast_rollout(screen, q0, t_now, cands.face, search.spline,
                                         search.ball_ref, rows=rest, **search.problem.path)
                    rest = rest[passes(screen, whole)]
                picks = np.r_[picks[:start], rest]
            rows = picks[start:start + LAZY_BATCH]
            rollout = fast_rollout(free, q0, t_now, cands.face, search.spline, search.ball_ref,
                                   rows=rows, **search.problem.path)
            caught = np.flatnonzero(passes(free, rollout))
            if len(caught):
                k = int(caught[0])
                return _limit_words(system, "the gentlest", float(cands.t_c[rows[k]]),
                                    cands.v_ball[rows[k]],
                                    RolloutResult(*(x[k:k + 1] for x in rollout)))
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


def _why(plan, counts: dict, failures: dict) -> str:
    if plan is not None:
        return ""
    if not counts["candidates"]:
        return _reason(counts)
    return failure_words(failures)
