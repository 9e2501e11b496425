"""What the arm's joint acceleration limits allow at the tip, from rest.

A soft catch needs the paddle to *give*: just before contact the face must
accelerate away from the ball, along its normal, faster than gravity pulls the
ball toward it (``g cos(tilt)``); otherwise the normal gap closes with a speed
that only grows (the relative acceleration never changes sign), and the first
contact leaves at least ``sqrt(2 (g cos(tilt) - a) h)`` of normal speed for a
gap ``h`` closed that way (``tests/test_ball_physics.py`` checks the engine
against this). :func:`max_tip_acceleration` answers the question for a
configuration: the largest tip acceleration along a direction that the joint
acceleration limits allow, at rest (no velocity-product terms), with the face
normal's direction held - a linear program over the joint accelerations.
"""

from __future__ import annotations

import numpy as np
from scipy.optimize import linprog

from paddlecatch.robot.kinematics import BatchKinematics
from paddlecatch.robot.limits import FRANKA_PANDA_LIMITS, JointLimits


def max_tip_acceleration(
    kinematics: BatchKinematics, q: np.ndarray, direction_world: np.ndarray,
    limits: JointLimits = FRANKA_PANDA_LIMITS, share: float = 1.0, hold_normal: bool = True,
) -> float:
    """The largest tip acceleration [m/s^2] along ``direction_world`` at rest at ``q``.

    Args:
        q: (7,) joint positions [rad]; the arm at rest (dq = 0).
        direction_world: (3,) direction (normalised here).
        share: fraction of each joint's acceleration limit allowed (the planner
            works at ``planner.limit_margin``).
        hold_normal: the face normal's direction does not start to turn: the
            angular acceleration has no component that tilts the normal (a spin
            about the normal is free).

    Returns the optimum of: maximise ``u . J_v ddq`` subject to
    ``|ddq_i| <= share * ddq_max_i`` (and ``(I - n n^T) J_w ddq = 0``).
    """
    u = np.asarray(direction_world, float)
    u = u / np.linalg.norm(u)
    _, R, J = kinematics.forward(np.asarray(q, float)[None])
    bound = share * np.asarray(limits.ddq_max, float)
    A_eq = b_eq = None
    if hold_normal:
        n = R[0, :, 2]
        # the angular acceleration's components along two axes perpendicular to n
        e1 = np.cross(n, [1.0, 0.0, 0.0] if abs(n[0]) < 0.9 else [0.0, 1.0, 0.0])
        e1 /= np.linalg.norm(e1)
        e2 = np.cross(n, e1)
        A_eq = np.stack([e1 @ J[0, 3:], e2 @ J[0, 3:]])
        b_eq = np.zeros(2)
    result = linprog(-(u @ J[0, :3]), A_eq=A_eq, b_eq=b_eq,
                     bounds=list(zip(-bound, bound)), method="highs")
    if not result.success:
        raise RuntimeError(f"linear program failed: {result.message}")
    return float(-result.fun)


__all__ = ["max_tip_acceleration"]
