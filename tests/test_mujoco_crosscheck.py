"""The ball's flight against MuJoCo, an independent physics engine."""

import numpy as np
import pytest

from paddlecatch.ball.params import PhysicsConfig
from paddlecatch.ball.physics import predict_flight
from paddlecatch.ball.state import BallState

mujoco = pytest.importorskip("mujoco")

BALL_XML = """
<mujoco>
  <option timestep="0.001" gravity="0 0 -9.81" integrator="Euler"/>
  <worldbody>
    <body name="ball" pos="{x} {y} {z}">
      <freejoint/>
      <geom type="sphere" size="0.0335" mass="0.057" contype="0" conaffinity="0"/>
    </body>
  </worldbody>
</mujoco>
"""


def test_flight_matches_mujoco():
    p0, v0 = np.array([0.3, -1.2, 1.5]), np.array([0.5, 3.0, 2.0])
    model = mujoco.MjModel.from_xml_string(BALL_XML.format(x=p0[0], y=p0[1], z=p0[2]))
    data = mujoco.MjData(model)
    data.qvel[:3] = v0
    ours = predict_flight(BallState.at(p0, v0), 0.6, PhysicsConfig())
    for k in range(1, len(ours)):
        mujoco.mj_step(model, data)
        assert np.allclose(data.qpos[:3], ours[k, :3], atol=1e-9), k
        assert np.allclose(data.qvel[:3], ours[k, 3:6], atol=1e-9), k
