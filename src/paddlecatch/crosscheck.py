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
  relative to it, or creeping along the face (tangential relative acceleration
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

import dataclasses
import json
import time
import zipfile
from dataclasses import dataclass
from pathlib import Path
from typing import NamedTuple

import numpy as np

from paddlecatch.ball.params import PhysicsConfig
from paddlecatch.exceptions import ConfigError, RecordingError
from paddlecatch.mujoco_world import MujocoWorld, import_mujoco, world_for
from paddlecatch.outcome import MAX_SEPARATION, MIN_RECORD_AFTER_STOP, REST_SPEED, contact_runs
from paddlecatch.robot.paddle import PaddleGeometry

CREEP_WINDOW = 0.2  # s: the end window in which the ball must not accelerate along the face
CREEP_ACCELERATION = 0.02  # m/s^2
SELF_DISTANCE_MAX = 0.05  # m: self distances are measured up to this (closer pairs only)
DISC_DISTANCE_MAX = 0.01  # m: the ball-disc gap is measured up to this (+inf beyond)
NOT_CAUGHT = ("dropped", "missed", "unreachable", "infeasible")
AUTO = "auto"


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
        disc_normal: (N, 3) contact normal disc -> ball (0 when not touching).
        floor_dist: (N,) signed ball-floor distance when touching, +inf otherwise [m].
        touches: ((row, body, dist), ...) every ball contact with a robot geom
            other than the disc with dist <= 0 [m].
        max_penetration: deepest ball penetration into a robot geom [m] (>= 0)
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
    """Run the ball in MuJoCo against the recorded arm motion (see the module docstring)."""
    mujoco = import_mujoco()
    m, n = world.model, len(t)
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
        if k < n - 1:
            mujoco.mj_step(m, d)  # contacts, positions and velocities of the state at t[k]
        else:
            mujoco.mj_forward(m, d)
        mujoco.mj_objectVelocity(m, d, mujoco.mjtObj.mjOBJ_XBODY, world.tip_body, vel6, 0)
        p_tip = d.xpos[world.tip_body]
        v_rel[k] = v_ball[k] - (vel6[3:] + np.cross(vel6[:3], p_ball[k] - p_tip))
        n_face[k] = d.xmat[world.tip_body].reshape(3, 3)[:, 2]
        disc_dist[k] = mujoco.mj_geomDistance(m, d, disc, ball, DISC_DISTANCE_MAX, None)
        for i in range(d.ncon):
            g1, g2 = d.contact.geom[i]
            if ball not in (g1, g2):
                continue
            other, dist = (g2 if g1 == ball else g1), float(d.contact.dist[i])
            if other == floor:
                floor_dist[k] = min(floor_dist[k], dist)
                continue
            if -dist > worst[0]:
                worst = (-dist, world.geom_body[other])
            if other == disc:
                normal = d.contact.frame[i, :3]
                disc_normal[k] = normal if g1 == disc else -normal
            elif dist <= 0.0:
                touches.append((k, world.geom_body[other], dist))
    return Trace(np.asarray(t, dtype=float), p_ball, v_ball, v_rel, n_face, disc_dist,
                 disc_normal, floor_dist, tuple(touches), worst)
