"""The Gymnasium environment paddlecatch/Catch-v0: API, spaces, actions, outcomes, rendering."""

from __future__ import annotations

import warnings

import numpy as np
import pytest

gym = pytest.importorskip("gymnasium")

import paddlecatch.envs  # noqa: F401  (registers the environment)
from paddlecatch.ball.scenarios import get_scenario
from paddlecatch.envs import CatchEnv, CatchEnvConfig, PlannerPolicy, RewardConfig
from paddlecatch.exceptions import ConfigError, ScenarioError
from paddlecatch.robot.limits import motion_limit_usage

ENDINGS = {"caught", "dropped", "blocked", "missed", "collided"}
NORMALIZE_WARNING = "symmetric and normalized"  # our actions are in SI units, by design


def _rendering_works() -> bool:
    from paddlecatch.viz.video import RenderingUnavailable

    env = CatchEnv(render_mode="rgb_array")
    env.reset(seed=0)
    try:
        env.render()
        return True
    except RenderingUnavailable:
        return False
    finally:
        env.close()


def _run(env, policy, **reset):
    obs, info = env.reset(**reset)
    steps = [(obs, None, info)]
    while True:
        obs, reward, terminated, truncated, info = env.step(policy(obs))
        steps.append((obs, reward, info))
        if terminated or truncated:
            return steps, terminated, truncated


def test_check_env_passes():
    from gymnasium.utils.env_checker import check_env

    env = gym.make("paddlecatch/Catch-v0")
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        check_env(env.unwrapped, skip_render_check=not _rendering_works())
    others = [str(w.message) for w in caught if NORMALIZE_WARNING not in str(w.message)]
    assert not others, others
    assert gym.spec("paddlecatch/Catch-v0").entry_point == "paddlecatch.envs.catch_env:CatchEnv"


def test_a_random_policy_runs_20_episodes():
    env = gym.make("paddlecatch/Catch-v0")
    env.action_space.seed(0)
    outcomes = []
    for episode in range(20):
        steps, terminated, truncated = _run(env, lambda obs: env.action_space.sample(),
                                            seed=episode)
        for obs, _, _ in steps:
            assert env.observation_space.contains(obs)
        info = steps[-1][2]
        assert (info["outcome"] in ENDINGS) == terminated
        assert (info["outcome"] == "timeout") == truncated
        assert all(np.isfinite(r) for _, r, _ in steps[1:])
        outcomes.append(info["outcome"])
    assert len(set(outcomes)) >= 2  # the arm flails: balls are blocked, missed, dropped


def test_reset_draws_the_throw_the_command_line_runs():
    env = CatchEnv()
    obs, info = env.reset(options={"throws": "toss", "throw_seed": 7})
    expected = get_scenario("random", 7, "toss")
    assert env.scenario == expected and info["throws"] == "toss" and info["throw_seed"] == 7
    assert np.array_equal(obs["p_ball_world"], expected.p_world)
    assert np.array_equal(obs["v_ball_world"], expected.v_world)
    obs, info = env.reset(options={"scenario": "short-drop"})
    assert info["scenario"] == "short-drop" and info["throws"] is None
    assert np.allclose(obs["p_tip_world"], (0.45, 0.0, 0.45), atol=1e-3)  # paddle-up
    seen = {env.reset(seed=s)[1]["throws"] for s in range(12)}
    assert seen == {"human", "gentle", "toss"}
    gentle_only = CatchEnv(throws="gentle")
    assert gentle_only.config.throws == ("gentle",)
    assert {gentle_only.reset(seed=s)[1]["throws"] for s in range(4)} == {"gentle"}
    a, _ = env.reset(seed=5)
    b, _ = env.reset(seed=5)
    for key in a:
        assert np.array_equal(a[key], b[key])


@pytest.mark.parametrize("options, field", [
    ({"wind": 1}, "options.wind"),
    ({"throws": "fast"}, "options.throws"),
    ({"scenario": "nowhere"}, "options.scenario"),
    ({"scenario": 3}, "options.scenario"),
])
def test_bad_reset_options_name_the_field(options, field):
    with pytest.raises(ConfigError) as info:
        CatchEnv().reset(options=options)
    assert info.value.field == field


@pytest.mark.parametrize("fields, field", [
    ({"control_mode": "torque"}, "control_mode"),
    ({"action_repeat": 0}, "action_repeat"),
    ({"action_repeat": 2.5}, "action_repeat"),
    ({"throws": ("human", "fast")}, "throws"),
    ({"robot": "kuka"}, "robot"),
    ({"sensing": "camera"}, "sensing"),
    ({"base_controller": "mpc"}, "base_controller"),
    ({"base_controller": "planner", "control_mode": "tip_twist"}, "base_controller"),
    ({"max_time_s": 0.0}, "max_time_s"),
    ({"render_size": (8, 8)}, "render_size"),
    ({"reward": "dense"}, "reward"),
    ({"speed": 3}, "speed"),
])
def test_bad_configuration_names_the_field(fields, field):
    with pytest.raises(ConfigError) as info:
        gym.make("paddlecatch/Catch-v0", **fields)
    assert info.value.field == field
    with pytest.raises(ConfigError, match="reward.success_bonus"):
        RewardConfig(success_bonus=-1.0)


def test_steps_need_a_reset_and_a_valid_action():
    env = CatchEnv(action_repeat=1)
    with pytest.raises(gym.error.ResetNeeded):
        env.step(np.zeros(7))
    env.reset(options={"scenario": "drop-down"})
    with pytest.raises(ConfigError, match="action"):
        env.step(np.zeros(6))
    with pytest.raises(ConfigError, match="action"):
        env.step(np.full(7, np.nan))
    with pytest.raises(ConfigError, match="render_mode"):
        CatchEnv(render_mode="human")


def test_a_still_arm_misses_the_drop_down_ball_and_the_episode_ends_on_the_ground():
    env = CatchEnv()
    steps, terminated, truncated = _run(env, lambda obs: np.zeros(7),
                                        options={"scenario": "drop-down"})
    info = steps[-1][2]
    assert terminated and not truncated and info["outcome"] == "missed"
    assert "ground" in info["reason"] and info["contacts"] == 0
    q = np.array([obs["q_rad"] for obs, _, _ in steps])
    assert np.array_equal(q, np.broadcast_to(q[0], q.shape))
    assert all(r < 0.0 for _, r, _ in steps[1:])  # the shaped reward: distance and speed
    assert info["t_s"] == pytest.approx(np.sqrt(2 * (1.33 - 0.0335) / 9.81), abs=0.02)


def test_the_planner_base_controller_catches_and_earns_the_bonus():
    env = gym.make("paddlecatch/Catch-v0", base_controller="planner")
    policy = PlannerPolicy(env)
    steps, terminated, _ = _run(env, policy, options={"scenario": "drop-down"})
    _, reward, info = steps[-1]
    assert terminated and info["outcome"] == "caught" and info["is_success"]
    assert info["contacts"] == 1 and info["bounces"] == 0
    assert info["contact_mismatch_m_s"] < 0.05 and info["contact_offset_m"] < 0.01
    assert reward > RewardConfig().success_bonus - 1.0
    assert len(steps) - 1 == int(np.ceil(info["t_s"] / 0.01 - 1e-9))


def test_a_still_paddle_up_lets_a_short_drop_bounce_but_a_creeping_ball_is_no_catch():
    """The paddle-up face, held still, is tilted by 0.02 deg: the ball bounces, settles and
    creeps (as ``paddlecatch.simulate`` judges it too), so the time runs out."""
    env = CatchEnv(max_time_s=3.0)
    steps, terminated, truncated = _run(env, lambda obs: np.zeros(7),
                                        options={"scenario": "short-drop"})
    info = steps[-1][2]
    assert info["bounces"] >= 2 and info["contacts"] >= 2
    assert truncated and not terminated and info["outcome"] == "timeout"
    assert "on the paddle" in info["reason"] and info["t_s"] == pytest.approx(3.0, abs=1e-9)


def test_the_panda_profile_keeps_random_commands_within_frankas_limits():
    env = CatchEnv(robot="panda", action_repeat=1, max_time_s=0.6)
    env.action_space.seed(3)
    steps, _, _ = _run(env, lambda obs: env.action_space.sample(),
                       options={"scenario": "side"})
    q = np.array([obs["q_rad"] for obs, _, _ in steps])
    for kind, usage in motion_limit_usage(q, 1e-3, env.system.profile.limits).items():
        assert usage.ratio <= 1.0, (kind, usage)


def test_a_tip_twist_moves_the_disc_centre_at_that_velocity():
    env = CatchEnv(control_mode="tip_twist", action_repeat=10)
    obs, _ = env.reset(options={"scenario": "drop-down"})
    assert env.action_space.shape == (6,)
    p0 = obs["p_tip_world"]
    still, *_ = env.step(np.zeros(6))
    assert np.allclose(still["p_tip_world"], p0, atol=1e-9)  # the start pose: no pull
    twist = np.array([0.0, 0.1, 0.2, 0.0, 0.0, 0.0])
    for _ in range(10):
        obs, *_ = env.step(twist)
    assert np.allclose(obs["p_tip_world"] - p0, 0.1 * twist[:3], atol=2e-4)
    # no angular velocity: the face normal holds (the rotation about it is free)
    assert np.allclose(obs["R_world_tip"][:, 2], still["R_world_tip"][:, 2], atol=1e-4)


def test_the_reward_is_shaped_by_distance_and_speed():
    cfg = CatchEnvConfig(reward=RewardConfig(distance_weight=2.0, speed_weight=0.0))
    env = CatchEnv(cfg)
    obs, _ = env.reset(options={"scenario": "drop-down"})
    obs, reward, *_ = env.step(np.zeros(7))
    d = np.linalg.norm(obs["p_ball_world"] - obs["p_tip_world"]) - env.system.standoff
    assert reward == pytest.approx(-2.0 * d * 0.01, rel=1e-12)


def test_a_ball_inside_the_robot_is_refused():
    from paddlecatch.ball.scenarios import Scenario

    inside = Scenario("inside", "in the base", (0.0, 0.0, 0.1), (0.0, 0.0, 0.0))
    with pytest.raises(ScenarioError):
        CatchEnv().reset(options={"scenario": inside})


def test_render_returns_a_picture_of_the_scene():
    from paddlecatch.viz.video import RenderingUnavailable

    env = gym.make("paddlecatch/Catch-v0", render_mode="rgb_array", render_size=(320, 240))
    env.reset(options={"scenario": "drop-down"})
    try:
        frame = env.render()
    except RenderingUnavailable as exc:
        pytest.skip(f"no offscreen OpenGL: {exc}")
    for _ in range(20):
        env.step(np.zeros(7))
    later = env.render()
    env.close()
    assert frame.shape == (240, 320, 3) and frame.dtype == np.uint8
    assert frame.std() > 10.0 and len(np.unique(frame.reshape(-1, 3), axis=0)) > 50
    assert np.abs(later.astype(int) - frame).sum() > 0  # the ball fell
