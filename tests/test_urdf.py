"""The composed URDF: loadable, 7 DOF, paddle geometry as documented; MuJoCo agrees."""

import numpy as np
import pinocchio as pin
import pytest

from paddlecatch.robot.paddle import PaddleGeometry
from paddlecatch.robot.urdf import BACK_FACE_FRAME, TIP_FRAME, compose_urdf, write_urdf


def test_urdf_loads_with_seven_joints_and_paddle_frames(tmp_path):
    path = write_urdf(tmp_path / "robot.urdf")
    model = pin.buildModelFromUrdf(str(path))
    assert model.nq == 7
    for frame in (TIP_FRAME, BACK_FACE_FRAME, "paddle_handle", "panda_leftfinger"):
        assert model.existFrame(frame)
    text = path.read_text()
    assert "package://" not in text and 'type="prismatic"' not in text


def test_tip_and_faces_geometry(system):
    paddle = PaddleGeometry()
    model = pin.buildModelFromXML(compose_urdf(paddle))
    data = model.createData()
    pin.framesForwardKinematics(model, data, system.q_start)
    hand = data.oMf[model.getFrameId("panda_hand")]
    tip = data.oMf[model.getFrameId(TIP_FRAME)]
    back = data.oMf[model.getFrameId(BACK_FACE_FRAME)]
    offset = hand.rotation.T @ (tip.translation - hand.translation)
    assert np.allclose(offset, [0.0, 0.0, paddle.tip_offset_hand], atol=1e-12)
    # disc plane contains the approach axis; the normal is the finger-closing axis
    assert np.allclose(tip.rotation[:, 2], hand.rotation[:, 1], atol=1e-12)
    assert np.allclose(back.rotation[:, 2], -tip.rotation[:, 2], atol=1e-12)
    assert abs(tip.rotation[2, 2]) < 1e-12  # horizontal at the ready pose


def test_fingers_grip_the_handle():
    paddle = PaddleGeometry(handle_thickness=0.024)
    model = pin.buildModelFromXML(compose_urdf(paddle))
    data = model.createData()
    pin.framesForwardKinematics(model, data, np.zeros(7))
    left = data.oMf[model.getFrameId("panda_leftfinger")].translation
    right = data.oMf[model.getFrameId("panda_rightfinger")].translation
    assert np.linalg.norm(left - right) == pytest.approx(0.024, abs=1e-12)


def test_mujoco_kinematics_agree_with_pinocchio(tmp_path, system):
    mujoco = pytest.importorskip("mujoco")
    import re

    xml = compose_urdf(mesh_paths="absolute")
    # MuJoCo cannot read the DAE visual meshes: keep the STL collision geometry only,
    # and keep every link a body so the tip frame can be looked up
    xml = re.sub(r"<visual>.*?</visual>", "", xml, flags=re.DOTALL)
    xml = re.sub(r"(<robot[^>]*>)", r'\1<mujoco><compiler fusestatic="false" strippath="false"/>'
                 r"</mujoco>", xml, count=1)
    path = tmp_path / "robot.urdf"
    path.write_text(xml)
    model = mujoco.MjModel.from_xml_path(str(path))
    data = mujoco.MjData(model)
    body = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_BODY, TIP_FRAME)
    rng = np.random.default_rng(5)
    for _ in range(10):
        q = system.q_start + rng.normal(scale=0.5, size=7)
        data.qpos[:7] = q
        mujoco.mj_kinematics(model, data)
        pose = system.robot.tip_pose(q)
        assert np.allclose(data.xpos[body], pose.p_world_tip, atol=1e-9)
        assert np.allclose(data.xmat[body].reshape(3, 3), pose.R_world_tip, atol=1e-9)
