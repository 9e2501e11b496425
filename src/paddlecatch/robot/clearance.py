"""How far a ball is from the robot standing at a pose: the whole robot, the disc included.

Used to reject a ball that starts inside or touching the robot (bad input) and by
throw generators that place a thrower's hand near the arm. The capsules of
:mod:`paddlecatch.robot.collision` answer for the parts they keep clear; where a
capsule is touched, the part's exact geometry (:mod:`paddlecatch.robot.hulls`)
decides. World = robot base frame, SI units.
"""

from __future__ import annotations

import numpy as np

from paddlecatch.robot.collision import capsules_world, disc_world
from paddlecatch.robot.paddle import PaddleGeometry
from paddlecatch.robot.proximity import point_disc_signed_distance, point_segment_closest

DISC_PART = "paddle_disc"


def _geometry(paddle: PaddleGeometry):
    from paddlecatch.robot.hulls import hulls_for  # Coal's shapes, built when first needed

    hulls = hulls_for(paddle)
    return hulls.collision, hulls


def ball_gap(p_world: np.ndarray, q: np.ndarray, ball_radius: float,
             paddle: PaddleGeometry | None = None) -> tuple[float, str]:
    """(smallest gap [m] between a ball of ``ball_radius`` [m] centred at ``p_world`` (3,)
    and any part of the robot at configuration ``q`` (7,) [rad], that part's name);
    negative when they overlap."""
    collision, hulls = _geometry(paddle or PaddleGeometry())
    p = np.asarray(p_world, dtype=float)
    q = np.asarray(q, dtype=float)
    a, b = (x[0] for x in capsules_world(collision, q[None]))
    R_disc, p_disc = (x[0] for x in disc_world(collision, q[None]))
    gaps = {DISC_PART: float(point_disc_signed_distance(
        p, p_disc, R_disc, collision.disc_radius, collision.disc_thickness)) - ball_radius}
    _, d_axis = point_segment_closest(p[None], a, b)
    near = np.flatnonzero(d_axis - collision.radius - ball_radius <= 0.0)
    for i, name in enumerate(collision.names):
        gaps[name] = float(d_axis[i] - collision.radius[i] - ball_radius)
    if len(near):
        hulls.pose(q)
        for i in near:  # touching the capsule: the part itself decides
            gaps[collision.names[i]] = hulls.sphere_contact(int(i), p, ball_radius)[0]
    part = min(gaps, key=gaps.get)
    return gaps[part], part


__all__ = ["DISC_PART", "ball_gap"]
