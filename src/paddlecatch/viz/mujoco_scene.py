"""The robot, paddle, ball and floor as a MuJoCo model, for offscreen rendering.

Built from the composed URDF (:func:`paddlecatch.robot.urdf.compose_urdf`) with
the arm's collision meshes (STL: MuJoCo cannot read the visual DAE files); the
ball is a mocap body, so the model is only posed (``qpos`` from the recorded
``q``, the ball from ``ball_pos``), never simulated. World = robot base frame,
z up, SI units.
"""

from __future__ import annotations

import numpy as np

from paddlecatch.robot.paddle import PaddleGeometry
from paddlecatch.robot.urdf import mujoco_urdf

JOINT_NAMES = tuple(f"panda_joint{i}" for i in range(1, 8))
BALL_BODY = "ball"

ROBOT_RGBA = (0.93, 0.93, 0.95, 1.0)
JOINT_CAP_RGBA = (0.25, 0.25, 0.28, 1.0)   # hand and fingers
PADDLE_RGBA = {"paddle_handle": (0.72, 0.52, 0.30, 1.0), "paddle_tip": (0.80, 0.10, 0.10, 1.0)}
BALL_RGBA = (0.84, 0.91, 0.16, 1.0)
CONTACT_RGBA = (1.0, 0.47, 0.0, 1.0)


def build_model(paddle: PaddleGeometry, ball_radius: float, size: tuple[int, int],
                fovy_deg: float = 45.0):
    """A ``mujoco.MjModel`` of robot, paddle, mocap ball, floor and lights.

    Args:
        paddle: the run's paddle geometry.
        ball_radius: [m].
        size: (width, height) of the largest image to render [px].
        fovy_deg: vertical field of view of the free camera [deg].
    """
    import mujoco

    spec = mujoco.MjSpec.from_string(mujoco_urdf(paddle))
    _add_world(spec, ball_radius)
    vis = spec.visual
    vis.global_.offwidth, vis.global_.offheight = int(size[0]), int(size[1])
    vis.global_.fovy = float(fovy_deg)
    vis.quality.shadowsize = 1024
    vis.headlight.ambient = [0.5, 0.5, 0.5]
    vis.headlight.diffuse = [0.5, 0.5, 0.5]
    vis.headlight.specular = [0.1, 0.1, 0.1]
    model = spec.compile()
    _colour(model)
    return model


def _add_world(spec, ball_radius: float) -> None:
    import mujoco

    spec.add_texture(name="sky", type=mujoco.mjtTexture.mjTEXTURE_SKYBOX,
                     builtin=mujoco.mjtBuiltin.mjBUILTIN_GRADIENT, rgb1=[0.93, 0.95, 0.98],
                     rgb2=[0.70, 0.76, 0.85], width=256, height=256)
    spec.add_texture(name="floor", type=mujoco.mjtTexture.mjTEXTURE_2D,
                     builtin=mujoco.mjtBuiltin.mjBUILTIN_CHECKER, rgb1=[0.96, 0.96, 0.94],
                     rgb2=[0.88, 0.88, 0.86], width=256, height=256)
    floor = spec.add_material(name="floor", texrepeat=[10, 10], reflectance=0.0)
    floor.textures[mujoco.mjtTextureRole.mjTEXROLE_RGB] = "floor"
    world = spec.worldbody
    world.add_geom(name="floor", type=mujoco.mjtGeom.mjGEOM_PLANE, size=[2.5, 2.5, 0.05],
                   material="floor", contype=0, conaffinity=0)
    world.add_light(name="key", pos=[1.0, -1.5, 3.0], dir=[-0.3, 0.45, -1.0],
                    diffuse=[0.5, 0.5, 0.5], castshadow=True)
    ball = world.add_body(name=BALL_BODY, mocap=True, pos=[0.0, 0.0, 1.0])
    ball.add_geom(name=BALL_BODY, type=mujoco.mjtGeom.mjGEOM_SPHERE, size=[ball_radius, 0, 0],
                  rgba=list(BALL_RGBA), contype=0, conaffinity=0)


def _colour(model) -> None:
    import mujoco

    for g in range(model.ngeom):
        body = mujoco.mj_id2name(model, mujoco.mjtObj.mjOBJ_BODY, model.geom_bodyid[g]) or ""
        if body in PADDLE_RGBA:
            model.geom_rgba[g] = PADDLE_RGBA[body]
        elif body in ("panda_hand", "panda_leftfinger", "panda_rightfinger"):
            model.geom_rgba[g] = JOINT_CAP_RGBA
        elif body.startswith("panda_link"):
            model.geom_rgba[g] = ROBOT_RGBA


class PosedScene:
    """A MuJoCo model and data posed from recorded rows.

    Args:
        model: from :func:`build_model`.
    """

    def __init__(self, model) -> None:
        import mujoco

        self.model = model
        self.data = mujoco.MjData(model)
        self.qpos_adr = np.array([
            model.jnt_qposadr[mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_JOINT, name)]
            for name in JOINT_NAMES
        ])
        body = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_BODY, BALL_BODY)
        self.ball_mocap = int(model.body_mocapid[body])
        self.ball_geom = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_GEOM, BALL_BODY)

    def pose(self, q: np.ndarray, p_ball_world: np.ndarray, contact: bool) -> None:
        """Set the joints q (7,) [rad], the ball centre (3,) [m] and its colour; run FK."""
        import mujoco

        self.data.qpos[self.qpos_adr] = q
        self.data.mocap_pos[self.ball_mocap] = p_ball_world
        self.model.geom_rgba[self.ball_geom] = CONTACT_RGBA if contact else BALL_RGBA
        mujoco.mj_kinematics(self.model, self.data)

    def body_pos(self, name: str) -> np.ndarray:
        """World position of body ``name`` at the current pose [m]."""
        return self.data.body(name).xpos.copy()
