"""``episode.mp4``: the run rendered offscreen with MuJoCo on a CPU-only machine.

MuJoCo's ``Renderer`` needs an offscreen OpenGL: EGL (Mesa's llvmpipe on a CPU)
or OSMesa, chosen with ``MUJOCO_GL``. :func:`render_video` uses ``MUJOCO_GL``
when it is set, else tries ``egl`` then ``osmesa`` (each probed in a short
subprocess, because the choice is fixed once ``mujoco`` is imported). Where
neither works it raises :class:`RenderingUnavailable`, naming the Debian
packages to install. Frames go to ffmpeg (``imageio-ffmpeg`` ships a binary)
as H.264, yuv420p.

Each frame shows the robot (collision meshes), the paddle, the ball (orange
while it touches the paddle) with its trail, the predicted path, the planned
intercept and the paddle's face normal, and the time and phase in a corner.
World = robot base frame, z up, SI units.
"""

from __future__ import annotations

import itertools
import os
import subprocess
import sys
from pathlib import Path

import numpy as np

from paddlecatch.exceptions import ConfigError, PaddlecatchError
from paddlecatch.recording import load_episode
from paddlecatch.viz.replay import (
    MissingDependency,
    frame_catch,
    paddle_geometry,
    phase_name,
)

VIDEO_NAME = "episode.mp4"
GL_BACKENDS = ("egl", "osmesa")
DEBIAN_GL_PACKAGES = {
    "egl": ("libegl1", "libegl-mesa0", "libgl1-mesa-dri"),
    "osmesa": ("libosmesa6",),
}

PATH_RGBA = (0.16, 0.43, 0.90, 0.9)
TRAIL_RGBA = (0.59, 0.63, 0.16, 1.0)
TRAIL_CONTACT_RGBA = (1.0, 0.47, 0.0, 1.0)
INTERCEPT_RGBA = (0.16, 0.43, 0.90, 0.35)
NORMAL_RGBA = (0.86, 0.12, 0.63, 1.0)
NORMAL_LENGTH = 0.15  # [m]

_PROBE = (
    "import mujoco\n"
    "m = mujoco.MjModel.from_xml_string('<mujoco/>')\n"
    "r = mujoco.Renderer(m, 16, 16)\n"
    "r.update_scene(mujoco.MjData(m))\n"
    "r.render()\n"
)


class RenderingUnavailable(PaddlecatchError):
    """No offscreen OpenGL works on this machine.

    Attributes:
        errors: {backend: last line of its error}.
        packages: the Debian packages that provide EGL or OSMesa.
    """

    def __init__(self, errors: dict[str, str]) -> None:
        self.errors = dict(errors)
        self.packages = DEBIAN_GL_PACKAGES
        tried = "; ".join(f"MUJOCO_GL={b}: {e}" for b, e in self.errors.items())
        super().__init__(
            "no offscreen OpenGL for MuJoCo (" + tried + "). Install Mesa's EGL "
            f"(Debian/Ubuntu: apt-get install {' '.join(DEBIAN_GL_PACKAGES['egl'])}) "
            f"or OSMesa (apt-get install {' '.join(DEBIAN_GL_PACKAGES['osmesa'])})"
        )


def _probe(backend: str) -> str | None:
    """None if MuJoCo renders with ``backend`` in a fresh interpreter, else the error."""
    env = dict(os.environ, MUJOCO_GL=backend, PYOPENGL_PLATFORM=backend)
    try:
        run = subprocess.run([sys.executable, "-c", _PROBE], env=env, capture_output=True,
                             text=True, timeout=120, check=False)
    except subprocess.TimeoutExpired:
        return "timed out"
    if run.returncode == 0:
        return None
    lines = [ln.strip() for ln in run.stderr.splitlines() if ln.strip()]
    return lines[-1] if lines else f"exit status {run.returncode}"


def select_gl_backend() -> str:
    """Choose and export ``MUJOCO_GL`` (``MUJOCO_GL`` if set, else egl, then osmesa).

    Raises:
        RenderingUnavailable: when none of them renders.
    """
    requested = os.environ.get("MUJOCO_GL", "").strip().lower()
    already_imported = "mujoco" in sys.modules
    if already_imported and requested:
        return requested  # the backend was fixed when mujoco was imported
    errors = {}
    for backend in (requested,) if requested else GL_BACKENDS:
        error = _probe(backend)
        if error is None and already_imported:
            error = _rebind_offscreen_context(backend)
        if error is None:
            os.environ["MUJOCO_GL"] = backend
            os.environ.setdefault("PYOPENGL_PLATFORM", backend)
            return backend
        errors[backend] = error
    raise RenderingUnavailable(errors)


def _rebind_offscreen_context(backend: str) -> str | None:
    """Point an already imported mujoco (which chose GLFW, needing a display) at ``backend``.

    Possible while PyOpenGL is not yet bound to another platform; returns None
    on success, else why not.
    """
    platform = os.environ.get("PYOPENGL_PLATFORM", "").lower()
    if "OpenGL" in sys.modules and platform != backend:
        return f"PyOpenGL is already bound to {platform or 'the default platform'!r}"
    import importlib

    os.environ["PYOPENGL_PLATFORM"] = backend
    context = importlib.import_module(f"mujoco.{backend}").GLContext
    for name in ("mujoco.rendering.classic.gl_context", "mujoco.gl_context"):
        module = sys.modules.get(name)
        if module is not None:
            module.GLContext = context
    return None


def frame_times(t_start: float, t_end: float, fps: float, slow_motion: float) -> np.ndarray:
    """Episode times [s] of the video's frames: ``fps * slow_motion`` per episode second."""
    step = 1.0 / (fps * slow_motion)
    n = int(np.floor((t_end - t_start) / step + 1e-9)) + 1
    return t_start + step * np.arange(n)


def _check(fps: float, size: tuple[int, int], slow_motion: float) -> tuple[int, int]:
    if not (np.isfinite(fps) and 1 <= fps <= 240):
        raise ConfigError("fps", f"got {fps!r}", "a number in [1, 240]")
    if not (np.isfinite(slow_motion) and 0.01 <= slow_motion <= 100):
        raise ConfigError("slow_motion", f"got {slow_motion!r}", "a number in [0.01, 100]")
    try:
        width, height = (int(v) for v in size)
    except (TypeError, ValueError):
        raise ConfigError("size", f"got {size!r}", "(width, height) in pixels") from None
    if not (16 <= width <= 4096 and 16 <= height <= 4096 and width % 2 == 0 and height % 2 == 0):
        raise ConfigError("size", f"got {width}x{height}", "even width and height in [16, 4096]")
    return width, height


class _Overlay:
    """Trail, predicted path, intercept and normal drawn into a MuJoCo scene (user geoms)."""

    def __init__(self, data: dict[str, np.ndarray], rows: np.ndarray, ball_radius: float):
        import mujoco

        self.mj = mujoco
        self.data, self.rows, self.ball_radius = data, rows, ball_radius
        path = np.asarray(data["predicted_ball_pos"], dtype=float)
        path = path[np.all(np.isfinite(path), axis=1) & (path[:, 2] >= -0.05)]
        self.path = path[:: max(1, len(path) // 150)]

    def _geom(self, scn, kind, size, pos, rgba):
        if scn.ngeom >= scn.maxgeom:
            return None
        geom = scn.geoms[scn.ngeom]
        self.mj.mjv_initGeom(geom, kind, np.asarray(size, float), np.asarray(pos, float),
                             np.eye(3).ravel(), np.asarray(rgba, np.float32))
        scn.ngeom += 1
        return geom

    def _connector(self, scn, kind, width, a, b, rgba) -> None:
        geom = self._geom(scn, kind, np.zeros(3), np.zeros(3), rgba)
        if geom is not None:
            self.mj.mjv_connector(geom, kind, width, np.asarray(a, float), np.asarray(b, float))

    def draw(self, scn, row: int) -> None:
        """Add the overlay at recording row ``row`` to ``scn`` (after ``update_scene``)."""
        # Lines, not capsules: on a CPU (llvmpipe) 200 capsules triple the frame time.
        line, arrow = self.mj.mjtGeom.mjGEOM_LINE, self.mj.mjtGeom.mjGEOM_ARROW
        for a, b in itertools.pairwise(self.path):
            self._connector(scn, line, 2.0, a, b, PATH_RGBA)
        d = self.data
        p_int, p_tip, n = (np.asarray(d[k], float)
                           for k in ("intercept_p", "intercept_tip", "intercept_normal"))
        if np.all(np.isfinite(p_int)):
            self._geom(scn, self.mj.mjtGeom.mjGEOM_SPHERE, [self.ball_radius, 0, 0], p_int,
                       INTERCEPT_RGBA)
        if np.all(np.isfinite(p_tip)) and np.all(np.isfinite(n)):
            self._connector(scn, arrow, 0.006, p_tip, p_tip + NORMAL_LENGTH * n / np.linalg.norm(n),
                            PATH_RGBA)
        shown = self.rows[self.rows <= row]
        for r0, r1 in itertools.pairwise(shown):
            hot = d["contact"][r0] or d["contact"][r1]
            self._connector(scn, line, 4.0 if hot else 3.0, d["ball_pos"][r0], d["ball_pos"][r1],
                            TRAIL_CONTACT_RGBA if hot else TRAIL_RGBA)
        tip = d["tip_pos"][row]
        self._connector(scn, arrow, 0.006, tip, tip + NORMAL_LENGTH * d["tip_rot"][row][:, 2],
                        NORMAL_RGBA)


def _caption(image: np.ndarray, text: str) -> np.ndarray:
    """``image`` with ``text`` in its top-left corner."""
    from PIL import Image, ImageDraw, ImageFont

    pil = Image.fromarray(image)
    draw = ImageDraw.Draw(pil)
    try:
        font = ImageFont.load_default(size=max(12, image.shape[0] // 32))
    except TypeError:  # Pillow < 10.1: fixed-size bitmap font
        font = ImageFont.load_default()
    left, top, right, bottom = draw.textbbox((10, 8), text, font=font)
    draw.rectangle([left - 4, top - 3, right + 4, bottom + 3], fill=(255, 255, 255))
    draw.text((10, 8), text, fill=(20, 20, 20), font=font)
    return np.asarray(pil)


def render_video(run_dir: str | Path, fps: float = 30, size: tuple[int, int] = (640, 480),
                 slow_motion: float = 1.0) -> Path:
    """Render ``run_dir/episode.mp4`` from the run's ``episode.npz`` and ``summary.json``.

    Args:
        run_dir: a run folder (as written by ``paddlecatch run``).
        fps: frames per second of the video [1/s].
        size: (width, height) [px], both even.
        slow_motion: K >= 1 plays the episode K times slower (K * duration seconds of
            video, fps * K frames per episode second).

    Returns:
        The path of ``episode.mp4``.

    Raises:
        ConfigError: a bad fps, size or slow_motion.
        RenderingUnavailable: no offscreen OpenGL (names the Debian packages).
        MissingDependency: mujoco or imageio-ffmpeg is not installed.
    """
    width, height = _check(fps, size, slow_motion)
    run_dir = Path(run_dir)
    data, summary = load_episode(run_dir)
    select_gl_backend()
    try:
        import imageio_ffmpeg
        import mujoco
    except ImportError as exc:
        raise MissingDependency(exc.name or "mujoco / imageio-ffmpeg") from exc
    from paddlecatch.viz.mujoco_scene import PosedScene, build_model

    t = data["t"]
    rows = np.clip(np.searchsorted(t, frame_times(t[0], t[-1], fps, slow_motion) - 1e-9),
                   0, len(t) - 1)
    trail_rows = np.unique(rows[:: max(1, round(slow_motion * fps / 100.0))])
    ball_radius = float(summary["ball_radius"])
    framing = frame_catch(data, aspect=width / height)
    model = build_model(paddle_geometry(summary), ball_radius, (width, height),
                        fovy_deg=float(np.degrees(framing.fov)))
    scene = PosedScene(model)
    overlay = _Overlay(data, np.union1d(trail_rows, rows), ball_radius)
    camera = _camera(mujoco, framing)
    out = run_dir / VIDEO_NAME
    tmp = out.with_name(f".{out.stem}.partial.mp4")
    try:
        renderer = mujoco.Renderer(scene.model, height, width)
    except Exception as exc:  # GL failures surface as many types
        raise RenderingUnavailable({os.environ.get("MUJOCO_GL", "default"): str(exc)}) from exc
    writer = imageio_ffmpeg.write_frames(str(tmp), (width, height), fps=fps, codec="libx264",
                                         pix_fmt_in="rgb24", pix_fmt_out="yuv420p",
                                         quality=8, macro_block_size=2)
    try:
        writer.send(None)
        for row in rows:
            scene.pose(data["q"][row], data["ball_pos"][row], bool(data["contact"][row]))
            renderer.update_scene(scene.data, camera)
            overlay.draw(renderer.scene, int(row))
            text = f"t = {t[row]:.3f} s   {phase_name(data['phase'][row])}"
            text += "   CONTACT" if data["contact"][row] else ""
            writer.send(np.ascontiguousarray(_caption(renderer.render(), text)))
        writer.close()
        os.replace(tmp, out)
    finally:
        renderer.close()
        if tmp.exists():
            tmp.unlink()
    return out


def _camera(mujoco, framing):
    """A free MuJoCo camera with the pose of ``framing``."""
    camera = mujoco.MjvCamera()
    camera.type = mujoco.mjtCamera.mjCAMERA_FREE
    camera.lookat[:] = framing.look_at
    camera.distance = framing.distance
    camera.azimuth = framing.azimuth_deg
    camera.elevation = framing.elevation_deg
    return camera
