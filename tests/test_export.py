"""Exports that travel: the URDF folder loads with every mesh in MuJoCo, yourdfpy and Pinocchio
from wherever it is moved; the MCAP file reads back with the expected topics, schemas, counts and
values (joint positions, the tf chain to paddle_tip)."""

import re
import shutil
import sys

import numpy as np
import pinocchio as pin
import pytest

from paddlecatch.cli import main
from paddlecatch.export.quaternions import matrix_from_quat, quat_from_matrix
from paddlecatch.export.urdf_folder import URDF_NAME
from paddlecatch.robot.limits import JOINT_NAMES
from paddlecatch.robot.urdf import TIP_FRAME, mesh_filenames

MESH_SUFFIXES = (".dae", ".stl")


def _mesh_elements(xml: str, kind: str) -> int:
    """Mesh geometries inside <visual> or <collision> elements."""
    blocks = re.findall(rf"<{kind}>(.*?)</{kind}>", xml, flags=re.DOTALL)
    return sum("<mesh " in block for block in blocks)


@pytest.fixture(scope="module")
def urdf_dir(tmp_path_factory):
    """`paddlecatch urdf --out DIR`, then the folder moved elsewhere (relocatable)."""
    base = tmp_path_factory.mktemp("urdf")
    assert main(["urdf", "--out", str(base / "made")]) == 0
    moved = base / "elsewhere" / "robot"
    moved.parent.mkdir()
    shutil.move(str(base / "made"), moved)
    return moved


def test_urdf_folder_holds_its_meshes_under_relative_paths(urdf_dir):
    text = (urdf_dir / URDF_NAME).read_text()
    files = mesh_filenames(text)
    assert len(files) == 19  # 10 visual DAE (the fingers share one), 9 collision STL
    for name in files:
        assert name.startswith("meshes/") and (urdf_dir / name).is_file(), name
    assert "package://" not in text and "/site-packages/" not in text
    assert (urdf_dir / "meshes" / "LICENSE").is_file()
    assert '<compiler fusestatic="false"' in text


def test_urdf_folder_loads_in_mujoco_with_a_paddle_tip_body(urdf_dir):
    mujoco = pytest.importorskip("mujoco")
    text = (urdf_dir / URDF_NAME).read_text()
    model = mujoco.MjModel.from_xml_path(str(urdf_dir / URDF_NAME))
    assert mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_BODY, TIP_FRAME) >= 0
    assert mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_BODY, "paddle_handle") >= 0
    mesh_geoms = int(np.sum(model.geom_type == mujoco.mjtGeom.mjGEOM_MESH))
    assert model.nmesh == mesh_geoms == _mesh_elements(text, "collision") == 9
    assert model.nq == 7


@pytest.mark.filterwarnings("ignore::DeprecationWarning")  # yourdfpy's use of trimesh
def test_urdf_folder_loads_in_yourdfpy_with_every_mesh(urdf_dir):
    yourdfpy = pytest.importorskip("yourdfpy")
    path = urdf_dir / URDF_NAME
    text = path.read_text()
    urdf = yourdfpy.URDF.load(str(path), build_scene_graph=True, load_meshes=True,
                              force_mesh=True, build_collision_scene_graph=True,
                              load_collision_meshes=True, force_collision_mesh=True)
    for scene, kind in ((urdf.scene, "visual"), (urdf.collision_scene, "collision")):
        files = [g.metadata["file_path"] for g in scene.geometry.values()
                 if "file_path" in g.metadata]
        assert all(f.startswith(str(urdf_dir / "meshes" / kind)) for f in files), kind
        expected = {name for name in mesh_filenames(text) if f"/{kind}/" in name}
        assert {f[len(str(urdf_dir)) + 1:] for f in files} == expected, kind
    visual_meshes = [g for g in urdf.scene.geometry.values() if "file_path" in g.metadata]
    assert len(visual_meshes) == _mesh_elements(text, "visual") == 11  # one per <visual> mesh


def test_urdf_folder_loads_in_pinocchio_with_every_mesh(urdf_dir):
    path = urdf_dir / URDF_NAME
    text = path.read_text()
    model, collision, visual = pin.buildModelsFromUrdf(str(path), package_dirs=[str(urdf_dir)])
    assert model.nq == 7 and model.existFrame(TIP_FRAME)
    for geoms, kind in ((visual, "visual"), (collision, "collision")):
        paths = [g.meshPath for g in geoms.geometryObjects if g.meshPath.endswith(MESH_SUFFIXES)]
        assert len(paths) == _mesh_elements(text, kind)
        for mesh in paths:
            assert mesh.startswith(str(urdf_dir)) and (urdf_dir / mesh).is_file(), mesh
    assert visual.ngeoms == 13 and collision.ngeoms == 19


def test_urdf_file_stays_as_before_and_relative_copies_meshes_beside_it(tmp_path):
    assert main(["urdf", "--out", str(tmp_path / "a.urdf")]) == 0
    text = (tmp_path / "a.urdf").read_text()
    assert all(name.startswith("/") for name in mesh_filenames(text))  # absolute, as before
    assert not (tmp_path / "meshes").exists()
    assert main(["urdf", "--out", str(tmp_path / "b" / "r.urdf"), "--mesh-paths",
                 "relative"]) == 0
    text = (tmp_path / "b" / "r.urdf").read_text()
    assert all((tmp_path / "b" / name).is_file() for name in mesh_filenames(text))


@pytest.mark.parametrize("argv, message", [
    (["urdf", "--mesh-paths", "package"], "--mesh-paths: package applies to a single .urdf"),
    (["urdf", "--mesh-paths", "zip"], "invalid choice: 'zip'"),
])
def test_bad_urdf_arguments_exit_2(argv, message, tmp_path, capsys):
    with pytest.raises(SystemExit) as exc:
        raise SystemExit(main([*argv, "--out", str(tmp_path / "dir")]))
    assert exc.value.code == 2
    err = capsys.readouterr().err
    assert message in err and "Traceback" not in err
    assert not (tmp_path / "dir").exists()


# ---------------------------------------------------------------- MCAP

EXPECTED_TOPICS = {
    "/joint_states": "sensor_msgs/msg/JointState",
    "/tf": "tf2_msgs/msg/TFMessage",
    "/tf_static": "tf2_msgs/msg/TFMessage",
    "/markers": "visualization_msgs/msg/MarkerArray",
    "/robot_description": "std_msgs/msg/String",
}


@pytest.fixture(scope="module")
def run_dir(tmp_path_factory):
    out = tmp_path_factory.mktemp("export") / "drop"
    assert main(["run", "--out", str(out), "--no-plots", "--no-replay"]) == 0
    return out


def _read(path):
    reader_mod = pytest.importorskip("mcap.reader")
    decoder = pytest.importorskip("mcap_ros2.decoder")
    with open(path, "rb") as stream:
        reader = reader_mod.make_reader(stream, validate_crcs=True,
                                        decoder_factories=[decoder.DecoderFactory()])
        summary = reader.get_summary()
        profile = reader.get_header().profile
        messages = {}
        for _, channel, message, decoded in reader.iter_decoded_messages():
            messages.setdefault(channel.topic, []).append((message.log_time, decoded))
    return profile, summary, messages


@pytest.fixture(scope="module")
def mcap_read(run_dir):
    pytest.importorskip("mcap_ros2")
    assert main(["export", str(run_dir), "--format", "mcap"]) == 0
    return _read(run_dir / "episode.mcap")


def test_mcap_topics_schemas_and_counts(mcap_read, run_dir):
    profile, summary, messages = mcap_read
    n = len(np.load(run_dir / "episode.npz")["t"])
    assert profile == "ros2"
    channels = {c.topic: c for c in summary.channels.values()}
    assert {t: summary.schemas[c.schema_id].name for t, c in channels.items()} == EXPECTED_TOPICS
    for topic, channel in channels.items():
        assert channel.message_encoding == "cdr"
        assert summary.schemas[channel.schema_id].encoding == "ros2msg"
        latched = topic in ("/tf_static", "/robot_description")
        assert ("durability: 1" in channel.metadata["offered_qos_profiles"]) == latched
        expected = 1 if latched else n
        assert summary.statistics.channel_message_counts[channel.id] == expected, topic
        assert len(messages[topic]) == expected, topic


def test_mcap_joint_states_are_the_recording(mcap_read, run_dir):
    _, _, messages = mcap_read
    with np.load(run_dir / "episode.npz") as data:
        t, q, dq = data["t"], data["q"], data["dq"]
    states = [m for _, m in messages["/joint_states"]]
    assert all(tuple(m.name) == JOINT_NAMES for m in states)
    assert np.array_equal([m.position for m in states], q)
    assert np.array_equal([m.velocity for m in states], dq)
    log_ns = np.array([time for time, _ in messages["/joint_states"]])
    assert np.array_equal(log_ns, np.round(t * 1e9).astype(np.int64))
    stamps = np.array([m.header.stamp.sec * 10**9 + m.header.stamp.nanosec for m in states])
    assert np.array_equal(stamps, log_ns)


def _pose(transform):
    tr, rot = transform.translation, transform.rotation
    return np.array([tr.x, tr.y, tr.z]), matrix_from_quat([rot.x, rot.y, rot.z, rot.w])


def test_mcap_tf_chain_puts_paddle_tip_and_ball_where_recorded(mcap_read, run_dir):
    _, _, messages = mcap_read
    with np.load(run_dir / "episode.npz") as data:
        tip_pos, tip_rot, ball_pos = data["tip_pos"], data["tip_rot"], data["ball_pos"]
    static = {m.child_frame_id: m for m in messages["/tf_static"][0][1].transforms}
    assert static["panda_link0"].header.frame_id == "world"
    assert {"paddle_handle", TIP_FRAME, "paddle_tip_back", "panda_hand"} <= set(static)
    for k in (0, len(tip_pos) // 3, len(tip_pos) - 1):
        edges = dict(static)
        edges.update({m.child_frame_id: m for m in messages["/tf"][k][1].transforms})
        frame, p, rot = TIP_FRAME, np.zeros(3), np.eye(3)
        while frame != "world":  # compose child -> ... -> world
            p_edge, r_edge = _pose(edges[frame].transform)
            p, rot = r_edge @ p + p_edge, r_edge @ rot
            frame = edges[frame].header.frame_id
        assert np.allclose(p, tip_pos[k], atol=1e-9)
        assert np.allclose(rot, tip_rot[k], atol=1e-9)
        ball = edges["ball"]
        assert ball.header.frame_id == "world"
        assert np.allclose(_pose(ball.transform)[0], ball_pos[k], atol=1e-12)


def test_mcap_markers_ball_paddle_predicted_path(mcap_read, run_dir):
    _, _, messages = mcap_read
    with np.load(run_dir / "episode.npz") as data:
        k = int(np.flatnonzero(data["contact"])[0])
        ball_pos, tip_pos = data["ball_pos"][k], data["tip_pos"][k]
        path, intercept = data["predicted_ball_pos"], data["intercept_p"]
    markers = {m.ns: m for m in messages["/markers"][k][1].markers}
    assert set(markers) == {"ball", "paddle", "predicted_path", "intercept"}
    ball, paddle, line = markers["ball"], markers["paddle"], markers["predicted_path"]
    assert ball.type == 2 and paddle.type == 3 and line.type == 4
    assert all(m.header.frame_id == "world" for m in markers.values())
    position = ball.pose.position
    assert np.allclose([position.x, position.y, position.z], ball_pos)
    assert ball.scale.x == pytest.approx(2 * 0.0335) and ball.color.g < 0.7  # in contact
    position = paddle.pose.position
    assert np.allclose([position.x, position.y, position.z], tip_pos)
    assert paddle.scale.x == pytest.approx(0.18) and paddle.scale.z == pytest.approx(0.015)
    points = np.array([[p.x, p.y, p.z] for p in line.points])
    assert np.allclose(points[0], path[0]) and np.allclose(points[-1], path[-1])
    assert len(points) == len(path[::10]) + 1
    position = markers["intercept"].pose.position
    assert np.allclose([position.x, position.y, position.z], intercept)


def test_mcap_rate_decimates_and_out_names_the_file(run_dir, tmp_path, capsys):
    pytest.importorskip("mcap_ros2")
    out = tmp_path / "sub" / "catch.mcap"
    assert main(["export", str(run_dir), "--rate", "100", "--out", str(out)]) == 0
    assert "at 100 Hz" in capsys.readouterr().out
    _, _, messages = _read(out)
    with np.load(run_dir / "episode.npz") as data:
        t, q = data["t"][::10], data["q"][::10]
    assert len(messages["/joint_states"]) == len(messages["/markers"]) == len(t)
    assert np.array_equal([m.position for _, m in messages["/joint_states"]], q)
    assert np.array_equal([time for time, _ in messages["/tf"]], np.round(t * 1e9))


def test_mcap_without_an_intercept_has_no_intercept_marker(run_dir, tmp_path):
    pytest.importorskip("mcap_ros2")
    folder = tmp_path / "no-plan"
    shutil.copytree(run_dir, folder)
    with np.load(folder / "episode.npz") as npz:
        data = {key: npz[key] for key in npz.files}
    data["intercept_p"] = np.full(3, np.nan)
    np.savez_compressed(folder / "episode.npz", **data)
    assert main(["export", str(folder), "--rate", "50"]) == 0
    _, _, messages = _read(folder / "episode.mcap")
    assert {m.ns for m in messages["/markers"][0][1].markers} == {"ball", "paddle",
                                                                  "predicted_path"}


def _damaged(tmp_path, run_dir):
    folder = tmp_path / "damaged"
    shutil.copytree(run_dir, folder)
    (folder / "episode.npz").write_bytes(b"not a zip file")
    return folder


@pytest.mark.parametrize("case, message", [
    ("missing", "no such run folder"),
    ("empty", "holds no episode.npz"),
    ("damaged", "episode.npz: damaged"),
    ("rate", "--rate: 300 Hz is not the recording's 1000 Hz divided by a whole number"),
    ("out-is-folder", "--out:"),
])
def test_bad_export_input_exits_2_with_a_message(case, message, run_dir, tmp_path, capsys):
    folder, extra = {
        "missing": (tmp_path / "nosuch", []),
        "empty": (tmp_path, []),
        "damaged": (None, []),
        "rate": (run_dir, ["--rate", "300"]),
        "out-is-folder": (run_dir, ["--out", str(tmp_path)]),
    }[case]
    folder = _damaged(tmp_path, run_dir) if case == "damaged" else folder
    before = set(tmp_path.rglob("*"))
    assert main(["export", str(folder), *extra]) == 2
    err = capsys.readouterr().err
    assert message in err and "Traceback" not in err
    assert not [p for p in set(tmp_path.rglob("*")) - before if p.suffix == ".mcap"]


def test_export_without_the_ros_extra_names_the_install(run_dir, tmp_path, capsys, monkeypatch):
    monkeypatch.setitem(sys.modules, "mcap", None)
    assert main(["export", str(run_dir), "--out", str(tmp_path / "x.mcap")]) == 2
    assert "pip install 'paddlecatch[ros]'" in capsys.readouterr().err
    assert not (tmp_path / "x.mcap").exists()


def test_quaternions_round_trip():
    rng = np.random.default_rng(3)
    q = rng.normal(size=(200, 4))
    q /= np.linalg.norm(q, axis=1, keepdims=True)
    q *= np.sign(q[:, 3:])
    assert np.allclose(quat_from_matrix(matrix_from_quat(q)), q, atol=1e-12)
    half_turns = np.diag([1.0, -1.0, -1.0]), np.diag([-1.0, 1.0, -1.0]), np.diag([-1.0, -1.0, 1.0])
    for rot in half_turns:
        assert np.allclose(matrix_from_quat(quat_from_matrix(rot)), rot, atol=1e-12)
