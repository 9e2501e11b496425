"""Replay a recorded episode in MuJoCo and classify MuJoCo's own outcome.

The recorded joint motion is imposed on MuJoCo's arm tick by tick (``qpos`` =
``q[k]``, ``qvel`` = ``dq[k + 1]``, the command that moves ``q[k]`` to
``q[k + 1]``), the ball is free, and its contacts with the robot's collision
geometry and the floor are MuJoCo's (:mod:`paddlecatch.mujoco_world` holds the
model and the contact parameters). The outcome is classified from MuJoCo's
trajectory and contacts by the rules of :mod:`paddlecatch.outcome`:

* ``blocked``: the ball touched a robot geom other than the paddle disc before
  the disc (the reason names the body);
* ``missed``: it never touched the disc;
* after the first touch: the floor, or another robot body -> ``dropped``
  (``released`` when ``after`` is not ``hold`` and it happened after the arm
  stopped); at the end of the recording not on the disc -> ``dropped``
  (``released`` when letting go was asked); on it but moving faster than 2 cm/s
  relative to it (averaged over the last 50 ms: a resting ball vibrates on the
  soft contact), or creeping along the face (tangential relative acceleration
  over the last 0.2 s above ``CREEP_ACCELERATION``), or the arm not stopped 0.5 s
  before the end -> ``dropped``; otherwise ``caught``.

Also measured: the separate disc contacts (separations of more than 20 ms split
them), bounces (disc impacts faster than ``stickiness``, the simple engine's
bounce rule), the deepest penetration of the ball into any robot geom, the
deepest penetration between robot geoms not adjacent in the chain (on the
recorded poses, outside the dynamics), and the lowest point of the moving
robot geoms. Agreement compares classes: caught, released, blocked, not caught.
"""

from __future__ import annotations

import copy
import dataclasses
import time
from dataclasses import dataclass
from pathlib import Path
from typing import NamedTuple

import numpy as np

from paddlecatch.ball.params import PhysicsConfig
from paddlecatch.exceptions import ConfigError, RecordingError
from paddlecatch.mujoco_world import MujocoWorld, import_mujoco, world_for
from paddlecatch.outcome import (
    CREEP_ACCEL,
    CREEP_WINDOW,
    GROUND_TOLERANCE,
    MIN_RECORD_AFTER_STOP,
    REST_SPEED,
    contact_runs,
)
from paddlecatch.robot.paddle import PaddleGeometry

REST_WINDOW = 0.05  # s: the end speed is the mean relative velocity over this window (four
# periods of the soft contact's 12.6 ms vibration, which a resting ball keeps at ~1 cm/s)
CREEP_ACCELERATION = CREEP_ACCEL  # m/s^2 over the last CREEP_WINDOW: the program's rule
SELF_DISTANCE_MAX = 0.005  # m: self distances are measured up to this (closer pairs only)
DISC_DISTANCE_MAX = 0.01  # m: the ball-disc gap is measured up to this (+inf beyond)
NOT_CAUGHT = ("dropped", "missed", "unreachable", "infeasible")  # one agreement class
AUTO = "auto"
#: the paddle side's bodies: their overlaps with the arm are the paddle's penetrations
PADDLE_SIDE = ("panda_hand", "panda_leftfinger", "panda_rightfinger", "paddle_handle",
               "paddle_tip")


def outcome_class(outcome: str) -> str:
    """The agreement class: caught, released, blocked or not caught."""
    return outcome if outcome in ("caught", "released", "blocked") else "not caught"


class Trace(NamedTuple):
    """What MuJoCo did, one row per recorded tick (state at ``t[k]``, SI, world frame).

    Attributes:
        t: (N,) [s]; p_ball, v_ball: (N, 3) ball centre [m] and velocity [m/s].
        v_rel: (N, 3) ball velocity relative to the paddle's rigid motion at the
            ball's centre [m/s]; n_face: (N, 3) the disc's axis (tip frame z).
        disc_dist: (N,) signed ball-disc distance (``mj_geomDistance``), capped at
            ``DISC_DISTANCE_MAX`` [m].
        disc_normal: (N, 3) contact normal disc -> ball (MuJoCo's when touching,
            else the face normal on the ball's side).
        floor_dist: (N,) signed ball-floor distance when touching, +inf otherwise [m].
        touches: ((row, body, dist), ...) every ball contact with a robot geom
            other than the disc with dist <= 0 [m].
        max_penetration: deepest ball penetration into a robot geom other than the
            paddle disc [m] (>= 0)
            and the body it was in (or "").
    """

    t: np.ndarray
    p_ball: np.ndarray
    v_ball: np.ndarray
    v_rel: np.ndarray
    n_face: np.ndarray
    disc_dist: np.ndarray
    disc_normal: np.ndarray
    floor_dist: np.ndarray
    touches: tuple
    max_penetration: tuple[float, str]


def replay(world: MujocoWorld, t: np.ndarray, q: np.ndarray, dq: np.ndarray,
           p_ball0: np.ndarray, v_ball0: np.ndarray, w_ball0: np.ndarray) -> Trace:
    """Run the ball in MuJoCo against the recorded arm motion (see the module docstring).

    A face whose e changes with speed (``world.face_damping``) runs on a copy of
    the model whose disc damping is set, while the ball is off the face, for its
    current normal approach speed (:mod:`paddlecatch.mujoco_world`)."""
    mujoco = import_mujoco()
    m, n = world.model, len(t)
    damping = world.face_damping
    if damping is not None:
        m = copy.copy(m)  # the shared model is never changed
    d = mujoco.MjData(m)
    b, bd = world.ball_qpos, world.ball_dof
    d.qpos[b:b + 3], d.qpos[b + 3:b + 7] = p_ball0, (1.0, 0.0, 0.0, 0.0)
    d.qvel[bd:bd + 3], d.qvel[bd + 3:bd + 6] = v_ball0, w_ball0  # identity pose: local = world
    k_drag = world.physics.drag_per_mass * world.physics.ball_mass
    p_ball, v_ball, v_rel, n_face = (np.zeros((n, 3)) for _ in range(4))
    disc_dist, floor_dist = np.full(n, np.inf), np.full(n, np.inf)
    disc_normal = np.zeros((n, 3))
    touches, worst = [], (0.0, "")
    vel6 = np.zeros(6)
    ball, disc, floor = world.ball_geom, world.disc_geom, world.floor_geom
    for k in range(n):
        d.qpos[world.arm_qpos] = q[k]
        d.qvel[world.arm_dof] = dq[min(k + 1, n - 1)]
        p_ball[k], v_ball[k] = d.qpos[b:b + 3], d.qvel[bd:bd + 3]
        if k_drag > 0.0:
            d.xfrc_applied[world.ball_body, :3] = -k_drag * np.linalg.norm(v_ball[k]) * v_ball[k]
        if damping is not None and k > 0 and disc_dist[k - 1] > 0.0:
            approach = -float(v_rel[k - 1] @ disc_normal[k - 1])
            if approach > 0.0:  # the impact to come runs on the damping of this speed
                m.geom_solref[disc, 1] = -damping.at(approach)
        if k < n - 1:
            mujoco.mj_step(m, d)  # contacts, positions and velocities of the state at t[k]
        else:
            mujoco.mj_forward(m, d)
        mujoco.mj_objectVelocity(m, d, mujoco.mjtObj.mjOBJ_XBODY, world.tip_body, vel6, 0)
        p_tip = d.xpos[world.tip_body]
        v_rel[k] = v_ball[k] - (vel6[3:] + np.cross(vel6[:3], p_ball[k] - p_tip))
        n_face[k] = d.xmat[world.tip_body].reshape(3, 3)[:, 2]
        side = 1.0 if (p_ball[k] - p_tip) @ n_face[k] >= 0.0 else -1.0
        disc_normal[k] = side * n_face[k]  # the face toward the ball, unless a contact says
        disc_dist[k] = mujoco.mj_geomDistance(m, d, disc, ball, DISC_DISTANCE_MAX, None)
        for i in range(d.ncon):
            g1, g2 = d.contact.geom[i]
            if ball not in (g1, g2):
                continue
            other, dist = (g2 if g1 == ball else g1), float(d.contact.dist[i])
            if other == floor:
                floor_dist[k] = min(floor_dist[k], dist)
                continue
            if other != disc and -dist > worst[0]:  # the paddle's own soft contact is no fault
                worst = (-dist, world.geom_body[other])
            if other == disc:
                normal = d.contact.frame[i, :3]
                disc_normal[k] = normal if g1 == disc else -normal
            elif dist <= 0.0:
                touches.append((k, world.geom_body[other], dist))
    return Trace(np.asarray(t, dtype=float), p_ball, v_ball, v_rel, n_face, disc_dist,
                 disc_normal, floor_dist, tuple(touches), worst)


class Clearance(NamedTuple):
    """How close the imposed arm came to itself and to the floor (recorded poses).

    Attributes:
        max_self_penetration: deepest overlap of two robot geoms not adjacent in
            the chain [m] (0 when none overlap); self_pair: their bodies ("" when
            none came within ``SELF_DISTANCE_MAX``); self_t: when [s].
        min_self_distance: smallest signed distance of such a pair, capped at
            ``SELF_DISTANCE_MAX`` [m].
        min_robot_height: lowest point of the moving robot geoms [m] (< 0: below
            the floor); lowest_body, lowest_t: which and when.
        max_paddle_penetration: the same as ``max_self_penetration`` over the
            pairs with a part of the paddle side (hand, fingers, handle, disc)
            against the arm [m]; paddle_pair: their bodies.
    """

    max_self_penetration: float
    min_self_distance: float
    self_pair: tuple[str, str] | tuple[()]
    self_t: float | None
    min_robot_height: float
    lowest_body: str
    lowest_t: float
    max_paddle_penetration: float = 0.0
    paddle_pair: tuple = ()


def arm_clearance(world: MujocoWorld, t: np.ndarray, q: np.ndarray) -> Clearance:
    """Self-distances and the lowest point of the robot over the recorded poses.

    Outside the dynamics: a pair is measured with ``mj_geomDistance`` only on the
    rows where the geoms' bounding spheres come within ``SELF_DISTANCE_MAX``.
    """
    mujoco = import_mujoco()
    m = world.model
    d = mujoco.MjData(m)
    n, moving, pairs = len(t), world.moving_geoms, world.self_pairs
    xpos = np.empty((n, m.ngeom, 3))
    zrow = np.empty((n, m.ngeom, 3))  # third row of each geom's rotation: z of its local axes
    for k in range(n):
        d.qpos[world.arm_qpos] = q[k]
        mujoco.mj_kinematics(m, d)
        xpos[k] = d.geom_xpos
        zrow[k] = d.geom_xmat[:, 6:9]
    low = np.stack([xpos[:, g, 2] + (zrow[:, g] @ pts.T).min(axis=1)
                    for g, pts in zip(moving, world.hull_points)], axis=1)
    k_low, i_low = np.unravel_index(np.argmin(low), low.shape)
    gap = np.linalg.norm(xpos[:, pairs[:, 0]] - xpos[:, pairs[:, 1]], axis=2)
    near = gap < m.geom_rbound[pairs[:, 0]] + m.geom_rbound[pairs[:, 1]] + SELF_DISTANCE_MAX
    best = (SELF_DISTANCE_MAX, (), None)
    paddle = (SELF_DISTANCE_MAX, ())
    for k in np.flatnonzero(near.any(axis=1)):
        d.qpos[world.arm_qpos] = q[k]
        mujoco.mj_kinematics(m, d)
        for a, b in pairs[near[k]]:
            dist = mujoco.mj_geomDistance(m, d, a, b, SELF_DISTANCE_MAX, None)
            bodies = (world.geom_body[a], world.geom_body[b])
            if dist < best[0]:
                best = (dist, bodies, float(t[k]))
            if dist < paddle[0] and (bodies[0] in PADDLE_SIDE) != (bodies[1] in PADDLE_SIDE):
                paddle = (dist, bodies)
    return Clearance(max(0.0, -best[0]), float(best[0]), best[1], best[2],
                     float(low[k_low, i_low]), world.geom_body[moving[i_low]], float(t[k_low]),
                     max(0.0, -paddle[0]), paddle[1])


@dataclass(frozen=True)
class CrosscheckResult:
    """MuJoCo's outcome of a recorded episode next to the program's (SI units).

    Attributes:
        outcome, reason: MuJoCo's outcome (``caught``, ``released``, ``blocked``,
            ``dropped``, ``missed``, or ``collided``: a robot mesh more than
            ``GROUND_TOLERANCE`` below the floor, as the program's capsules are
            judged) and why.
        first_contact_t: first ball-disc touch in MuJoCo [s] (or None).
        contacts: separate disc contacts after the first (20 ms separations split).
        bounces: disc impacts faster than ``stickiness``; ground_bounces: floor
            impacts faster than ``rest_speed``.
        touched: robot bodies other than the disc the ball touched, in order.
        max_ball_penetration: deepest ball penetration into a robot geom other than
            the paddle disc (its soft contact sinks a few mm by design) [m];
            penetration_body: which.
        max_self_penetration: deepest overlap of non-adjacent robot geoms [m];
            self_pair: their bodies; min_self_distance: [m] (capped at 5 mm).
        max_paddle_penetration: the same between the paddle side (hand,
            fingers, handle, disc) and the arm [m]; paddle_pair: their bodies.
        min_robot_height: lowest point of the moving robot geoms [m]; lowest_body.
        end_speed: ball speed relative to the paddle at the end [m/s];
            end_acceleration: its tangential relative acceleration over the
            last 0.2 s [m/s^2].
        max_flight_deviation: largest distance between MuJoCo's and the
            recorded ball before either engine's first contact [m] (None
            without a recorded path).
        program_*: the program's outcome, reason, first contact [s], contacts, bounces.
        agrees: the two outcomes fall in the same class (:func:`outcome_class`).
        wall_s: time the crosscheck took [s].
    """

    outcome: str
    reason: str
    first_contact_t: float | None
    contacts: int
    bounces: int
    ground_bounces: int
    touched: tuple[str, ...]
    max_ball_penetration: float
    penetration_body: str
    max_self_penetration: float
    self_pair: tuple
    min_self_distance: float
    min_robot_height: float
    lowest_body: str
    end_speed: float
    end_acceleration: float
    max_flight_deviation: float | None
    program_outcome: str
    program_reason: str
    program_first_contact_t: float | None
    program_contacts: int | None
    program_bounces: int | None
    agrees: bool
    wall_s: float
    max_paddle_penetration: float = 0.0
    paddle_pair: tuple = ()

    @property
    def first_contact_dt(self) -> float | None:
        """MuJoCo's first contact minus the program's [s] (None unless both touched)."""
        if self.first_contact_t is None or self.program_first_contact_t is None:
            return None
        return self.first_contact_t - self.program_first_contact_t

    def as_dict(self) -> dict:
        out = dataclasses.asdict(self)
        out["touched"], out["self_pair"] = list(self.touched), list(self.self_pair)
        out["paddle_pair"] = list(self.paddle_pair)
        out["first_contact_dt"] = self.first_contact_dt
        out["program_class"], out["mujoco_class"] = (outcome_class(self.program_outcome),
                                                     outcome_class(self.outcome))
        return out


def _segments(mask: np.ndarray) -> list[tuple[int, int]]:
    """(start, end) rows of the runs of True in ``mask``."""
    edges = np.diff(np.concatenate([[0], mask.astype(np.int8), [0]]))
    return list(zip(np.flatnonzero(edges == 1), np.flatnonzero(edges == -1) - 1))


def _impacts(touching: np.ndarray, normals: np.ndarray, velocity: np.ndarray,
             threshold: float) -> int:
    """Touch runs whose first row approaches faster than ``threshold`` [m/s]."""
    count = 0
    for start, _ in _segments(touching):
        if -float(velocity[start] @ normals[start]) >= threshold:
            count += 1
    return count


def end_motion(trace: Trace) -> tuple[float, float]:
    """The ball's speed relative to the paddle at the end, averaged over the last
    ``REST_WINDOW`` [m/s], and its tangential relative acceleration (least-squares
    slope over the last ``CREEP_WINDOW``) [m/s^2]."""
    dt = float(trace.t[1] - trace.t[0])
    rest = max(1, int(round(REST_WINDOW / dt)))
    rows = max(2, int(round(CREEP_WINDOW / dt)))
    t, v = trace.t[-rows:], trace.v_rel[-rows:]
    n = trace.n_face[-1]
    v_t = v - np.outer(v @ n, n)
    slope = np.polyfit(t - t.mean(), v_t, 1)[0]
    return float(np.linalg.norm(trace.v_rel[-rest:].mean(axis=0))), float(np.linalg.norm(slope))


def _first(rows: np.ndarray) -> int | None:
    return int(rows[0]) if len(rows) else None


def classify_trace(trace: Trace, physics: PhysicsConfig, after: str,
                   arm_stopped_t: float | None) -> tuple[str, str, dict]:
    """(outcome, reason, details) of MuJoCo's run, by the rules of :mod:`paddlecatch.outcome`.

    Args:
        trace: from :func:`replay`.
        physics: the run's physics (dt, stickiness, rest speed, contact tolerance).
        after: hold / drop / roll / toss.
        arm_stopped_t: when the arm stopped [s], or None if it never did.
    """
    t, dt = trace.t, physics.dt
    touching = trace.disc_dist <= 0.0
    near = trace.disc_dist <= physics.contact_tolerance
    floor = trace.floor_dist <= 0.0
    details = {
        "contacts": 0,
        "bounces": _impacts(touching, trace.disc_normal, trace.v_rel, physics.stickiness),
        "ground_bounces": _impacts(floor, np.tile([0.0, 0.0, 1.0], (len(t), 1)),
                                   trace.v_ball, physics.rest_speed),
    }
    first = _first(np.flatnonzero(touching))
    details["first"] = first
    robot = trace.touches[0] if trace.touches else None
    landed = _first(np.flatnonzero(floor))
    if (robot is not None and (landed is None or robot[0] < landed)
            and (first is None or robot[0] < first)):  # as the program: before paddle or floor
        return "blocked", f"the ball struck {robot[1]} at t = {t[robot[0]]:.3f} s before the paddle", details
    if first is None:
        return "missed", "the ball never touched the paddle", details
    details["contacts"] = len([r for r in contact_runs(near, dt) if r[1] >= first])
    letting_go = after != "hold" and arm_stopped_t is not None
    ground = _first(np.flatnonzero(floor[first:]))
    events = [(first + ground, "the ground")] if ground is not None else []
    events += [(k, body) for k, body, _ in trace.touches if k >= first][:1]
    if events:
        k, what = min(events)
        if letting_go and t[k] > arm_stopped_t:
            return "released", f"the ball was let go ({after}) and met {what} at t = {t[k]:.3f} s", details
        verb = "touched the ground" if what == "the ground" else f"struck {what}"
        return "dropped", f"the ball {verb} at t = {t[k]:.3f} s", details
    if not near[-1]:
        if after != "hold":
            return "released", f"the ball was let go ({after})", details
        return "dropped", "the ball is not on the paddle at the end of the recording", details
    speed, accel = end_motion(trace)
    details["end_speed"], details["end_acceleration"] = speed, accel
    if speed >= REST_SPEED:
        return "dropped", f"the ball still moves at {speed:.3f} m/s relative to the paddle", details
    if accel > CREEP_ACCELERATION:
        return "dropped", (f"the ball creeps along the face (relative acceleration "
                           f"{accel:.3f} m/s^2 over the last {CREEP_WINDOW:.1f} s)"), details
    if arm_stopped_t is None or t[-1] - arm_stopped_t < MIN_RECORD_AFTER_STOP - 1e-9:
        return "dropped", "the arm did not stop in time to hold the ball for 0.5 s", details
    return "caught", "", details


def stop_time_from_dq(t: np.ndarray, dq: np.ndarray) -> float | None:
    """First time from which every joint velocity stays 0 to the end [s] (None if it moves at the end)."""
    moving = np.flatnonzero(np.any(dq != 0.0, axis=1))
    if not len(moving):
        return float(t[0])
    return float(t[moving[-1] + 1]) if moving[-1] + 1 < len(t) else None


def crosscheck_arrays(t, q, dq, p_ball0, v_ball0, w_ball0, physics: PhysicsConfig,
                      paddle: PaddleGeometry, program_outcome: str, after: str = "hold", *,
                      arm_stopped_t: float | None | str = AUTO, program_reason: str = "",
                      program_first_contact_t: float | None = None,
                      program_contacts: int | None = None, program_bounces: int | None = None,
                      ball_pos: np.ndarray | None = None) -> CrosscheckResult:
    """Replay a recording in MuJoCo (model cached per paddle and physics) and compare.

    Args:
        t: (N,) [s]; q, dq: (N, 7) the recorded joints [rad], [rad/s] (dq[k]
            moved q[k-1] to q[k]).
        p_ball0, v_ball0, w_ball0: (3,) the ball at t[0] [m, m/s, rad/s].
        physics, paddle: the run's parameters.
        program_outcome: the program's outcome; after: hold / drop / roll / toss.
        arm_stopped_t: when the arm stopped [s] (None: never); ``"auto"``: the
            first time from which dq stays 0.
        program_reason, program_first_contact_t, program_contacts, program_bounces:
            the program's figures, carried into the result.
        ball_pos: (N, 3) the recorded ball [m], for ``max_flight_deviation``.

    Raises:
        MissingDependency: mujoco is not installed.
        ConfigError: arrays of the wrong shape.
    """
    start = time.perf_counter()
    t, q, dq = (np.asarray(a, dtype=float) for a in (t, q, dq))
    n = len(t)
    if n < 2 or q.shape != (n, 7) or dq.shape != (n, 7):
        raise ConfigError("episode", f"t {t.shape}, q {q.shape}, dq {dq.shape}",
                          "t (N,) with N >= 2, q and dq (N, 7)")
    state0 = [np.asarray(a, dtype=float).reshape(3) for a in (p_ball0, v_ball0, w_ball0)]
    world = world_for(paddle, physics)
    trace = replay(world, t, q, dq, *state0)
    if isinstance(arm_stopped_t, str):
        arm_stopped_t = stop_time_from_dq(t, dq)
    outcome, reason, details = classify_trace(trace, physics, after, arm_stopped_t)
    clearance = arm_clearance(world, t, q)
    if outcome != "blocked" and clearance.min_robot_height < -GROUND_TOLERANCE:
        # as the program (:func:`paddlecatch.outcome.classify`): a robot in the floor
        outcome = "collided"
        reason = (f"the robot struck the ground: {clearance.lowest_body} "
                  f"{-clearance.min_robot_height * 1e3:.1f} mm below it at "
                  f"t = {clearance.lowest_t:.3f} s")
    speed, accel = end_motion(trace)
    first = details["first"]
    return CrosscheckResult(
        outcome=outcome, reason=reason,
        first_contact_t=float(t[first]) if first is not None else None,
        contacts=details["contacts"], bounces=details["bounces"],
        ground_bounces=details["ground_bounces"],
        touched=tuple(dict.fromkeys(body for _, body, _ in trace.touches)),
        max_ball_penetration=float(trace.max_penetration[0]),
        penetration_body=trace.max_penetration[1],
        max_self_penetration=clearance.max_self_penetration, self_pair=clearance.self_pair,
        max_paddle_penetration=clearance.max_paddle_penetration,
        paddle_pair=clearance.paddle_pair,
        min_self_distance=clearance.min_self_distance,
        min_robot_height=clearance.min_robot_height, lowest_body=clearance.lowest_body,
        end_speed=speed, end_acceleration=accel,
        max_flight_deviation=_flight_deviation(trace, ball_pos, first, program_first_contact_t),
        program_outcome=program_outcome, program_reason=program_reason,
        program_first_contact_t=program_first_contact_t, program_contacts=program_contacts,
        program_bounces=program_bounces,
        agrees=outcome_class(outcome) == outcome_class(program_outcome),
        wall_s=time.perf_counter() - start,
    )


def _flight_deviation(trace: Trace, ball_pos, first: int | None,
                      program_first_t: float | None) -> float | None:
    if ball_pos is None:
        return None
    ends = [len(trace.t)]
    if first is not None:
        ends.append(first)
    if program_first_t is not None:
        ends.append(int(np.searchsorted(trace.t, program_first_t - 1e-9)))
    end = max(1, min(ends))
    return float(np.max(np.linalg.norm(trace.p_ball[:end] - np.asarray(ball_pos)[:end], axis=1)))


def crosscheck_episode(episode) -> CrosscheckResult:
    """Crosscheck an in-memory :class:`paddlecatch.episode.Episode`."""
    from paddlecatch.ball.physics import ContactEvent
    from paddlecatch.outcome import classify, first_contact_index

    outcome, reason, details = classify(episode)
    first = first_contact_index(episode)
    system = episode.system
    return crosscheck_arrays(
        episode.t, episode.q, episode.dq, episode.ball_pos[0], episode.ball_vel[0],
        episode.ball_spin[0], system.physics, system.robot.paddle, outcome,
        system.controller.after, arm_stopped_t=episode.arm_stopped_t, program_reason=reason,
        program_first_contact_t=float(episode.t[first]) if first is not None else None,
        program_contacts=details.get("contacts", 0),
        program_bounces=int(np.sum(episode.paddle_event == ContactEvent.BOUNCE)),
        ball_pos=episode.ball_pos,
    )


def load_run(folder: str | Path) -> tuple[dict[str, np.ndarray], dict]:
    """The arrays and summary of a run folder, checked (:func:`paddlecatch.recording.load_episode`).

    Raises:
        RecordingError: the folder, ``episode.npz`` or ``summary.json`` is
            missing or damaged.
    """
    from paddlecatch.recording import load_episode

    return load_episode(folder)


def run_parameters(summary: dict) -> tuple[PhysicsConfig, PaddleGeometry]:
    """The physics and paddle of a run from its ``summary.json`` (defaults for what an
    older folder does not record)."""
    physics = summary.get("physics")
    if physics is None:  # before the summary carried every physics parameter
        physics = {k: summary[k] for k in ("ball_radius", "stickiness", "drag") if k in summary}
    paddle = summary.get("paddle")
    if paddle is None:
        paddle = {"radius": summary.get("paddle_radius", PaddleGeometry.radius),
                  "thickness": summary.get("paddle_thickness", PaddleGeometry.thickness)}
    try:
        return PhysicsConfig(**physics), PaddleGeometry(**paddle)
    except TypeError as exc:
        raise RecordingError("summary.json", f"unknown parameter ({exc})") from None


def crosscheck_run(folder: str | Path) -> CrosscheckResult:
    """Crosscheck a run folder written by ``paddlecatch run`` (episode.npz + summary.json).

    Raises:
        RecordingError: missing or damaged files; MissingDependency: no mujoco.
    """
    data, s = load_run(folder)
    physics, paddle = run_parameters(s)
    return crosscheck_arrays(
        data["t"], data["q"], data["dq"], data["ball_pos"][0], data["ball_vel"][0],
        data["ball_spin"][0], physics, paddle, s["outcome"], s.get("after", "hold"),
        arm_stopped_t=s.get("arm_stopped_t"), program_reason=s.get("reason", ""),
        program_first_contact_t=s.get("first_contact_t"), program_contacts=s.get("contacts"),
        program_bounces=s.get("bounces"), ball_pos=data["ball_pos"],
    )


__all__ = ["Clearance", "CrosscheckResult", "Trace", "arm_clearance", "classify_trace",
           "crosscheck_arrays", "crosscheck_episode", "crosscheck_run", "load_run",
           "outcome_class", "replay", "run_parameters"]
