"""Command line: files written by run, bad input rejected with exit 2 and no files."""

import json

import numpy as np
import pytest

from paddlecatch.ball.scenarios import THROW_DISTRIBUTIONS, get_scenario
from paddlecatch.cli import THROWS_SUMMARY, main

REQUIRED_ARRAYS = {
    "t": (None,), "q": (None, 7), "dq": (None, 7), "tip_pos": (None, 3), "tip_vel": (None, 3),
    "tip_rot": (None, 3, 3), "ball_pos": (None, 3), "ball_vel": (None, 3), "phase": (None,),
    "contact": (None,),
}
SUMMARY_KEYS = {
    "format_version", "scenario", "seed", "robot", "ball_radius", "paddle_radius",
    "paddle_thickness", "stickiness", "slowdown", "drag", "outcome", "reason", "intercept",
    "first_contact_t", "rest_t", "contact_velocity_mismatch", "bounces", "planning_ms", "limits",
}


@pytest.fixture(scope="module")
def run_dir(tmp_path_factory):
    out = tmp_path_factory.mktemp("run") / "drop"
    assert main(["run", "--out", str(out)]) == 0
    return out


def test_run_writes_every_file(run_dir):
    for name in ("episode.npz", "episode.csv", "summary.json", "ball.png", "velocity.png",
                 "joints.png"):
        assert (run_dir / name).stat().st_size > 0, name
    assert not list(run_dir.parent.glob(".paddlecatch-*"))  # no temp folders left


def test_episode_npz_format(run_dir):
    with np.load(run_dir / "episode.npz") as data:
        n = len(data["t"])
        for key, shape in REQUIRED_ARRAYS.items():
            assert data[key].shape == (n, *shape[1:]), key
        assert np.allclose(np.diff(data["t"]), 1e-3)
        assert data["contact"].dtype == bool
        assert set(np.unique(data["phase"])) <= {0, 1, 2, 3, 4}
        # tip_rot are rotations whose z is the catching face's normal, toward the ball
        R = data["tip_rot"]
        assert np.allclose(R @ R.transpose(0, 2, 1), np.eye(3), atol=1e-9)
        c = np.flatnonzero(data["contact"])[0]
        to_ball = data["ball_pos"][c] - data["tip_pos"][c]
        assert to_ball @ R[c, :, 2] > 0


def test_summary_and_csv(run_dir):
    s = json.loads((run_dir / "summary.json").read_text())
    assert SUMMARY_KEYS <= set(s)
    assert s["outcome"] == "caught" and s["format_version"] == 1
    assert set(s["limits"]) == {"position", "velocity", "acceleration", "jerk"}
    header = (run_dir / "episode.csv").read_text().splitlines()[0].split(",")
    table = np.loadtxt(run_dir / "episode.csv", delimiter=",", skiprows=1)
    with np.load(run_dir / "episode.npz") as data:
        assert table.shape[0] == len(data["t"])
        assert np.allclose(table[:, header.index("ball_pos_z")], data["ball_pos"][:, 2])
        assert np.allclose(table[:, header.index("q4")], data["q"][:, 3])


def test_run_prints_summary(run_dir, capsys, tmp_path):
    assert main(["run", "side", "--out", str(tmp_path / "s"), "--no-plots"]) == 0
    text = capsys.readouterr().out
    for word in ("outcome", "caught", "intercept", "first at", "mismatch", "planning", "limits"):
        assert word in text


def test_scenarios_lists_initial_states(capsys):
    assert main(["scenarios"]) == 0
    out = capsys.readouterr().out
    for name in ("drop-down", "side", "other-side", "random"):
        assert name in out
    assert "+1.330" in out  # drop-down's height
    for name in THROW_DISTRIBUTIONS:
        assert name == "human" or f"--throws {name}: " in out


def test_every_throw_distribution_has_a_summary_line():
    assert set(THROWS_SUMMARY) == set(THROW_DISTRIBUTIONS)


def test_run_random_toss_writes_the_throw_of_its_seed(tmp_path):
    out = tmp_path / "toss"
    assert main(["run", "random", "--throws", "toss", "--seed", "3", "--no-plots", "--no-replay",
                 "--out", str(out)]) == 0
    s = json.loads((out / "summary.json").read_text())
    assert s["scenario"] == "random" and s["seed"] == 3
    sc = get_scenario("random", 3, "toss")
    with np.load(out / "episode.npz") as data:
        assert np.allclose(data["ball_pos"][0], sc.p_world, atol=1e-9)


@pytest.mark.parametrize("argv, message", [
    (["run", "nosuch"], "unknown scenario 'nosuch'"),
    (["run", "--slowdown", "nan"], "not a finite number"),
    (["run", "--slowdown", "-1"], "slowdown"),
    (["run", "--robot", "ur5"], "unknown profile 'ur5'"),
    (["run", "drop-down", "--seed", "3"], "--seed"),
    (["run", "random", "--seed", "-2"], "must be >= 0"),
    (["eval", "--n", "0"], "must be >= 1"),
    (["run", "random", "--throws", "bogus"], "invalid choice: 'bogus'"),
    (["eval", "--throws", "bogus"], "invalid choice: 'bogus'"),
])
def test_bad_arguments_exit_2_with_a_message(argv, message, capsys, tmp_path):
    out = tmp_path / "never"
    with pytest.raises(SystemExit) as exc:
        code = main([*argv, "--out", str(out)])
        raise SystemExit(code)
    assert exc.value.code == 2
    err = capsys.readouterr().err
    assert message in err and "Traceback" not in err
    assert not out.exists()


def test_panda_run_with_bounces_writes_every_file_and_says_how_many_contacts(tmp_path, capsys):
    out = tmp_path / "short"
    assert main(["run", "short-drop", "--robot", "panda", "--out", str(out), "--no-replay"]) == 0
    for name in ("episode.npz", "episode.csv", "summary.json", "ball.png", "velocity.png",
                 "joints.png"):
        assert (out / name).stat().st_size > 0, name
    s = json.loads((out / "summary.json").read_text())
    assert s["robot"] == "panda" and s["outcome"] == "caught" and s["contacts"] >= 2
    assert all(u["ratio"] <= 1.0 for u in s["limits"].values())
    assert s["intercept"]["match"] < 1.0 and s["intercept"]["planned_mismatch"] > 0.1
    assert 5 in np.load(out / "episode.npz")["phase"]  # it settled the ball
    text = capsys.readouterr().out
    assert f"caught after {s['contacts']} contacts" in text and "partial match" in text
