"""The built-in planner and catcher through the environment: the command line's episodes.

At ``action_repeat=1`` the :class:`PlannerPolicy` steps the world exactly as
``paddlecatch run`` does (every tick's joints, command and ball, bit for bit, the
``panda`` profile's replans included); with ``base_controller="planner"`` the
environment runs the catcher inside its 10-tick repeat, with the same result. Over
20 seeds of each throw family, the environment catches exactly the throws the
command line catches.
"""

from __future__ import annotations

import time

import numpy as np
import pytest

gym = pytest.importorskip("gymnasium")

import paddlecatch.envs  # noqa: F401  (registers the environment)
from paddlecatch.ball.scenarios import THROW_DISTRIBUTIONS, get_scenario
from paddlecatch.envs import PlannerPolicy
from paddlecatch.episode import run_episode
from paddlecatch.exceptions import ConfigError
from paddlecatch.outcome import summarize
from paddlecatch.simulation import system_for

SEEDS = range(20)


def _steps(env, policy, scenario):
    obs, _ = env.reset(options={"scenario": scenario})
    rows = []
    while True:
        obs, _, terminated, truncated, info = env.step(policy(obs))
        rows.append(obs)
        if terminated or truncated:
            return rows, info


@pytest.mark.parametrize("robot, name, seed, throws", [
    ("ideal", "side", None, "human"),
    ("ideal", "random", 3, "toss"),
    ("panda", "short-drop", None, "human"),  # two replans after bounces
])
def test_one_step_per_tick_reproduces_the_command_line_bit_for_bit(robot, name, seed, throws):
    scenario = get_scenario(name, seed, throws)
    record = run_episode(system_for(robot, {}), scenario)
    env = gym.make("paddlecatch/Catch-v0", robot=robot, action_repeat=1)
    rows, info = _steps(env, PlannerPolicy(env), scenario)
    n = len(rows)
    assert summarize(record)["outcome"] == info["outcome"] == "caught"
    # the env ends at the catch (the ball at rest, the arm slower than 1e-3 rad/s, for 0.5 s),
    # within the command line's recording (which goes on until 0.6 s after the arm stops)
    assert n <= len(record.t) - 1
    for key, field in (("q_rad", "q"), ("dq_rad_s", "dq"), ("p_ball_world", "ball_pos"),
                      ("v_ball_world", "ball_vel"), ("v_tip_world", "tip_vel"),
                      ("p_tip_world", "tip_pos")):
        assert np.array_equal(np.array([r[key] for r in rows]), getattr(record, field)[1:n + 1]), key
    assert info["contacts"] == summarize(record)["contacts"]


def test_the_catcher_inside_the_action_repeat_is_the_same_run():
    scenario = get_scenario("random", 1, "gentle")
    record = run_episode(system_for("panda", {}), scenario)
    env = gym.make("paddlecatch/Catch-v0", robot="panda", base_controller="planner")
    rows, info = _steps(env, PlannerPolicy(env), scenario)
    assert info["outcome"] == summarize(record)["outcome"] == "caught"
    q = np.array([r["q_rad"] for r in rows])
    k = np.array([round(r["t_s"][0] * 1e3) for r in rows])
    assert np.array_equal(q, record.q[k])


def test_the_policy_refuses_an_environment_it_cannot_run_in():
    with pytest.raises(ConfigError, match="action_repeat"):
        PlannerPolicy(gym.make("paddlecatch/Catch-v0"))
    with pytest.raises(ConfigError, match="control_mode"):
        PlannerPolicy(gym.make("paddlecatch/Catch-v0", action_repeat=1, control_mode="tip_twist"))


@pytest.mark.slow
def test_the_planner_through_the_env_catches_the_throws_paddlecatch_run_catches():
    """``paddlecatch run random --seed S --throws F`` (ideal robot) against the environment
    at its default 100 Hz with the catcher inside the repeat, 20 seeds per family."""
    start = time.perf_counter()
    system = system_for("ideal", {})
    env = gym.make("paddlecatch/Catch-v0", base_controller="planner")
    policy = PlannerPolicy(env)
    disagree, caught = [], {}
    for throws in THROW_DISTRIBUTIONS:
        for seed in SEEDS:
            cli = summarize(run_episode(system, get_scenario("random", seed, throws)))["outcome"]
            obs, info = env.reset(options={"throws": throws, "throw_seed": seed})
            while True:
                obs, _, terminated, truncated, info = env.step(policy(obs))
                if terminated or truncated:
                    break
            if (cli == "caught") != (info["outcome"] == "caught"):
                disagree.append((throws, seed, cli, info["outcome"], info["reason"]))
            caught[throws] = caught.get(throws, 0) + (cli == "caught")
    assert not disagree
    assert caught["gentle"] == caught["toss"] == len(SEEDS)  # the README's evaluation
    print(f"\n60 throws, CLI and env agree; caught {caught}; "
          f"{time.perf_counter() - start:.1f} s")
