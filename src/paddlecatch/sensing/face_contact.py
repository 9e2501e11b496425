"""The ball's estimate through a contact the paddle felt: the face's constraint and its
impact, applied to the filter's state (a bounce starts a new flight, which the filter
continues instead of losing the ball).

The wrist feels the tick in which the face touched the ball (Franka's external wrench
estimate: the catcher's :meth:`~paddlecatch.control.catcher.Catcher.feel_contact`);
the catcher knows where its face was then and how it moved (its own kinematics and
command). A contact at the tick ending at ``t`` tells the filter two things about the
ball's state at ``t``, the world's own contact model
(:func:`paddlecatch.ball.physics.resolve_impact`, the face frictionless as the
default paddle is):

1. **The ball is on the face**: its centre is put ``standoff`` off the face's plane,
   ``p' = p + (standoff - n . (p - p_disc)) n``, as the world puts a ball its step
   left in the face (the velocity kept). A map, not a measurement: the position
   along the normal is then known to ``sigma_p`` whatever it was believed before
   (``P' = F P F^T + sigma_p^2 n n^T``, ``dp'/dp = I - n n^T``). Conditioned on as a
   measurement instead, the penetration of the world's step would be read, through
   the covariance, as an error of the velocity; and the ticks of a ball at rest,
   taken as independent measurements, would make the filter sure of the position
   to microns, deaf to the face moving under it.
2. **The impact**: with ``u_n = n . (v - v_face)`` (``v_face`` the face's velocity
   at the contact point ``p - r n``), an approaching ball (``u_n < 0``) slower than
   the stickiness sticks, ``v' = v - u_n n``; faster it bounces,
   ``v' = v - (1 + e(|u_n|)) u_n n``, ``e`` the face's restitution at that speed.
   The covariance goes through the map's Jacobian
   ``dv'/dv = I - (1 + e + s e'(s)) n n^T`` (stick: ``I - n n^T``; ``s = -u_n``,
   ``e'`` from the curve's slope), plus the restitution's uncertainty along the
   normal, ``(sigma_e s)^2``. A ball the estimate believes already leaving keeps its
   velocity (only the constraint).

``tests/test_face_contact.py`` checks the filter through a bounce against the
analytic flight after it, and the Jacobian against finite differences.
"""

from __future__ import annotations

from typing import NamedTuple

import numpy as np

from paddlecatch.ball.restitution import restitution_at


class FaceContact(NamedTuple):
    """A contact the paddle felt in the tick ending at ``t``.

    Attributes:
        t: the end of the tick [s] (the ball's state at ``t`` is after the contact).
        p_disc_world: (3,) the disc's centre at ``t`` [m], world frame.
        n_world: (3,) the unit normal of the face the ball touches (out of the face).
        v_disc_world: (3,) the disc centre's velocity over the tick [m/s].
        w_disc_world: (3,) the disc's angular velocity [rad/s].
        standoff: the ball's centre from the disc's mid-plane when it touches a face [m]
            (the ball's radius plus half the disc's thickness).
        ball_radius: [m].
        restitution: the face's e [-], or its e(v_n) curve
            (:class:`~paddlecatch.ball.restitution.RestitutionCurve`).
        stickiness: normal approach speed below which the face absorbs the impact [m/s].
    """

    t: float
    p_disc_world: np.ndarray
    n_world: np.ndarray
    v_disc_world: np.ndarray
    w_disc_world: np.ndarray
    standoff: float
    ball_radius: float
    restitution: object
    stickiness: float


def _impact(v: np.ndarray, v_face: np.ndarray, n: np.ndarray, contact: FaceContact
            ) -> tuple[np.ndarray, float, float, bool]:
    """The velocity after the impact, the approach speed s [m/s] (0: none), the
    factor f of ``dv'/dv = I - f n n^T`` (0 without an impact) and whether it bounced."""
    u_n = float((v - v_face) @ n)
    if u_n >= 0.0:
        return v, 0.0, 0.0, False
    s = -u_n
    if s < contact.stickiness:
        return v + s * n, s, 1.0, False
    e = restitution_at(contact.restitution, s)
    h = 1e-4 * max(s, 1.0)  # e'(s) by a central difference (the curve is piecewise linear)
    de = (restitution_at(contact.restitution, s + h)
          - restitution_at(contact.restitution, max(s - h, 0.0))) / (2.0 * h)
    return v + (1.0 + e) * s * n, s, 1.0 + e + s * de, True


def apply_contact(x: np.ndarray, P: np.ndarray, contact: FaceContact, sigma_p: float,
                  sigma_e: float) -> tuple[np.ndarray, np.ndarray]:
    """The filter's state ``x`` (n,) [m, m/s (, 1/m)] and covariance ``P`` at
    ``contact.t`` through the contact (see the module docstring): ``sigma_p`` [m] the
    constraint's standard deviation, ``sigma_e`` [-] the restitution's."""
    n_vec = np.asarray(contact.n_world, float)
    dim = len(x)
    # 1. the centre is put standoff off the face's plane, as the world puts it (a ball
    # the step left in the face is moved out along the normal, its velocity kept): a
    # map, not a measurement - where the ball was before says nothing of where it is
    # now along the normal (conditioned on instead, the penetration of the world's step
    # would be read, through the covariance, as an error of the velocity), and a ball
    # at rest constrained every tick keeps the constraint's own error, not the average
    # of the ticks (which would make the filter sure of it to microns)
    y = contact.standoff - float((x[0:3] - contact.p_disc_world) @ n_vec)
    x = x.copy()
    x[0:3] += y * n_vec
    F = np.eye(dim)
    F[0:3, 0:3] -= np.outer(n_vec, n_vec)
    P = F @ P @ F.T
    P[0:3, 0:3] += sigma_p**2 * np.outer(n_vec, n_vec)
    # 2. the impact, at the contact point's face velocity
    c = x[0:3] - contact.ball_radius * n_vec
    v_face = contact.v_disc_world + np.cross(contact.w_disc_world, c - contact.p_disc_world)
    v_new, s, f, bounced = _impact(x[3:6], v_face, n_vec, contact)
    if s > 0.0:
        x[3:6] = v_new
        F = np.eye(dim)
        F[3:6, 3:6] -= f * np.outer(n_vec, n_vec)
        P = F @ P @ F.T
        if bounced:  # the restitution's uncertainty along the normal
            P[3:6, 3:6] += (sigma_e * s) ** 2 * np.outer(n_vec, n_vec)
    return x, 0.5 * (P + P.T)


__all__ = ["FaceContact", "apply_contact"]
