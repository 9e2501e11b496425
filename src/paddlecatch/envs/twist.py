"""The ``tip_twist`` action: the disc centre's twist turned into joint velocities every 1 ms.

The same 5-DOF task and damped, weighted pseudo-inverse the catcher tracks with
(:mod:`paddlecatch.control.solve`, its compiled twin
:func:`paddlecatch.control.kernels.track_into`), fed the twist as feedforward
and no error feedback::

    x_dot = [v;  (R^T w)[0:2]],    dq = D J# (S x_dot - S J z_0) + z_0,   z_0 = k_0 (q_0 - q)

so rotation about the face normal is free (the normal's component of ``w`` is
dropped), the redundancy is pulled toward the start pose at the controller's
``k_null`` and a joint near the end of its range gives way to the others.
"""

from __future__ import annotations

import numpy as np

from paddlecatch.control import kernels as K
from paddlecatch.control.tracking import ArmKinematics
from paddlecatch.planning.system import CatchSystem


class TwistSolver:
    """Joint velocities for a tip twist, at the arm's configuration (one per episode).

    Args:
        system: the episode's system (its start pose is the null-space target).
    """

    def __init__(self, system: CatchSystem) -> None:
        gains = system.controller.gains
        limits = system.profile.limits
        self.system = system
        self.q_rest = system.q_start.copy()
        self.joint_scale = np.asarray(gains.joint_scale, dtype=float)
        self.q_range = np.stack([limits.q_min, limits.q_max])
        self._work = K.new_work()
        self._scratch = (np.empty((5, 7)), np.empty(3), np.empty(3))

    def __call__(self, q: np.ndarray, arm: ArmKinematics, v_world: np.ndarray,
                 w_world: np.ndarray) -> np.ndarray:
        """(7,) joint velocities [rad/s] that move the disc centre at ``v_world`` [m/s] and
        turn the face at ``w_world`` [rad/s] (world frame; about the normal: free)."""
        g = self.system.controller.gains
        p_tip, R_face = arm.p_world_tip[0], arm.R_world_face[0]
        dq = np.empty(7)
        J5, e_p, e_n = self._scratch
        K.track_into(p_tip, R_face, arm.J_world_tip[0], np.asarray(q, float), p_tip,
                     np.asarray(v_world, float), R_face[:, 2].copy(), np.asarray(w_world, float),
                     self.q_rest, self.system.length_scale, 0.0, 0.0, g.k_null, g.damping,
                     self.joint_scale, self.q_range, g.limit_zone, self._work, J5, dq, e_p, e_n)
        return dq


__all__ = ["TwistSolver"]
