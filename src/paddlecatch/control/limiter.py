"""Joint-limit enforcement: a jerk-limited filter on the joint-velocity commands.

Franka's controller aborts a motion whose joint position, velocity,
acceleration or jerk leaves the published range (FCI control-parameters
table, :mod:`paddlecatch.robot.limits`). The arm integrates
``q_{k+1} = q_k + dq_k dt``, so the recorded motion's finite differences are
exactly: velocity ``dq_k``, acceleration ``(dq_k - dq_{k-1}) / dt``, jerk the
difference of those over ``dt``. The filter turns a desired ``dq`` into one
whose every difference stays inside the limits (times ``margin``), per joint:

1. velocity bounds that leave room to brake before a position bound:
   ``|dq| <= min(v_max, sqrt(a_b (d - dq_k dt)))`` with ``d`` the distance to the
   bound and ``a_b`` a braking deceleration that a jerk-limited stop achieves;
2. acceleration bounds that leave room to bring the acceleration back to zero
   before the velocity bound, under the jerk limit: ``a <= sqrt(2 j (v_hi - v))``;
3. the desired acceleration, ``(dq_des - dq_k) / dt`` but at most
   ``sqrt(2 j |dq_des - dq_k|)`` (so it can return to zero in time), clipped to
   those bounds and to ``a_k +- j dt``.

Starting from rest, a zero command brings the arm back to rest with zero
velocity and acceleration and no jump. Written as a numba kernel, used by the
episode and the planner's rollouts alike; ``tests/test_limiter.py`` drives it
with random commands and checks every ratio stays <= 1.
"""

from __future__ import annotations

import numpy as np
from numba import njit

from paddlecatch.robot.limits import JointLimits

DEFAULT_MARGIN = 0.95


def limit_arrays(limits: JointLimits, margin: float = DEFAULT_MARGIN) -> np.ndarray:
    """(6, 7) array of q_min, q_max, dq_max, ddq_max, dddq_max, braking deceleration."""
    q_pad = 0.01  # rad kept clear of the position bounds
    return np.stack([
        limits.q_min + q_pad, limits.q_max - q_pad, margin * limits.dq_max,
        margin * limits.ddq_max, margin * limits.dddq_max, 0.5 * margin * limits.ddq_max,
    ])


@njit(cache=True, nogil=True, error_model="numpy")
def limit_command(dq_des, q, v, a, lim, dt, dq_out, a_out):
    """Write the limited command into ``dq_out`` and its acceleration into ``a_out``.

    Args:
        dq_des: (7,) desired joint velocity [rad/s]; q: (7,) joint position [rad];
        v, a: (7,) last command and its acceleration [rad/s, rad/s^2];
        lim: :func:`limit_arrays`; dt: tick [s].

    Returns whether the command and its acceleration are all zero (at rest).
    """
    rest = True
    for i in range(7):
        v_max, a_max, j_max, a_brake = lim[2, i], lim[3, i], lim[4, i], lim[5, i]
        room_hi = max(lim[1, i] - q[i] - max(v[i], 0.0) * dt, 0.0)
        room_lo = max(q[i] - lim[0, i] + min(v[i], 0.0) * dt, 0.0)
        v_hi = min(v_max, np.sqrt(a_brake * room_hi))
        v_lo = -min(v_max, np.sqrt(a_brake * room_lo))
        # room to bring the acceleration to zero before the velocity bound
        a_hi = min(a_max, np.sqrt(2.0 * j_max * max(v_hi - v[i], 0.0)), (v_hi - v[i]) / dt)
        a_lo = max(-a_max, -np.sqrt(2.0 * j_max * max(v[i] - v_lo, 0.0)), (v_lo - v[i]) / dt)
        # toward the desired velocity, slowing the acceleration in time (no overshoot)
        e = dq_des[i] - v[i]
        a_des = np.sign(e) * min(abs(e) / dt, np.sqrt(2.0 * j_max * abs(e)))
        a_new = min(max(a_des, a_lo), a_hi) if a_lo <= a_hi else 0.5 * (a_lo + a_hi)
        a_new = min(max(a_new, a[i] - j_max * dt), a[i] + j_max * dt)
        a_new = min(max(a_new, -a_max), a_max)
        a_out[i] = a_new
        dq_out[i] = v[i] + a_new * dt
        rest = rest and a_new == 0.0 and dq_out[i] == 0.0
    return rest


class JointLimiter:
    """Stateful wrapper: remembers the last command and its acceleration.

    Attributes:
        lim: :func:`limit_arrays`; dt: tick [s].
    """

    def __init__(self, limits: JointLimits, dt: float, margin: float = DEFAULT_MARGIN) -> None:
        self.lim = limit_arrays(limits, margin)
        self.dt = dt
        self.v = np.zeros(7)
        self.a = np.zeros(7)
        self.at_rest = True  # the last command and its acceleration are zero

    def __call__(self, dq_des: np.ndarray, q: np.ndarray) -> np.ndarray:
        """The limited joint velocity command (7,) [rad/s] for desired ``dq_des`` at ``q``."""
        out, acc = np.empty(7), np.empty(7)
        self.at_rest = limit_command(np.asarray(dq_des, float), np.asarray(q, float), self.v,
                                     self.a, self.lim, self.dt, out, acc)
        self.v, self.a = out, acc  # replaced, never changed in place: no copy needed
        return out
