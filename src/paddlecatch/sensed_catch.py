"""The built-in catcher with ``camera`` sensing: what it believes about the ball, and
when it plans.

The world steps the true ball (drag as ``system.physics`` says); the catcher sees
only the camera's estimate (:class:`~paddlecatch.sensing.camera_sensor.CameraSensor`)
and the planner predicts with the *estimator's* drag (:func:`planning_system`).
Per 1 ms tick, before the catcher's tick, :meth:`SensedCatch.see`:

1. shows the true ball to the camera and reads the estimate at the tick's time;
2. on a tick where a frame arrived, while the paddle has not yet met the ball:
   * **the first plan** once the estimate is good enough
     (:meth:`~paddlecatch.sensing.estimator.BallFilter.ready`: the largest standard
     deviation of the position under ``ready_sigma_p``, of the velocity under
     ``ready_sigma_v``; for a profile that catches over bounces, ``panda``, under
     ``replan.bounces_ready_sigma_*``: a younger estimate);
   * **a new plan** when the ball's predicted position at the plan's intercept time
     moves by more than ``replan.tol_position_m``, or its velocity there by more
     than ``replan.tol_velocity_mps``, and stage 1's end is at least
     ``replan.min_lead_s`` away. While the arm waits a plan starts from rest; once
     it moves, from its current joint velocity and acceleration (stage 1's spline
     starts from the tip's motion now: the commanded velocity does not jump). A
     plan that finds no intercept leaves the last one standing;
   * each adopted plan of full velocity matching gets a **closing window**
     (:mod:`paddlecatch.control.window`, ``replan.window_s``,
     ``replan.closing_speed_mps``): stage 1 ends before the intercept, matched to
     the believed ball but short of it along the normal, and the paddle then
     closes on it slowly, so that millimetres of estimation error along the normal
     become a soft contact a few milliseconds early or late;
   * between plans, stage 1's end (and, in the window, the window's path) follows
     the estimate, smoothed (``replan.offset_tau_s``, ``replan.window_tau_s``);
3. from the tick the paddle feels the ball (the face pushed it, or the ball is in
   it: the wrist's force sensing, Franka's external wrench estimate, not the
   camera) stage 2 starts (:meth:`~paddlecatch.control.catcher.Catcher.feel_contact`)
   and the ball is believed to ride on the face: the catcher's ball is the
   stage-2 reference across the face and the face itself along its normal (the
   filter's free flight is wrong on the paddle, and the camera's millimetres
   would push the face into the ball); until a measurement shows it
   more than ``replan.separation_m`` (at least ``SEPARATION_SIGMAS`` times the
   camera's noise) off the face as it was at the frame's instant (a bounce): then the filter
   starts again from the next frames, and the catcher rides on the paddle's
   belief until it has. Meanwhile the camera's frames steer the ball it sees drift
   across the face back to the reference, then let go so that the face comes
   level (:meth:`SensedCatch._steer`, :mod:`paddlecatch.sensing.on_face`);
4. every contact the paddle feels goes to the filter, which applies it to every
   prediction across its tick (:mod:`paddlecatch.sensing.face_contact`: the ball put
   on the disc, then bounced or stuck as the face's restitution says): after a
   partial match's first contact (``panda``, the ball bounces 5-12 times before it
   rests) the catcher reads that estimate - a new flight after each bounce, the
   episode replanning from it as with perfect sensing - and, while the ball rests on
   the face, reads it through a dead zone of the estimate's own uncertainty
   (:meth:`SensedCatch._rest_deadband`), so that the settling finds it at rest.

Plans are made at frame instants, synchronously here (the simulation is
deterministic); each records its wall time (``planning_ms``), which a real-time
loop would have to fit in the frame. ``tests/test_sensed_catch.py``.
"""

from __future__ import annotations

import copy
import dataclasses
from typing import NamedTuple

import numpy as np

from paddlecatch.ball.kernels import predict_flight_fast
from paddlecatch.ball.physics import Disc
from paddlecatch.ball.state import BallState
from paddlecatch.control import kernels as K
from paddlecatch.control.catcher import Catcher, CatchTargets
from paddlecatch.control.phases import Phase
from paddlecatch.control.splines import smoothstep7
from paddlecatch.control.tracking import ArmKinematics
from paddlecatch.control.window import open_window, window_start
from paddlecatch.identity_cache import by_identity
from paddlecatch.planning.intercept import PlanResult
from paddlecatch.planning.realtime import plan_realtime
from paddlecatch.planning.system import CatchSystem
from paddlecatch.sensing import make_sensor
from paddlecatch.sensing.config import SensingConfig
from paddlecatch.sensing.face_contact import FaceContact
from paddlecatch.sensing.flight_model import flight_step
from paddlecatch.sensing.on_face import (
    FACE_KD,
    FACE_KP,
    RELEASE_HOLD_S,
    RELEASE_SPEED,
    RELEASE_TAU_S,
    STEER_MAX_S,
    OnFaceTracker,
)

IN_FLIGHT = (Phase.WAITING, Phase.INTERCEPT)
FACE_HISTORY = 250  # ticks of the face's poses kept (longer than any camera latency)
SEPARATION_SIGMAS = 4.0  # a frame this many noise sigmas off the face (at least) is a bounce
RESTING_FELT_S = 0.02  # s: the paddle felt the ball this long without a break: it rests on it
REST_SIGMAS = 2.0  # the across-face speed within this many sigmas of the estimate reads as rest


@by_identity
def planning_system(system: CatchSystem, drag: bool, drag_coefficient: float,
                    min_lead_time: float | None = None) -> CatchSystem:
    """``system`` with the physics the estimator assumes (its drag): what the planner
    predicts the ball's path with; ``min_lead_time`` [s] (None: the planner's own) the
    earliest intercept after a plan from the waiting arm."""
    if min_lead_time is not None and min_lead_time != system.planner.min_lead_time:
        planner = dataclasses.replace(system.planner, min_lead_time=min_lead_time)
        system = dataclasses.replace(system, planner=planner)
    if system.physics.drag == drag and (
            not drag or system.physics.drag_coefficient == drag_coefficient):
        return system
    physics = dataclasses.replace(system.physics, drag=drag, drag_coefficient=drag_coefficient)
    return dataclasses.replace(system, physics=physics)


class PlanRecord(NamedTuple):
    """One plan the camera's catcher made.

    Attributes:
        t: when [s]; result: the planner's result; adopted: the catcher follows it;
        why: ``first``, ``moved`` (the intercept moved) or ``retry`` (no plan yet).
    """

    t: float
    result: PlanResult
    adopted: bool
    why: str


class SensedCatch:
    """The camera, its estimate and the plans of one episode (stateful).

    Args:
        system: the episode's (true) system; sensing: the camera mode's configuration.

    Attributes:
        sensor: the :class:`~paddlecatch.sensing.camera_sensor.CameraSensor`;
        plans: :class:`PlanRecord` of every plan, in order;
        plan: the last adopted plan's result (None until the first).
        contact_t: the first tick the paddle touched the ball in the catcher's belief.
    """

    def __init__(self, system: CatchSystem, sensing: SensingConfig) -> None:
        est = sensing.estimator
        self.system = system
        self.cfg = sensing.replan
        lead = None if system.profile.recover_bounces else self.cfg.intercept_lead_s
        self.planner_system = planning_system(system, est.drag, est.drag_coefficient, lead)
        self.sensor = make_sensor("camera", sensing.camera, est, system.physics)
        self.plans: list[PlanRecord] = []
        self.plan: PlanResult | None = None
        self._n_frames = 0
        self.contact_t: float | None = None
        # (p_est, v_est, p_true, v_true) at the first touch or the planned intercept
        self.at_intercept: tuple | None = None
        self._riding = False  # the ball is believed to ride on the face
        self._has_ridden = False
        self._slide = OnFaceTracker()  # where the ball rides across the face
        # the first plan's criterion: the estimator's, or a younger estimate for a
        # profile that catches over bounces (ReplanConfig.bounces_ready_sigma_*)
        self._ready = ((self.cfg.bounces_ready_sigma_p_m, self.cfg.bounces_ready_sigma_v_mps)
                       if system.profile.recover_bounces else (None, None))
        # off the face: farther than the camera's noise would put it (4 sigma; with 1 cm
        # frames the 1.5 cm default saw bounces that were not, and let go of the ball)
        self._separation = max(self.cfg.separation_m, SEPARATION_SIGMAS * sensing.camera.noise_m)
        self._released = False  # the across-face steering has let go (_steer)
        self._slow_since: float | None = None
        self._faces: dict[int, tuple] = {}  # tick -> the face's centre and normal then
        self._ref = tuple(np.empty(3) for _ in range(3))  # the stage-2 reference's p, v, a
        self._plan_t = 0.0
        self._end: tuple = (np.inf, None, None)  # stage 1's end: t [s], the ball's p, v there
        self._delta = (np.zeros(3), np.zeros(3))  # stage 1's smoothed end offset (p, v)
        self._delta_target: tuple | None = None
        self._blends: list[tuple[Catcher, float]] = []  # older plans' catchers, retarget times
        self._tip_prev: np.ndarray | None = None  # the disc's centre at the last tick
        self._coast: tuple | None = None  # (t, the last estimate) in free flight (_partial)
        self._contact: FaceContact | None = None  # the last contact the paddle felt
        self._felt_ticks = 0  # ticks in a row the paddle has felt the ball
        self._rest_p: np.ndarray | None = None  # where the ball came to rest (_rest_deadband)

    @property
    def last_result(self) -> PlanResult | None:
        """The last plan's result, adopted or not (None before the first)."""
        return self.plans[-1].result if self.plans else None

    def see(self, t: float, q: np.ndarray, arm: ArmKinematics, p_ball_world: np.ndarray,
            v_ball_world: np.ndarray, catcher: Catcher, touched: bool = False
            ) -> tuple[np.ndarray, np.ndarray]:
        """The ball the catcher believes in at ``t`` [s] (p [m], v [m/s], world), given the
        true one (shown to the camera only) and whether the paddle felt the ball in the
        last tick (``touched``); plans and retargets ``catcher`` (see the module
        docstring)."""
        if touched:
            self._contact = self._felt_contact(t, arm, catcher)
            self.sensor.felt(self._contact)
            if self.plan is not None and self.plan.plan.match < 1.0:
                catcher.felt_touch()  # a bounce before the planned intercept is one too
        self._felt_ticks = self._felt_ticks + 1 if touched else 0
        self._tip_prev = arm.p_world_tip[0].copy()
        sensed = self.sensor.observe(t, p_ball_world, v_ball_world)
        if (self.at_intercept is None and self.plan is not None
                and (touched or t >= self.plan.plan.t_c - 0.5 * self.system.physics.dt)):
            self.at_intercept = (sensed.p_world, sensed.v_world, np.array(p_ball_world),
                                 np.array(v_ball_world))
        frame = len(self.sensor.frames) > self._n_frames
        self._n_frames = len(self.sensor.frames)
        if touched and catcher.phase == Phase.INTERCEPT:
            catcher.feel_contact(t, arm, sensed.p_world, sensed.v_world)  # within the window
        if catcher.phase not in IN_FLIGHT or self.contact_t is not None:
            if self.contact_t is None:
                self.contact_t = t
            if self.plan is not None and self.plan.plan.match < 1.0:
                return self._partial(t, sensed, catcher)
            return self._on_face(t, sensed.p_world, sensed.v_world, arm, catcher, touched)
        if frame and self.sensor.ready(*self._ready):
            self._maybe_plan(t, q, sensed.p_world, sensed.v_world, catcher)
            if self.plan is not None:
                self._learn_offset(t, sensed.p_world, sensed.v_world, catcher)
        self._offset_reference(t, catcher)
        return sensed.p_world, sensed.v_world

    # -- stage 1 follows the estimate ----------------------------------------------------

    def _learn_offset(self, t: float, p: np.ndarray, v: np.ndarray, catcher: Catcher) -> None:
        """The ball's predicted state at stage 1's end less the plan's: what stage 1's
        end must move by (target of the smoothed offset). In a closing window the
        estimate now less the window's path now, as the same offset at the window's
        start (``dp + (t - t_end) dv``): the window keeps following the estimate."""
        t_end, p_end, v_end = self._end
        if t_end - t > 0.0:
            path = predict_flight_fast(BallState.at(p, v), t_end - t,
                                       self.planner_system.physics)
            self._delta_target = (path[-1, 0:3] - p_end, path[-1, 3:6] - v_end)
            return
        window = catcher.targets.window if catcher.targets is not None else None
        if window is None or catcher.phase != Phase.INTERCEPT:
            return
        p_w, v_w = window.ball_at(t)
        dv = v - v_w
        self._delta_target = (p - p_w - (t - t_end) * dv, dv)

    def _offset_reference(self, t: float, catcher: Catcher) -> None:
        """Stage 1's reference moved by the smoothed offset (dp, dv) as
        ``s(t) (dp + (t - t_c) dv)``, s a degree-7 smooth step from the plan's time to its
        intercept: it starts at zero with zero rate, and reaches the intercept with the
        position moved by dp and the velocity by dv. The offset follows its target with
        the time constant ``replan.offset_tau_s`` (no step in the reference); in a
        closing window with ``replan.window_tau_s`` (the estimate's frame-to-frame
        millimetres, followed faster, would shake the paddle by centimetres per second)."""
        if self.plan is None or self._delta_target is None:
            return
        dt = self.system.physics.dt
        in_window = t >= self._end[0]
        a = min(1.0, dt / (self.cfg.window_tau_s if in_window else self.cfg.offset_tau_s))
        dp, dv = self._delta
        dp += a * (self._delta_target[0] - dp)
        dv += a * (self._delta_target[1] - dv)
        t_end = self._end[0]
        t0 = self._plan_t
        span = max(t_end - t0, 1e-3)
        s, ds = (float(x[0]) for x in smoothstep7(np.array([(t - t0) / span])))
        ds /= span
        shift = dp + (t - t_end) * dv
        catcher.intercept_offset = (s * shift, ds * shift + s * dv)

    # -- plans -------------------------------------------------------------------------

    def _moved(self, t: float, p: np.ndarray, v: np.ndarray) -> bool:
        """Whether the ball's predicted state at the plan's intercept moved past the tolerances."""
        plan = self.plan.plan
        path = predict_flight_fast(BallState.at(p, v), plan.t_c - t, self.planner_system.physics)
        dp = float(np.linalg.norm(path[-1, 0:3] - plan.p_ball))
        dv = float(np.linalg.norm(path[-1, 3:6] - plan.v_ball))
        return dp > self.cfg.tol_position_m or dv > self.cfg.tol_velocity_mps

    def _maybe_plan(self, t, q, p, v, catcher: Catcher) -> None:
        if self.plan is None:
            why = "first" if not self.plans else "retry"
        elif self._end[0] - t < self.cfg.min_lead_s or (
                catcher.phase != Phase.WAITING and not self.cfg.while_moving):
            return  # too late: the last plan stands
        elif self._moved(t, p, v):
            why = "moved"
        else:
            return
        ball = BallState.at(p, v)
        if catcher.phase == Phase.WAITING:  # the arm is at rest where it started
            q_now = None if np.array_equal(q, self.system.q_start) else q
            result = plan_realtime(self.planner_system, ball, t, q_now,
                                   face=None if self.plan is None else catcher.face)
        else:
            dq_now, ddq_now = catcher.arm_state
            result = plan_realtime(self.planner_system, ball, t, q, dq_now=dq_now,
                                   ddq_now=ddq_now, face=catcher.face)
        adopted = result.plan is not None
        self.plans.append(PlanRecord(t, result, adopted, why))
        if not adopted:
            return
        self.plan = result
        self._plan_t = t
        self._delta = (np.zeros(3), np.zeros(3))
        self._delta_target = None
        targets = self._targets(result.plan, t, ball)
        if catcher.phase == Phase.WAITING:
            catcher.targets = targets  # the phase moves on at its t_start
        else:
            if catcher.limiter is None:  # the ideal arm: blend from the old plan's command
                self._blends.append((copy.deepcopy(catcher), t))
            catcher.retarget(t, targets)

    def _targets(self, plan, t: float, ball: BallState) -> CatchTargets:
        """The catcher's targets of ``plan`` made at ``t`` from the believed ``ball``:
        with a closing window (``replan.window_s`` > 0, a full velocity match), stage 1
        ends at the window's start (:func:`~paddlecatch.control.window.open_window`).
        Sets the state stage 1's end follows the estimate to (``_end``)."""
        targets = CatchTargets.of(plan)
        self._end = (plan.t_c, plan.p_ball, plan.v_ball)
        cfg = self.cfg
        if cfg.window_s <= 0.0 or plan.match < 1.0:
            return targets
        start = window_start(plan.spline, plan.t_c, cfg.window_s, t)
        if start is None:
            return targets
        t0, width = start
        path = predict_flight_fast(ball, plan.t_c - width - t, self.planner_system.physics)
        spline, window = open_window(plan.spline, plan.t_c, t0, path[-1], self.system.standoff,
                                     cfg.closing_speed_mps, width, plan.slowdown)
        self._end = (window.t_open, path[-1, 0:3].copy(), path[-1, 3:6].copy())
        return dataclasses.replace(targets, t_start=t0, spline=spline, window=window)

    def tick(self, catcher: Catcher, t: float, q: np.ndarray, arm: ArmKinematics,
             p: np.ndarray, v: np.ndarray) -> np.ndarray:
        """The catcher's command at ``t`` (7,) [rad/s]. For ``blend_s`` after a retarget
        of the moving ideal arm, the command blends from the old plan's to the new one's
        along a degree-7 smooth step (the new stage-1 spline starts from the tip's
        velocity and acceleration, but its face normal from rest, which alone would
        jump the joint velocities); retargets within that time chain their blends, the
        older plans' catchers ticking on until their weight is gone. (``panda``: its
        limiter keeps the command continuous and within Franka's limits.)"""
        dq = catcher.tick(t, q, arm, p, v)
        if not self._blends:
            return dq
        weights = [float(smoothstep7(np.array([(t - t0) / self.cfg.blend_s]))[0][0])
                   for _, t0 in self._blends]
        done = [i for i, w in enumerate(weights) if w >= 1.0]
        if done:  # everything before a finished blend no longer counts
            self._blends = self._blends[done[-1] + 1:]
            weights = weights[done[-1] + 1:]
        if not self._blends or any(c.phase not in IN_FLIGHT for c, _ in self._blends):
            self._blends = []
            return dq
        out = self._blends[0][0].tick(t, q, arm, p, v)
        for j, w in enumerate(weights):
            later = self._blends[j + 1][0].tick(t, q, arm, p, v) if j + 1 < len(self._blends) \
                else dq
            out = (1.0 - w) * out + w * later
        for c, _ in self._blends:
            c._dq_last = out
        catcher._dq_last = out  # the arm's motion, for the next replan
        return out

    # -- contact -----------------------------------------------------------------------

    def _felt_contact(self, t: float, arm: ArmKinematics, catcher: Catcher) -> FaceContact:
        """The contact the paddle felt in the tick ending at ``t``, with the disc as the
        catcher knows it: where it is now, its velocity over the tick as the world moves
        it (the centre's mean velocity, the angular velocity of the last command at the
        new pose), its size and its face's restitution."""
        p_tip = arm.p_world_tip[0]
        twist = arm.J_world_tip[0] @ catcher.arm_state[0]
        v_disc = twist[:3] if self._tip_prev is None else \
            (p_tip - self._tip_prev) / self.system.physics.dt
        paddle = self.system.robot.paddle
        disc = Disc(p_tip.copy(), arm.R_world_face[0].copy(), v_disc, twist[3:].copy(),
                    paddle.radius, paddle.thickness, paddle.restitution_curve, paddle.friction)
        return FaceContact(t, disc, self.system.physics.ball_radius,
                           self.system.physics.stickiness)

    def _rest_deadband(self, p: np.ndarray, v: np.ndarray, stopping: bool = False
                       ) -> tuple[np.ndarray, np.ndarray]:
        """The ball resting on the face as the catcher reads it (position [m], velocity
        [m/s]): along the normal as estimated (on the face, through the contacts);
        across it (the face is frictionless: the ball's own motion there, whatever the
        face does) with a dead zone of ``REST_SIGMAS`` standard deviations of the
        estimate - the velocity shrunk toward zero by that much (``u (1 - tau / |u|)``
        beyond ``tau``, zero within), the position held where the ball came to rest
        until the estimate leaves it by that much (then dragged along). The camera
        cannot tell a ball at rest from one drifting at a few millimetres per second:
        without the dead zone the settling would follow the estimate's noise - its
        tilt against the ball's velocity, its face under the ball's position - and
        never find the ball at rest (its own check: under 1 cm/s relative to the face,
        the face level within 0.01 degrees). Once the arm stops (``stopping``: the
        catcher found the ball at rest) the ball is at rest across the face: the face
        comes level as it stops, rather than tilting on against a drift the camera
        cannot confirm."""
        n = self._contact.normal_at(p)[1]
        T = np.eye(3) - np.outer(n, n)
        P = self.sensor.frames[-1].P_now

        def dead_zone(u: np.ndarray, cov: np.ndarray) -> np.ndarray:
            sigma = float(np.sqrt(max(np.linalg.eigvalsh(T @ cov @ T)[-1], 0.0)))
            tau, size = REST_SIGMAS * sigma, float(np.linalg.norm(u))
            return u * (0.0 if size <= tau else 1.0 - tau / size)

        v_n = float(v @ n) * n
        v_out = v_n if stopping else v_n + dead_zone(v - v_n, P[3:6, 3:6])
        if self._rest_p is None:
            self._rest_p = p.copy()
        d = T @ (p - self._rest_p)
        self._rest_p = self._rest_p + dead_zone(d, P[0:3, 0:3])
        p_out = p + T @ (self._rest_p - p)  # across the face: the held point
        return p_out, v_out

    def _partial(self, t: float, sensed, catcher: Catcher):
        """After the first contact of a partial match (``panda``: the ball bounces on
        the face, 5-12 times, before it rests): the catcher reads the estimate, which
        goes through every contact the paddle feels (a bounce is a new flight, a ball at
        rest on the face stays on it: :mod:`paddlecatch.sensing.face_contact`), and
        replans after a bounce as with perfect sensing (the episode's replans); stage
        1's estimate-following offset is the first plan's and is dropped. While the
        filter starts again (the ball struck the arm: its frames were gated), the last
        estimate, in free flight."""
        catcher.intercept_offset = None
        if not np.isnan(sensed.p_world[0]):
            self._coast = None
            if self._felt_ticks * self.system.physics.dt >= RESTING_FELT_S:
                return self._rest_deadband(sensed.p_world, sensed.v_world,
                                           catcher.stop_started_t is not None)
            self._rest_p = None
            return sensed.p_world, sensed.v_world
        dt = self.system.physics.dt
        if self._coast is None:
            last = self.sensor.last_estimate()
            if last is None:
                return sensed.p_world, sensed.v_world
            self._coast = last
        t_x, x = self._coast
        for _ in range(int(round((t - t_x) / dt))):
            x = flight_step(x, dt, self.planner_system.physics.g_world, self.sensor.k_drag_assumed)
        self._coast = (t, x)
        return x[0:3].copy(), x[3:6].copy()

    def _on_face(self, t, p, v, arm: ArmKinematics, catcher: Catcher, touched: bool):
        """The ball riding on the face (module docstring, 3), or the estimate."""
        p_tip, n = arm.p_world_tip[0], arm.R_world_face[0, :, 2]
        standoff = self.system.standoff
        seen = not np.isnan(p[0])
        k = int(round(t / self.system.physics.dt))
        self._faces[k] = (p_tip.copy(), n.copy())
        self._faces.pop(k - FACE_HISTORY, None)
        if self._riding and self.sensor.frames:
            m = self.sensor.frames[-1].measurement
            # the face where it was when the frame was taken (the frame is latency old)
            p_then, n_then = self._faces.get(int(round(m.t_capture / self.system.physics.dt)),
                                             (p_tip, n))
            if float((m.p_world - p_then) @ n_then) - standoff > self._separation:
                self._riding = False  # off the face: a new flight, a new estimate
                self.sensor.filter.restart()
                seen = False
            else:
                self._track_on_face(m, n_then, catcher)
        if not self._riding and (touched or not seen):
            self._riding = touched or self._has_ridden
            self._has_ridden |= touched
            if touched:
                self._slide = OnFaceTracker()
                self._released, self._slow_since = False, None
        if not self._riding and seen:
            return p, v
        if not self._riding and not self._has_ridden:  # never on the face, not seen
            return p, v
        return self._riding_ball(t, k, arm, catcher)

    def _track_on_face(self, m, n_then: np.ndarray, catcher: Catcher) -> None:
        """Hand a frame taken while the ball rides on the face to the across-face
        tracker (:mod:`paddlecatch.sensing.on_face`), once."""
        br = catcher.targets.ball_ref
        slide = self._slide
        if (m.t_capture < br.t_c[0] or np.isnan(m.p_world[0])
                or (slide.t is not None and m.t_capture <= slide.t)):
            return
        p_ref, v_ref, a_ref = (np.empty(3) for _ in range(3))
        K.stop_into(m.t_capture, br.t_c[0], br.slowdown[0], br.p_c[0], br.v_c[0], br.a_c[0],
                    p_ref, v_ref, a_ref)
        slide.update(m.t_capture, m.p_world - p_ref, n_then)

    def _steer(self, t: float, n: np.ndarray, catcher: Catcher) -> None:
        """Steer the ball the camera sees drift across the face back to the reference,
        then let go (:mod:`paddlecatch.sensing.on_face`): stage 2's ball acceleration
        gains ``-(FACE_KP c + FACE_KD c_dot)`` (c, c_dot the smoothed offset), faded in
        over the slowdown (while the push is still small, even a small correction
        would tilt the face fast); after the slowdown, once the drift has stayed under
        ``RELEASE_SPEED`` for ``RELEASE_HOLD_S`` (or ``STEER_MAX_S`` on), the
        correction decays (``RELEASE_TAU_S``) and the face comes level: the catcher's
        own rest check (level within its tilt, the ball at rest) stops the arm; until
        then that check waits (``rest_unseen``)."""
        br = catcher.targets.ball_ref
        dt = self.system.physics.dt
        c, c_dot = self._slide.smoothed(t, dt, n)
        tau = t - br.t_c[0] - br.slowdown[0]  # time since the slowdown ended
        if self._released:
            catcher.ball_accel_offset = catcher.ball_accel_offset * (1.0 - dt / RELEASE_TAU_S)
            catcher.rest_unseen = False
            return
        slow = tau >= 0.0 and float(np.linalg.norm(c_dot)) < RELEASE_SPEED
        self._slow_since = (self._slow_since if self._slow_since is not None else t) if slow \
            else None
        if tau >= STEER_MAX_S or (slow and t - self._slow_since >= RELEASE_HOLD_S):
            self._released = True
        w = float(smoothstep7(np.array([(t - br.t_c[0]) / br.slowdown[0]]))[0][0])
        catcher.ball_accel_offset = -w * (FACE_KP * c + FACE_KD * c_dot)
        catcher.rest_unseen = True

    def _riding_ball(self, t: float, k: int, arm: ArmKinematics, catcher: Catcher):
        """The ball on the face: the stage-2 reference across the face, corrected by
        what the camera sees of it there (:mod:`paddlecatch.sensing.on_face`), and the
        face itself along its normal (where it holds the ball, moving as it moves)."""
        br = catcher.targets.ball_ref
        p_ref, v_ref, a_ref = self._ref
        K.stop_into(t, br.t_c[0], br.slowdown[0], br.p_c[0], br.v_c[0], br.a_c[0], p_ref, v_ref,
                    a_ref)
        n = arm.R_world_face[0, :, 2]
        self._steer(t, n, catcher)
        p_face = arm.p_world_tip[0] + self.system.standoff * n
        # the face's point under the ball, as it moved over the last tick (J(q) times the
        # last command would add the arm's centripetal terms, and the belief would
        # integrate them: stage 2 commands the ball's velocity plus its push)
        if k - 1 in self._faces:
            p_prev, n_prev = self._faces[k - 1]
            v_face = (p_face - p_prev - self.system.standoff * n_prev) / self.system.physics.dt
        else:  # the first tick on the face: the last command's
            twist = arm.J_world_tip[0] @ catcher.arm_state[0]
            v_face = twist[:3] + self.system.standoff * np.cross(twist[3:], n)
        p = p_ref + n * float((p_face - p_ref) @ n)
        v = v_ref + n * float((v_face - v_ref) @ n)
        return p, v


def sensing_record(belief: SensedCatch, truth: list, rows: dict):
    """The episode's :class:`~paddlecatch.episode.SensingRecord` of ``belief``, with the
    true ball at each frame's arrival ``truth`` [(p, v)]."""
    from paddlecatch.episode import SensingRecord

    sensor = belief.sensor
    frames = sensor.frames
    n = sensor.filter.n
    F = len(frames)

    def stack(values, shape):
        return np.array(values, dtype=float).reshape((len(values), *shape))

    plans = [r.result.plan for r in belief.plans]
    nan3 = [np.nan] * 3
    at = belief.at_intercept
    at_contact = (np.full((2, 2, 3), np.nan) if at is None
                  else np.array([[at[0], at[1]], [at[2], at[3]]], dtype=float))
    return SensingRecord(
        frame_t=stack([f.t for f in frames], ()),
        frame_t_capture=stack([f.measurement.t_capture for f in frames], ()),
        frame_p=stack([f.measurement.p_world for f in frames], (3,)),
        frame_accepted=np.array([f.accepted for f in frames], dtype=bool),
        estimate=stack([f.x_now for f in frames], (n,)),
        covariance=stack([f.P_now for f in frames], (n, n)),
        true_p=stack([p for p, _ in truth[:F]], (3,)),
        true_v=stack([v for _, v in truth[:F]], (3,)),
        plan_t=stack([r.t for r in belief.plans], ()),
        plan_adopted=np.array([r.adopted for r in belief.plans], dtype=bool),
        plan_intercept_t=stack([p.t_c if p else np.nan for p in plans], ()),
        plan_intercept_p=stack([p.p_ball if p else nan3 for p in plans], (3,)),
        plan_intercept_v=stack([p.v_ball if p else nan3 for p in plans], (3,)),
        plan_ms=stack([r.result.planning_ms for r in belief.plans], ()),
        plan_why=tuple(r.why for r in belief.plans),
        estimate_at_contact=at_contact,
        camera=dataclasses.asdict(sensor.camera_cfg),
        estimator=dataclasses.asdict(sensor.estimator_cfg),
    )


__all__ = ["PlanRecord", "SensedCatch", "planning_system", "sensing_record"]
