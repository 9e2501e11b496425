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

1. **The ball is on the face**: its centre is put a ball's radius off the disc's
   closest point ``c`` along the contact normal ``n`` there (a face's, or off the rim:
   :func:`~paddlecatch.ball.physics.closest_point_on_disc`, at the estimate's
   centre), ``p' = c + r n``, as the world puts a ball its step left in the disc
   (the velocity kept). A map, not a measurement: the position
   along the normal is then known to ``sigma_p`` whatever it was believed before
   (``P' = F P F^T + sigma_p^2 n n^T``, ``dp'/dp = I - n n^T``). Conditioned on as a
   measurement instead, the penetration of the world's step would be read, through
   the covariance, as an error of the velocity; and the ticks of a ball at rest,
   taken as independent measurements, would make the filter sure of the position
   to microns, deaf to the face moving under it.
2. **The impact**: with ``u_n = n . (v - v_face)`` (``v_face`` the face's velocity
   at the contact point ``c``), an approaching ball (``u_n < 0``) slower than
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

from paddlecatch.ball.physics import Disc, closest_point_on_disc
from paddlecatch.ball.restitution import restitution_at


class FaceContact(NamedTuple):
    """A contact the paddle felt in the tick ending at ``t``.

    Attributes:
        t: the end of the tick [s] (the ball's state at ``t`` is after the contact).
        disc: the paddle's disc then, as the catcher knows it (its pose, its velocity
            over the tick, its size, the face's restitution:
            :class:`~paddlecatch.ball.physics.Disc`).
        ball_radius: [m].
        stickiness: normal approach speed below which the face absorbs the impact [m/s].
    """

    t: float
    disc: Disc
    ball_radius: float
    stickiness: float

    def normal_at(self, p_world: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """The disc's closest point to a ball centred at ``p_world`` [m] and the contact
        normal there (a face's, or off the rim), as the world finds them
        (:func:`~paddlecatch.ball.physics.closest_point_on_disc`)."""
        c, n, _ = closest_point_on_disc(np.asarray(p_world, float), self.disc)
        return c, n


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
    e = restitution_at(contact.disc.restitution, s)
    h = 1e-4 * max(s, 1.0)  # e'(s) by a central difference (the curve is piecewise linear)
    de = (restitution_at(contact.disc.restitution, s + h)
          - restitution_at(contact.disc.restitution, max(s - h, 0.0))) / (2.0 * h)
    return v + (1.0 + e) * s * n, s, 1.0 + e + s * de, True


def apply_contact(x: np.ndarray, P: np.ndarray, contact: FaceContact, sigma_p: float,
                  sigma_e: float) -> tuple[np.ndarray, np.ndarray]:
    """The filter's state ``x`` (n,) [m, m/s (, 1/m)] and covariance ``P`` at
    ``contact.t`` through the contact (see the module docstring): ``sigma_p`` [m] the
    constraint's standard deviation, ``sigma_e`` [-] the restitution's."""
    dim = len(x)
    c, n_vec = contact.normal_at(x[0:3])
    # 1. the centre is put a ball's radius off the disc's closest point, along the
    # normal, as the world puts it (a ball the step left in the disc is moved out, its
    # velocity kept): a map, not a measurement - where the ball was before says nothing
    # of where it is now along the normal (conditioned on instead, the penetration of
    # the world's step would be read, through the covariance, as an error of the
    # velocity), and a ball at rest constrained every tick keeps the constraint's own
    # error, not the average of the ticks (which would make the filter sure of it to
    # microns)
    x = x.copy()
    x[0:3] = c + contact.ball_radius * n_vec
    F = np.eye(dim)
    F[0:3, 0:3] -= np.outer(n_vec, n_vec)
    P = F @ P @ F.T
    P[0:3, 0:3] += sigma_p**2 * np.outer(n_vec, n_vec)
    # 2. the impact, at the contact point's velocity
    disc = contact.disc
    v_face = disc.v_world + np.cross(disc.w_world, c - disc.p_world)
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
