"""A run folder as an MCAP file of ROS 2 messages (Foxglove, ``ros2 bag info``/``play``, RViz).

Frames: ``world`` is the robot's base frame (``panda_link0``, z up), the others
are the URDF's links (:func:`paddlecatch.robot.urdf.compose_urdf` with the run's
paddle) and ``ball``. SI units.

============================  ==================================  ==========================
topic                         type                                messages
============================  ==================================  ==========================
``/joint_states``             ``sensor_msgs/msg/JointState``      one per exported step
``/tf``                       ``tf2_msgs/msg/TFMessage``          one per exported step
``/markers``                  ``visualization_msgs/msg/MarkerArray``  one per exported step
``/tf_static`` (latched)      ``tf2_msgs/msg/TFMessage``          one, at t = 0
``/robot_description``        ``std_msgs/msg/String``             one, at t = 0
(latched)
============================  ==================================  ==========================

* ``/joint_states``: ``panda_joint1..7`` (the URDF's names), position [rad] and
  velocity [rad/s] as recorded, no effort.
* ``/tf``: ``panda_link{i-1} -> panda_link{i}`` of the seven arm joints (what
  ``robot_state_publisher`` would publish) and ``world -> ball`` (the ball's
  centre; identity rotation: the recording holds its spin, not its attitude).
* ``/tf_static``: ``world -> panda_link0`` (identity) and every fixed joint of the
  URDF: link 8, the hand, its TCP, the locked fingers, ``paddle_handle``,
  ``paddle_tip`` (the disc centre, z the front face normal), ``paddle_tip_back``.
* ``/markers`` (in ``world``): namespace ``ball`` (a sphere of the ball's
  diameter, orange while it touches the paddle, tennis yellow otherwise),
  ``paddle`` (a cylinder of the disc at the recorded tip pose), ``predicted_path``
  (a line strip of the plan's predicted ball path, every ``PATH_STRIDE`` samples,
  10 ms) and ``intercept`` (a small sphere at the planned meeting point, when the
  plan found one). Every message carries all of them (lifetime 0), so a viewer
  that seeks shows the path at once.
* ``/robot_description``: the URDF with ``package://example-robot-data/`` mesh
  URIs (the ROS convention: RViz resolves them with ``ros-$ROS_DISTRO-example-robot-data``
  installed, Foxglove with that package on its ROS package path).

Time: the episode's simulated time ``t`` from 0. Log time, publish time and
header stamps are ``t`` in nanoseconds from the epoch 0, so a viewer's wall-clock
display reads 1970-01-01 00:00:00 at the throw. Rate: every recorded step (the
recording's 1000 Hz) or ``rate_hz``, the recording's rate divided by a whole
number (every k-th step from the first).
"""

from __future__ import annotations

import os
import zipfile
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from paddlecatch.exceptions import ConfigError, ModelError, RecordingError
from paddlecatch.export.quaternions import quat_from_matrix
from paddlecatch.export.ros2_mcap import Ros2McapWriter
from paddlecatch.export.urdf_tree import ROTATING, root_link, urdf_joints
from paddlecatch.robot.limits import JOINT_NAMES
from paddlecatch.robot.urdf import compose_urdf

MCAP_NAME = "episode.mcap"
WORLD_FRAME, BALL_FRAME = "world", "ball"
PATH_STRIDE = 10  # predicted path samples (1 ms apart) per line-strip point
PATH_WIDTH = 0.005  # m: the line strip's width
INTERCEPT_DIAMETER = 0.02  # m
BALL_RGBA, BALL_CONTACT_RGBA = (0.80, 0.93, 0.20, 1.0), (1.00, 0.55, 0.00, 1.0)
PADDLE_RGBA, PATH_RGBA, INTERCEPT_RGBA = (0.80, 0.10, 0.10, 1.0), (0.20, 0.60, 1.00, 0.8), \
    (1.0, 1.0, 1.0, 1.0)
MARKER_SPHERE, MARKER_CYLINDER, MARKER_LINE_STRIP = 2, 3, 4

TOPICS = {  # topic: (type, latched)
    "/robot_description": ("std_msgs/msg/String", True),
    "/tf_static": ("tf2_msgs/msg/TFMessage", True),
    "/joint_states": ("sensor_msgs/msg/JointState", False),
    "/tf": ("tf2_msgs/msg/TFMessage", False),
    "/markers": ("visualization_msgs/msg/MarkerArray", False),
}
#: arrays the export needs beyond crosscheck.load_run's, and their row shapes
EXTRA_ARRAYS = {"tip_pos": (3,), "tip_rot": (3, 3), "contact": ()}


@dataclass(frozen=True)
class McapExport:
    """What was written: the file, messages per topic, the rate [Hz] and the span [s]."""

    path: Path
    counts: dict[str, int]
    rate_hz: float
    duration_s: float


def load_export_run(folder: str | Path) -> tuple[dict[str, np.ndarray], dict]:
    """The arrays and summary of a run folder, checked (``crosscheck.load_run`` plus the
    tip pose, the contact flags and the plan's predicted path and intercept).

    Raises:
        RecordingError: the folder or its files are missing or damaged.
    """
    from paddlecatch.crosscheck import load_run
    from paddlecatch.recording import NPZ_NAME

    data, summary = load_run(folder)
    npz_path = Path(folder) / NPZ_NAME
    n = len(data["t"])
    try:
        with np.load(npz_path) as npz:
            for key, row in EXTRA_ARRAYS.items():
                if key not in npz.files:
                    raise RecordingError(npz_path, f"lacks {key}")
                data[key] = np.asarray(npz[key])
                if data[key].shape != (n, *row):
                    raise RecordingError(npz_path, f"{key} has shape {data[key].shape}, "
                                                   f"not {(n, *row)}")
            path = npz["predicted_ball_pos"] if "predicted_ball_pos" in npz.files else None
            data["predicted_ball_pos"] = np.zeros((0, 3)) if path is None else np.asarray(path)
            point = npz["intercept_p"] if "intercept_p" in npz.files else np.full(3, np.nan)
            data["intercept_p"] = np.asarray(point, dtype=float).reshape(-1)
    except (OSError, ValueError, EOFError, zipfile.BadZipFile) as exc:
        raise RecordingError(npz_path, f"damaged ({exc})") from None
    if n < 2 or not np.all(np.isfinite(data["t"])) or np.any(np.diff(data["t"]) <= 0.0):
        raise RecordingError(npz_path, "t is not an increasing time line of two steps or more")
    return data, summary


def recording_rate_hz(t: np.ndarray) -> float:
    """Steps per second of a recording (its median step)."""
    return round(float(1.0 / np.median(np.diff(t))), 6)


def stride_for(rate_hz: float | None, recorded_hz: float) -> int:
    """Every how many steps to export for ``rate_hz`` (None: every step).

    Raises:
        ConfigError: ``rate_hz`` is not the recorded rate divided by a whole number.
    """
    if rate_hz is None:
        return 1
    k = recorded_hz / rate_hz if rate_hz > 0 else 0.0
    if rate_hz <= 0 or k < 1 - 1e-9 or abs(k - round(k)) > 1e-6 * k:
        examples = ", ".join(f"{recorded_hz / d:g}" for d in (1, 2, 4, 10, 20))
        raise ConfigError("--rate", f"{rate_hz:g} Hz is not the recording's {recorded_hz:g} Hz "
                                    "divided by a whole number", f"{examples} ...")
    return round(k)


def _stamp(t_ns: int) -> dict:
    return {"sec": t_ns // 1_000_000_000, "nanosec": t_ns % 1_000_000_000}


def _transform(stamp: dict, parent: str, child: str, p, q) -> dict:
    return {"header": {"stamp": stamp, "frame_id": parent}, "child_frame_id": child,
            "transform": {"translation": dict(zip("xyz", map(float, p))),
                          "rotation": dict(zip("xyzw", map(float, q)))}}


def _marker(header: dict, ns: str, kind: int, p, q, scale, rgba, points=()) -> dict:
    return {"header": header, "ns": ns, "id": 0, "type": kind, "action": 0,
            "pose": {"position": dict(zip("xyz", map(float, p))),
                     "orientation": dict(zip("xyzw", map(float, q)))},
            "scale": dict(zip("xyz", map(float, scale))), "color": dict(zip("rgba", rgba)),
            "points": list(points)}


class _Scene:
    """The run's messages: static ones and those of step k."""

    def __init__(self, data: dict[str, np.ndarray], summary: dict) -> None:
        from paddlecatch.crosscheck import run_parameters

        physics, paddle = run_parameters(summary)
        self.data = data
        self.urdf = compose_urdf(paddle, mesh_paths="package")
        joints = urdf_joints(self.urdf)
        self.root = root_link(joints)
        self.fixed = [j for j in joints if j.kind not in ROTATING]
        by_name = {j.name: j for j in joints if j.kind in ROTATING}
        missing = [name for name in JOINT_NAMES if name not in by_name]
        if missing or len(by_name) != len(JOINT_NAMES):
            raise ModelError(f"the URDF's moving joints are {sorted(by_name)}, "
                             f"not {list(JOINT_NAMES)}")
        self.arm = [by_name[name] for name in JOINT_NAMES]
        self.q_arm = np.stack([j.rotation(data["q"][:, i]) for i, j in enumerate(self.arm)], 1)
        self.q_tip = quat_from_matrix(data["tip_rot"])
        self.ball_d = 2.0 * physics.ball_radius
        self.disc = (2.0 * paddle.radius, 2.0 * paddle.radius, paddle.thickness)
        path = data["predicted_ball_pos"]
        path = path[np.all(np.isfinite(path), axis=1)]
        if len(path) > 1:
            path = np.vstack([path[::PATH_STRIDE], path[-1:]])
        self.path = [dict(zip("xyz", map(float, p))) for p in path]
        self.intercept = data["intercept_p"] if np.all(np.isfinite(data["intercept_p"])) \
            else None

    def static_tf(self, stamp: dict) -> dict:
        identity = ((0.0, 0.0, 0.0), (0.0, 0.0, 0.0, 1.0))
        transforms = [_transform(stamp, WORLD_FRAME, self.root, *identity)]
        transforms += [_transform(stamp, j.parent, j.child, j.p_parent_child, j.q_parent_origin)
                       for j in self.fixed]
        return {"transforms": transforms}

    def joint_state(self, k: int, stamp: dict) -> dict:
        return {"header": {"stamp": stamp, "frame_id": ""}, "name": list(JOINT_NAMES),
                "position": self.data["q"][k].tolist(), "velocity": self.data["dq"][k].tolist(),
                "effort": []}

    def tf(self, k: int, stamp: dict) -> dict:
        transforms = [_transform(stamp, j.parent, j.child, j.p_parent_child, self.q_arm[k, i])
                      for i, j in enumerate(self.arm)]
        transforms.append(_transform(stamp, WORLD_FRAME, BALL_FRAME, self.data["ball_pos"][k],
                                     (0.0, 0.0, 0.0, 1.0)))
        return {"transforms": transforms}

    def markers(self, k: int, stamp: dict) -> dict:
        header, identity = {"stamp": stamp, "frame_id": WORLD_FRAME}, (0.0, 0.0, 0.0, 1.0)
        ball_rgba = BALL_CONTACT_RGBA if self.data["contact"][k] else BALL_RGBA
        markers = [
            _marker(header, "ball", MARKER_SPHERE, self.data["ball_pos"][k], identity,
                    (self.ball_d,) * 3, ball_rgba),
            _marker(header, "paddle", MARKER_CYLINDER, self.data["tip_pos"][k], self.q_tip[k],
                    self.disc, PADDLE_RGBA),
            _marker(header, "predicted_path", MARKER_LINE_STRIP, (0.0, 0.0, 0.0), identity,
                    (PATH_WIDTH, 0.0, 0.0), PATH_RGBA, self.path),
        ]
        if self.intercept is not None:
            markers.append(_marker(header, "intercept", MARKER_SPHERE, self.intercept, identity,
                                   (INTERCEPT_DIAMETER,) * 3, INTERCEPT_RGBA))
        return {"markers": markers}


def _output_path(folder: Path, out: str | Path | None) -> Path:
    path = Path(out) if out is not None else folder / MCAP_NAME
    if path.is_dir():
        raise ConfigError("--out", f"{path} is a folder", "a file path such as DIR/episode.mcap")
    return path


def export_mcap(folder: str | Path, out: str | Path | None = None,
                rate_hz: float | None = None) -> McapExport:
    """Write the run in ``folder`` as an MCAP file (default ``folder/episode.mcap``).

    Raises:
        RecordingError: the run folder is missing or damaged; ConfigError: a bad
        ``rate_hz`` or ``out``; MissingDependency: mcap / mcap-ros2-support.
    """
    folder = Path(folder)
    data, summary = load_export_run(folder)
    recorded_hz = recording_rate_hz(data["t"])
    stride = stride_for(rate_hz, recorded_hz)
    path = _output_path(folder, out)
    scene = _Scene(data, summary)
    rows = range(0, len(data["t"]), stride)
    t_ns = np.round(data["t"] * 1e9).astype(np.int64)
    try:
        path.parent.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise ConfigError("--out", f"cannot create {path.parent} ({exc.strerror})") from None
    tmp = path.with_name(f".{path.name}.tmp")
    try:
        with open(tmp, "wb") as stream:
            writer = Ros2McapWriter(stream)
            for topic, (msgtype, latched) in TOPICS.items():
                writer.add_topic(topic, msgtype, latched)
            t0 = int(t_ns[0])
            writer.write("/robot_description", {"data": scene.urdf}, t0)
            writer.write("/tf_static", scene.static_tf(_stamp(t0)), t0)
            for k in rows:
                stamp = _stamp(int(t_ns[k]))
                writer.write("/joint_states", scene.joint_state(k, stamp), int(t_ns[k]))
                writer.write("/tf", scene.tf(k, stamp), int(t_ns[k]))
                writer.write("/markers", scene.markers(k, stamp), int(t_ns[k]))
            writer.finish()
        os.replace(tmp, path)
    except OSError as exc:
        raise ConfigError("--out", f"cannot write {path} ({exc.strerror})") from None
    finally:
        if tmp.exists():
            tmp.unlink()
    counts = {topic: (1 if latched else len(rows)) for topic, (_, latched) in TOPICS.items()}
    return McapExport(path, counts, recorded_hz / stride, float(data["t"][rows[-1]] - data["t"][0]))
