"""One tick of the task-space tracker, shared by the planner's rollouts and the episode."""

from __future__ import annotations

from typing import NamedTuple

import numpy as np

from paddlecatch.control.references import TipReference
from paddlecatch.control.solve import (
    SolverGains,
    solve_weighted,
    task_command,
    task_errors,
    task_jacobian,
)


class ArmKinematics(NamedTuple):
    """Forward kinematics of a batch (B) of configurations, face applied.

    Attributes:
        p_world_tip: (B, 3) disc centre [m].
        R_world_face: (B, 3, 3) catching face frame (z its normal).
        J_world_tip: (B, 6, 7) tip Jacobian, world axes.
    """

    p_world_tip: np.ndarray
    R_world_face: np.ndarray
    J_world_tip: np.ndarray


def apply_face(R_world_tip: np.ndarray, face: np.ndarray) -> np.ndarray:
    """Face frames from tip frames: face +1 keeps it, -1 turns it by pi about x.

    Args:
        R_world_tip: (B, 3, 3); face: (B,) of +1 / -1.
    """
    flip = np.stack([np.ones_like(face), face, face], axis=-1).astype(float)
    return R_world_tip * flip[:, None, :]


class TrackResult(NamedTuple):
    """Output of :func:`track_step`.

    Attributes:
        dq: (B, 7) joint velocity command [rad/s].
        e_p: (B, 3) position error [m]; e_n: (B, 3) normal error n x n_d [-].
        J_task: (B, 5, 7) task Jacobian used.
    """

    dq: np.ndarray
    e_p: np.ndarray
    e_n: np.ndarray
    J_task: np.ndarray


def track_step(
    arm: ArmKinematics,
    q: np.ndarray,
    ref: TipReference,
    q_rest: np.ndarray,
    length_scale: float,
    gains: SolverGains,
    q_range: np.ndarray | None = None,
) -> TrackResult:
    """Joint velocities that track ``ref`` (5-DOF task + null-space pull to ``q_rest``;
    ``q_range`` (2, 7): the position bounds near which a joint gives way [rad])."""
    J_task = task_jacobian(arm.J_world_tip, arm.R_world_face)
    e_p, e_n = task_errors(arm.p_world_tip, arm.R_world_face, ref.p_d, ref.n_d)
    x_dot = task_command(arm.R_world_face, e_p, e_n, ref.v_d, ref.w_d, gains)
    dq = solve_weighted(J_task, x_dot, q, q_rest, length_scale, gains, q_range)
    return TrackResult(dq, e_p, e_n, J_task)
