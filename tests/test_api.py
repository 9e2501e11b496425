"""The public API: simulate -> Episode, overrides, errors, evaluate, a light import."""

from __future__ import annotations

import subprocess
import sys

import numpy as np
import pytest

import paddlecatch
from paddlecatch.ball.scenarios import get_scenario
from paddlecatch.episode import Episode as EpisodeRecord
from paddlecatch.episode import run_episode
from paddlecatch.exceptions import ConfigError, PaddlecatchError, ScenarioError
from paddlecatch.simulation import system_for


@pytest.fixture(scope="module")
def gentle():
    return paddlecatch.simulate("random", seed=3, throws="gentle")


def test_simulate_wraps_run_episode_bit_for_bit(gentle):
    record = run_episode(system_for("ideal", {}), get_scenario("random", 3, "gentle"))
    for name in EpisodeRecord.ARRAYS:
        assert np.array_equal(getattr(gentle.record, name), getattr(record, name),
                              equal_nan=True), name
    assert gentle.outcome == "caught" and gentle.reason == ""
    assert gentle.robot == "ideal" and gentle.scenario.seed == 3


def test_episode_arrays_have_units_in_their_names_and_are_read_only(gentle):
    n = len(gentle)
    assert gentle.t_s.shape == (n,) and gentle.q_rad.shape == (n, 7)
    assert gentle.dq_rad_s.shape == (n, 7) and gentle.R_world_face.shape == (n, 3, 3)
    for arr in (gentle.p_ball_world, gentle.v_ball_world, gentle.p_tip_world, gentle.v_tip_world):
        assert arr.shape == (n, 3)
        with pytest.raises(ValueError):
            arr[0, 0] = 1.0
    assert gentle.t_s[1] - gentle.t_s[0] == pytest.approx(1e-3, abs=1e-12)
    assert gentle.duration_s == pytest.approx(gentle.t_s[-1], abs=0.0)
    assert "caught" in repr(gentle)


def test_summary_is_a_fresh_copy(gentle):
    s = gentle.summary()
    s["outcome"] = "changed"
    assert gentle.summary()["outcome"] == "caught"
    assert gentle.summary()["contacts"] == 1


def test_save_writes_the_episode_files(gentle, tmp_path):
    from paddlecatch.recording import load_episode

    paths = gentle.save(tmp_path / "run")
    assert sorted(p.name for p in paths) == ["episode.csv", "episode.npz", "summary.json"]
    data, summary = load_episode(tmp_path / "run")
    assert summary["outcome"] == "caught"
    assert np.array_equal(data["q"], gentle.q_rad)


def test_overrides_reach_the_system():
    ep = paddlecatch.simulate("drop-down", stickiness=0.2, paddle_restitution=0.5, slowdown=0.3,
                              duration_s=0.05)
    system = ep.record.system
    assert system.physics.stickiness == 0.2
    assert system.robot.paddle.restitution == 0.5
    assert system.controller.slowdown == 0.3
    assert len(ep) == 51  # 50 ms at 1 ms, and the start


def test_a_scenario_file_applies_its_tables_and_the_keywords_win(tmp_path):
    path = tmp_path / "throw.toml"
    path.write_text('name = "mine"\n[ball]\np_world = [0.5, 0.0, 1.2]\nv_world = [0, 0, 0]\n'
                    '[physics]\nstickiness = 0.15\nball_mass = 0.058\n')
    ep = paddlecatch.simulate(path, ball_mass=0.06, duration_s=0.01)
    assert ep.scenario.name == "mine"
    assert ep.record.system.physics.stickiness == 0.15
    assert ep.record.system.physics.ball_mass == 0.06


@pytest.mark.parametrize("kwargs, field", [
    ({"scenario": "nowhere"}, "scenario"),
    ({"scenario": "side", "seed": 3}, "seed"),
    ({"scenario": "side", "throws": "toss"}, "throws"),
    ({"scenario": "random", "throws": "fast"}, "throws"),
    ({"robot": "kuka"}, "robot"),
    ({"sensing": "radar"}, "sensing"),
    ({"duration_s": -1.0}, "duration_s"),
    ({"duration_s": 100.0}, "duration_s"),
    ({"wind": 3.0}, "wind"),
    ({"stickiness": "sticky"}, "stickiness"),
    ({"drag": 1}, "drag"),
    ({"stickiness": 9.0}, "physics.stickiness"),
    ({"paddle_radius": 1.0}, "paddle.radius"),
    ({"after": "juggle"}, "controller.after"),
])
def test_bad_input_is_a_config_error_naming_the_field(kwargs, field):
    kwargs = {"scenario": "drop-down", **kwargs}
    with pytest.raises(ConfigError) as info:
        paddlecatch.simulate(kwargs.pop("scenario"), **kwargs)
    assert info.value.field == field
    assert isinstance(info.value, PaddlecatchError)


def test_unknown_override_lists_the_valid_ones():
    with pytest.raises(ConfigError, match="stickiness.*paddle_restitution|paddle_restitution"):
        paddlecatch.simulate("drop-down", wind=3.0)


def test_a_ball_inside_the_robot_is_a_scenario_error():
    from paddlecatch.ball.scenarios import Scenario

    inside = Scenario("inside", "in the base", (0.0, 0.0, 0.1), (0.0, 0.0, 0.0))
    with pytest.raises(ScenarioError, match="ball.p_world"):
        paddlecatch.simulate(inside)


def test_evaluate_checks_its_arguments_before_any_worker_starts():
    for kwargs, field in (({"n": 0}, "n"), ({"seed": -1}, "seed"), ({"throws": "fast"}, "throws"),
                          ({"jobs": 0}, "jobs"), ({"robot": "kuka"}, "robot")):
        with pytest.raises(ConfigError) as info:
            paddlecatch.evaluate(**{"n": 2, **kwargs})
        assert info.value.field == field


def test_evaluate_is_the_function_even_after_the_module_is_imported():
    import paddlecatch.evaluate  # the module of the same name
    from paddlecatch import evaluate
    from paddlecatch.evaluate import format_report

    assert callable(evaluate) and evaluate is paddlecatch.evaluation.evaluate
    assert callable(format_report)


def test_import_paddlecatch_is_light():
    code = ("import sys, paddlecatch; print(paddlecatch.simulate.__name__, "
            "'numba' in sys.modules, 'pinocchio' in sys.modules)")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert out.stdout.split() == ["simulate", "False", "False"]
    core = ("import sys, paddlecatch.controller, paddlecatch.planner_controller, "
            "paddlecatch.simulator, paddlecatch.episode_view; print('gymnasium' in sys.modules)")
    out = subprocess.run([sys.executable, "-c", core], capture_output=True, text=True, check=True)
    assert out.stdout.split() == ["False"]  # the core never imports the environments
    assert {"simulate", "evaluate", "Episode", "Controller"} <= set(paddlecatch.__all__)
    assert paddlecatch.Episode.__name__ == "Episode"
    with pytest.raises(AttributeError):
        paddlecatch.nothing_here  # noqa: B018
