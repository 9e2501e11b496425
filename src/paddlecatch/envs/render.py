"""``render_mode="rgb_array"``: the world's current state drawn by MuJoCo's offscreen renderer.

The scene is the video's (:mod:`paddlecatch.viz.mujoco_scene`: the robot's
collision meshes, the paddle, the ball - orange while it touches the paddle -
and the floor), seen by a fixed camera that frames the workspace. The OpenGL
backend is chosen as for the video (:func:`paddlecatch.viz.video.select_gl_backend`:
``MUJOCO_GL`` if set, else EGL, then OSMesa); without one,
:class:`~paddlecatch.viz.video.RenderingUnavailable` names the Debian packages.
"""

from __future__ import annotations

import numpy as np

from paddlecatch.exceptions import MissingDependency
from paddlecatch.planning.system import CatchSystem

LOOK_AT = (0.3, 0.0, 0.55)  # m, world: the middle of the workspace
DISTANCE = 2.3  # m from LOOK_AT
AZIMUTH_DEG = 150.0  # camera direction about +z (MuJoCo's convention)
ELEVATION_DEG = -20.0  # looking down


class SceneRenderer:
    """Frames of one system's robot and a ball (built on the first frame).

    Args:
        system: the environment's system (paddle and ball sizes); size: (width, height) [px].
    """

    def __init__(self, system: CatchSystem, size: tuple[int, int]) -> None:
        self.system = system
        self.width, self.height = size
        self._renderer = None
        self._scene = None
        self._camera = None

    def _build(self) -> None:
        from paddlecatch.viz.video import select_gl_backend

        select_gl_backend()
        try:
            import mujoco
        except ImportError as exc:
            raise MissingDependency("mujoco", "pip install 'paddlecatch[viz]'") from exc
        from paddlecatch.viz.mujoco_scene import PosedScene, build_model
        from paddlecatch.viz.video import RenderingUnavailable

        model = build_model(self.system.robot.paddle, self.system.physics.ball_radius,
                            (self.width, self.height))
        self._scene = PosedScene(model)
        try:
            self._renderer = mujoco.Renderer(model, self.height, self.width)
        except Exception as exc:  # GL failures surface as many types
            raise RenderingUnavailable({"MuJoCo renderer": str(exc)}) from exc
        camera = mujoco.MjvCamera()
        camera.type = mujoco.mjtCamera.mjCAMERA_FREE
        camera.lookat[:] = LOOK_AT
        camera.distance, camera.azimuth, camera.elevation = DISTANCE, AZIMUTH_DEG, ELEVATION_DEG
        self._camera = camera

    def frame(self, q: np.ndarray, p_ball_world: np.ndarray, contact: bool) -> np.ndarray:
        """(height, width, 3) uint8 image of the arm at ``q`` [rad] and the ball at
        ``p_ball_world`` [m] (orange when ``contact``)."""
        if self._renderer is None:
            self._build()
        self._scene.pose(np.asarray(q, float), np.asarray(p_ball_world, float), bool(contact))
        self._renderer.update_scene(self._scene.data, self._camera)
        return self._renderer.render().copy()

    def close(self) -> None:
        if self._renderer is not None:
            self._renderer.close()
            self._renderer = None


__all__ = ["SceneRenderer"]
