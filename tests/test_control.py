"""The 5-DOF task solver: exactness, null space, closed-loop convergence."""

import dataclasses

import numpy as np
import pytest

from paddlecatch.control.references import TipReference
from paddlecatch.control.solve import SolverGains, solve_weighted, task_jacobian
from paddlecatch.control.tracking import track_step
from paddlecatch.exceptions import ConfigError


def arm_at(system, q, face=1.0):
    return system.arm(np.atleast_2d(q), np.array([face]))


def test_at_rest_on_target_gives_zero_velocity(system):
    q = system.q_start[None]
    arm = arm_at(system, q)
    ref = TipReference(arm.p_world_tip, np.zeros((1, 3)), arm.R_world_face[:, :, 2], np.zeros((1, 3)))
    res = track_step(arm, q, ref, system.q_start, system.length_scale, system.controller.gains)
    assert np.abs(res.dq).max() < 1e-12


def test_commanded_task_velocity_is_realised_and_null_space_is_invisible(system):
    rng = np.random.default_rng(0)
    gains = SolverGains(damping=1e-6, k_null=5.0)
    for _ in range(10):
        q = system.q_start + rng.normal(scale=0.3, size=7)
        arm = arm_at(system, q)
        J5 = task_jacobian(arm.J_world_tip, arm.R_world_face)
        x_dot = rng.normal(size=(1, 5))
        dq = solve_weighted(J5, x_dot, q[None], system.q_start, system.length_scale, gains)
        assert np.allclose(J5[0] @ dq[0], x_dot[0], atol=1e-6)
        # the null-space pull changes dq but not the task velocity
        dq0 = solve_weighted(J5, x_dot, q[None], system.q_start, system.length_scale,
                             SolverGains(damping=1e-6, k_null=0.0))
        assert not np.allclose(dq, dq0)
        assert np.allclose(J5[0] @ (dq - dq0)[0], 0.0, atol=1e-6)


@pytest.mark.parametrize("face", [1.0, -1.0])
def test_closed_loop_converges_to_a_static_target(system, face):
    q = system.q_start.copy()[None]
    arm = arm_at(system, q, face)
    target_p = arm.p_world_tip + [[0.05, -0.04, 0.06]]
    n = np.array([[0.0, 0.3, 1.0]]) / np.linalg.norm([0.0, 0.3, 1.0])
    ref = TipReference(target_p, np.zeros((1, 3)), n, np.zeros((1, 3)))
    errors = []
    for _ in range(200):
        arm = arm_at(system, q, face)
        res = track_step(arm, q, ref, system.q_start, system.length_scale, system.controller.gains)
        errors.append(np.linalg.norm(res.e_p) + np.linalg.norm(res.e_n))
        q = q + 1e-3 * res.dq
    assert errors[-1] < 1e-5  # damping and the null-space pull leave a micrometre
    assert all(b <= a + 1e-12 for a, b in zip(errors, errors[1:]))  # monotone decrease


def test_bad_gains_are_rejected():
    with pytest.raises(ConfigError, match="k_position"):
        SolverGains(k_position=-1.0)


def test_a_joint_near_its_bound_gives_way_to_the_others():
    from paddlecatch.control.solve import MIN_LIMIT_WEIGHT, limit_weights
    from paddlecatch.planning.system import CatchSystem
    from paddlecatch.robot.limits import FRANKA_PANDA_LIMITS as LIM

    system = CatchSystem()
    q = system.q_start.copy()
    q[3] = LIM.q_max[3] - 0.05  # joint 4 0.05 rad from its upper bound
    w = limit_weights(q[None], LIM.q_min, LIM.q_max, 0.3)[0]
    assert w[3] == pytest.approx((0.05 / 0.3) ** 2 * (3 - 2 * 0.05 / 0.3), abs=1e-12)
    assert np.all(w[[0, 1, 2, 4, 5, 6]] == 1.0)
    at_bound = q.copy()
    at_bound[3] = LIM.q_max[3]
    assert limit_weights(at_bound[None], LIM.q_min, LIM.q_max, 0.3)[0, 3] == MIN_LIMIT_WEIGHT
    # a task that the joint near its bound would carry a good share of (no null-space
    # pull): with the weighting the others carry it, and it is still met
    gains = dataclasses.replace(system.controller.gains, k_null=0.0)
    q_range = np.stack([LIM.q_min, LIM.q_max])
    scale = np.array([1 / system.length_scale] * 3 + [1.0, 1.0])
    for j in range(7):
        q = system.q_start.copy()
        q[j] = LIM.q_max[j] - 0.05
        arm = system.arm(q[None], np.ones(1))
        J5 = task_jacobian(arm.J_world_tip, arm.R_world_face)
        x_dot = (J5[0] @ np.eye(7)[j])[None]  # what joint j alone would do at 1 rad/s
        free = solve_weighted(J5, x_dot, q[None], system.q_start, system.length_scale, gains)[0]
        kept = solve_weighted(J5, x_dot, q[None], system.q_start, system.length_scale, gains,
                              q_range)[0]
        assert abs(kept[j]) < 0.1 * abs(free[j]), j
        residual = np.linalg.norm(scale * (J5[0] @ kept - x_dot[0]))
        assert residual < 0.01 * np.linalg.norm(scale * x_dot[0]), j
