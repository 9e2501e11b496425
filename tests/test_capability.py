"""What Franka's acceleration limits allow at the tip (a linear program)."""

import numpy as np
import pytest

from paddlecatch.ball.scenarios import PADDLE_UP_POSE
from paddlecatch.robot.capability import max_tip_acceleration
from paddlecatch.robot.limits import FRANKA_PANDA_LIMITS


def _random_feasible(kin, q, rng, share):
    """The best tip acceleration along each direction over many random joint
    accelerations within the bounds (a lower bound of the program's optimum)."""
    bound = share * FRANKA_PANDA_LIMITS.ddq_max
    ddq = rng.uniform(-1.0, 1.0, (20000, 7)) * bound
    ddq[:7] = np.diag(bound)  # and the vertices along each joint
    _, _, J = kin.forward(q[None])
    return ddq @ J[0, :3].T


def test_optimum_bounds_every_feasible_acceleration_and_is_attained(panda_system):
    kin = panda_system.kinematics
    q = np.array(PADDLE_UP_POSE)
    rng = np.random.default_rng(0)
    a = _random_feasible(kin, q, rng, 1.0)
    for u in ([0, 0, -1], [1, 0, 0], [0, 1, 1]):
        u = np.asarray(u, float) / np.linalg.norm(u)
        best = max_tip_acceleration(kin, q, u, hold_normal=False)
        # no sample beats the optimum; the optimum is a box vertex: sum |u J_i| ddq_max_i
        assert np.max(a @ u) <= best + 1e-9
        _, _, J = kin.forward(q[None])
        assert best == pytest.approx(np.sum(np.abs(u @ J[0, :3]) * FRANKA_PANDA_LIMITS.ddq_max))
        # holding the normal can only cost, and the share scales it
        held = max_tip_acceleration(kin, q, u)
        assert held <= best + 1e-9
        assert max_tip_acceleration(kin, q, u, share=0.9) == pytest.approx(0.9 * held, rel=1e-6)


def test_a_level_paddle_up_face_cannot_drop_faster_than_gravity_at_the_planners_margin(
        panda_system):
    """At the paddle-up pose the face, held level, cannot accelerate downward at g
    within 90 % of Franka's acceleration limits: a ball dropped onto it must bounce
    (tests/test_ball_physics.py: the contact speed is sqrt(2 (g - a) h))."""
    kin = panda_system.kinematics
    q = np.array(PADDLE_UP_POSE)
    a = max_tip_acceleration(kin, q, [0.0, 0.0, -1.0], share=panda_system.planner.limit_margin)
    assert a < panda_system.physics.gravity
