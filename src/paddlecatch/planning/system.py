"""Everything a catch needs, built once: the robot, its batched kinematics and the configs."""

from __future__ import annotations

from dataclasses import dataclass, field
from functools import cached_property

import numpy as np

from paddlecatch.ball.params import PhysicsConfig
from paddlecatch.control import kernels as K
from paddlecatch.control.config import ControllerConfig
from paddlecatch.control.tracking import ArmKinematics, apply_face
from paddlecatch.planning.config import PlannerConfig
from paddlecatch.robot.collision import CollisionModel
from paddlecatch.robot.kinematics import BatchKinematics
from paddlecatch.robot.model import RobotModel
from paddlecatch.robot.profiles import RobotProfile, get_profile


@dataclass(frozen=True)
class CatchSystem:
    """The robot and all parameters of one catch (immutable).

    Attributes:
        robot: Panda + paddle model.
        physics: ball and contact parameters.
        controller: stage 1-3 controller configuration.
        planner: stage 0 configuration.
        profile: robot profile (``ideal`` or ``panda``).
    """

    robot: RobotModel = field(default_factory=RobotModel)
    physics: PhysicsConfig = field(default_factory=PhysicsConfig)
    controller: ControllerConfig = field(default_factory=ControllerConfig)
    planner: PlannerConfig = field(default_factory=PlannerConfig)
    profile: RobotProfile = field(default_factory=lambda: get_profile("ideal"))

    @cached_property
    def kinematics(self) -> BatchKinematics:
        return BatchKinematics.from_model(self.robot)

    @cached_property
    def collision(self) -> CollisionModel:
        """The robot's collision geometry: fitted capsules and the exact disc."""
        return CollisionModel.from_robot(self.robot)

    @cached_property
    def hulls(self):
        """The parts' exact geometry (:class:`paddlecatch.robot.hulls.RobotHulls`), which
        decides a contact that a capsule reports (built when first needed)."""
        from paddlecatch.robot.hulls import hulls_for

        return hulls_for(self.robot.paddle)

    @cached_property
    def length_scale(self) -> float:
        """Characteristic length L: Angeles's natural length at the start pose [m]."""
        return self.robot.length_scale

    @property
    def q_start(self) -> np.ndarray:
        return self.robot.q_start

    @property
    def standoff(self) -> float:
        """Ball centre to disc centre when the ball rests on the face centre [m]."""
        return self.physics.ball_radius + 0.5 * self.robot.paddle.thickness

    @cached_property
    def fk_work(self) -> tuple:
        """Scratch arrays of the compiled forward kinematics (one set per system; the
        single-configuration paths reuse it)."""
        return K.new_work()

    def arm_at(self, q: np.ndarray, face: float = 1.0) -> ArmKinematics:
        """Kinematics of one configuration ``q`` (7,) with face ``face`` (+1 / -1), as a
        batch of one, from the compiled kernel (the same values as :meth:`arm`; the
        per-tick and per-plan path)."""
        kin = self.kinematics
        p, R, J = np.empty(3), np.empty((3, 3)), np.empty((6, 7))
        K.fk_into(np.asarray(q, float), kin.R_parent_joint, kin.p_parent_joint, kin.R_link7_tip,
                  kin.p_link7_tip, float(face), self.fk_work, p, R, J)
        return ArmKinematics(p[None], R[None], J[None])

    def arm(self, q: np.ndarray, face: np.ndarray) -> ArmKinematics:
        """Batched kinematics of configurations ``q`` (B, 7) with faces (B,)."""
        p, R, J = self.kinematics.forward(q)
        return ArmKinematics(p, apply_face(R, face), J)
