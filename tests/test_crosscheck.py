"""The MuJoCo crosscheck: calibrated contacts, MuJoCo's outcome of recorded episodes, the command."""

import dataclasses
import json
import sys

import numpy as np
import pytest

from paddlecatch.ball.params import PhysicsConfig
from paddlecatch.ball.scenarios import PADDLE_UP_POSE, get_scenario
from paddlecatch.cli import main
from paddlecatch.configure import build_system
from paddlecatch.episode import run_episode
from paddlecatch.robot.limits import READY_POSE
from paddlecatch.robot.paddle import PaddleGeometry

mujoco = pytest.importorskip("mujoco")

from paddlecatch.crosscheck import (
    crosscheck_arrays,
    crosscheck_episode,
    crosscheck_run,
    outcome_class,
    replay,
    run_parameters,
)
from paddlecatch.mujoco_world import build_world, world_for

PHYSICS, PADDLE = PhysicsConfig(), PaddleGeometry()
R = PHYSICS.ball_radius
E_TOL = 0.03  # restitution: MuJoCo's soft contact against the configured value


@pytest.fixture(scope="module")
def world():
    return world_for(PADDLE, PHYSICS)


def still(pose, duration: float):
    """t, q, dq of an arm held at ``pose`` for ``duration`` [s]."""
    n = int(round(duration / PHYSICS.dt)) + 1
    return np.arange(n) * PHYSICS.dt, np.tile(pose, (n, 1)), np.zeros((n, 7))


def rebound_apex(z: np.ndarray) -> float:
    """Height of the first apex after the first bounce [m]."""
    up = np.argmax(np.diff(z) > 0)
    return float(z[up + np.argmax(np.diff(z[up:]) < 0)])


def body_pos(world, pose, body: str) -> np.ndarray:
    data = mujoco.MjData(world.model)
    data.qpos[world.arm_qpos] = pose
    mujoco.mj_kinematics(world.model, data)
    return data.body(body).xpos.copy()


def test_floor_restitution_is_the_itf_rule(world):
    # the ITF test: dropped from 254 cm (bottom of the ball) onto the floor, away from the arm
    t, q, dq = still(READY_POSE, 1.6)
    trace = replay(world, t, q, dq, np.array([0.8, 0.8, 2.54 + R]), np.zeros(3), np.zeros(3))
    e = np.sqrt((rebound_apex(trace.p_ball[:, 2]) - R) / 2.54)
    assert e == pytest.approx(PHYSICS.ground_restitution, abs=E_TOL)
    assert trace.touches == ()  # nothing but the floor


@pytest.mark.parametrize("height", [0.3, 0.6])
def test_paddle_face_restitution(world, height):
    # the paddle-up pose holds the face level, its centre at (0.45, 0, 0.45)
    top = body_pos(world, PADDLE_UP_POSE, "paddle_tip")[2] + 0.5 * PADDLE.thickness
    t, q, dq = still(PADDLE_UP_POSE, 1.0)
    p0 = np.array([0.45, 0.0, top + R + height])
    trace = replay(world, t, q, dq, p0, np.zeros(3), np.zeros(3))
    e = np.sqrt((rebound_apex(trace.p_ball[:, 2]) - top - R) / height)
    assert e == pytest.approx(PADDLE.restitution, abs=E_TOL)
    assert trace.max_penetration[0] == 0.0  # the paddle's own soft contact is not counted


@pytest.mark.parametrize("speed", [1.0, 3.0])
def test_link_restitution_along_the_contact_normal(speed):
    # gravity off (a model of our own), so the normal speed ratio is the contact's own; the
    # ball meets link3's faceted hull obliquely, so its normal turns during the contact: take
    # the mean normal (the direction of the impulse without friction)
    w = build_world(PADDLE, PHYSICS)
    m = w.model
    m.opt.gravity[:] = 0.0
    d = mujoco.MjData(m)
    d.qpos[w.arm_qpos] = READY_POSE
    mujoco.mj_kinematics(m, d)
    target = d.body("panda_link3").xpos.copy()
    b, bd = w.ball_qpos, w.ball_dof
    d.qpos[b:b + 7] = [*(target + [0.0, 0.25, 0.0]), 1, 0, 0, 0]
    d.qvel[bd:bd + 3] = [0.0, -speed, 0.0]
    normals, v_in = [], None
    for _ in range(1000):
        d.qpos[w.arm_qpos], d.qvel[w.arm_dof] = READY_POSE, 0.0
        v = d.qvel[bd:bd + 3].copy()
        mujoco.mj_step(m, d)
        hits = [i for i in range(d.ncon) if w.ball_geom in d.contact.geom[i]]
        for i in hits:
            g1, g2 = d.contact.geom[i]
            assert w.geom_body[g2 if g1 == w.ball_geom else g1] == "panda_link3"
            normals.append(d.contact.frame[i, :3] * (1.0 if g2 == w.ball_geom else -1.0))
        if hits and v_in is None:
            v_in = v
        if v_in is not None and not hits:
            break
    normal = np.mean(normals, axis=0)
    normal /= np.linalg.norm(normal)
    e = -(d.qvel[bd:bd + 3] @ normal) / (v_in @ normal)
    assert e == pytest.approx(PHYSICS.robot_restitution, abs=E_TOL)
    assert m.geom_friction[w.geom_body.index("panda_link3"), 0] == PHYSICS.robot_friction


def test_contact_parameters_follow_the_configuration():
    physics = dataclasses.replace(PHYSICS, ground_friction=0.3, robot_restitution=0.5)
    w = world_for(dataclasses.replace(PADDLE, friction=0.2), physics)
    assert w.surfaces["floor"].friction == 0.3 and w.surfaces["paddle"].condim == 3
    assert w.surfaces["robot"].restitution == 0.5
    assert w.surfaces["robot"].solref[1] < w.surfaces["paddle"].solref[1]  # more damping
    assert world_for(PADDLE, PHYSICS) is world_for(PaddleGeometry(), PhysicsConfig())  # cached


def test_free_fall_next_to_the_arm_is_the_parabola(world):
    t, q, dq = still(READY_POSE, 0.5)
    p0, v0 = np.array([0.5, 0.7, 1.5]), np.array([0.3, -0.2, 1.0])
    trace = replay(world, t, q, dq, p0, v0, np.zeros(3))
    k = np.arange(len(t))[:, None]
    g = np.array([0.0, 0.0, -PHYSICS.gravity])
    # semi-implicit Euler: p_k = p0 + k dt v0 + k (k + 1) / 2 dt^2 g
    expected = p0 + k * PHYSICS.dt * v0 + 0.5 * k * (k + 1) * PHYSICS.dt**2 * g
    assert np.abs(trace.p_ball - expected).max() < 1e-9
    assert np.isinf(trace.floor_dist).all() and trace.touches == ()


@pytest.fixture(scope="module")
def drop_down():
    episode = run_episode(build_system("ideal"), get_scenario("drop-down"))
    return episode, crosscheck_episode(episode)


def test_drop_down_demo_is_caught_in_mujoco(drop_down):
    _, r = drop_down
    assert r.outcome == "caught" and r.program_outcome == "caught" and r.agrees, r.reason
    assert abs(r.first_contact_dt) <= 0.003
    assert r.contacts == 1 and r.bounces == 0 and r.touched == ()
    assert r.max_flight_deviation < 1e-9  # the same flight up to the first contact
    assert r.max_ball_penetration == 0.0  # it touched only the paddle (whose soft contact is not counted)
    assert r.end_speed < 0.02 and r.min_robot_height > 0.0


def throw_at(target: np.ndarray, duration: float, t_flight: float = 0.25):
    """A recording of the still ready pose and a ball thrown from +y to hit ``target``."""
    t, q, dq = still(READY_POSE, duration)
    p0 = target + np.array([0.0, 0.6, 0.0])
    v0 = (target - p0) / t_flight + np.array([0.0, 0.0, 0.5 * PHYSICS.gravity * t_flight])
    return t, q, dq, p0, v0


@pytest.mark.parametrize("body", ["panda_link3", "panda_hand"])
def test_a_ball_thrown_at_the_arm_is_blocked(world, body):
    t, q, dq, p0, v0 = throw_at(body_pos(world, READY_POSE, body), 0.6)
    r = crosscheck_arrays(t, q, dq, p0, v0, np.zeros(3), PHYSICS, PADDLE, "missed", "hold")
    assert r.outcome == "blocked" and body in r.reason
    assert r.touched[0] == body and r.first_contact_t is None
    assert not r.agrees  # the program (before robot contact) let it pass: not caught
    assert outcome_class("blocked") == "blocked"


def test_a_ball_falling_past_the_still_arm_is_not_caught():
    t, q, dq = still(READY_POSE, 0.8)
    r = crosscheck_arrays(t, q, dq, [0.6, 0.5, 1.0], np.zeros(3), np.zeros(3), PHYSICS, PADDLE,
                          "missed", "hold")
    assert r.outcome == "missed" and r.agrees and outcome_class(r.outcome) == "not caught"
    assert r.ground_bounces >= 1 and r.touched == () and r.max_ball_penetration == 0.0


def test_run_folder_crosschecks_as_in_memory(tmp_path, drop_down):
    out = tmp_path / "dd"
    assert main(["run", "--out", str(out), "--no-plots", "--no-replay"]) == 0
    summary = json.loads((out / "summary.json").read_text())
    assert summary["physics"] == dataclasses.asdict(PHYSICS)
    from_disk = crosscheck_run(out).as_dict()
    in_memory = drop_down[1].as_dict()
    for d in (from_disk, in_memory):
        d.pop("wall_s")
    assert from_disk == in_memory


def test_older_folders_fall_back_to_default_physics():
    physics, paddle = run_parameters({"ball_radius": 0.03, "stickiness": 0.2, "drag": False,
                                      "paddle_radius": 0.1, "paddle_thickness": 0.01})
    assert physics == dataclasses.replace(PHYSICS, ball_radius=0.03, stickiness=0.2)
    assert paddle == dataclasses.replace(PADDLE, radius=0.1, thickness=0.01)


def test_crosscheck_command_prints_the_table_and_json(tmp_path, capsys):
    out = tmp_path / "side"
    assert main(["run", "side", "--out", str(out), "--no-plots", "--no-replay"]) == 0
    capsys.readouterr()
    assert main(["crosscheck", str(out)]) == 0
    text = capsys.readouterr().out
    for word in ("program", "MuJoCo", "first contact", "bounces", "penetration", "AGREE"):
        assert word in text
    assert main(["crosscheck", str(out), "--json"]) == 0
    result = json.loads(capsys.readouterr().out)
    assert result["program_outcome"] == "caught" and isinstance(result["agrees"], bool)


def _fails_cleanly(argv, capsys, *words):
    assert main(argv) == 2
    captured = capsys.readouterr()
    err = captured.err.strip()
    assert "Traceback" not in captured.err and len(err.splitlines()) == 1, err
    for word in words:
        assert word in err


def test_crosscheck_command_rejects_missing_and_damaged_folders(tmp_path, capsys, drop_down):
    _fails_cleanly(["crosscheck", str(tmp_path / "nowhere")], capsys, "no such run folder")
    out = tmp_path / "damaged"
    from paddlecatch.outcome import summarize
    from paddlecatch.recording import save_episode

    save_episode(drop_down[0], summarize(drop_down[0]), out)
    npz = out / "episode.npz"
    npz.write_bytes(npz.read_bytes()[: npz.stat().st_size // 2])
    _fails_cleanly(["crosscheck", str(out)], capsys, "episode.npz", "damaged")


def test_crosscheck_command_without_mujoco(tmp_path, capsys, monkeypatch, drop_down):
    from paddlecatch.outcome import summarize
    from paddlecatch.recording import save_episode

    save_episode(drop_down[0], summarize(drop_down[0]), tmp_path / "dd")
    world_for.cache_clear()
    monkeypatch.setitem(sys.modules, "mujoco", None)  # import mujoco now raises ImportError
    try:
        _fails_cleanly(["crosscheck", str(tmp_path / "dd")], capsys, "pip install mujoco")
    finally:
        world_for.cache_clear()


def test_eval_crosscheck_block_counts_agreement(drop_down):
    from paddlecatch.evaluate import crosscheck_block, format_crosscheck_block

    caught = drop_down[1].as_dict()
    dropped = {**caught, "outcome": "dropped", "agrees": False, "reason": "the ball struck x",
               "mujoco_class": "not caught"}
    missed = {**caught, "program_outcome": "unreachable", "outcome": "missed", "agrees": True,
              "first_contact_dt": None}
    block = crosscheck_block([{"seed": 1, "crosscheck": caught}, {"seed": 2, "crosscheck": dropped},
                              {"seed": 3, "crosscheck": missed}])
    assert block["agreement"] == pytest.approx(2 / 3) and block["agreement_caught"] == 0.5
    assert block["confusion"] == {"caught": {"caught": 1, "dropped": 1},
                                  "unreachable": {"missed": 1}}
    assert [d["seed"] for d in block["disagree"]] == [2]
    assert block["caught_max_ball_penetration"] == caught["max_ball_penetration"]
    text = "\n".join(format_crosscheck_block(block))
    assert "66.7 % agree" in text and "seed     2" in text
