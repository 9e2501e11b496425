"""Batched forward kinematics and Jacobians in numpy, for many configurations at once
(and the task Jacobians' condition numbers, compiled).

The chain's constants (joint placements, tip placement) are read from the
Pinocchio model, never retyped; each Panda joint turns about its own z axis.
Results agree with Pinocchio to 1e-9 (``tests/test_kinematics.py``).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numba import njit

from paddlecatch.robot.model import RobotModel


@dataclass(frozen=True)
class BatchKinematics:
    """Constants of the serial chain, read from a :class:`RobotModel`.

    Attributes:
        R_parent_joint: (7, 3, 3) rotation of each joint frame in its parent at q = 0.
        p_parent_joint: (7, 3) translation of each joint frame in its parent [m].
        R_link7_tip: (3, 3) tip frame in the last joint's frame.
        p_link7_tip: (3,) tip position in the last joint's frame [m].
    """

    R_parent_joint: np.ndarray
    p_parent_joint: np.ndarray
    R_link7_tip: np.ndarray
    p_link7_tip: np.ndarray

    @classmethod
    def from_model(cls, robot: RobotModel) -> BatchKinematics:
        model = robot.pin_model
        for j in range(1, model.njoints):
            if model.joints[j].shortname() != "JointModelRZ":
                raise ValueError("batched kinematics expects revolute-z joints")
        frame = model.frames[robot.tip_frame_id]
        if frame.parentJoint != model.njoints - 1:
            raise ValueError("the tip must hang on the last joint")
        placements = [model.jointPlacements[j] for j in range(1, model.njoints)]
        return cls(
            R_parent_joint=np.array([m.rotation for m in placements]),
            p_parent_joint=np.array([m.translation for m in placements]),
            R_link7_tip=frame.placement.rotation.copy(),
            p_link7_tip=frame.placement.translation.copy(),
        )

    def forward(self, q: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Tip pose and Jacobian for a batch of configurations.

        Args:
            q: (B, 7) joint positions [rad].

        Returns:
            p_world_tip (B, 3) [m], R_world_tip (B, 3, 3), J_world_tip (B, 6, 7)
            with ``[v; w]`` rows in world axes (Pinocchio LOCAL_WORLD_ALIGNED):
            column i is ``[z_i x (p_tip - o_i); z_i]``.
        """
        q = np.atleast_2d(q)
        batch = q.shape[0]
        R = np.broadcast_to(np.eye(3), (batch, 3, 3))
        p = np.zeros((batch, 3))
        origins = np.empty((batch, 7, 3))
        axes = np.empty((batch, 7, 3))
        cos, sin = np.cos(q), np.sin(q)
        for i in range(7):
            p = p + R @ self.p_parent_joint[i]
            R = R @ self.R_parent_joint[i]
            c, s = cos[:, i, None], sin[:, i, None]
            # R @ Rz(q_i): columns x' = c x + s y, y' = -s x + c y, z' = z
            x, y = R[:, :, 0], R[:, :, 1]
            R = np.stack([c * x + s * y, c * y - s * x, R[:, :, 2]], axis=2)
            origins[:, i] = p
            axes[:, i] = R[:, :, 2]
        p_tip = p + R @ self.p_link7_tip
        R_tip = R @ self.R_link7_tip
        J = np.empty((batch, 6, 7))
        J[:, :3] = np.cross(axes, p_tip[:, None, :] - origins).transpose(0, 2, 1)
        J[:, 3:] = axes.transpose(0, 2, 1)
        return p_tip, R_tip, J


def task_jacobian(J_world_tip: np.ndarray, R_world_face: np.ndarray) -> np.ndarray:
    """(B, 5, 7) task Jacobian from (B, 6, 7) tip Jacobians and face frames."""
    Jw_face = np.einsum("bji,bjk->bik", R_world_face, J_world_tip[:, 3:])
    return np.concatenate([J_world_tip[:, :3], Jw_face[:, :2]], axis=1)


def condition_numbers(J_task: np.ndarray, length_scale: float) -> np.ndarray:
    """(B,) condition numbers of task Jacobians with position rows divided by
    ``length_scale`` [m].

    From the eigenvalues of the (5, 5) Gram matrices J J^T (the squared singular
    values; half the time of an SVD), compiled (the planner asks this after every
    batch of screens: numpy's batched call cost 25 us before its first matrix); a
    row whose squared condition number passes 1e10, where those lose digits, takes
    the SVD. Against numpy's SVD in ``tests/test_kinematics.py``."""
    J = np.ascontiguousarray(J_task, dtype=float)
    return _condition_numbers(J.reshape(-1, 5, 7), float(length_scale))


@njit(cache=True, nogil=True)
def _condition_numbers(J, length_scale):
    out = np.empty(J.shape[0])
    for b in range(J.shape[0]):
        A = J[b].copy()
        A[:3] /= length_scale
        eig = np.linalg.eigvalsh(A @ A.T)
        if eig[0] > 1e-10 * eig[4]:
            out[b] = np.sqrt(eig[4] / eig[0])
        else:
            s = np.linalg.svd(A)[1]
            out[b] = s[0] / s[4] if s[4] > 0 else np.inf
    return out


__all__ = ["BatchKinematics", "condition_numbers", "task_jacobian"]
