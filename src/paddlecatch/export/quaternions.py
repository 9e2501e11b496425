"""Unit quaternions in ROS order ``(x, y, z, w)``, batched over leading axes.

All functions take and return NumPy arrays; rotations act on column vectors
(``v_parent = R_parent_child @ v_child``) and the product ``q_a ⊗ q_b`` is the
rotation ``R_a @ R_b``.
"""

from __future__ import annotations

import numpy as np


def quat_multiply(q_a: np.ndarray, q_b: np.ndarray) -> np.ndarray:
    """Hamilton product ``q_a ⊗ q_b`` (the rotation ``R_a @ R_b``)."""
    ax, ay, az, aw = np.moveaxis(np.asarray(q_a, dtype=float), -1, 0)
    bx, by, bz, bw = np.moveaxis(np.asarray(q_b, dtype=float), -1, 0)
    return np.stack([
        aw * bx + ax * bw + ay * bz - az * by,
        aw * by - ax * bz + ay * bw + az * bx,
        aw * bz + ax * by - ay * bx + az * bw,
        aw * bw - ax * bx - ay * by - az * bz,
    ], axis=-1)


def quat_from_axis_angle(axis: np.ndarray, angle_rad: np.ndarray) -> np.ndarray:
    """Rotation by ``angle_rad`` (any shape) about the unit ``axis`` (3,)."""
    axis = np.asarray(axis, dtype=float)
    half = 0.5 * np.asarray(angle_rad, dtype=float)[..., None]
    return np.concatenate([np.sin(half) * axis, np.cos(half)], axis=-1)


def quat_from_rpy(roll_rad: float, pitch_rad: float, yaw_rad: float) -> np.ndarray:
    """URDF roll-pitch-yaw: ``R = Rz(yaw) Ry(pitch) Rx(roll)``."""
    q_x = quat_from_axis_angle(np.array([1.0, 0.0, 0.0]), roll_rad)
    q_y = quat_from_axis_angle(np.array([0.0, 1.0, 0.0]), pitch_rad)
    q_z = quat_from_axis_angle(np.array([0.0, 0.0, 1.0]), yaw_rad)
    return quat_multiply(q_z, quat_multiply(q_y, q_x))


def quat_from_matrix(rotation: np.ndarray) -> np.ndarray:
    """Quaternion (..., 4) with ``w >= 0`` of rotation matrices (..., 3, 3).

    Takes the largest of the four diagonal combinations as the pivot (Shepperd's
    method), so it is accurate for every rotation.
    """
    rotation = np.asarray(rotation, dtype=float)
    m = rotation.reshape(-1, 3, 3)
    m00, m11, m22 = m[:, 0, 0], m[:, 1, 1], m[:, 2, 2]
    pivots = np.stack([1 + m00 + m11 + m22, 1 + m00 - m11 - m22,
                       1 - m00 + m11 - m22, 1 - m00 - m11 + m22], axis=-1)
    k = np.argmax(pivots, axis=-1)
    s = 2.0 * np.sqrt(np.maximum(pivots[np.arange(len(m)), k], 1e-300))
    d21, d02, d10 = m[:, 2, 1] - m[:, 1, 2], m[:, 0, 2] - m[:, 2, 0], m[:, 1, 0] - m[:, 0, 1]
    s01, s02, s12 = m[:, 0, 1] + m[:, 1, 0], m[:, 0, 2] + m[:, 2, 0], m[:, 1, 2] + m[:, 2, 1]
    candidates = np.stack([
        np.stack([d21, d02, d10, 0.25 * s * s], axis=-1),  # w pivot
        np.stack([0.25 * s * s, s01, s02, d21], axis=-1),  # x pivot
        np.stack([s01, 0.25 * s * s, s12, d02], axis=-1),  # y pivot
        np.stack([s02, s12, 0.25 * s * s, d10], axis=-1),  # z pivot
    ], axis=1)
    q = candidates[np.arange(len(m)), k] / s[:, None]
    q *= np.where(q[:, 3:] < 0.0, -1.0, 1.0)
    return q.reshape(*rotation.shape[:-2], 4)


def matrix_from_quat(q: np.ndarray) -> np.ndarray:
    """Rotation matrices (..., 3, 3) of unit quaternions (..., 4)."""
    x, y, z, w = np.moveaxis(np.asarray(q, dtype=float), -1, 0)
    return np.stack([
        np.stack([1 - 2 * (y * y + z * z), 2 * (x * y - z * w), 2 * (x * z + y * w)], axis=-1),
        np.stack([2 * (x * y + z * w), 1 - 2 * (x * x + z * z), 2 * (y * z - x * w)], axis=-1),
        np.stack([2 * (x * z - y * w), 2 * (y * z + x * w), 1 - 2 * (x * x + y * y)], axis=-1),
    ], axis=-2)
