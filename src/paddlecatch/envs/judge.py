"""What has happened in an environment episode, decided tick by tick.

The command line classifies a whole recording afterwards
(:func:`paddlecatch.outcome.classify`); a learning agent needs to know when an
episode ends. :class:`OutcomeJudge` applies the same rules online, with the same
thresholds, to each 1 ms tick:

* ``blocked``: the ball strikes another part of the robot (a link, the hand, a
  finger, the handle) before it touches the paddle or the ground;
* ``missed``: it reaches the ground (or leaves the scene, a box of
  ``SCENE_HALF_WIDTH`` around the base up to ``SCENE_HEIGHT``) without touching
  the paddle;
* ``dropped``: after touching the paddle, it strikes another part, the ground,
  or leaves the scene;
* ``collided``: a part of the robot (its capsules or the disc) goes more than
  ``outcome.GROUND_TOLERANCE`` below the ground, whatever the ball does;
* ``caught``: it rests on the paddle - touching it, slower than
  ``outcome.REST_SPEED`` relative to it - while the arm is still, for
  ``rest_hold_s``, and its relative velocity changes by less than
  ``outcome.CREEP_ACCEL`` over the last ``outcome.CREEP_WINDOW`` of that time.

Each ends the episode (``terminated``). While none has happened the outcome is
``in_play``; the environment's time limit turns it into ``timeout``. Contacts
and bounces are counted as the summary counts them
(:func:`paddlecatch.outcome.contact_runs`).
"""

from __future__ import annotations

import collections
import math

import numpy as np

from paddlecatch.ball.physics import ContactEvent, StepResult
from paddlecatch.control import kernels as K
from paddlecatch.outcome import (
    CREEP_ACCEL,
    CREEP_WINDOW,
    GROUND_TOLERANCE,
    MAX_SEPARATION,
    REST_SPEED,
)
from paddlecatch.robot.collision_kernels import BodyClearance
from paddlecatch.planning.system import CatchSystem
from paddlecatch.simulator import Simulator

IN_PLAY, TIMEOUT = "in_play", "timeout"
ENDINGS = ("caught", "dropped", "blocked", "missed", "collided")
SCENE_HALF_WIDTH = 10.0  # m: the ball leaves the scene beyond |x| or |y| of this
SCENE_HEIGHT = 10.0  # m: ... or above this height


def _norm(v: np.ndarray) -> float:
    x, y, z = v.tolist()
    return math.sqrt(x * x + y * y + z * z)


class OutcomeJudge:
    """The outcome and contact figures of one episode so far.

    Args:
        system: the episode's system; rest_hold_s: how long a caught ball rests [s];
        arm_rest_speed: the arm is still while no joint command is faster [rad/s].
    """

    def __init__(self, system: CatchSystem, rest_hold_s: float, arm_rest_speed: float) -> None:
        physics = system.physics
        self.dt, self.tolerance = physics.dt, physics.contact_tolerance
        self.part_names = system.collision.names
        self._body = BodyClearance(system.collision)  # the robot's lowest point, per tick
        self.gap_ticks = round(MAX_SEPARATION / self.dt)
        self.hold_ticks = max(1, round(rest_hold_s / self.dt))
        self.arm_rest_speed = arm_rest_speed
        self.outcome, self.reason = IN_PLAY, ""
        self.first_contact_t: float | None = None
        self.mismatch: float | None = None
        self.normal_mismatch: float | None = None
        self.offset: float | None = None
        self.body_part: str | None = None
        self.body_contact_t: float | None = None
        self.contacts = self.bounces = 0
        self._last_touch_k: int | None = None
        self._last_bounced = False
        self._run_counted = False
        self._rest_ticks = 0
        self._creep = collections.deque(maxlen=max(3, round(CREEP_WINDOW / self.dt)))

    @property
    def ended(self) -> bool:
        return self.outcome in ENDINGS

    def _end(self, outcome: str, reason: str) -> bool:
        self.outcome, self.reason = outcome, reason
        return True

    def update(self, sim: Simulator, step: StepResult) -> bool:
        """Judge the tick ``sim`` just made (``step``); True when it ends the episode."""
        if self.ended:
            return True
        k, t = sim.k, sim.t
        ball = step.state
        lowest, part = self._body.lowest(sim.q)
        if lowest < -GROUND_TOLERANCE:  # as paddlecatch.outcome.classify
            name = self._body.cm.part_names[part]
            return self._end("collided", f"the robot struck the ground: {name} "
                             f"{-lowest * 1e3:.1f} mm below it at t = {t:.3f} s")
        touching = step.paddle_gap_raw <= self.tolerance
        if self.first_contact_t is None and step.paddle_gap_raw <= 0.0:
            self._first_contact(t, sim, step)
        self._count_contacts(k, touching, step.paddle_event)
        touched = self.first_contact_t is not None
        struck = step.body_gap_raw <= 0.0
        if struck and self.body_part is None:
            part = int(step.body_part)
            self.body_part = (self.part_names[part] if 0 <= part < len(self.part_names)
                              else "the robot's body")
            self.body_contact_t = t
        grounded = step.ground_event != ContactEvent.NONE
        p = ball.p_world
        left = abs(p[0]) > SCENE_HALF_WIDTH or abs(p[1]) > SCENE_HALF_WIDTH or p[2] > SCENE_HEIGHT
        if not touched:
            if grounded:
                return self._end("missed", f"the ball reached the ground at t = {t:.3f} s "
                                 "without touching the paddle")
            if struck:
                return self._end("blocked", f"the ball struck {self.body_part} at t = {t:.3f} s "
                                 "before it reached the paddle")
            if left:
                return self._end("missed", f"the ball left the scene at t = {t:.3f} s")
            return False
        if struck:
            return self._end("dropped", f"after first contact the ball struck {self.body_part} "
                             f"at t = {t:.3f} s")
        if grounded:
            return self._end("dropped", f"the ball touched the ground at t = {t:.3f} s")
        if left:
            return self._end("dropped", f"the ball left the scene at t = {t:.3f} s")
        return self._watch_rest(sim, ball.v_world, touching)

    def _first_contact(self, t: float, sim: Simulator, step: StepResult) -> None:
        R = sim.arm.R_world_face[0]
        u = step.u_paddle
        self.first_contact_t = t
        self.mismatch = _norm(u)
        self.normal_mismatch = float(abs(u @ R[:, 2]))
        self.offset = float(K.face_offsets(step.state.p_world, sim.arm.p_world_tip[0], R)[1])

    def _count_contacts(self, k: int, touching: bool, paddle_event: int) -> None:
        """Separate touches as :func:`paddlecatch.outcome.contact_runs` counts them: a gap of
        more than ``MAX_SEPARATION`` or a bounce ends one; a touch counts once the first
        contact has happened (within it or before it)."""
        if paddle_event == ContactEvent.BOUNCE:
            self.bounces += 1
        if not touching:
            return
        if (self._last_touch_k is None or k - self._last_touch_k > self.gap_ticks + 1
                or self._last_bounced):
            self._run_counted = False
        self._last_touch_k = k
        self._last_bounced = paddle_event == ContactEvent.BOUNCE
        if self.first_contact_t is not None and not self._run_counted:
            self.contacts += 1
            self._run_counted = True

    def _watch_rest(self, sim: Simulator, v_ball: np.ndarray, touching: bool) -> bool:
        v_rel = v_ball - sim.v_tip
        still = float(np.max(np.abs(sim.dq))) <= self.arm_rest_speed
        if not (touching and still and _norm(v_rel) < REST_SPEED):
            self._rest_ticks = 0
            self._creep.clear()
            return False
        self._rest_ticks += 1
        self._creep.append(v_rel)
        if self._rest_ticks < self.hold_ticks:
            return False
        rel = np.array(self._creep)
        tc = np.arange(len(rel)) * self.dt
        tc -= tc.mean()
        creep = float(np.linalg.norm(tc @ (rel - rel.mean(axis=0)) / float(tc @ tc)))
        if creep >= CREEP_ACCEL:
            return False
        return self._end("caught", "")

    def time_out(self, t: float) -> None:
        """The time limit ran out at ``t`` [s] with the ball still in play."""
        if not self.ended:
            where = "on the paddle" if self._rest_ticks else "not at rest on the paddle"
            self.outcome = TIMEOUT
            self.reason = f"the time limit ran out at t = {t:.3f} s with the ball {where}"

    def info(self, t: float) -> dict:
        """The ``info`` dict of a step at ``t`` [s] (fresh objects every call)."""
        return {
            "outcome": self.outcome, "reason": self.reason, "is_success": self.outcome == "caught",
            "t_s": float(t), "contacts": self.contacts, "bounces": self.bounces,
            "first_contact_t_s": self.first_contact_t,
            "contact_mismatch_m_s": self.mismatch,
            "contact_normal_mismatch_m_s": self.normal_mismatch,
            "contact_offset_m": self.offset,
            "body_part": self.body_part, "body_contact_t_s": self.body_contact_t,
        }


__all__ = ["ENDINGS", "IN_PLAY", "SCENE_HALF_WIDTH", "SCENE_HEIGHT", "TIMEOUT", "OutcomeJudge"]
