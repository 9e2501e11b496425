"""Scenarios: named initial states and the random throw generator."""

import numpy as np
import pytest

from paddlecatch.ball.scenarios import (
    NAMED_SCENARIOS,
    START_TIP_WORLD,
    ThrowDistribution,
    get_scenario,
)
from paddlecatch.exceptions import ConfigError


def test_start_tip_constant_matches_the_model(system):
    tip = system.robot.tip_pose(system.q_start).p_world_tip
    assert np.allclose(tip, START_TIP_WORLD, atol=1e-5)


def test_drop_down_is_one_metre_above_and_twenty_cm_in_front():
    sc = NAMED_SCENARIOS["drop-down"]
    assert np.allclose(np.subtract(sc.p_world, START_TIP_WORLD), [0.2, 0.0, 1.0])
    assert sc.v_world == (0.0, 0.0, 0.0)


def test_random_throws_always_cross_the_workspace_above_the_ground():
    dist = ThrowDistribution()
    dt, g = 1e-3, 9.81
    t = np.arange(0, 3.0, dt)[:, None]
    for seed in range(3000):
        sc = dist.sample(seed)
        p0, v0 = np.array(sc.p_world), np.array(sc.v_world)
        d = np.hypot(p0[0], p0[1])
        assert 1.5 <= d <= 4.0 and 0.5 <= p0[2] <= 2.0
        path = p0 + v0 * t + 0.5 * np.array([0, 0, -g]) * t**2
        landed = np.flatnonzero(path[:, 2] <= 0.0335)
        path = path[: landed[0]] if len(landed) else path
        inside = (np.linalg.norm(path, axis=1) <= 0.855) & (path[:, 2] >= 0.25)
        assert inside.sum() >= 20, f"seed {seed} does not cross the workspace"


def test_same_seed_same_throw_and_seeds_differ():
    a, b, c = get_scenario("random", 5), get_scenario("random", 5), get_scenario("random", 6)
    assert a == b and a != c


def test_unknown_scenario_lists_the_valid_names():
    with pytest.raises(ConfigError, match="drop-down, side, other-side, gentle-toss, short-drop, hand-off, random"):
        get_scenario("nope")
