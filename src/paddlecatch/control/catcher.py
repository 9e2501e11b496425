"""The closed-loop catch controller: one object per episode, one ``tick`` per 1 ms.

It owns the controller's state (phase, last normal command, stop ramp) and
turns the arm's kinematics and the ball's measured state into a joint velocity
command: stage 1 (the intercept spline), stage 2 (the ball brought to rest) and
the level-hold-stop; after a partial match (``panda``) the tip follows through
along the planned stopping path until the ball rests on the face; after an
unplanned separation it asks for a replan (``needs_replan``, served by the
episode) and, if nothing is reachable, settles (``Phase.SETTLE``). With a
:class:`~paddlecatch.control.limiter.JointLimiter` every command is filtered to
Franka's limits. Stage references and the tracker are the compiled kernels of
:mod:`paddlecatch.control.kernels` - the same math the planner unrolls, checked
against the numpy reference in :mod:`paddlecatch.control.references` and
:func:`paddlecatch.control.tracking.track_step`.
"""

from __future__ import annotations

import dataclasses
import functools
import math
from collections.abc import Callable
from dataclasses import dataclass, field

import numpy as np

from paddlecatch.ball.params import PhysicsConfig
from paddlecatch.control import kernels as K
from paddlecatch.control.config import ControllerConfig
from paddlecatch.control.limiter import JointLimiter
from paddlecatch.control.phases import Phase
from paddlecatch.control.references import (
    BallStopReference,
    InterceptSpline,
    TipReference,
    decelerate_reference,
    normalize,
)
from paddlecatch.control.splines import smoothstep7
from paddlecatch.control.tracking import ArmKinematics
from paddlecatch.control.window import ClosingWindow
from paddlecatch.robot.limits import FRANKA_PANDA_LIMITS


def _norm3(v: np.ndarray) -> float:
    """Length of a 3-vector (np.linalg.norm, or arithmetic on numpy scalars, costs more
    than Python floats here)."""
    x, y, z = v.tolist()
    return math.sqrt(x * x + y * y + z * z)


def _guarded(dq: np.ndarray, max_speed: np.ndarray) -> np.ndarray:
    """``dq`` scaled down as a whole so that no joint is faster than ``max_speed``."""
    ratio = float(np.max(np.abs(dq) / max_speed))
    return dq if ratio <= 1.0 else dq / ratio


@dataclass(frozen=True)
class CatchTargets:
    """What the catcher follows (from the planner).

    Attributes:
        t_start: start of stage 1 [s]; t_c: intercept time [s]; face: +1 / -1;
        spline: stage-1 reference; ball_ref: stage-2 ball reference (batch of one).
        match: fraction of the ball's velocity the paddle has at contact (< 1: a
            partial match; the ball is expected to bounce, and while it is off
            the paddle the arm brakes instead of chasing it).
        joint_dq: (K, 7) stage 1 in joint space: the commands [rad/s] of the
            ticks from ``t_start``, played as they are (None: track the spline).
        window: None, or the :class:`~paddlecatch.control.window.ClosingWindow` in which
            the paddle closes on the ball (``spline`` then ends at its start; the camera's
            catcher, :mod:`paddlecatch.sensed_catch`).
    """

    t_start: float
    t_c: float
    face: int
    spline: InterceptSpline
    ball_ref: BallStopReference
    match: float = 1.0
    joint_dq: np.ndarray | None = None
    window: ClosingWindow | None = None

    @classmethod
    def of(cls, plan) -> CatchTargets | None:
        """The targets of a planner's :class:`~paddlecatch.planning.intercept.InterceptPlan`
        (None: no plan, the arm waits)."""
        if plan is None:
            return None
        return cls(plan.t_start, plan.t_c, plan.face, plan.spline, plan.ball_ref, plan.match,
                   plan.joint_dq)

    @property
    def t_rest(self) -> float:
        """End of the slowdown [s]."""
        return float(self.t_c + self.ball_ref.slowdown[0])


@dataclass
class Catcher:
    """Stateful controller of one catch.

    Attributes:
        controller: gains and timings; physics: ball parameters (radius, g, dt).
        q_rest: null-space target [rad]; length_scale: L [m]; standoff: [m];
        workspace_radius: [m]; targets: the plan, or None (the arm waits).
        q_range: (2, 7) joint position bounds [rad] near which a joint gives way
            to the others (Franka's range by default).
        max_speed: (7,) the ``ideal`` arm's joint speed guard [rad/s]: a command
            faster than this on any joint is scaled down as a whole (None: none).
        intercept_offset: None, or (3,) position [m] and (3,) velocity [m/s] added to
            stage 1's reference (the camera's catcher moves the intercept by what its
            estimate has learnt since the plan, :mod:`paddlecatch.sensed_catch`).
        ball_accel_offset: None, or (3,) added to stage 2's ball acceleration reference
            [m/s^2] (the camera's catcher steers the ball it sees drift across the face).
        rest_unseen: the ball is not at rest whatever the catcher's ball says (the
            camera's catcher still sees it drift): the stop waits.
        body: None, or the robot's clearance from itself at a configuration [m]
            (:class:`paddlecatch.robot.collision_kernels.BodyClearance`): while the
            paddle levels and holds, or settles a ball after a bounce - motions no plan
            checked - a command that would bring two overlapping parts closer is
            replaced by a stop (see :meth:`_clear_of_itself`).
    """

    controller: ControllerConfig
    physics: PhysicsConfig
    q_rest: np.ndarray
    length_scale: float
    standoff: float
    workspace_radius: float
    targets: CatchTargets | None
    phase: Phase = Phase.WAITING
    ball_entered: bool = False
    stop_started_t: float | None = None
    arm_stopped_t: float | None = None
    rest_since_t: float | None = None
    frozen_t: float | None = None
    _n_prev: np.ndarray = field(default_factory=lambda: np.zeros((1, 3)))
    _hold_p: np.ndarray | None = None
    _behaviour_t: float | None = None
    _work: tuple = field(default_factory=lambda: K.new_work(), repr=False)
    limiter: JointLimiter | None = None
    _ramp_done: bool = False
    paddle_radius: float = 0.09
    replan_enabled: bool = False
    needs_replan: bool = False
    _separated_ticks: int = 0
    _dq_last: np.ndarray = field(default_factory=lambda: np.zeros(7))
    _settle_z: float | None = None
    _anchored: bool = False
    _on_face_ticks: int = 0
    _touched: bool = False
    _settled_ticks: int = 0
    _dq_before: np.ndarray = field(default_factory=lambda: np.zeros(7))
    q_range: np.ndarray = field(default_factory=lambda: np.stack(
        [FRANKA_PANDA_LIMITS.q_min, FRANKA_PANDA_LIMITS.q_max]))
    max_speed: np.ndarray | None = None
    intercept_offset: tuple[np.ndarray, np.ndarray] | None = None
    ball_accel_offset: np.ndarray | None = None
    rest_unseen: bool = False
    body: Callable[[np.ndarray], float] | None = None
    # the tip position [m] at the last tick and the tip velocity [m/s] its command gave to
    # first order (J dq): what the stage-2 command corrects its next tick by (see _track)
    _p_tip_last: np.ndarray | None = None
    _v_tip_expected: np.ndarray = field(default_factory=lambda: np.zeros(3))

    @property
    def face(self) -> int:
        return 1 if self.targets is None else self.targets.face

    @functools.cached_property
    def _ref_buffers(self) -> tuple[TipReference, tuple, tuple]:
        """The tick's reference (batch of one), the (3,) views the kernels fill, and the
        ball's planned state (p, v, a): reused every tick, never kept."""
        ref = TipReference(*(np.empty((1, 3)) for _ in range(4)))
        return ref, tuple(x[0] for x in ref), tuple(np.empty(3) for _ in range(3))

    @functools.cached_property
    def _track_buffers(self) -> tuple:
        """Scratch arrays of the tracking kernel (J5, e_p, e_n) and the joint scale."""
        scale = np.asarray(self.controller.gains.joint_scale, dtype=float)
        return np.empty((5, 7)), np.empty(3), np.empty(3), scale

    def tick(self, t: float, q: np.ndarray, arm: ArmKinematics, p_ball: np.ndarray,
             v_ball: np.ndarray) -> np.ndarray:
        """Joint velocity command (7,) [rad/s] for the tick starting at t [s].

        Args:
            q: (7,) joint positions [rad]; arm: kinematics at q (batch of one);
            p_ball, v_ball: (3,) measured ball state [m, m/s].
        """
        window = None if self.targets is None else self.targets.window
        if window is not None and self.phase == Phase.INTERCEPT and t >= window.t_close - 1e-9:
            self.feel_contact(t, arm, p_ball, v_ball)  # the window closed without a touch
        self._update_phase(t, p_ball)
        follow = self._follows_through(t, arm, p_ball, v_ball)
        if self.phase in (Phase.WAITING, Phase.FROZEN) or self._ramp_done:
            dq_des = np.zeros(7)
        elif follow:
            dq_des = self._follow_through(t, q, arm)
        elif self.phase == Phase.SETTLE:
            dq_des = self._settle(t, q, arm, p_ball, v_ball)
        else:
            dq_des = self._track(t, q, arm, p_ball, v_ball)
        if self.body is not None and self.phase in (Phase.SETTLE, Phase.LEVEL_AND_HOLD):
            dq_des = self._clear_of_itself(q, dq_des)
        if self.limiter is not None:
            dq = self.limiter(dq_des, q)
        elif self.max_speed is not None:
            dq = _guarded(dq_des, self.max_speed)
        else:
            dq = dq_des
        # the commands are fresh arrays, never changed after they are returned: kept as they are
        self._dq_before, self._dq_last = self._dq_last, dq
        if self.replan_enabled:
            self._watch_separation(t, arm, p_ball, v_ball)
        resting = self.limiter is None or self.limiter.at_rest
        if self._ramp_done and resting and self.arm_stopped_t is None:
            self.arm_stopped_t = t
        if self.phase == Phase.FROZEN and self.limiter is None:
            dq = np.zeros(7)  # the ideal arm freezes at once; a Panda brakes within limits
        self._p_tip_last = arm.p_world_tip[0].copy()
        self._v_tip_expected = K.linear_velocity(arm.J_world_tip[0], dq)  # for _tip_drift
        return dq

    BODY_LOOKAHEAD = 0.05  # s: the command is checked this far ahead (a Panda's braking)

    def _clear_of_itself(self, q: np.ndarray, dq: np.ndarray) -> np.ndarray:
        """``dq`` unless the configuration it leads to ``BODY_LOOKAHEAD`` later has two
        parts of the robot overlapping (capsules, which contain the meshes) and closer
        than now: then a stop (zeros; ``panda``'s limiter brakes to it within Franka's
        limits, hence the look ahead). A ball that then rolls off is ``dropped`` - what
        a real arm that refuses to fold into itself would do."""
        after = self.body(q + self.BODY_LOOKAHEAD * dq)
        if after >= 0.0 or after >= self.body(q):
            return dq
        return np.zeros(7)

    # -- bounces and replanning ---------------------------------------------------------

    SEPARATION_GAP = 0.003  # m between ball and face that counts as "off the paddle"
    SEPARATION_TICKS = 3  # consecutive ticks off the paddle before a replan is asked for

    @property
    def arm_state(self) -> tuple[np.ndarray, np.ndarray]:
        """The last command (joint velocity [rad/s]) and its rate [rad/s^2]: the state
        a replan starts from."""
        return self._dq_last.copy(), (self._dq_last - self._dq_before) / self.physics.dt

    def _watch_separation(self, t: float, arm: ArmKinematics, p_ball: np.ndarray,
                          v_ball: np.ndarray | None = None) -> None:
        """After the planned contact, ask for a replan (``needs_replan``) when the
        ball, having touched the face, has been off it - bounced, or rolled over
        the rim - for ``SEPARATION_TICKS`` ticks: once per separation. While the
        paddle settles a ball, only a hop higher than ``SETTLE_HOP`` asks (the
        settling takes the small ones)."""
        if self.targets is None or self.phase not in (
                Phase.DECELERATE, Phase.LEVEL_AND_HOLD, Phase.SETTLE):
            self._separated_ticks = 0
            return
        if self.stop_started_t is not None or self._behaviour_t is not None:
            return  # letting go on purpose (drop / roll / toss), or stopping
        height, lateral = K.face_offsets(p_ball, arm.p_world_tip[0], arm.R_world_face[0])
        gap = height - self.standoff
        off = gap > self.SEPARATION_GAP or lateral > self.paddle_radius
        if gap <= self.physics.contact_tolerance and not off:
            self._touched = True
        self._separated_ticks = self._separated_ticks + 1 if off else 0
        if self._separated_ticks >= self.SEPARATION_TICKS and self._touched:
            self._touched = False
            if self.phase == Phase.SETTLE and v_ball is not None:
                up = (v_ball - self._dq_tip(arm)) @ arm.R_world_face[0, :, 2]
                if up <= 0.0 or up * up / (-2.0 * self.physics.g_world[2]) < self.SETTLE_HOP:
                    return
            self.needs_replan = True

    def felt_touch(self) -> None:
        """The paddle felt the ball (the camera's catcher: the wrist's force sensing):
        the next separation asks for a replan, even after a touch before the planned
        intercept (the ball met early, along the normal where the estimate was off)."""
        self._touched = True

    def retarget(self, t: float, targets: CatchTargets | None) -> None:
        """Follow a new plan from tick ``t`` on (a replan after a bounce). With
        ``None`` (nothing reachable within the limits) the paddle settles: it
        turns level and waits under the ball (``SETTLE``); the next separation
        asks for a replan again."""
        self.needs_replan = False
        self._separated_ticks = 0
        self.stop_started_t = self.rest_since_t = self._behaviour_t = None
        self._ramp_done = False
        if targets is None:
            if self.phase != Phase.SETTLE:
                self._settle_z = None
            self.phase = Phase.SETTLE
            return
        self.targets = targets
        self._anchored = False
        self._on_face_ticks = 0
        t_end = targets.t_c if targets.window is None else targets.window.t_close
        self.phase = Phase.INTERCEPT if t < t_end else Phase.DECELERATE

    def feel_contact(self, t: float, arm: ArmKinematics, p_ball: np.ndarray,
                     v_ball: np.ndarray) -> None:
        """The paddle felt the ball at ``t`` (or the closing window ended): with a
        closing window, stage 2 starts now, its ball reference from the window's
        believed ball (its path, not ``p_ball`` and ``v_ball``: the face turned with
        that path, so stage 2's first push is along the face), along the normal where
        the face is and as fast as it closed (the ball stuck to it); without one, or
        outside stage 1, nothing changes."""
        window = None if self.targets is None else self.targets.window
        if self.phase != Phase.INTERCEPT or window is None:
            return
        self.phase = Phase.DECELERATE
        p_ball, v_ball = window.ball_at(t, self.intercept_offset)
        # along the normal the ball is where the face holds it, moving as the face does
        n = arm.R_world_face[0, :, 2]
        p_face = arm.p_world_tip[0] + self.standoff * n
        p_ball = p_ball + n * float((p_face - p_ball) @ n)
        v_ball = v_ball + window.closing_speed * n
        self._anchor(t, arm, p_ball, v_ball, window.ball_open[6:9])

    def _on_face(self, arm: ArmKinematics, p_ball: np.ndarray) -> bool:
        height, lateral = K.face_offsets(p_ball, arm.p_world_tip[0], arm.R_world_face[0])
        return (height - self.standoff <= self.physics.contact_tolerance
                and lateral <= self.paddle_radius)

    def _anchor(self, t: float, arm: ArmKinematics, p_ball: np.ndarray, v_ball: np.ndarray,
                a_ball: np.ndarray | None = None) -> None:
        """Restart the stage-2 ball reference from the ball's measured state at t (its
        acceleration ``a_ball``, or the plan's at the intercept)."""
        br = self.targets.ball_ref
        n = arm.R_world_face[0, :, 2][None].copy()
        a_c = br.a_c.copy() if a_ball is None else np.array(a_ball, dtype=float)[None]
        ball_ref = BallStopReference(np.array([t]), br.slowdown.copy(), p_ball[None].copy(),
                                     v_ball[None].copy(), a_c, n)
        self.targets = dataclasses.replace(self.targets, t_c=t, ball_ref=ball_ref)
        self._n_prev = n
        self._anchored = True

    ANCHOR_TIME = 0.01  # s the ball must rest on the face before stage 2 follows it (partial match)
    SETTLE_HOP = 0.05  # m: while settling, a hop at least this high is replanned for
    SETTLE_GAIN = 10.0  # 1/s: settling is unhurried, so the joint-limit filter stays idle
    SETTLE_TILT = 0.3  # s/m: face tilt per sideways ball speed while settling

    def _settle(self, t, q, arm, p_ball, v_ball) -> np.ndarray:
        """Keep the face under the ball while it bounces itself out.

        A ball bouncing on a still face loses a factor e of its normal speed at
        each bounce until the stickiness absorbs it; on a frictionless face it
        keeps its sideways speed, so the face (i) waits under the point where the
        ball will come down next, moving with the ball's sideways velocity, and
        (ii) tilts against that velocity, ``n ~ (-k v_x, -k v_y, 1)``, so each
        bounce - and, once the ball rests on it, the face itself - takes some of
        it away. All of it slowly (gain ``SETTLE_GAIN``), at the height the face
        had. Once the ball rests on the face (slower than ``level_speed``) and the
        face is level (within the controller's ``level_tilt``, as after any catch)
        for ``level_hold``, the arm stops."""
        if self._settle_z is None:
            self._settle_z = float(arm.p_world_tip[0, 2])
        ctrl = self.controller
        tilt = math.acos(min(max(float(arm.R_world_face[0, 2, 2]), -1.0), 1.0))
        at_rest = (tilt < ctrl.level_tilt and self._on_face(arm, p_ball)
                   and _norm3(v_ball - self._dq_tip(arm)) < ctrl.level_speed)
        self._settled_ticks = self._settled_ticks + 1 if at_rest else 0
        if self._settled_ticks * self.physics.dt >= ctrl.level_hold and self.stop_started_t is None:
            # at rest on a level face: stop, as after any catch
            self.stop_started_t = t
            self.needs_replan = False
        # where the ball comes down to the face's height next (now, if it is on it)
        ref, out, _ = self._ref_buffers
        K.settle_into(p_ball, v_ball, self._settle_z, self.standoff, -self.physics.g_world[2],
                      self.SETTLE_TILT, *out)
        return self._scaled(self._track_reference(q, arm, ref, gain=self.SETTLE_GAIN), t)

    def _follows_through(self, t, arm, p_ball, v_ball) -> bool:
        """A partial match after contact: the paddle follows through along the
        planned (scaled) stopping path, as the planner checked it, until the ball
        has rested on the face for ``ANCHOR_TIME`` - then stage 2 restarts from the
        ball's measured state (:meth:`_anchor`) - or a replan takes over."""
        if (self.targets is None or self.targets.match == 1.0 or self._anchored
                or self.phase not in (Phase.DECELERATE, Phase.LEVEL_AND_HOLD)):
            return False
        n = arm.R_world_face[0, :, 2]
        resting = (self._on_face(arm, p_ball)
                   and abs((v_ball - self._dq_tip(arm)) @ n) < self.physics.stickiness)
        self._on_face_ticks = self._on_face_ticks + 1 if resting else 0
        if self._on_face_ticks * self.physics.dt >= self.ANCHOR_TIME:
            self._anchor(t, arm, p_ball, v_ball)
            return False
        return True

    def _follow_through(self, t, q, arm) -> np.ndarray:
        """Partial match, after contact: the tip follows through along the planned
        stopping path, normal held (what the planner checked against the limits)."""
        br = self.targets.ball_ref
        ref = tuple(np.empty(3) for _ in range(4))
        K.follow_through_into(t, self.physics.dt, br.t_c[0], br.slowdown[0], br.p_c[0], br.v_c[0],
                              br.a_c[0], br.n_c[0], self.standoff, *ref)
        return self._track_reference(q, arm, TipReference(*(x[None] for x in ref)))

    def _track_reference(self, q, arm, ref: TipReference, gain: float | None = None) -> np.ndarray:
        g = self.controller.gains
        k_p, k_n = (g.k_position, g.k_normal) if gain is None else (gain, gain)
        dq = np.empty(7)
        J5, e_p, e_n, joint_scale = self._track_buffers
        K.track_into(arm.p_world_tip[0], arm.R_world_face[0], arm.J_world_tip[0], q,
                     ref.p_d[0], ref.v_d[0], ref.n_d[0], ref.w_d[0], self.q_rest,
                     self.length_scale, k_p, k_n, g.k_null, g.damping,
                     joint_scale, self.q_range, g.limit_zone, self._work, J5, dq, e_p, e_n)
        return dq

    def _dq_tip(self, arm: ArmKinematics) -> np.ndarray:
        """Tip velocity of the last command [m/s]."""
        return K.linear_velocity(arm.J_world_tip[0], self._dq_last)

    def _track(self, t, q, arm, p_ball, v_ball) -> np.ndarray:
        joint = self.targets.joint_dq
        if self.phase == Phase.INTERCEPT and joint is not None:
            # stage 1 in joint space: the planned motion's command of this tick (the
            # camera's intercept_offset moves the spline only: a joint plan is replanned)
            k = min(max(round((t - self.targets.t_start) / self.physics.dt), 0),
                    len(joint) - 1)
            return joint[k].copy()
        ref = self._reference(t, arm, p_ball, v_ball)
        if self.phase in (Phase.DECELERATE, Phase.LEVEL_AND_HOLD):
            ref.v_d[0] += self._tip_drift(arm)
        return self._scaled(self._track_reference(q, arm, ref), t)

    def _tip_drift(self, arm: ArmKinematics) -> np.ndarray:
        """(3,) [m/s] the tip velocity the last command gave to first order (J dq) less
        the tip's motion over that tick: the arc a constant joint velocity sweeps (the
        arm's centripetal terms, about (1/2) dJ/dt dq dt: 5-15 mm/s a tick at the
        ideal arm's stage-2 speeds). Stage 2 commands the ball's velocity plus the
        deceleration of one tick, and the ball on the face moves as the face does: left
        uncorrected, that drift adds up tick by tick (the ``side`` demo's ball came to
        rest 3.5 cm further along its stopping path than planned, the hand 2 cm into the
        ground), while the planner's rollout, which tracks the stopping path itself,
        never sees it. Added to the next command, it keeps the ball on the planned
        path. Zero before the first tick."""
        if self._p_tip_last is None:
            return np.zeros(3)
        moved = (arm.p_world_tip[0] - self._p_tip_last) / self.physics.dt
        return self._v_tip_expected - moved

    # -- phases ---------------------------------------------------------------------------

    def _update_phase(self, t: float, p_ball: np.ndarray) -> None:
        r = self.physics.ball_radius
        inside = _norm3(p_ball) <= self.workspace_radius + r
        self.ball_entered |= bool(inside)
        if self.phase == Phase.FROZEN or self.targets is None:
            return
        left = self.ball_entered and not inside
        grounded = p_ball[2] <= r + 1e-3 and t > self.targets.t_c
        if self.phase != Phase.WAITING and (left or grounded) and self.arm_stopped_t is None:
            self.phase, self.frozen_t = Phase.FROZEN, t
            return
        if self.phase == Phase.WAITING and t >= self.targets.t_start - 1e-9:
            self.phase = Phase.INTERCEPT
        if (self.phase == Phase.INTERCEPT and self.targets.window is None
                and t >= self.targets.t_c - 1e-9):
            self.phase = Phase.DECELERATE
            self._n_prev = self.targets.ball_ref.n_c.copy()
        if self.phase == Phase.DECELERATE and t >= self.targets.t_rest - 1e-9:
            self.phase = Phase.LEVEL_AND_HOLD
            if self.controller.after == "drop":
                self.stop_started_t = t

    def _scaled(self, dq: np.ndarray, t: float) -> np.ndarray:
        """``dq`` scaled down by the stop ramp (itself until a stop starts)."""
        scale = self._stop_scale(t)
        return dq if scale == 1.0 else dq * scale

    def _stop_scale(self, t: float) -> float:
        if self.stop_started_t is None:
            return 1.0
        s = (t - self.stop_started_t) / max(self.controller.stop_duration, 1e-9)
        if s >= 1.0:
            self._ramp_done = True
            return 0.0
        return float(1.0 - smoothstep7(np.array(s))[0])

    # -- references -----------------------------------------------------------------------

    def _reference(self, t: float, arm: ArmKinematics, p_ball, v_ball) -> TipReference:
        """The tick's tip reference, from the compiled kernels (batch-of-one arrays)."""
        dt = self.physics.dt
        ref, out, ball_ref = self._ref_buffers
        window = self.targets.window
        if self.phase == Phase.INTERCEPT and window is not None and t >= window.t_open - 1e-9:
            window.reference_into(t, dt, self.intercept_offset, self.standoff, *out)
            return ref
        if self.phase == Phase.INTERCEPT:
            sp = self.targets.spline
            K.spline_into(t, dt, sp.t0[0], sp.t_c[0], sp.coeffs[0], sp.n0[0], sp.axis[0],
                          sp.angle[0], *out)
            if self.intercept_offset is not None:
                out[0][:] += self.intercept_offset[0]
                out[1][:] += self.intercept_offset[1]
            return ref
        ctrl = self.controller
        br = self.targets.ball_ref
        K.stop_into(t, br.t_c[0], br.slowdown[0], br.p_c[0], br.v_c[0], br.a_c[0], *ball_ref)
        if self.ball_accel_offset is not None:
            ball_ref[2][:] += self.ball_accel_offset
        if self.phase == Phase.LEVEL_AND_HOLD and ctrl.after in ("roll", "toss"):
            special = self._behaviour_reference(t, arm, p_ball[None], v_ball[None],
                                                tuple(x[None] for x in ball_ref))
            if special is not None:
                return special
        K.decelerate_into(
            p_ball, v_ball, *ball_ref, br.n_c[0], self._n_prev[0], self.physics.g_world,
            self.standoff, dt, ctrl.ball_kp, ctrl.ball_kd, ctrl.force_floor,
            K.feedback_weight(t - self.targets.t_c, ctrl.feedback_ramp), ctrl.max_normal_rate, *out,
        )
        self._n_prev = ref.n_d.copy()
        if self.phase == Phase.LEVEL_AND_HOLD and self.stop_started_t is None:
            self._watch_rest(t, arm, v_ball[None])
        return ref

    def _watch_rest(self, t: float, arm: ArmKinematics, v_ball: np.ndarray) -> None:
        """Start the stop once the ball is at rest on a level paddle (or on timeout)."""
        ctrl = self.controller
        tilt = math.acos(min(max(float(arm.R_world_face[0, 2, 2]), -1.0), 1.0))
        v_paddle_rel = _norm3(v_ball[0])
        at_rest = (v_paddle_rel < ctrl.level_speed and tilt < ctrl.level_tilt
                   and not self.rest_unseen)
        if not at_rest:
            self.rest_since_t = None
        elif self.rest_since_t is None:
            self.rest_since_t = t
        timed_out = t >= self.targets.t_rest + ctrl.level_timeout
        settled = self.rest_since_t is not None and t - self.rest_since_t >= ctrl.level_hold
        if settled and ctrl.after in ("roll", "toss"):
            self._behaviour_t = t
            self._hold_p = arm.p_world_tip.copy()
        elif settled or timed_out:
            self.stop_started_t = t

    def _behaviour_reference(self, t, arm, p_ball, v_ball, ball_ref) -> TipReference | None:
        """``roll``: tilt the level paddle by ``roll_tilt`` and stop; ``toss``: push the
        ball up and sideways to ``toss_speed`` and stop (it flies off)."""
        if self._behaviour_t is None:
            return None
        ctrl, dt = self.controller, self.physics.dt
        tau = t - self._behaviour_t
        if ctrl.after == "roll":
            duration = 0.4
            s, ds = smoothstep7(np.array([tau / duration]))
            angle = ctrl.roll_tilt * s
            axis = np.array([[0.0, 1.0, 0.0]])  # tilt toward +x, away from the base
            n_d = np.concatenate([np.sin(angle), [0.0], np.cos(angle)])[None]
            w_d = axis * (ctrl.roll_tilt * ds / duration)
            if tau >= duration and self.stop_started_t is None:
                self.stop_started_t = t
            return TipReference(self._hold_p, np.zeros((1, 3)), n_d, w_d)
        duration = 0.15
        direction = normalize(np.array([[0.0, -np.sign(self._hold_p[0, 1] or 1.0), 1.0]]))
        s, ds = smoothstep7(np.array([tau / duration]))
        a_cmd = direction * (ctrl.toss_speed * ds / duration)
        if tau >= duration and self.stop_started_t is None:
            self.stop_started_t = t
        ref = (p_ball, v_ball, a_cmd)
        out = decelerate_reference(
            p_ball, v_ball, ref, self._n_prev, self._n_prev, self.physics.g_world,
            self.standoff, dt, 0.0, 0.0, ctrl.force_floor,
        )
        self._n_prev = out.n_d
        return out
