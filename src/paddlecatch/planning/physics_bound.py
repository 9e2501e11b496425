"""What physics allows: the least relative normal speed any motion within Franka's limits reaches.

For a throw (the ball's state at t = 0, the arm at rest at its start pose q0) this
module bounds, over the intercept candidates along the ball's predicted path
(:func:`paddlecatch.planning.candidates.make_candidates`, the planner's
workspace rules), the least relative **normal** speed at contact [m/s]:

    u_n = (1 - s*) |v_ball . n|,

where n is a face normal a catch may meet the ball with - between the candidate's
catching normal n_c (the one stage 2 starts pushing along,
:func:`paddlecatch.control.references.contact_normal`) and the start pose's face
normal n_0, as the planner's partial matches lean - and s* the largest share s in
[0, 1] of the ball's velocity the paddle can meet it with.

For each candidate (t_c, p_c, v_ball), every ``candidate_stride``-th, and each normal n:

1. **q_c** - the planner's 5-DOF inverse kinematics at the intercept, the face's
   centre at p_c - n (r + h/2) with normal n
   (:func:`paddlecatch.planning.joint_targets.intercept_states`, seeded at q0, then at
   each candidate's solution at the previous normal);
2. for a share s, the paddle's velocity at contact u(s) - either ``s (v_ball . n)
   n`` (the normal part only; a tangential slip stays, which stage 2 takes up)
   or ``s v_ball`` (the whole velocity scaled, as the planner's partial match) - and
   the face not turning (the two angular rates about axes in the face zero, the
   spin about the normal free); the joint velocity is the least one in Franka's
   velocity units, dq_c = D (J D)^+ [u; 0; 0] with D = diag(dq_max) (it minimises
   sum (dq_i / dq_max_i)^2), the arrival acceleration zero; and the joint planner's
   own intercept state at match s = the normal's blend (the planner couples the two:
   its stage-2 or follow-through controller's dq and ddq at contact,
   :mod:`paddlecatch.planning.joint_search`) - without it 71 of 200 gentle lobs were
   bounded above the joint planner's own plans, whose arrival acceleration helps;
3. s is reachable iff Ruckig's time-optimal duration from rest at q0 to
   (q_c, dq_c(s), ddq_c(s)), within Franka's full velocity, acceleration and jerk limits
   (``limit_share`` of them) and the position range at the target, is at most t_c
   (:class:`paddlecatch.planning.joint_motion.TimeOptimal`);
4. s* by a grid of ``grid_points`` shares (up to the share at which a joint reaches
   its speed limit), from the top down to the first reachable one, then
   ``bisection_steps`` halvings between it and the grid share above it. Every share
   is asked: reachability is not monotone in s (arriving with some speed along the
   ball's path can take less time than arriving at rest);
5. over the face normals ``normal_blends`` between n_c and the start pose's normal
   (the planner's partial-match normals), the least u_n of all among the contacts
   that leave at most ``max_relative_speed_m_s`` of relative speed in all, the normal
   part and the slip along the face (default: the planner's ``max_partial_mismatch``,
   1.5 m/s - the most it offers; a face leaning far from the ball's velocity leaves
   little normal speed but a slip no catch takes up).

**What makes it a bound, and what keeps it an estimate.** It is permissive where
the planner is strict: Franka's full limits (the planner keeps 90 %), the position
range only at the target (a lower bound on any motion's time that keeps within
it), nothing after contact (no stage 2, no tracking, no collision of the body), no
planning latency, and only the normal part of the velocity to match. It is an
estimate where a motion could do better than the one looked at: one IK branch per
candidate (the tracker's, pulled toward the start pose), the limit-weighted
least-norm joint velocity or the planner's own (the null space is not searched),
zero or the planner's acceleration and no tilt rate at contact, candidates ``candidate_stride`` ms apart, s found on a
grid and by bisection (assuming reachability falls with s between two grid shares),
and the face normals restricted to the blends of n_c and n_0 (a face tilted further
leaves less normal speed and more slip than stage 2 is built to take up). So:
``best_normal_speed_m_s`` is the least over these motions (:data:`BOUND_METHOD`) - a
bound on what the planner, whose motions are among the ones allowed, can reach
(tested on its own plans), but not a proof over every motion the limits allow.
"""

from __future__ import annotations

import time
from dataclasses import dataclass

import numpy as np
from ruckig import Result, Ruckig, RuckigError, Trajectory

from paddlecatch.ball.kernels import predict_flight_fast
from paddlecatch.control.references import BallStopReference
from paddlecatch.exceptions import ConfigError
from paddlecatch.planning.candidates import make_candidates
from paddlecatch.planning.joint_motion import DOFS, JointState, MotionBounds, TimeOptimal
from paddlecatch.planning.joint_targets import intercept_states
from paddlecatch.planning.system import CatchSystem

BOUND_METHOD = ("ruckig time-optimal from rest at q0 within Franka's full limits, per "
                "candidate and face normal (catching to start-pose blends): planner IK; "
                "the joint planner's intercept state at match = blend, or the "
                "limit-weighted least-norm joint velocity at zero acceleration for the "
                "largest reachable share of the ball's velocity (grid + bisection)")
VELOCITY_MODES = ("planner", "normal", "velocity")  # PhysicsBoundConfig.velocity_modes
_GENERATOR = Ruckig(DOFS)


@dataclass(frozen=True)
class PhysicsBoundConfig:
    """What :func:`physics_bound` searches.

    Attributes:
        candidate_stride: every this many candidates (1 ms apart on the path) [-].
        grid_points: shares s of the ball's velocity tried first, evenly over [0, 1] [-].
        bisection_steps: halvings of s between the largest reachable grid share and the
            next [-] (6 after a grid of 5: s to 1/256).
        limit_share: the fraction of Franka's velocity, acceleration and jerk limits a
            motion may use [-] (1: the limits themselves; the planner keeps 0.9).
        velocity_modes: the arm's state at contact: ``planner`` (the joint planner's own
            intercept state at match s = the normal's blend: the stage-2 or follow-through
            controller's joint velocity and acceleration), ``normal`` (the least joint
            velocity for s times the ball's normal velocity) and / or ``velocity`` (for s
            times its whole velocity), the last two at zero acceleration.
        normal_blends: the face normals tried, each ``normalize(b n_c + (1 - b) n_0)``
            between the catching normal n_c (b = 1) and the start pose's face normal n_0
            (b = 0): the normals the planner's partial matches lean through (its match
            levels) [-]. The start pose's first: its low bounds let the shares that
            cannot beat them go unasked.
        max_relative_speed_m_s: a contact counts only if it leaves at most this relative
            speed in all, normal and slip along the face [m/s]; None (the default): the
            planner's ``max_partial_mismatch`` (the most it offers: a rebound it can catch
            again; a face leaning far from the ball's velocity leaves little normal speed
            but a slip no catch takes up); inf: any.
    """

    candidate_stride: int = 4
    grid_points: int = 5
    bisection_steps: int = 6
    limit_share: float = 1.0
    velocity_modes: tuple[str, ...] = VELOCITY_MODES
    normal_blends: tuple[float, ...] = (0.0, 0.1, 0.2, 0.3, 0.4, 0.5, 0.6, 0.7, 0.8, 0.9, 1.0)
    max_relative_speed_m_s: float | None = None

    def __post_init__(self) -> None:
        for name in ("candidate_stride", "grid_points"):
            value = getattr(self, name)
            if value != int(value) or value < (1 if name == "candidate_stride" else 2):
                raise ConfigError(f"physics_bound.{name}", f"got {value!r}",
                                  "an integer >= 1" if name == "candidate_stride"
                                  else "an integer >= 2")
        if self.bisection_steps != int(self.bisection_steps) or self.bisection_steps < 0:
            raise ConfigError("physics_bound.bisection_steps", f"got {self.bisection_steps!r}",
                              "an integer >= 0")
        if not 0.0 < self.limit_share <= 1.0:
            raise ConfigError("physics_bound.limit_share", f"got {self.limit_share!r}",
                              "(0, 1]")
        if self.max_relative_speed_m_s is not None and not self.max_relative_speed_m_s > 0.0:
            raise ConfigError("physics_bound.max_relative_speed_m_s",
                              f"got {self.max_relative_speed_m_s!r}", "> 0 m/s, or None")
        if not self.normal_blends or any(not 0.0 <= b <= 1.0 for b in self.normal_blends):
            raise ConfigError("physics_bound.normal_blends", f"got {self.normal_blends!r}",
                              "values in [0, 1]")
        bad = [m for m in self.velocity_modes if m not in VELOCITY_MODES]
        if bad or not self.velocity_modes:
            raise ConfigError("physics_bound.velocity_modes", f"got {self.velocity_modes!r}",
                              ", ".join(VELOCITY_MODES))


@dataclass(frozen=True)
class PhysicsBound:
    """The bound of one throw (SI).

    Attributes:
        best_normal_speed_m_s: the least relative normal speed at contact any motion
            looked at reaches [m/s] (inf: none reaches any candidate in time).
        full_normal_speed_m_s: the ball's normal speed at that candidate [m/s] (NaN: none).
        t_contact_s: that candidate's time [s] (NaN: none).
        speed_share: s* there [-]; velocity_mode: the mode that reached it ("" none).
        slip_m_s: the relative speed along the face that contact leaves [m/s] (a face
            leaning toward the start pose's normal trades normal speed for slip).
        normal_blend: the face normal's blend there (1: the catching normal) [-].
        n_candidates: the candidates looked at (every ``candidate_stride``-th).
        reason: "" when a candidate is reachable, else why none is.
        elapsed_s: the wall time of the computation [s].
        bound_method: how it was computed (:data:`BOUND_METHOD`).
    """

    best_normal_speed_m_s: float
    full_normal_speed_m_s: float
    t_contact_s: float
    speed_share: float
    slip_m_s: float
    velocity_mode: str
    normal_blend: float
    n_candidates: int
    reason: str
    elapsed_s: float
    bound_method: str = BOUND_METHOD

    def as_dict(self) -> dict:
        """The ``summary.json`` ``physics_bound`` block (inf and NaN as None)."""
        out = {}
        for key, value in self.__dict__.items():
            if isinstance(value, float) and not np.isfinite(value):
                value = None
            out[key] = value
        return out

    def allows(self, threshold_m_s: float) -> bool:
        """Whether the bound is at most ``threshold_m_s`` [m/s]."""
        return bool(self.best_normal_speed_m_s <= threshold_m_s)


def limit_bounds(system: CatchSystem, share: float) -> MotionBounds:
    """Franka's limits times ``share`` [-], the full position range [rad]."""
    lim = system.profile.limits
    return MotionBounds(np.asarray(lim.q_min, float), np.asarray(lim.q_max, float),
                        share * lim.dq_max, share * lim.ddq_max, share * lim.dddq_max)


def contact_joint_velocity(J_world_tip: np.ndarray, R_world_face: np.ndarray,
                           u_world: np.ndarray, dq_max: np.ndarray) -> np.ndarray:
    """(K, 7) the least joint velocities, in units of ``dq_max`` [rad/s], that move the tip
    at each of ``u_world`` (K, 3) [m/s] with no angular rate about the face's own x and y
    axes (``R_world_face``'s first two columns; the spin about its normal free):
    dq = D (A D)^+ [u; 0; 0], A the tip Jacobian's linear rows over its angular ones
    projected on those axes, D = diag(dq_max); (A D)^+ = (A D)^T ((A D)(A D)^T)^-1."""
    A = np.vstack([J_world_tip[:3], R_world_face[:, :2].T @ J_world_tip[3:]]) * dq_max[None]
    rhs = np.zeros((5, len(u_world)))
    rhs[:3] = np.asarray(u_world, float).T
    try:
        y = A.T @ np.linalg.solve(A @ A.T, rhs)
    except np.linalg.LinAlgError:  # a singular pose: the pseudo-inverse's least squares
        y = np.linalg.pinv(A, rcond=1e-8) @ rhs
    return (dq_max[:, None] * y).T


class _Reach:
    """Whether the arm, at rest at q0, reaches a candidate's pose with a given contact
    velocity in time: Ruckig's time-optimal duration
    (:meth:`paddlecatch.planning.joint_motion.TimeOptimal.duration`, the same
    calculation with its input kept between calls: only the target velocity changes
    from one share to the next)."""

    def __init__(self, system: CatchSystem, q0: np.ndarray, share: float) -> None:
        self.bounds = limit_bounds(system, share)
        self.q0 = q0
        self._input = TimeOptimal(JointState.at_rest(q0), self.bounds)._input
        self._input.target_acceleration = [0.0] * DOFS
        self._traj = Trajectory(DOFS)
        self._target: np.ndarray | None = None

    def __call__(self, q_c: np.ndarray, dq_unit: np.ndarray, s: float, t_c: float) -> bool:
        b = self.bounds
        dq = s * dq_unit
        if np.any(np.abs(dq) > b.dq_max):
            return False
        if self._target is not q_c:
            if np.any(q_c < b.q_min) or np.any(q_c > b.q_max):
                return False
            self._input.target_position, self._target = q_c.tolist(), q_c
        self._input.target_velocity = dq.tolist()
        try:
            result = _GENERATOR.calculate(self._input, self._traj)
        except RuckigError:
            return False
        return result == Result.Working and self._traj.duration <= t_c

    def state(self, q_c: np.ndarray, dq_c: np.ndarray, ddq_c: np.ndarray, t_c: float) -> bool:
        """Whether Ruckig reaches (q_c, dq_c, ddq_c) by ``t_c`` [s] (:meth:`__call__` with
        the target's own acceleration)."""
        b = self.bounds
        if np.any(np.abs(dq_c) > b.dq_max) or np.any(np.abs(ddq_c) > b.ddq_max):
            return False
        self._input.target_acceleration = ddq_c.tolist()
        try:
            return self(q_c, dq_c, 1.0, t_c)
        finally:
            self._input.target_acceleration = [0.0] * DOFS

    def hopeless(self, q_c: np.ndarray, t_c: float) -> bool:
        """Whether no motion from rest reaches ``q_c`` by ``t_c`` at any velocity: some joint
        cannot cover its travel d even at its speed limit, d / dq_max, or accelerating at
        its limit all the way, sqrt(2 d / ddq_max)."""
        b, d = self.bounds, np.abs(q_c - self.q0)
        return bool(np.max(np.maximum(d / b.dq_max, np.sqrt(2.0 * d / b.ddq_max))) > t_c)


def _largest_share(reach: _Reach, q_c, dq_unit, t_c, cfg: PhysicsBoundConfig, floor: float,
                   cap: float) -> float | None:
    """The largest reachable share in [floor, cap] of one candidate and mode, or None
    when no share there is reachable: the grid from ``cap`` down to the first reachable
    share, then bisection between it and the grid share above it (reachability is not
    monotone in s - arriving with some speed along the ball's path can take less time
    than arriving at rest - so every grid share is asked)."""
    grid = np.linspace(floor, cap, cfg.grid_points)
    for k in range(len(grid) - 1, -1, -1):
        if reach(q_c, dq_unit, float(grid[k]), t_c):
            break
    else:
        return None
    if k == len(grid) - 1:
        return float(grid[k])
    lo, hi = float(grid[k]), float(grid[k + 1])
    for _ in range(cfg.bisection_steps):
        mid = 0.5 * (lo + hi)
        if reach(q_c, dq_unit, mid, t_c):
            lo = mid
        else:
            hi = mid
    return lo


def _no_bound(reason: str, n_candidates: int, t0: float) -> PhysicsBound:
    return PhysicsBound(np.inf, np.nan, np.nan, np.nan, np.nan, "", np.nan, n_candidates, reason,
                        time.perf_counter() - t0)


def physics_bound(system: CatchSystem, ball, q0: np.ndarray | None = None,
                  config: PhysicsBoundConfig | None = None) -> PhysicsBound:
    """The throw's bound (see the module docstring).

    Args:
        system: the catch system (its profile's limits; the ``panda`` one is meant).
        ball: the ball's :class:`~paddlecatch.ball.state.BallState` at t = 0.
        q0: the arm's start pose at rest [rad] (default: ``system.q_start``).
        config: what is searched (default :class:`PhysicsBoundConfig`).

    Returns:
        A :class:`PhysicsBound`; no candidate, or none reachable: an infinite bound
        with the reason (an expected outcome, not an error).
    """
    t0 = time.perf_counter()
    cfg = PhysicsBoundConfig() if config is None else config
    q0 = np.asarray(system.q_start if q0 is None else q0, float)
    path = predict_flight_fast(ball, system.planner.horizon, system.physics)
    n0 = system.robot.tip_pose(q0).n_world
    cands = make_candidates(system, path, 0.0, 0.0, n0=n0).candidates
    if not len(cands):
        return _no_bound("no intercept candidate: the ball's path never enters the workspace "
                         "(or only after it touches the ground)", 0, t0)
    cands = cands.take(np.arange(0, len(cands), cfg.candidate_stride))
    reach = _Reach(system, q0, cfg.limit_share)
    best = _Best()
    max_relative = (system.planner.max_partial_mismatch if cfg.max_relative_speed_m_s is None
                    else cfg.max_relative_speed_m_s)
    seeds = np.full((len(cands), 7), np.nan)
    seeds[0] = q0
    for blend in cfg.normal_blends:
        n = _normals(cands.n_c, cands.face[:, None] * n0, blend)
        ref = BallStopReference(cands.t_c, cands.slowdown, cands.p_ball, cands.v_ball,
                                cands.a_ball, n)
        states = intercept_states(system, seeds, cands.face, cands.p_ball - system.standoff * n,
                                  ref)
        seeds[states.ok] = states.q[states.ok]
        v_n = -np.einsum("ij,ij->i", cands.v_ball, n)  # > 0: the ball closes on the face
        if "planner" in cfg.velocity_modes:
            _search_planner_states(system, reach, best, cands, seeds, n, v_n, blend,
                                   max_relative)
        for b in np.flatnonzero(states.ok & (v_n > 0.0)):
            _search_candidate(system, reach, cfg, best, states.q[b], n[b], cands.v_ball[b],
                              float(v_n[b]), float(cands.t_c[b]), float(cands.face[b]), blend,
                              max_relative)
            if best.value <= 0.0:
                break
        if best.value <= 0.0:
            break
    if not np.isfinite(best.value):
        return _no_bound("no motion within the limits meets the ball in time leaving at most "
                         f"{max_relative:g} m/s of relative speed ({len(cands)} intercepts "
                         "looked at)", len(cands), t0)
    return PhysicsBound(float(best.value), float(best.full), float(best.t_c), float(best.share),
                        float(best.slip), best.mode, float(best.blend), len(cands), "",
                        time.perf_counter() - t0)


def _search_planner_states(system: CatchSystem, reach: _Reach, best: _Best, cands, seeds, n,
                           v_n: np.ndarray, match: float, max_relative: float) -> None:
    """The joint planner's own intercept states at ``match`` (the ball's velocity and
    acceleration scaled by it, the face normal ``n``; its stage-2 controller's, or after a
    partial match the follow-through's, joint velocity and acceleration at contact,
    :func:`~paddlecatch.planning.joint_targets.intercept_states`) that Ruckig reaches in
    time within the bounds, into ``best``: (1 - match) |v_n| each, those that leave at most
    ``max_relative`` [m/s] of relative speed."""
    value = (1.0 - match) * v_n
    total = (1.0 - match) * np.linalg.norm(cands.v_ball, axis=1)  # the relative speed
    rows = np.flatnonzero((v_n > 0.0) & (value < best.value) & ~np.isnan(seeds[:, 0])
                          & (total <= max_relative + 1e-12))
    if not len(rows):
        return
    ref = BallStopReference(cands.t_c[rows], cands.slowdown[rows], cands.p_ball[rows],
                            match * cands.v_ball[rows], match * cands.a_ball[rows], n[rows])
    states = intercept_states(system, seeds[rows], cands.face[rows],
                              cands.p_ball[rows] - system.standoff * n[rows], ref,
                              follow_through=match < 1.0)
    for k in np.argsort(value[rows], kind="stable"):
        b = rows[k]
        if not states.ok[k] or value[b] >= best.value:
            continue
        if reach.hopeless(states.q[k], float(cands.t_c[b])):
            continue
        if reach.state(states.q[k], states.dq[k], states.ddq[k], float(cands.t_c[b])):
            best.value, best.full, best.t_c, best.share = float(value[b]), float(v_n[b]), \
                float(cands.t_c[b]), match
            best.mode, best.blend = "planner", match
            best.slip = (1.0 - match) * _tangential(cands.v_ball[b], n[b])
            return  # the rest leave more


def _normals(n_catch: np.ndarray, n_start: np.ndarray, blend: float) -> np.ndarray:
    """(B, 3) the face normals ``normalize(blend n_catch + (1 - blend) n_start)`` (the
    planner's partial-match normals, :meth:`ReferenceFamily.end`)."""
    n = blend * n_catch + (1.0 - blend) * n_start
    return n / np.maximum(np.linalg.norm(n, axis=1, keepdims=True), 1e-12)


class _Best:
    """The least value found so far and where."""

    def __init__(self) -> None:
        self.value, self.full, self.t_c, self.share = np.inf, np.nan, np.nan, np.nan
        self.mode, self.blend, self.slip = "", np.nan, np.nan


def _tangential(v_ball: np.ndarray, n: np.ndarray) -> float:
    """The ball's speed along the face (normal ``n``) [m/s]."""
    return float(np.linalg.norm(v_ball - (v_ball @ n) * n))


def _search_candidate(system, reach: _Reach, cfg: PhysicsBoundConfig, best: _Best, q_c, n, v_ball,
                      v_n: float, t_c: float, face: float, blend: float,
                      max_relative: float) -> None:
    """One candidate at one normal: s* of each velocity mode, into ``best``. Shares that
    cannot beat the best so far are not asked, nor those that leave more than
    ``max_relative`` [m/s] of relative speed: the ``normal`` mode leaves all of the ball's
    slip along the face, v_t, and (1 - s) v_n across it; ``velocity`` (1 - s) |v|."""
    b = reach.bounds
    if reach.hopeless(q_c, t_c):
        return
    arm = system.arm_at(q_c, face)
    modes = [mode for mode in cfg.velocity_modes if mode != "planner"]
    if not modes:
        return
    u = np.array([-v_n * n if mode == "normal" else v_ball for mode in modes])
    dq_units = contact_joint_velocity(arm.J_world_tip[0], arm.R_world_face[0], u, b.dq_max)
    better = max(0.0, 1.0 - best.value / v_n) if np.isfinite(best.value) else 0.0
    slip, speed = _tangential(v_ball, n), float(np.linalg.norm(v_ball))
    for mode, dq_unit in zip(modes, dq_units):
        if mode == "normal":
            if slip > max_relative:
                continue
            within = 1.0 - np.sqrt(max_relative ** 2 - slip ** 2) / v_n
        else:
            within = 1.0 - max_relative / speed
        floor = max(better, within, 0.0)
        cap = min(1.0, float(np.min(b.dq_max / np.maximum(np.abs(dq_unit), 1e-12))))
        if cap < floor:
            continue
        s = _largest_share(reach, q_c, dq_unit, t_c, cfg, floor, cap)
        if s is None:
            continue
        value = (1.0 - s) * v_n
        if value < best.value:
            best.value, best.full, best.t_c, best.share, best.mode = value, v_n, t_c, s, mode
            best.slip = _tangential(v_ball, n) * (1.0 if mode == "normal" else 1.0 - s)
            best.blend = blend
            better = max(0.0, 1.0 - best.value / v_n)


def thresholds(system: CatchSystem) -> dict[str, float]:
    """What a bound allows [m/s]: ``catch_again`` - a relative normal speed at most the
    planner's ``max_partial_mismatch`` (the most a partial match may leave for a second
    catch after the rebound); ``one_contact`` - at most the stickiness (the face absorbs
    it: a catch without a bounce)."""
    return {"catch_again": float(system.planner.max_partial_mismatch),
            "one_contact": float(system.physics.stickiness)}


def summary_block(system: CatchSystem, ball, q0: np.ndarray | None = None,
                  config: PhysicsBoundConfig | None = None) -> dict:
    """``summary.json``'s ``physics_bound``: :meth:`PhysicsBound.as_dict`, the
    :func:`thresholds` and whether the bound is within each."""
    bound = physics_bound(system, ball, q0, config)
    limits = thresholds(system)
    return {**bound.as_dict(), "thresholds_m_s": limits,
            "allows": {name: bound.allows(value) for name, value in limits.items()}}


__all__ = ["BOUND_METHOD", "PhysicsBound", "PhysicsBoundConfig", "contact_joint_velocity",
           "limit_bounds", "physics_bound", "summary_block", "thresholds"]
