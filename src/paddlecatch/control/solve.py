"""The 5-DOF task and its damped, weighted pseudo-inverse with a null-space pull.

Task (per configuration, batched over B):

    x_dot_r = [ v_d + k_p (p_d - p) ;  (R^T (w_d + k_n (n x n_d)))[:2] ]

where p, R are the tip position and face frame, n = R e_z the face normal,
``n x n_d`` the axis-angle error of the normal (rotation about n is free, so
only the two tip-frame components perpendicular to n are commanded).

Solve (with S = diag(1/L, 1/L, 1/L, 1, 1) the weighting that makes the
position rows commensurate with the angular ones, L the characteristic length):

    J_s = S J D,   J# = J_s^T (J_s J_s^T + mu^2 I)^-1
    dq  = D J# (S x_dot_r - S J z_0) + z_0,   z_0 = k_0 (q_0 - q)

with D = diag(d) a joint scaling: the solution minimises sum_i (dq_i / d_i)^2
among those that meet the task. ``d`` = 1 is the plain least-norm solution (the
``ideal`` profile); the ``panda`` profile uses d proportional to Franka's
velocity limits, so the motion is shared out in proportion to what each joint
can do (joints 5-7 may turn 20 % faster than 1-4).

Near the ends of its position range a joint's scale shrinks (``limit_zone``):
d_i is multiplied by w(m_i / zone), m_i the joint's distance from the nearer
end, w(s) = s^2 (3 - 2 s) on [0, 1] (floored at ``MIN_LIMIT_WEIGHT``), so the task
is carried by the other joints before one of them reaches its end - a
weighted least-norm solution in the spirit of Chan & Dubey (IEEE T-RA 1995).
The null-space pull toward the start pose, which lies inside the range, is
left as it is.

The damping mu keeps dq bounded near singularities (at the price of a
tracking error, which the planner watches for).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from paddlecatch.exceptions import ConfigError


@dataclass(frozen=True)
class SolverGains:
    """Gains of the task-space controller.

    Attributes:
        k_position: position error gain [1/s].
        k_normal: normal-direction error gain [1/s].
        k_null: null-space pull toward the start pose [1/s].
        damping: mu of the damped pseudo-inverse, in units of the scaled
            Jacobian's singular values [-].
        joint_scale: d, the joint scaling (7,) [-].
        limit_zone: distance from a position bound within which a joint's
            scale shrinks to zero at the bound [rad] (0: no shrinking).
    """

    k_position: float = 500.0
    k_normal: float = 500.0
    k_null: float = 2.0
    damping: float = 0.01
    joint_scale: tuple[float, ...] = (1.0,) * 7
    limit_zone: float = 0.3

    def __post_init__(self) -> None:
        for name in ("k_position", "k_normal", "k_null", "damping", "limit_zone"):
            value = getattr(self, name)
            if not (np.isfinite(value) and 0.0 <= value <= 1000.0):
                raise ConfigError(f"controller.{name}", f"got {value!r}", "[0, 1000]")
        d = np.asarray(self.joint_scale, dtype=float)
        if d.shape != (7,) or not (np.all(np.isfinite(d)) and np.all(d > 0.0)):
            raise ConfigError("controller.joint_scale", f"got {self.joint_scale!r}",
                              "seven positive numbers")


MIN_LIMIT_WEIGHT = 1e-3  # the smallest joint weight at a position bound [-]


def limit_weights(q: np.ndarray, q_min: np.ndarray, q_max: np.ndarray, zone: float) -> np.ndarray:
    """(B, 7) factors on the joint scale of configurations ``q`` (B, 7) [rad]: 1 farther
    than ``zone`` [rad] from both bounds, shrinking smoothly to ``MIN_LIMIT_WEIGHT``
    at a bound (see the module docstring)."""
    if zone <= 0.0:
        return np.ones_like(q)
    s = np.clip(np.minimum(q - q_min, q_max - q) / zone, 0.0, 1.0)
    return np.maximum(s * s * (3.0 - 2.0 * s), MIN_LIMIT_WEIGHT)


def task_jacobian(J_world_tip: np.ndarray, R_world_face: np.ndarray) -> np.ndarray:
    """(B, 5, 7) task Jacobian: world linear rows + the face frame's x, y angular rows."""
    Jw_face = np.einsum("bji,bjk->bik", R_world_face, J_world_tip[:, 3:])
    return np.concatenate([J_world_tip[:, :3], Jw_face[:, :2]], axis=1)


def task_errors(
    p_world_tip: np.ndarray, R_world_face: np.ndarray, p_d: np.ndarray, n_d: np.ndarray
) -> tuple[np.ndarray, np.ndarray]:
    """Position error p_d - p (B, 3) [m] and normal error n x n_d (B, 3) [-]."""
    return p_d - p_world_tip, np.cross(R_world_face[:, :, 2], n_d)


def task_command(
    R_world_face: np.ndarray,
    e_p: np.ndarray,
    e_n: np.ndarray,
    v_d: np.ndarray,
    w_d: np.ndarray,
    gains: SolverGains,
) -> np.ndarray:
    """(B, 5) commanded task velocity x_dot_r (see the module docstring)."""
    v_r = v_d + gains.k_position * e_p
    w_r = w_d + gains.k_normal * e_n
    w_face = np.einsum("bji,bj->bi", R_world_face, w_r)
    return np.concatenate([v_r, w_face[:, :2]], axis=1)


def solve_weighted(
    J_task: np.ndarray,
    x_dot: np.ndarray,
    q: np.ndarray,
    q_rest: np.ndarray,
    length_scale: float,
    gains: SolverGains,
    q_range: np.ndarray | None = None,
) -> np.ndarray:
    """Joint velocities (B, 7) [rad/s] from the damped weighted pseudo-inverse.

    Args:
        J_task: (B, 5, 7) task Jacobians.
        x_dot: (B, 5) commanded task velocities [m/s, rad/s].
        q: (B, 7) joint positions [rad]; q_rest: (7,) the null-space target [rad].
        length_scale: L [m] dividing the position rows.
        q_range: (2, 7) position bounds [rad] whose nearness shrinks the joint
            scale (None: no shrinking).
    """
    scale = np.array([1.0 / length_scale] * 3 + [1.0, 1.0])
    d = np.broadcast_to(np.asarray(gains.joint_scale, dtype=float), q.shape)
    if q_range is not None:
        d = d * limit_weights(q, q_range[0], q_range[1], gains.limit_zone)
    Js = J_task * scale[None, :, None]
    Jd = Js * d[:, None, :]
    xs = x_dot * scale
    A = Jd @ Jd.transpose(0, 2, 1)
    A[:, range(5), range(5)] += gains.damping**2
    # the task through the scaled pseudo-inverse, the null-space pull outside it
    z0 = gains.k_null * (q_rest - q)
    rhs = xs - np.einsum("bij,bj->bi", Js, z0)
    y = np.linalg.solve(A, rhs[..., None])[..., 0]
    return d * np.einsum("bji,bj->bi", Jd, y) + z0
