"""The MuJoCo crosscheck with each paddle face: drops on the level face rebound at e(v)."""

import numpy as np
import pytest

from paddlecatch.ball.params import PhysicsConfig
from paddlecatch.ball.restitution import FACES
from paddlecatch.ball.scenarios import PADDLE_UP_POSE
from paddlecatch.robot.paddle import PaddleGeometry

mujoco = pytest.importorskip("mujoco")

from paddlecatch.crosscheck import replay
from paddlecatch.mujoco_world import FACE_E_TOL, world_for

PHYSICS = PhysicsConfig()
R = PHYSICS.ball_radius


def drop_on_face(world, height: float) -> float:
    """e = sqrt(rebound / drop) of a ball dropped ``height`` [m] onto the level face
    of the still arm at the paddle-up pose, in MuJoCo."""
    n = int(round(2.0 / PHYSICS.dt)) + 1
    t, q, dq = np.arange(n) * PHYSICS.dt, np.tile(PADDLE_UP_POSE, (n, 1)), np.zeros((n, 7))
    data = mujoco.MjData(world.model)
    data.qpos[world.arm_qpos] = PADDLE_UP_POSE
    mujoco.mj_kinematics(world.model, data)
    top = data.body("paddle_tip").xpos[2] + 0.5 * world.paddle.thickness
    trace = replay(world, t, q, dq, np.array([0.45, 0.0, top + R + height]), np.zeros(3),
                   np.zeros(3))
    z = trace.p_ball[:, 2]
    up = np.argmax(np.diff(z) > 0)
    apex = float(z[up + np.argmax(np.diff(z[up:]) < 0)])
    return float(np.sqrt((apex - top - R) / height))


@pytest.mark.parametrize("face", sorted(FACES))
@pytest.mark.parametrize("height", [0.1, 0.6, 1.8])  # impacts at 1.4, 3.4 and 5.9 m/s
def test_crosscheck_rebound_follows_the_face(face, height):
    world = world_for(PaddleGeometry(face=face), PHYSICS)
    e_want = FACES[face].at(np.sqrt(2.0 * PHYSICS.gravity * height))
    assert drop_on_face(world, height) == pytest.approx(e_want, abs=FACE_E_TOL)


def test_crosscheck_faces_differ_and_the_shared_model_is_unchanged():
    worlds = {f: world_for(PaddleGeometry(face=f), PHYSICS) for f in ("rigid", "foam")}
    before = worlds["rigid"].model.geom_solref[worlds["rigid"].disc_geom].copy()
    e = {f: drop_on_face(w, 0.6) for f, w in worlds.items()}
    assert e["rigid"] - e["foam"] > 0.1
    np.testing.assert_array_equal(worlds["rigid"].model.geom_solref[worlds["rigid"].disc_geom],
                                  before)


def test_constant_face_keeps_one_damping():
    world = world_for(PaddleGeometry(), PHYSICS)
    assert world.face_damping is None
    assert world.surfaces["paddle"].restitution == 0.7
