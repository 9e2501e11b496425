"""What happened in an episode: outcome, reason and the figures of merit. No file I/O.

Outcomes:

* ``unreachable``: stage 0 found no intercept (the reason says which check failed);
* ``infeasible``: (``panda`` profile) the ideal arm could catch it, but not within
  Franka's limits (the reason names the binding limit);
* ``blocked``: the ball struck another part of the robot (a link, the hand, a
  finger, the handle) before it reached the paddle or the ground (a ball that
  lands and then rolls into the base is a throw lost on the ground, not a
  blocked one); the reason names the part
  (and, when no intercept was planned, why: a throw the planner rejects still
  hits the arm waiting for it);
* ``collided``: the robot itself struck the ground - a part of it (its collision
  capsules, which contain the meshes, or the paddle disc) more than
  ``GROUND_TOLERANCE`` below it at some instant: a real arm would have hit the
  floor there, whatever became of the ball (the reason names the part, the depth
  and the time). The built-in planner never plans such a motion; a camera's catcher
  steering on a noisy estimate, or a controller of your own, can drive one;
* ``missed``: a plan existed (or a controller other than the built-in catcher
  ran the episode, :mod:`paddlecatch.controller`) but the ball never touched
  the paddle;
* ``caught``: after first contact the ball touches neither the ground nor any
  other part of the robot, and at the end of the recording - which runs at
  least 0.5 s past the moment the arm stops - it is on the paddle, at rest
  relative to it (< 2 cm/s) and staying at rest: its velocity relative to the
  face changes by less than ``CREEP_ACCEL`` over the last ``CREEP_WINDOW`` (a
  ball creeping down a face tilted by 0.05 deg gathers 8.6 mm/s^2 and would
  roll off within seconds). ``contacts`` counts the separate touches: a
  separation of more than 20 ms, or a bounce, ends one, so a caught ball's
  ``bounces`` is at most ``contacts - 1`` (a touch can also end with the ball
  lifting off the face; 1 contact: a clean catch, no bounce);
* ``released``: with ``after`` = drop / roll / toss, the ball was brought to rest
  on the paddle and then let go as asked;
* ``dropped``: anything else after a first contact (the reason says what).
"""

from __future__ import annotations

import dataclasses

import numpy as np

from paddlecatch.ball.physics import ContactEvent
from paddlecatch.episode import BUILTIN, Episode
from paddlecatch.robot.collision import ground_clearances
from paddlecatch.robot.limits import motion_limit_usage

FORMAT_VERSION = 1
MAX_SEPARATION = 0.020  # s
REST_SPEED = 0.02  # m/s
MIN_RECORD_AFTER_STOP = 0.5  # s
CREEP_WINDOW = 0.3  # s at the end of the recording over which creep is measured
CREEP_ACCEL = 3e-3  # m/s^2: relative acceleration of a ball that stays at rest (tilt 0.018 deg)
# m: a part of the robot this far below the ground has struck it (the capsules contain the
# meshes, a few millimetres loose; the planner keeps its plans 5 mm above it)
GROUND_TOLERANCE = 0.002


def first_contact_index(ep: Episode) -> int | None:
    """Row of the first touch (gap <= 0 before projection), or None."""
    rows = np.flatnonzero(ep.paddle_gap <= 0.0)
    return int(rows[0]) if len(rows) else None


def contact_runs(contact: np.ndarray, dt: float,
                 paddle_event: np.ndarray | None = None) -> list[tuple[int, int]]:
    """(start, end) rows of the separate contacts: touching rows, merging gaps up to
    MAX_SEPARATION, and ending a contact at each bounce (``paddle_event`` BOUNCE)."""
    rows = np.flatnonzero(contact)
    if not len(rows):
        return []
    bounce = (np.zeros(len(contact), bool) if paddle_event is None
              else np.asarray(paddle_event) == ContactEvent.BOUNCE)
    gap = int(round(MAX_SEPARATION / dt))
    runs, start, last = [], rows[0], rows[0]
    for r in rows[1:]:
        if r - last > gap + 1 or bounce[last]:
            runs.append((int(start), int(last)))
            start = r
        last = r
    runs.append((int(start), int(last)))
    return runs


def body_touches(ep: Episode) -> np.ndarray:
    """Rows in which the ball touches a part of the robot other than the paddle."""
    return np.flatnonzero(np.asarray(ep.body_gap) <= 0.0)


def part_name(ep: Episode, row: int) -> str:
    """The name of the robot part the ball touches at ``row``."""
    part = int(ep.body_part[row])
    return ep.body_parts[part] if 0 <= part < len(ep.body_parts) else "the robot's body"


def creep_acceleration(ep: Episode) -> float:
    """The ball's acceleration relative to the paddle over the last CREEP_WINDOW
    [m/s^2]: the slope of a least-squares line through the relative velocity."""
    n = max(3, int(round(CREEP_WINDOW / ep.system.physics.dt)))
    t = np.asarray(ep.t[-n:], float)
    rel = np.asarray(ep.ball_vel[-n:] - ep.tip_vel[-n:], float)
    tc = t - t.mean()
    slope = (tc @ (rel - rel.mean(axis=0))) / max(float(tc @ tc), 1e-12)
    return float(np.linalg.norm(slope))


def relative_speed_at_end(ep: Episode) -> float:
    """Ball speed relative to the paddle surface under it at the last row [m/s]."""
    return float(np.linalg.norm(ep.ball_vel[-1] - ep.tip_vel[-1]))


def rest_time(ep: Episode, start: int) -> float | None:
    """First time after row ``start`` from which the ball's speed stays below 2 cm/s."""
    fast = np.flatnonzero(np.linalg.norm(ep.ball_vel[start:], axis=1) >= REST_SPEED)
    if not len(fast):
        return float(ep.t[start])
    row = start + fast[-1] + 1
    return float(ep.t[row]) if row < len(ep.t) else None


def robot_below_ground(ep: Episode) -> tuple[str, float, float] | None:
    """(part, t [s]) of the first instant a part of the robot (its collision capsules or
    the paddle disc) is more than ``GROUND_TOLERANCE`` below the ground, and the
    deepest it goes over the recording [m]; None where it never does."""
    cm = ep.system.collision
    heights = ground_clearances(cm, np.asarray(ep.q, dtype=float))
    below = np.flatnonzero(heights.min(axis=1) < -GROUND_TOLERANCE)
    if not len(below):
        return None
    k = int(below[0])
    names = [cm.part_names[i] for i in cm.ground_parts] + [cm.part_names[cm.disc_index]]
    return names[int(np.argmin(heights[k]))], float(ep.t[k]), float(-heights.min())


def classify(ep: Episode) -> tuple[str, str, dict]:
    """(outcome, reason, details) of an episode."""
    dt = ep.system.physics.dt
    first = first_contact_index(ep)
    touches = body_touches(ep)
    runs = [] if first is None else [r for r in contact_runs(ep.contact, dt, ep.paddle_event)
                                     if r[1] >= first]
    details = {"contacts": len(runs)}  # whatever the outcome: a still paddle can be touched
    grounded = np.flatnonzero(np.asarray(ep.ground_event) != ContactEvent.NONE)
    landed = int(grounded[0]) if len(grounded) else len(ep.t)  # a throw on the ground is lost
    # another controller than the built-in catcher plans nothing: judged by what happened
    planned = ep.plan.plan is not None or ep.controller != BUILTIN
    if len(touches) and touches[0] < landed and (first is None or touches[0] < first):
        # what happened, whatever the plan: a ball the arm could not intercept still hits it
        row = int(touches[0])
        unplanned = "" if planned else (
            f" ({'infeasible' if ep.plan.infeasible else 'unreachable'}: {ep.plan.reason})")
        return ("blocked", f"the ball struck {part_name(ep, row)} at t = {ep.t[row]:.3f} s "
                f"before it reached the paddle{unplanned}", details)
    if not planned:
        return ("infeasible" if ep.plan.infeasible else "unreachable"), ep.plan.reason, details
    below = robot_below_ground(ep)
    if below is not None:
        part, t_in, depth = below
        return ("collided", f"the robot struck the ground: {part} at t = {t_in:.3f} s (down to "
                f"{depth * 1e3:.1f} mm below it)", details)
    if first is None:
        return "missed", "the ball never touched the paddle", details
    ground_after = np.flatnonzero(ep.ground_event[first:] != ContactEvent.NONE)
    after = ep.system.controller.after
    let_go = after != "hold" and ep.arm_stopped_t is not None
    struck = [r for r in touches if r >= first and not (let_go and ep.t[r] > ep.arm_stopped_t)]
    if struck:
        row = int(struck[0])
        return ("dropped", f"after first contact the ball struck {part_name(ep, row)} at "
                f"t = {ep.t[row]:.3f} s", details)
    if len(ground_after):
        t_ground = float(ep.t[first + ground_after[0]])
        if after != "hold" and ep.arm_stopped_t is not None and t_ground > ep.arm_stopped_t:
            return "released", f"the ball was let go ({after}) and landed at t = {t_ground:.3f} s", details
        return "dropped", f"the ball touched the ground at t = {t_ground:.3f} s", details
    if ep.frozen_t is not None:
        return "dropped", f"the ball left the workspace; the arm froze at t = {ep.frozen_t:.3f} s", details
    if not ep.contact[-1]:
        if after != "hold":
            return "released", f"the ball was let go ({after})", details
        return "dropped", "the ball is not on the paddle at the end of the recording", details
    speed = relative_speed_at_end(ep)
    if speed >= REST_SPEED:
        return "dropped", f"the ball still moves at {speed:.3f} m/s relative to the paddle", details
    if ep.arm_stopped_t is None or ep.t[-1] - ep.arm_stopped_t < MIN_RECORD_AFTER_STOP - 1e-9:
        return "dropped", "the arm did not stop in time to hold the ball for 0.5 s", details
    creep = creep_acceleration(ep)
    if creep >= CREEP_ACCEL:
        tilt = np.degrees(np.arccos(np.clip(ep.tip_rot[-1, 2, 2], -1.0, 1.0)))
        return ("dropped", f"the ball creeps on the face at {creep * 1e3:.1f} mm/s^2 (face "
                f"tilted {tilt:.3f} deg): it would roll off", details)
    return "caught", "", details


def summarize(ep: Episode, physics_bound: bool | None = None) -> dict:
    """The ``summary.json`` contents of an episode (format version 1).

    ``physics_bound``: include the throw's ``physics_bound``
    (:mod:`paddlecatch.planning.physics_bound`; tens of ms); None: for ``panda`` only."""
    system = ep.system
    if physics_bound is None:
        physics_bound = system.profile.name == "panda"
    plan = ep.plan.plan
    outcome, reason, details = classify(ep)
    first = first_contact_index(ep)
    mismatch = offset = None
    if first is not None:
        u = ep.contact_velocity[first]
        n = ep.tip_rot[first, :, 2]
        mismatch = {"normal": float(abs(u @ n)), "total": float(np.linalg.norm(u))}
        offset = float(ep.contact_offset[first])
    usage = motion_limit_usage(ep.q, system.physics.dt, system.profile.limits)
    return {
        "format_version": FORMAT_VERSION,
        "scenario": ep.scenario.name,
        "seed": ep.scenario.seed,
        "initial_state": {"p_world": list(ep.scenario.p_world), "v_world": list(ep.scenario.v_world)},
        "robot": system.profile.name,
        "ball_radius": system.physics.ball_radius,
        "paddle_radius": system.robot.paddle.radius,
        "paddle_thickness": system.robot.paddle.thickness,
        "paddle": dataclasses.asdict(system.robot.paddle),
        "physics": dataclasses.asdict(system.physics),
        "stickiness": system.physics.stickiness,
        "slowdown": plan.slowdown if plan else system.controller.slowdown,
        "slowdown_requested": system.controller.slowdown,
        "after": system.controller.after,
        "drag": system.physics.drag,
        "outcome": outcome,
        "reason": reason,
        "intercept": plan.as_dict() if plan else None,
        "first_contact_t": float(ep.t[first]) if first is not None else None,
        "rest_t": rest_time(ep, first) if first is not None and outcome == "caught" else None,
        "arm_stopped_t": ep.arm_stopped_t,
        "frozen_t": ep.frozen_t,
        "contact_velocity_mismatch": mismatch,
        "contact_offset": offset,
        "bounces": int(np.sum(ep.paddle_event == ContactEvent.BOUNCE)),
        "body_contact": _first_body_contact(ep),
        "ground_bounces": int(np.sum(ep.ground_event == ContactEvent.BOUNCE)),
        "contacts": details.get("contacts", 0),
        "replans": [
            {"t": t, "outcome": "planned" if r.plan else "none", "reason": r.reason,
             "planning_ms": r.planning_ms, "intercept": r.plan.as_dict() if r.plan else None}
            for t, r in ep.replans
        ],
        "planning_ms": ep.plan.planning_ms,
        "planning_realtime": ep.plan.realtime,
        "planner_counts": ep.plan.counts,
        "duration": float(ep.t[-1]),
        "limits": {kind: u.as_dict() for kind, u in usage.items()},
        **({"sensing": sensing_summary(ep.sensing)} if ep.sensing is not None else {}),
        **({"physics_bound": _physics_bound(ep)} if physics_bound else {}),
    }


def _physics_bound(ep: Episode) -> dict:
    """The throw's bound from the ball's state at t = 0 and the arm at rest at its start."""
    from paddlecatch.planning.physics_bound import summary_block

    return summary_block(ep.system, ep.scenario.initial_state(), ep.system.q_start)


def sensing_summary(record) -> dict:
    """``summary.json`` ``sensing`` of a camera episode
    (:class:`~paddlecatch.episode.SensingRecord`): the number of plans, their median
    time, and the estimation error at the intercept (the camera's estimate against the
    true ball at the first touch or the planned intercept's tick, whichever came first)."""
    e = record.estimate_at_contact
    err = None
    if np.all(np.isfinite(e)):
        err = {"p": float(np.linalg.norm(e[0, 0] - e[1, 0])),
               "v": float(np.linalg.norm(e[0, 1] - e[1, 1]))}
    return {
        "mode": record.mode,
        "plans": len(record.plan_t),
        "plans_adopted": int(np.sum(record.plan_adopted)),
        "planning_ms_median": float(np.median(record.plan_ms)) if len(record.plan_ms) else None,
        "first_plan_t": float(record.plan_t[0]) if len(record.plan_t) else None,
        "frames": len(record.frame_t),
        "frames_gated": int(np.sum(~record.frame_accepted)),
        "estimation_error_at_intercept": err,
        "camera": record.camera,
        "estimator": record.estimator,
        "plan_list": [{"t": float(t), "adopted": bool(a), "why": w,
                       "intercept_t": None if not np.isfinite(tc) else float(tc),
                       "intercept_p": None if not np.isfinite(tc) else [float(x) for x in p],
                       "planning_ms": float(ms)}
                      for t, a, w, tc, p, ms in zip(record.plan_t, record.plan_adopted,
                                                    record.plan_why, record.plan_intercept_t,
                                                    record.plan_intercept_p, record.plan_ms)],
    }


def _first_body_contact(ep: Episode) -> dict | None:
    """When and where the ball first touched a part of the robot other than the paddle."""
    touches = body_touches(ep)
    if not len(touches):
        return None
    row = int(touches[0])
    return {"t": float(ep.t[row]), "part": part_name(ep, row)}
