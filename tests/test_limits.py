"""Franka's limits table and the finite-difference limit check."""

import numpy as np
import pytest

from paddlecatch.robot.limits import FRANKA_PANDA_LIMITS as LIM
from paddlecatch.robot.limits import READY_POSE, motion_limit_usage


def test_table_values_and_read_only():
    assert LIM.dq_max.tolist() == [2.175] * 4 + [2.61] * 3
    assert LIM.ddq_max[1] == 7.5 and LIM.dddq_max[1] == 3750.0
    assert LIM.q_min[3] == -3.0718 and LIM.q_max[5] == 3.7525
    with pytest.raises(ValueError):
        LIM.dq_max[0] = 10.0
    assert np.all(READY_POSE > LIM.q_min) and np.all(READY_POSE < LIM.q_max)


def test_finite_differences_of_a_known_motion():
    dt = 1e-3
    t = np.arange(0, 1.0, dt)
    q = np.tile(READY_POSE, (len(t), 1))
    q[:, 1] += 0.5 * t**3  # joint 2: velocity 1.5 t^2, acceleration 3 t, jerk 3
    usage = motion_limit_usage(q, dt)
    assert usage["velocity"].joint == "panda_joint2"
    assert usage["velocity"].peak == pytest.approx(1.5 * 0.999**2, rel=2e-3)
    assert usage["velocity"].ratio == pytest.approx(usage["velocity"].peak / 2.175)
    assert usage["acceleration"].peak == pytest.approx(3.0, rel=3e-3)
    assert usage["jerk"].peak == pytest.approx(3.0, rel=1e-6)
    assert usage["jerk"].ratio == pytest.approx(3.0 / 3750.0, rel=1e-6)
    # position: joint 4 of the ready pose sits 0.74 of the way from centre to bound
    pos = usage["position"]
    assert 0.0 < pos.ratio < 1.0


def test_position_outside_range_exceeds_one():
    q = np.tile(READY_POSE, (3, 1))
    q[1, 5] = 4.0  # beyond joint 6's 3.7525
    usage = motion_limit_usage(q, 1e-3)
    assert usage["position"].joint == "panda_joint6" and usage["position"].ratio > 1.0
    assert usage["position"].limit == 3.7525
