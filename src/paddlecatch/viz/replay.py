"""The 3-D replay of a run: ``replay.html``, one self-contained file that opens offline.

The scene (viser, three.js in the browser) shows the Panda with
example-robot-data's visual meshes and the paddle, the ball with its trail
(orange while it touches the paddle), the predicted ball path, the planned
intercept (ball there, disc centre, face normal), the paddle's live face
normal and a highlight ring on the disc during contact. The page has viser's
play/pause, scrub and speed controls; the camera frames the catch.

The playback time can be set from the URL: ``replay.html#t=0.42`` (seconds of
episode time) seeks there and pauses; changing the hash seeks again, and
``window.paddlecatchReplay.seek(t)`` does the same from a script.
``window.paddlecatchReplay`` also holds ``duration`` [s], ``camera``
(position, look_at [m, world], vertical fov [rad]) and ``seekedTo`` (the
last time sought, or null).

World frame = robot base frame, z up, SI units throughout.
"""

from __future__ import annotations

import contextlib
import io
import itertools
import json
import tempfile
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from paddlecatch.exceptions import PaddlecatchError
from paddlecatch.recording import load_episode
from paddlecatch.robot.paddle import PaddleGeometry
from paddlecatch.robot.urdf import compose_urdf

REPLAY_NAME = "replay.html"
PHASE_NAMES = ("waiting", "intercept", "decelerate", "level & hold", "frozen", "settle")


def phase_name(phase) -> str:
    """The name of a recorded ``phase`` value (its number when unknown)."""
    k = int(phase)
    return PHASE_NAMES[k] if 0 <= k < len(PHASE_NAMES) else str(k)
FRAME_RATE_HZ = 100.0  # replay frames per second of episode time
JOINT_NAMES = tuple(f"panda_joint{i}" for i in range(1, 8))

BALL_RGB = (214, 232, 40)         # tennis-ball yellow
CONTACT_RGB = (255, 120, 0)       # ball, ring and trail while touching the paddle
BODY_HIT_RGB = (220, 30, 160)  # the ball while it touches a link, the hand or a finger
TRAIL_RGB = (150, 160, 40)
PATH_RGB = (40, 110, 230)         # predicted ball path
INTERCEPT_RGB = (40, 110, 230)
NORMAL_RGB = (220, 30, 160)       # face normals (live and planned)
NORMAL_LENGTH = 0.15              # [m]


class MissingDependency(PaddlecatchError, ImportError):
    """A Python package of the ``viz`` extra is not installed."""

    def __init__(self, package: str) -> None:
        self.package = package
        super().__init__(f"{package} is not installed: pip install 'paddlecatch[viz]'")


def require_viser():
    """The ``viser`` module, or :class:`MissingDependency`.

    Also checks ``yourdfpy`` (URDF loading for ``viser.extras.ViserUrdf``) and
    ``collada`` (pycollada: trimesh reads the Panda's DAE meshes with it).
    """
    try:
        import collada  # noqa: F401
        import viser
        import yourdfpy  # noqa: F401
    except ImportError as exc:
        raise MissingDependency(exc.name or "viser") from exc
    return viser


@dataclass(frozen=True)
class CatchFraming:
    """A camera that frames the catch.

    Attributes:
        position: (3,) camera position [m, world].
        look_at: (3,) point it looks at [m, world].
        fov: vertical field of view [rad].
    """

    position: np.ndarray
    look_at: np.ndarray
    fov: float = np.deg2rad(45.0)

    @property
    def distance(self) -> float:
        """Distance camera-target [m]."""
        return float(np.linalg.norm(self.position - self.look_at))

    @property
    def azimuth_deg(self) -> float:
        """Azimuth of the viewing direction (target - camera) in the xy plane [deg]."""
        d = self.look_at - self.position
        return float(np.degrees(np.arctan2(d[1], d[0])))

    @property
    def elevation_deg(self) -> float:
        """Elevation of the viewing direction [deg] (negative: looking down)."""
        d = self.look_at - self.position
        return float(np.degrees(np.arcsin(d[2] / np.linalg.norm(d))))


def frame_catch(data: dict[str, np.ndarray], aspect: float = 4 / 3) -> CatchFraming:
    """A camera looking across the ball's flight at the robot and the catch.

    The target is the centre of the box holding the robot's column, the ball's
    path and the intercept; the camera looks horizontally across the ball's
    horizontal travel (from the side of the robot's +x / -y quadrant),
    15 deg from above, far enough for the box's bounding sphere to fit.

    Args:
        data: the arrays of ``episode.npz``.
        aspect: image width / height [-].
    """
    points = [np.array([[0.0, 0.0, 0.0], [0.0, 0.0, 1.0]]), data["ball_pos"], data["tip_pos"]]
    p_int = np.asarray(data.get("intercept_p", np.full(3, np.nan)), dtype=float)
    if np.all(np.isfinite(p_int)):
        points.append(p_int[None])
    cloud = np.vstack(points)
    cloud = cloud[np.all(np.isfinite(cloud), axis=1)]
    cloud[:, 2] = np.maximum(cloud[:, 2], 0.0)  # ignore what happens below the floor
    lo, hi = cloud.min(axis=0), cloud.max(axis=0)
    centre = 0.5 * (lo + hi)
    radius = max(0.5 * float(np.linalg.norm(hi - lo)), 0.4)
    travel = data["ball_pos"][-1, :2] - data["ball_pos"][0, :2]
    if np.linalg.norm(travel) < 0.1:
        travel = np.array([1.0, 0.0])
    travel = travel / np.linalg.norm(travel)
    side = np.array([-travel[1], travel[0]])
    preferred = np.array([np.sqrt(0.5), -np.sqrt(0.5)])  # in front, on the robot's right
    side = side if side @ preferred >= 0 else -side
    side = side + 0.35 * preferred  # a little 3/4 view rather than a pure side view
    side /= np.linalg.norm(side)
    fov = np.deg2rad(45.0)
    half = min(fov, 2 * np.arctan(np.tan(fov / 2) * aspect)) / 2
    distance = 1.2 * radius / np.sin(half)
    elevation = np.deg2rad(15.0)
    direction = np.array([side[0] * np.cos(elevation), side[1] * np.cos(elevation),
                          np.sin(elevation)])
    return CatchFraming(position=centre + distance * direction, look_at=centre, fov=float(fov))


def frame_indices(t: np.ndarray, rate_hz: float = FRAME_RATE_HZ) -> np.ndarray:
    """Rows of the 1 ms recording to show at ``rate_hz`` (first and last included)."""
    if rate_hz <= 0:
        raise ValueError(f"rate_hz must be > 0, got {rate_hz}")
    times = np.arange(t[0], t[-1], 1.0 / rate_hz)
    rows = np.searchsorted(t, times - 1e-9)
    return np.unique(np.append(np.clip(rows, 0, len(t) - 1), len(t) - 1))


def paddle_geometry(summary: dict) -> PaddleGeometry:
    """The run's paddle: full geometry when the summary holds it, else radius and thickness."""
    if isinstance(summary.get("paddle"), dict):
        return PaddleGeometry(**summary["paddle"])
    return PaddleGeometry(radius=summary["paddle_radius"], thickness=summary["paddle_thickness"])


def _wxyz(rotation: np.ndarray) -> np.ndarray:
    import viser.transforms as vtf

    return vtf.SO3.from_matrix(np.asarray(rotation)).wxyz


def _arrow(p_start: np.ndarray, direction: np.ndarray) -> np.ndarray:
    """(1, 2, 3) arrow points from ``p_start`` along unit ``direction``."""
    return np.array([[p_start, p_start + NORMAL_LENGTH * direction]], dtype=np.float32)


class ReplayScene:
    """The replay's scene on a viser server; :meth:`show` moves it to one row.

    Args:
        server: a ``viser.ViserServer``.
        data: arrays of ``episode.npz``; summary: ``summary.json``.
        rows: rows of ``data`` the trail is built from (e.g. :func:`frame_indices`).
    """

    def __init__(self, server, data: dict[str, np.ndarray], summary: dict,
                 rows: np.ndarray) -> None:
        from viser.extras import ViserUrdf

        self.data, self.rows = data, np.asarray(rows)
        self.framing = frame_catch(data)
        scene = server.scene
        scene.set_up_direction("+z")
        scene.add_grid("/floor", width=4.0, height=4.0, cell_size=0.1, section_size=0.5,
                       plane_color=(235, 235, 232), plane_opacity=1.0, shadow_opacity=0.2)
        urdf = _load_urdf(paddle_geometry(summary))
        self.robot = ViserUrdf(server, urdf, root_node_name="/robot")
        self.joint_order = _joint_order(self.robot.get_actuated_joint_names())
        r_ball = float(summary["ball_radius"])
        self.ball = scene.add_icosphere("/ball", radius=r_ball, color=BALL_RGB, subdivisions=3)
        self.trail = scene.add_line_segments("/ball_trail", np.zeros((1, 2, 3)), TRAIL_RGB,
                                             thickness=0.006)
        self.contact_trail = scene.add_line_segments(
            "/ball_trail_contact", np.zeros((1, 2, 3)), CONTACT_RGB, thickness=0.01)
        self.tip = scene.add_frame("/tip", show_axes=False)
        r_ring = float(summary["paddle_radius"]) * 1.08
        self.ring = scene.add_cylinder(
            "/tip/contact_ring", radius=r_ring, height=float(summary["paddle_thickness"]) * 1.3,
            color=CONTACT_RGB, opacity=0.55, visible=False, wxyz=_wxyz(np.eye(3)))
        self.normal = scene.add_arrows("/paddle_normal", _arrow(np.zeros(3), np.array([0, 0, 1.0])),
                                       NORMAL_RGB, shaft_radius=0.004, head_radius=0.01,
                                       head_length=0.025)
        self._add_plan(scene, r_ball)
        self._segments = self._trail_segments()
        self._contact_seg = data["contact"][self.rows[1:]] | data["contact"][self.rows[:-1]]

    def _add_plan(self, scene, r_ball: float) -> None:
        data = self.data
        path = np.asarray(data["predicted_ball_pos"], dtype=np.float32)
        path = path[np.all(np.isfinite(path), axis=1)]
        path = path[path[:, 2] >= -0.05]
        if len(path) >= 2:
            path = path[:: max(1, len(path) // 300)]
            scene.add_line_segments("/plan/predicted_path", np.stack([path[:-1], path[1:]], 1),
                                    PATH_RGB, thickness=0.006)
        p_ball, p_tip, n = (np.asarray(data[k], dtype=float)
                            for k in ("intercept_p", "intercept_tip", "intercept_normal"))
        if np.all(np.isfinite(p_ball)):
            scene.add_icosphere("/plan/intercept_ball", radius=r_ball, color=INTERCEPT_RGB,
                                opacity=0.35, position=p_ball)
        if np.all(np.isfinite(p_tip)) and np.all(np.isfinite(n)):
            scene.add_icosphere("/plan/intercept_tip", radius=0.008, color=INTERCEPT_RGB,
                                position=p_tip)
            scene.add_arrows("/plan/intercept_normal", _arrow(p_tip, n / np.linalg.norm(n)),
                             INTERCEPT_RGB, shaft_radius=0.004, head_radius=0.01,
                             head_length=0.025)

    def _trail_segments(self) -> np.ndarray:
        p = self.data["ball_pos"][self.rows].astype(np.float32)
        return np.stack([p[:-1], p[1:]], axis=1)

    def show(self, row: int) -> None:
        """Put the robot, ball, trail, normal and contact ring at recording row ``row``."""
        d = self.data
        self.robot.update_cfg(np.asarray(d["q"][row])[self.joint_order])
        self.ball.position = d["ball_pos"][row]
        touching = bool(d["contact"][row])
        struck = "body_gap" in d and bool(d["body_gap"][row] <= 0.0)
        self.ball.color = BODY_HIT_RGB if struck else CONTACT_RGB if touching else BALL_RGB
        self.ring.visible = touching
        self.tip.position = d["tip_pos"][row]
        self.tip.wxyz = _wxyz(d["tip_rot"][row])
        self.normal.points = _arrow(d["tip_pos"][row], d["tip_rot"][row][:, 2])
        n = int(np.searchsorted(self.rows, row, side="right")) - 1  # segments ending by row
        segs, hot = self._segments[:n], self._contact_seg[:n]
        self.trail.points = segs if n > 0 else np.zeros((1, 2, 3), np.float32)
        self.contact_trail.points = segs[hot] if hot.any() else np.zeros((1, 2, 3), np.float32)


def _joint_order(names: tuple[str, ...]) -> np.ndarray:
    """Indices into q (panda_joint1..7) in the order of the URDF's actuated joints."""
    missing = [n for n in names if n not in JOINT_NAMES]
    if missing or len(names) != len(JOINT_NAMES):
        raise ValueError(f"unexpected actuated joints {names}; expected {JOINT_NAMES}")
    return np.array([JOINT_NAMES.index(n) for n in names])


def _load_urdf(paddle: PaddleGeometry):
    """The composed robot as a yourdfpy URDF with its visual meshes loaded."""
    import yourdfpy

    with tempfile.TemporaryDirectory(prefix="paddlecatch-urdf-") as tmp:
        path = Path(tmp) / "panda_paddle.urdf"
        path.write_text(compose_urdf(paddle, mesh_paths="absolute"))
        return yourdfpy.URDF.load(str(path), build_scene_graph=True, load_meshes=True,
                                  build_collision_scene_graph=False, load_collision_meshes=False)


def quiet_server(port: int = 0, host: str = "127.0.0.1"):
    """A viser server on ``host`` (an OS-chosen free port by default), without its banner."""
    viser = require_viser()
    with contextlib.redirect_stdout(io.StringIO()):
        return viser.ViserServer(host=host, port=port, verbose=False)


def _stop(server) -> None:
    with contextlib.redirect_stdout(io.StringIO()):
        server.stop()


def set_camera(server, framing: CatchFraming) -> None:
    """Make ``framing`` the initial (and "reset view") camera."""
    cam = server.initial_camera
    cam.fov = framing.fov
    cam.position = tuple(framing.position)
    cam.look_at = tuple(framing.look_at)
    cam.up = (0.0, 0.0, 1.0)


def write_replay(run_dir: str | Path, rate_hz: float = FRAME_RATE_HZ) -> Path:
    """Write ``run_dir/replay.html`` from the run's ``episode.npz`` and ``summary.json``.

    Args:
        run_dir: a run folder (as written by ``paddlecatch run``).
        rate_hz: replay frames per second of episode time (the recording has 1000).

    Returns:
        The path of ``replay.html`` (about 3-4 MB: the meshes dominate).
    """
    run_dir = Path(run_dir)
    data, summary = load_episode(run_dir)
    rows = frame_indices(data["t"], rate_hz)
    server = quiet_server()
    try:
        scene = ReplayScene(server, data, summary, rows)
        set_camera(server, scene.framing)
        scene.show(int(rows[0]))
        serializer = server.get_scene_serializer()
        for prev, row in itertools.pairwise(rows):
            serializer.insert_sleep(float(data["t"][row] - data["t"][prev]))
            scene.show(int(row))
        html = serializer.as_html(dark_mode=False)
    finally:
        _stop(server)
    html = _inject_time_control(html, float(data["t"][rows[-1]] - data["t"][rows[0]]),
                                scene.framing)
    out = run_dir / REPLAY_NAME
    tmp = out.with_name(f".{out.name}.tmp")
    tmp.write_text(html, encoding="utf-8")
    tmp.replace(out)
    return out


def _inject_time_control(html: str, duration: float, framing: CatchFraming) -> str:
    """Add the ``#t=`` seek hook (see the module docstring) before ``</body>``."""
    info = json.dumps({
        "duration": duration,
        "camera": {"position": framing.position.tolist(), "look_at": framing.look_at.tolist(),
                   "fov": framing.fov},
    })
    script = _SEEK_JS.replace("__INFO__", info)
    end = html.rindex("</body>")
    return html[:end] + script + html[end:]


# Seeks by typing into viser's playback time box (a React-controlled input), which
# pauses playback at that time; the time box appears once the recording is decoded.
_SEEK_JS = """<script>
(function () {
  var api = Object.assign(__INFO__, {seekedTo: null});
  window.paddlecatchReplay = api;
  function timeBox() {
    var box = document.querySelector(".mantine-NumberInput-input");
    return box && box.offsetParent !== null ? box : null;
  }
  function type(box, text) {
    var setter = Object.getOwnPropertyDescriptor(HTMLInputElement.prototype, "value").set;
    box.focus();
    setter.call(box, text);
    box.dispatchEvent(new Event("input", {bubbles: true}));
    box.blur();
  }
  api.seek = function (t) {
    t = Math.min(Math.max(Number(t), 0), api.duration - 1e-3);
    return new Promise(function (resolve) {
      (function attempt() {
        var box = timeBox();
        if (!box) { setTimeout(attempt, 50); return; }
        type(box, t.toFixed(3));
        api.seekedTo = t;
        resolve(t);
      })();
    });
  };
  function fromHash() {
    var m = /(?:^|[#&?])t=([0-9.eE+-]+)/.exec(location.hash);
    if (m && isFinite(parseFloat(m[1]))) api.seek(parseFloat(m[1]));
  }
  window.addEventListener("hashchange", fromHash);
  fromHash();
})();
</script>
"""
