"""Kinematics: batched numpy against Pinocchio, Jacobians against finite differences."""

import numpy as np
import pinocchio as pin
import pytest

from paddlecatch.robot.kinematics import BatchKinematics, condition_numbers, task_jacobian
from paddlecatch.robot.limits import FRANKA_PANDA_LIMITS as LIM
from paddlecatch.robot.model import RobotModel


@pytest.fixture(scope="module")
def robot():
    return RobotModel()


@pytest.fixture(scope="module")
def configs():
    rng = np.random.default_rng(42)
    return rng.uniform(LIM.q_min, LIM.q_max, size=(64, 7))


def test_batched_matches_pinocchio(robot, configs):
    kin = BatchKinematics.from_model(robot)
    p, R, J = kin.forward(configs)
    for i, q in enumerate(configs):
        pose = robot.tip_pose(q)
        assert np.allclose(p[i], pose.p_world_tip, atol=1e-9, rtol=0)
        assert np.allclose(R[i], pose.R_world_tip, atol=1e-9, rtol=0)
        assert np.allclose(J[i], robot.tip_jacobian(q), atol=1e-9, rtol=0)


def test_tip_jacobian_matches_finite_differences(robot, configs):
    h = 1e-6
    for q in configs[:16]:
        J = robot.tip_jacobian(q)
        pose = robot.tip_pose(q)
        J_fd = np.zeros((6, 7))
        for j in range(7):
            dq = np.zeros(7)
            dq[j] = h
            plus, minus = robot.tip_pose(q + dq), robot.tip_pose(q - dq)
            J_fd[:3, j] = (plus.p_world_tip - minus.p_world_tip) / (2 * h)
            # angular: log of the relative rotation, expressed in world axes
            w = pin.log3(minus.R_world_tip.T @ plus.R_world_tip) / (2 * h)
            J_fd[3:, j] = pose.R_world_tip @ w
        assert np.abs(J - J_fd).max() < 1e-5


def test_task_jacobian_predicts_normal_motion(robot, configs):
    """The 2 angular task rows give the normal's rate: dn/dt = w x n, with w
    perpendicular to n fully described by the tip-frame x, y components."""
    h = 1e-6
    rng = np.random.default_rng(1)
    for q in configs[:16]:
        for face in (1, -1):
            J5 = robot.task_jacobian(q, face)
            qdot = rng.normal(size=7)
            n0 = robot.tip_pose(q, face).n_world
            n1 = robot.tip_pose(q + h * qdot, face).n_world
            R = robot.tip_pose(q, face).R_world_tip
            w_xy = J5[3:] @ qdot
            n_dot = R @ np.cross(np.array([w_xy[0], w_xy[1], 0.0]), [0.0, 0.0, 1.0])
            assert np.allclose((n1 - n0) / h, n_dot, atol=1e-5)
            assert np.allclose(J5[:3], robot.tip_jacobian(q)[:3])


def test_batched_task_jacobian_and_condition(robot, configs):
    kin = BatchKinematics.from_model(robot)
    _, R, J = kin.forward(configs[:8])
    J5 = task_jacobian(J, R)
    kappa = condition_numbers(J5, robot.length_scale)
    for i, q in enumerate(configs[:8]):
        assert np.allclose(J5[i], robot.task_jacobian(q), atol=1e-12)
        assert kappa[i] == pytest.approx(robot.condition_number(q), rel=1e-9)


def test_start_pose_faces_horizontal_and_is_well_conditioned(robot):
    pose = robot.tip_pose(robot.q_start)
    assert abs(pose.n_world[2]) < 1e-9  # face normal horizontal at the ready pose
    assert robot.condition_number(robot.q_start) < 10.0
    assert 0.1 < robot.length_scale < 0.6


def test_natural_length_is_mean_axis_distance(robot):
    points, axes = robot.joint_axes(robot.q_start)
    tip = robot.tip_pose(robot.q_start).p_world_tip
    d = [np.linalg.norm(np.cross(tip - p, a)) for p, a in zip(points, axes)]
    assert robot.natural_length() == pytest.approx(np.mean(d), rel=1e-12)


def test_condition_numbers_of_near_singular_and_singular_jacobians():
    """Well conditioned, badly conditioned (kappa 1e7, where the Gram eigenvalues
    lose digits) and rank-deficient task Jacobians against numpy's SVD."""
    rng = np.random.default_rng(3)
    U, _ = np.linalg.qr(rng.normal(size=(5, 5)))
    V, _ = np.linalg.qr(rng.normal(size=(7, 7)))
    rows = []
    for smallest in (0.3, 1e-7, 0.0):
        S = np.zeros((5, 7))
        S[np.arange(5), np.arange(5)] = [1.0, 0.8, 0.6, 0.5, smallest]
        rows.append(U @ S @ V.T)
    J = np.stack(rows)
    kappa = condition_numbers(J, 1.0)
    assert kappa[0] == pytest.approx(np.linalg.cond(J[0]), rel=1e-9)
    assert kappa[1] == pytest.approx(1e7, rel=1e-6)
    assert kappa[2] > 1e12  # singular: infinite, or what rounding leaves of it
