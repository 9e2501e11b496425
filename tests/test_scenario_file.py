"""Scenario files: valid ones load, bad ones are rejected naming the field."""

import pytest

from paddlecatch.cli import main
from paddlecatch.exceptions import ScenarioError
from paddlecatch.scenario_file import parse_scenario

GOOD = """
name = "lob"
[ball]
p_world = [0.5, 1.3, 0.75]
v_world = [0.0, -2.2, 2.3]
[physics]
stickiness = 0.12
[controller]
slowdown = 0.3
"""


def test_good_file_parses_with_overrides():
    spec = parse_scenario(GOOD)
    assert spec.scenario.name == "lob"
    assert spec.scenario.p_world == (0.5, 1.3, 0.75)
    assert spec.overrides["physics"] == {"stickiness": 0.12}
    assert spec.overrides["controller"] == {"slowdown": 0.3}


@pytest.mark.parametrize("text, field", [
    ("[ball]\nv_world = [0, 0, 0]", "ball.p_world"),
    ("[ball]\np_world = [0, 0]\nv_world = [0, 0, 0]", "ball.p_world"),
    ("[ball]\np_world = [0, 0, nan]\nv_world = [0, 0, 0]", "ball.p_world"),
    ("[ball]\np_world = [0, 0, 1]\nv_world = [0, 0, 'x']", "ball.v_world"),
    ("[ball]\np_world = [0, 0, 1]\nv_world = [0, 0, 100]", "ball.v_world"),
    ("[ball]\np_world = [0, 0, -1]\nv_world = [0, 0, 0]", "ball.p_world"),
    ("[ball]\np_world = [0, 0, 1]\nv_world = [0, 0, 0]\nspin = 3", "ball.spin"),
    ("colour = 'red'\n[ball]\np_world = [0, 0, 1]\nv_world = [0, 0, 0]", "colour"),
    ("[ball]\np_world = [0, 0, 1]\nv_world = [0, 0, 0]\n[physics]\nstickiness = -1", "physics.stickiness"),
    ("[ball]\np_world = [0, 0, 1]\nv_world = [0, 0, 0]\n[physics]\ndrag = 1", "physics.drag"),
    ("[ball]\np_world = [0, 0, 1]\nv_world = [0, 0, 0]\n[controller]\nslowdown = 99", "controller.slowdown"),
    ("[ball\np_world = 1", "<scenario>"),
    ("name = 1\n[ball]\np_world = [0, 0, 1]\nv_world = [0, 0, 0]", "name"),
])
def test_bad_file_names_the_field(text, field):
    with pytest.raises(ScenarioError) as exc:
        parse_scenario(text)
    assert exc.value.field == field
    assert str(exc.value).startswith(field)


def test_cli_rejects_bad_file_with_exit_2_and_writes_nothing(tmp_path, capsys):
    bad = tmp_path / "bad.toml"
    bad.write_text("[ball]\np_world = [0, 0, 1]\nv_world = [0, 0, 'fast']\n")
    out = tmp_path / "out"
    assert main(["run", "--scenario-file", str(bad), "--out", str(out)]) == 2
    err = capsys.readouterr().err
    assert "ball.v_world" in err and "valid:" in err and "Traceback" not in err
    assert not out.exists()


def test_cli_bad_after_value_in_file(tmp_path, capsys):
    bad = tmp_path / "bad.toml"
    bad.write_text("[ball]\np_world = [0.5, 0, 1.3]\nv_world = [0, 0, 0]\n"
                   "[controller]\nafter = 'juggle'\n")
    assert main(["run", "--scenario-file", str(bad), "--out", str(tmp_path / "o")]) == 2
    assert "after" in capsys.readouterr().err


def test_cli_missing_file(tmp_path, capsys):
    assert main(["run", "--scenario-file", str(tmp_path / "nope.toml")]) == 2
    assert "cannot read" in capsys.readouterr().err


def test_cli_runs_a_good_file(tmp_path, capsys):
    good = tmp_path / "lob.toml"
    good.write_text(GOOD)
    assert main(["run", "--scenario-file", str(good), "--out", str(tmp_path / "o"),
                 "--no-plots"]) == 0
    assert (tmp_path / "o" / "summary.json").exists()


def test_arm_start_pose_by_name_or_joints_and_bad_values_named():
    from paddlecatch.ball.scenarios import PADDLE_UP_POSE
    base = '[ball]\np_world = [0.45, 0.0, 0.6]\nv_world = [0.0, 0.0, 0.0]\n'
    assert parse_scenario(base + '[arm]\nstart_pose = "paddle-up"\n').scenario.q_start == PADDLE_UP_POSE
    assert parse_scenario(base + '[arm]\nstart_pose = "ready"\n').scenario.q_start is None
    q = [0.1, -0.5, 0.0, -2.0, 0.0, 1.5, 0.7]
    assert parse_scenario(base + f'[arm]\nq_start = {q}\n').scenario.q_start == tuple(q)
    for bad, field in (('start_pose = "upside-down"', "arm.start_pose"),
                       ('q_start = [0, 0, 0]', "arm.q_start"),
                       ('q_start = [0, 0, 0, 0.5, 0, 1.5, 0.7]', "arm.q_start[3]"),
                       ('elbow = 1', "arm.elbow")):
        with pytest.raises(ScenarioError, match=field.replace("[", r"\[").replace("]", r"\]")):
            parse_scenario(base + f'[arm]\n{bad}\n')


@pytest.mark.parametrize("p_world,part", [
    ("[0.0, 0.0, 0.2]", "panda_link1"),       # inside the shoulder
    ("[0.307, 0.0, 0.33]", "paddle_disc"),    # inside the disc at the ready pose
])
def test_a_ball_that_starts_inside_the_robot_is_bad_input(tmp_path, capsys, p_world, part):
    from paddlecatch.cli import main

    path = tmp_path / "inside.toml"
    path.write_text(f"[ball]\np_world = {p_world}\nv_world = [0.0, 0.0, 0.0]\n")
    out = tmp_path / "run"
    assert main(["run", "--scenario-file", str(path), "--out", str(out), "--no-plots",
                 "--no-replay"]) == 2
    err = capsys.readouterr().err
    assert "ball.p_world" in err and part in err and "Traceback" not in err
    assert not out.exists()
