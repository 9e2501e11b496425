"""The joint-limit filter keeps every finite-difference ratio <= 1 and stops cleanly."""

import numpy as np
import pytest

from paddlecatch.control.limiter import JointLimiter
from paddlecatch.robot.limits import FRANKA_PANDA_LIMITS as LIM
from paddlecatch.robot.limits import READY_POSE, motion_limit_usage

DT = 1e-3


def drive(commands):
    limiter = JointLimiter(LIM, DT)
    q = READY_POSE.copy()
    qs = [q.copy()]
    for dq_des in commands:
        q = q + DT * limiter(dq_des, q)
        qs.append(q.copy())
    return np.array(qs), limiter


@pytest.mark.parametrize("kind", ["noise", "sine", "bang"])
def test_any_command_stays_within_limits_and_ends_at_rest(kind):
    rng = np.random.default_rng(1)
    k = np.arange(3000)[:, None]
    commands = {
        "noise": rng.normal(scale=5.0, size=(3000, 7)),
        "sine": 3.0 * np.sin(k * DT * np.arange(1, 8)),
        "bang": np.where((k // 300) % 2 == 0, 10.0, -10.0) * np.ones((1, 7)),  # into the bounds
    }[kind]
    commands[2500:] = 0.0
    qs, limiter = drive(commands)
    usage = motion_limit_usage(qs, DT)
    for name, u in usage.items():
        assert u.ratio <= 1.0, (name, u)
    assert usage["velocity"].ratio > 0.5  # the commands did push against the limits
    assert limiter.at_rest
    assert np.allclose(qs[-1], qs[-2], atol=0.0)


def test_feasible_command_passes_unchanged():
    commands = np.tile(0.01 * np.sin(np.arange(2000) * DT)[:, None], (1, 7))
    commands[0] = 0.0
    limiter = JointLimiter(LIM, DT)
    q = READY_POSE.copy()
    out = [limiter(c, q) for c in commands[:200]]
    assert np.allclose(out[-1], commands[199], atol=1e-9)


def test_at_rest_only_when_command_and_acceleration_are_zero():
    limiter = JointLimiter(LIM, DT)
    q = np.zeros(7)
    assert limiter.at_rest
    limiter(np.full(7, 0.5), q)
    assert not limiter.at_rest
    for _ in range(2000):  # ask for rest until it gets there
        limiter(np.zeros(7), q)
    assert limiter.at_rest and not limiter.v.any() and not limiter.a.any()
