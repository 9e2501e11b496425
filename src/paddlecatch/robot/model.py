"""The robot model: Pinocchio kinematics of the Panda with its paddle.

Conventions (SI, world = robot base frame, z up, ground at z = 0):

* ``p_world_tip`` (3,): disc centre in the world [m].
* ``R_world_tip`` (3, 3): tip frame in the world; column 2 is the front-face
  normal. For the back face use ``face=-1``: the frame turned by pi about x.
* ``J_world_tip`` (6, 7): ``[v; w]`` of the tip, both in world axes
  (Pinocchio's LOCAL_WORLD_ALIGNED), so ``v = J[:3] @ dq`` [m/s] and
  ``w = J[3:] @ dq`` [rad/s].
* Task Jacobian (5, 7): ``[J_v; (R^T J_w)[:2]]``: tip linear velocity in the
  world plus the two angular-velocity components perpendicular to the face
  normal, in the tip frame. Rotation about the normal is free.
"""

from __future__ import annotations

import functools
from dataclasses import dataclass, field
from functools import cached_property

import numpy as np
import pinocchio as pin

from paddlecatch.robot.limits import JOINT_NAMES, READY_POSE
from paddlecatch.robot.paddle import R_TIP_BACK, PaddleGeometry
from paddlecatch.robot.urdf import TIP_FRAME, compose_urdf


@dataclass(frozen=True)
class TipPose:
    """Pose of the catching face.

    Attributes:
        p_world_tip: disc centre [m], (3,).
        R_world_tip: face frame, z the face normal [-], (3, 3).
    """

    p_world_tip: np.ndarray
    R_world_tip: np.ndarray

    @property
    def n_world(self) -> np.ndarray:
        """Face normal in the world (unit) [-]."""
        return self.R_world_tip[:, 2]


def face_rotation(R_world_tip: np.ndarray, face: int) -> np.ndarray:
    """The frame of face ``face`` (+1 front, -1 back) from the tip frame."""
    if face == 1:
        return R_world_tip
    if face == -1:
        return R_world_tip @ R_TIP_BACK
    raise ValueError("face must be +1 (front) or -1 (back)")


@functools.lru_cache(maxsize=8)
def _urdf(paddle: PaddleGeometry) -> str:
    return compose_urdf(paddle)


@functools.lru_cache(maxsize=8)
def _pin_model(paddle: PaddleGeometry) -> pin.Model:
    model = pin.buildModelFromXML(_urdf(paddle))
    names = tuple(model.names[1:])
    if names != JOINT_NAMES:
        raise RuntimeError(f"unexpected joints {names}")
    return model


@dataclass(frozen=True)
class RobotModel:
    """Panda + paddle with Pinocchio kinematics.

    Attributes:
        paddle: paddle geometry.
        q_start: start pose [rad] (the MoveIt ready pose by default).
    """

    paddle: PaddleGeometry = field(default_factory=PaddleGeometry)
    q_start: np.ndarray = field(default_factory=lambda: READY_POSE.copy())

    @cached_property
    def urdf(self) -> str:
        """The composed URDF (package:// mesh URIs)."""
        return _urdf(self.paddle)

    @cached_property
    def pin_model(self) -> pin.Model:
        """The Pinocchio model (shared by every RobotModel with this paddle: a new
        start pose does not rebuild it)."""
        return _pin_model(self.paddle)

    @cached_property
    def tip_frame_id(self) -> int:
        return self.pin_model.getFrameId(TIP_FRAME)

    def _data(self, q: np.ndarray) -> pin.Data:
        data = self.pin_model.createData()
        pin.forwardKinematics(self.pin_model, data, np.asarray(q, dtype=float))
        pin.updateFramePlacements(self.pin_model, data)
        return data

    def tip_pose(self, q: np.ndarray, face: int = 1) -> TipPose:
        """Pose of face ``face`` at configuration ``q`` [rad]."""
        frame = self._data(q).oMf[self.tip_frame_id]
        return TipPose(frame.translation.copy(), face_rotation(frame.rotation.copy(), face))

    def tip_jacobian(self, q: np.ndarray) -> np.ndarray:
        """(6, 7) tip Jacobian ``[v; w]`` in world axes (LOCAL_WORLD_ALIGNED)."""
        model = self.pin_model
        data = model.createData()
        return pin.computeFrameJacobian(
            model, data, np.asarray(q, dtype=float), self.tip_frame_id,
            pin.ReferenceFrame.LOCAL_WORLD_ALIGNED,
        ).copy()

    def task_jacobian(self, q: np.ndarray, face: int = 1) -> np.ndarray:
        """(5, 7) task Jacobian: world linear velocity + the two tip-frame angular
        components perpendicular to the face normal."""
        J = self.tip_jacobian(q)
        R = self.tip_pose(q, face).R_world_tip
        return np.vstack([J[:3], (R.T @ J[3:])[:2]])

    def joint_axes(self, q: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Joint axis points (7, 3) [m] and unit directions (7, 3) in the world."""
        data = self._data(q)
        points = np.array([data.oMi[i].translation for i in range(1, 8)])
        axes = np.array([data.oMi[i].rotation[:, 2] for i in range(1, 8)])
        return points, axes

    def natural_length(self, q: np.ndarray | None = None) -> float:
        """Angeles's natural length at ``q`` (default: the start pose) [m].

        The mean distance from the tip to the seven joint axes: dividing the
        translational rows of the Jacobian by it makes the rows commensurate
        (Stocco, Salcudean & Sassani, ICRA 1998).
        """
        q = self.q_start if q is None else q
        points, axes = self.joint_axes(q)
        p_tip = self.tip_pose(q).p_world_tip
        offset = p_tip - points
        radial = offset - np.sum(offset * axes, axis=1, keepdims=True) * axes
        return float(np.mean(np.linalg.norm(radial, axis=1)))

    @cached_property
    def length_scale(self) -> float:
        """Characteristic length used for conditioning and task weighting [m]."""
        return self.natural_length()

    def condition_number(self, q: np.ndarray, face: int = 1) -> float:
        """Condition number of the task Jacobian with its position rows divided
        by :attr:`length_scale`."""
        J = self.task_jacobian(q, face)
        J[:3] /= self.length_scale
        s = np.linalg.svd(J, compute_uv=False)
        return float(s[0] / s[-1]) if s[-1] > 0 else float("inf")
