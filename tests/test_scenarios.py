"""Scenarios: named initial states and the random throw generator."""

import numpy as np
import pytest

from paddlecatch.ball.scenarios import (
    NAMED_SCENARIOS,
    START_TIP_WORLD,
    THROW_DISTRIBUTIONS,
    ThrowDistribution,
    TossThrows,
    get_scenario,
)
from paddlecatch.exceptions import ConfigError
from paddlecatch.planning.config import PlannerConfig

G = 9.81  # [m/s^2]
REACH = PlannerConfig().workspace_radius  # the workspace hemisphere's radius [m]
BALL_RADIUS = 0.0335  # [m]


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


def _toss_apex(sc):
    """Release point, apex [m], horizontal speed at the apex [m/s] and time to it
    [s], in closed form from the scenario's p, v: t_apex = v_z / g."""
    p0, v0 = np.array(sc.p_world), np.array(sc.v_world)
    t_apex = v0[2] / G
    apex = p0 + v0 * t_apex + 0.5 * np.array([0.0, 0.0, -G]) * t_apex**2
    return p0, v0, apex, float(np.hypot(v0[0], v0[1])), t_apex


def test_tosses_leave_a_hand_outside_the_reach_and_peak_slowly_inside_it():
    dist = TossThrows()
    lo, hi = dist.apex_speed_range
    azimuths, speeds = [], []
    for seed in range(3000):
        sc = dist.sample(seed)
        p0, v0, apex, speed, t_apex = _toss_apex(sc)
        assert sc.name == "random" and sc.seed == seed and sc.q_start is None
        assert sc.description == f"random underhand toss, seed {seed}"
        # the hand: outside the reach, in front of or beside the robot, above the ground
        assert np.linalg.norm(p0) > REACH and 0.9 - 1e-12 <= np.hypot(p0[0], p0[1]) <= 1.4 + 1e-12
        assert p0[2] >= 0.1 - 1e-12 > BALL_RADIUS
        az = np.arctan2(p0[1], p0[0])
        assert abs(az) <= np.deg2rad(100.0) + 1e-12
        # the apex: after release, inside the hemisphere, toward the robot, slow across
        assert t_apex > 0.0
        assert np.linalg.norm(apex) <= 0.8 + 1e-9 < REACH and apex[2] >= 0.3 - 1e-9
        d_az = np.angle(np.exp(1j * (np.arctan2(apex[1], apex[0]) - az)))
        assert abs(d_az) <= np.deg2rad(30.0) + 1e-9
        assert lo - 1e-9 <= speed <= hi + 1e-9
        # the path up to the apex rises, so it stays above the ground
        t = np.linspace(0.0, t_apex, 50)
        z = p0[2] + v0[2] * t - 0.5 * G * t**2
        assert np.all(np.diff(z) > 0.0) and z.min() >= p0[2] - 1e-12
        azimuths.append(az)
        speeds.append(speed)
    # the draws cover the person's positions on both sides and the feasible speeds
    assert min(azimuths) < -np.deg2rad(80.0) and max(azimuths) > np.deg2rad(80.0)
    assert min(speeds) < 1.0 and max(speeds) > 1.45


def test_toss_apex_in_closed_form_matches_the_highest_sampled_point():
    for seed in range(20):
        sc = TossThrows().sample(seed)
        p0, v0, apex, _, t_apex = _toss_apex(sc)
        t = np.arange(0.0, 2.0 * t_apex, 1e-5)[:, None]
        path = p0 + v0 * t + 0.5 * np.array([0.0, 0.0, -G]) * t**2
        assert np.allclose(path[np.argmax(path[:, 2])], apex, atol=1e-4)


def test_same_toss_seed_same_throw_and_seeds_differ():
    a, b, c = (get_scenario("random", s, "toss") for s in (5, 5, 6))
    assert a == b and a != c
    assert a != get_scenario("random", 5, "human")


@pytest.mark.parametrize("seed", [-1, 1.5, "3", None, True])
def test_toss_rejects_bad_seeds(seed):
    with pytest.raises(ConfigError, match="seed"):
        TossThrows().sample(seed)


def test_a_standing_release_admits_no_toss_in_the_speed_range():
    # why the hand height range is widened below a standing person's 0.5-1.1 m
    with pytest.raises(ConfigError, match="admit no throw"):
        TossThrows(hand_height_range=(0.5, 1.1), max_batches=8).sample(0)


@pytest.mark.parametrize("field, value", [("hand_height_range", (0.4, 0.1)),
                                          ("apex_speed_range", (1.5, 0.4)),
                                          ("apex_min_height", 0.9)])
def test_toss_rejects_bad_ranges(field, value):
    with pytest.raises(ConfigError, match=field):
        TossThrows(**{field: value})


def test_toss_hand_is_outside_and_apex_inside_the_planners_workspace():
    dist = TossThrows()
    assert dist.apex_radius < REACH < dist.hand_distance_range[0]


def test_unknown_distribution_lists_the_valid_ones():
    assert list(THROW_DISTRIBUTIONS) == ["human", "gentle", "toss"]
    with pytest.raises(ConfigError, match="human, gentle, toss"):
        get_scenario("random", 0, "bogus")


def test_gentle_lobs_start_clear_of_the_robot():
    """The thrower's hand never holds the ball inside the arm (paddle-up pose)."""
    from paddlecatch.ball.scenarios import PADDLE_UP_POSE, GentleThrows
    from paddlecatch.robot.clearance import ball_gap

    dist = GentleThrows()
    for seed in range(300):
        sc = dist.sample(seed)
        assert ball_gap(sc.p_world, PADDLE_UP_POSE, 0.0335)[0] >= dist.hand_clearance, seed
