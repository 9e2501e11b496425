"""Whether the estimate says the ball has left the face it was believed to ride on.

While the ball rides on the face the camera's catcher believes it where the face holds
it (:mod:`paddlecatch.sensed_catch`), not where the estimate has it. But the estimate
goes through every contact the paddle feels (:mod:`paddlecatch.sensing.face_contact`):
a touch faster than the stickiness is a bounce in the estimate at once, the ball moving
off the face, long before a latency-old frame can show it centimetres off. So on every
tick of the ride the estimate (p, v, world) is read against the face: where the centre
of a ball resting on it would be (``p_face_world``, moving at ``v_face_world``) and its
normal ``n_world``. The ball has left when

* its centre is more than ``separation_m`` off the face (``n . (p - p_face)``), or
* it moves off the face, ``u_n = n . (v - v_face)``, faster than the stickiness (the
  face would have held a slower one) and ``LEAVE_SIGMAS`` standard deviations of the
  estimate's velocity along the normal, fast enough to rise more than
  ``separation_m`` off a face that stood still under it (``gap + u_n^2 / (2 g_n)``,
  ``g_n`` gravity along the normal; a face that goes on pushing meets it sooner). A
  smaller hop comes back to the face within a few centimetres per second of it, and
  the catcher rides on through it, as it rides on a ball at rest.

``tests/test_sensed_catch.py``.
"""

from __future__ import annotations

import math

import numpy as np

LEAVE_SIGMAS = 3.0  # the speed off the face must exceed this many sigmas of the estimate's


def left_face(p_world: np.ndarray, v_world: np.ndarray, P_vel: np.ndarray,
              p_face_world: np.ndarray, v_face_world: np.ndarray, n_world: np.ndarray,
              g_world: np.ndarray, stickiness: float, separation_m: float) -> bool:
    """Whether the estimated ball (centre ``p_world`` [m], velocity ``v_world`` [m/s], the
    velocity's (3, 3) covariance ``P_vel`` [m^2/s^2]) has left the face on which a
    resting ball's centre would be at ``p_face_world`` [m], moving at ``v_face_world``
    [m/s], with unit normal ``n_world``, under gravity ``g_world`` [m/s^2] (see the
    module docstring; ``stickiness`` [m/s], ``separation_m`` [m])."""
    gap = float((p_world - p_face_world) @ n_world)
    if gap > separation_m:
        return True
    u_n = float((v_world - v_face_world) @ n_world)
    sigma_n = math.sqrt(max(float(n_world @ P_vel @ n_world), 0.0))
    if u_n <= max(stickiness, LEAVE_SIGMAS * sigma_n):
        return False
    g_n = -float(g_world @ n_world)  # gravity's pull back onto the face
    return g_n <= 0.0 or gap + u_n * u_n / (2.0 * g_n) > separation_m


class Reclosing:
    """The estimate as the catcher reads it once the ball has left the face: moved along
    the face's normal so that the face first keeps its distance from the ball and then
    closes on it at ``speed`` - as the closing window does (:mod:`paddlecatch.control.window`):
    stage 2 puts the face under the ball it reads, and a face put under the estimate
    itself would hover the estimate's millimetres off the true ball, never touching it
    (a ball in flight is not pushed, so the push never shows in its velocity).

    Args:
        t: when the catcher starts reading the estimate [s];
        gap_m: the estimated ball's distance off the face then [m] (kept at first);
        speed: the closing speed [m/s]; limit_m: how far past the estimate the face
            may close [m] (it stops closing there).
    """

    def __init__(self, t: float, gap_m: float, speed: float, limit_m: float) -> None:
        self.t, self.gap_m, self.speed, self.limit_m = t, max(gap_m, 0.0), speed, limit_m

    def belief(self, t: float, p_world: np.ndarray, v_world: np.ndarray,
               n_world: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """The ball the catcher reads at ``t`` [s] (p [m], v [m/s], world) for the estimate
        ``p_world``, ``v_world`` and the face's normal ``n_world``: shifted along the normal
        by ``speed (t - t0) - gap`` (at most ``limit_m``), moving that much faster."""
        shift = self.speed * (t - self.t) - self.gap_m
        if shift >= self.limit_m:
            return p_world + self.limit_m * n_world, v_world
        return p_world + shift * n_world, v_world + self.speed * n_world


__all__ = ["LEAVE_SIGMAS", "Reclosing", "left_face"]
