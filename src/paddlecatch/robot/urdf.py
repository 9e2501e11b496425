"""Compose one URDF of the whole robot: Panda arm + hand (example-robot-data),
fingers locked on the paddle handle, and the paddle with its tip frames.

The result is a plain URDF string: the arm's meshes are referenced as
``package://example-robot-data/...`` (resolvable by ROS tools, Pinocchio with
``package_dirs`` and most viewers) or, with ``mesh_paths="absolute"``, as
absolute file paths (for tools that do not resolve packages).
"""

from __future__ import annotations

import re
from functools import lru_cache
from importlib import metadata
from pathlib import Path

import numpy as np

from paddlecatch.exceptions import ModelError
from paddlecatch.robot.paddle import R_HAND_TIP, R_TIP_BACK, PaddleGeometry

PANDA_URDF_RELATIVE = "robots/panda_description/urdf/panda.urdf"
PACKAGE_PREFIX = "package://example-robot-data/"

TIP_FRAME = "paddle_tip"
BACK_FACE_FRAME = "paddle_tip_back"
HAND_FRAME = "panda_hand"


@lru_cache(maxsize=1)
def example_robot_data_dir() -> Path:
    """Directory that holds example-robot-data's ``robots/`` folder.

    Looks in the installed ``example-robot-data`` distribution (the PyPI wheel
    puts it under ``cmeel.prefix/share/example-robot-data``).

    Raises:
        ModelError: when the package is not installed.
    """
    try:
        dist = metadata.distribution("example-robot-data")
    except metadata.PackageNotFoundError as exc:
        raise ModelError(
            "example-robot-data is not installed: pip install example-robot-data"
        ) from exc
    for entry in dist.files or ():
        text = str(entry).replace("\\", "/")
        if text.endswith(PANDA_URDF_RELATIVE):
            urdf = Path(str(dist.locate_file(entry)))
            return urdf.parents[3]
    raise ModelError("example-robot-data is installed but holds no panda.urdf")


def package_dirs() -> list[str]:
    """Search path under which ``package://example-robot-data/`` resolves."""
    return [str(example_robot_data_dir().parent)]


def _rpy(rotation: np.ndarray) -> str:
    """URDF roll-pitch-yaw (R = Rz(yaw) Ry(pitch) Rx(roll)) of a rotation matrix."""
    pitch = np.arcsin(-np.clip(rotation[2, 0], -1.0, 1.0))
    if abs(np.cos(pitch)) > 1e-9:
        roll = np.arctan2(rotation[2, 1], rotation[2, 2])
        yaw = np.arctan2(rotation[1, 0], rotation[0, 0])
    else:  # gimbal lock: put everything in yaw
        roll = 0.0
        yaw = np.arctan2(-rotation[0, 1], rotation[1, 1])
    return f"{roll:.17g} {pitch:.17g} {yaw:.17g}"


def _box_inertia(mass: float, sx: float, sy: float, sz: float) -> str:
    ixx = mass * (sy**2 + sz**2) / 12
    iyy = mass * (sx**2 + sz**2) / 12
    izz = mass * (sx**2 + sy**2) / 12
    return f'<inertia ixx="{ixx:.6g}" ixy="0" ixz="0" iyy="{iyy:.6g}" iyz="0" izz="{izz:.6g}"/>'


def _paddle_xml(paddle: PaddleGeometry) -> str:
    """URDF links and joints of the handle, the disc and the two face frames."""
    hl, hw, ht = paddle.handle_length, paddle.handle_width, paddle.handle_thickness
    handle_centre = paddle.handle_start + 0.5 * hl
    r, h, m = paddle.radius, paddle.thickness, paddle.disc_mass
    disc_i = (m * (3 * r**2 + h**2) / 12, m * (3 * r**2 + h**2) / 12, m * r**2 / 2)
    box = f'<box size="{hw} {ht} {hl}"/>'
    cyl = f'<cylinder radius="{r}" length="{h}"/>'
    return f"""
    <!-- paddle: handle gripped between the fingers (faces normal to hand y) -->
    <link name="paddle_handle">
        <visual><origin xyz="0 0 {handle_centre}" rpy="0 0 0"/><geometry>{box}</geometry>
            <material name="paddle_wood"><color rgba="0.72 0.52 0.30 1"/></material></visual>
        <collision><origin xyz="0 0 {handle_centre}" rpy="0 0 0"/><geometry>{box}</geometry></collision>
        <inertial><origin xyz="0 0 {handle_centre}" rpy="0 0 0"/><mass value="{paddle.handle_mass}"/>
            {_box_inertia(paddle.handle_mass, hw, ht, hl)}</inertial>
    </link>
    <joint name="paddle_handle_joint" type="fixed">
        <parent link="{HAND_FRAME}"/><child link="paddle_handle"/>
        <origin xyz="0 0 0" rpy="0 0 0"/>
    </joint>
    <!-- the disc; its link frame is the tip frame: origin at the disc centre, z the front face normal -->
    <link name="{TIP_FRAME}">
        <visual><origin xyz="0 0 0" rpy="0 0 0"/><geometry>{cyl}</geometry>
            <material name="paddle_rubber"><color rgba="0.80 0.10 0.10 1"/></material></visual>
        <collision><origin xyz="0 0 0" rpy="0 0 0"/><geometry>{cyl}</geometry></collision>
        <inertial><origin xyz="0 0 0" rpy="0 0 0"/><mass value="{m}"/>
            <inertia ixx="{disc_i[0]:.6g}" ixy="0" ixz="0" iyy="{disc_i[1]:.6g}" iyz="0" izz="{disc_i[2]:.6g}"/></inertial>
    </link>
    <joint name="paddle_disc_joint" type="fixed">
        <parent link="paddle_handle"/><child link="{TIP_FRAME}"/>
        <origin xyz="0 0 {paddle.tip_offset_hand:.17g}" rpy="{_rpy(R_HAND_TIP)}"/>
    </joint>
    <!-- back face frame: z the back face normal -->
    <link name="{BACK_FACE_FRAME}"/>
    <joint name="paddle_back_face_joint" type="fixed">
        <parent link="{TIP_FRAME}"/><child link="{BACK_FACE_FRAME}"/>
        <origin xyz="0 0 0" rpy="{_rpy(R_TIP_BACK)}"/>
    </joint>
"""


def _lock_finger(xml: str, joint: str, opening: float, axis_sign: float) -> str:
    """Turn a prismatic finger joint into a fixed joint at ``opening`` [m]."""
    pattern = re.compile(rf'<joint name="{joint}" type="prismatic">(.*?)</joint>', re.DOTALL)
    match = pattern.search(xml)
    if match is None:
        raise ModelError(f"panda.urdf has no prismatic joint {joint}")
    body = match.group(1)
    parent = re.search(r'<parent link="([^"]+)"', body)
    child = re.search(r'<child link="([^"]+)"', body)
    origin = re.search(r'<origin rpy="([^"]+)" xyz="([^"]+)"', body)
    if not (parent and child and origin):
        raise ModelError(f"cannot parse joint {joint} in panda.urdf")
    x, y, z = (float(v) for v in origin.group(2).split())
    y += axis_sign * opening
    fixed = (
        f'<joint name="{joint}" type="fixed">\n'
        f'        <parent link="{parent.group(1)}"/>\n        <child link="{child.group(1)}"/>\n'
        f'        <origin rpy="{origin.group(1)}" xyz="{x:.17g} {y:.17g} {z:.17g}"/>\n    </joint>'
    )
    return xml[: match.start()] + fixed + xml[match.end():]


def compose_urdf(paddle: PaddleGeometry | None = None, mesh_paths: str = "package") -> str:
    """The whole robot as one URDF string.

    Args:
        paddle: paddle geometry (defaults to :class:`PaddleGeometry`).
        mesh_paths: ``"package"`` keeps ``package://example-robot-data/`` URIs;
            ``"absolute"`` writes absolute file paths.
    """
    paddle = paddle or PaddleGeometry()
    if mesh_paths not in ("package", "absolute"):
        raise ValueError("mesh_paths must be 'package' or 'absolute'")
    root = example_robot_data_dir()
    xml = (root / PANDA_URDF_RELATIVE).read_text()
    xml = re.sub(r"<!--.*?-->", "", xml, flags=re.DOTALL)
    xml = xml.replace('<robot name="panda"', '<robot name="panda_paddle"', 1)
    xml = _lock_finger(xml, "panda_finger_joint1", paddle.finger_opening, +1.0)
    xml = _lock_finger(xml, "panda_finger_joint2", paddle.finger_opening, -1.0)
    xml = re.sub(r"\s*<mimic[^>]*/>", "", xml)
    xml = xml.replace("</robot>", _paddle_xml(paddle) + "</robot>")
    if mesh_paths == "absolute":
        xml = xml.replace(PACKAGE_PREFIX, str(root) + "/")
    return xml


# Keep link names, keep the STL paths absolute, and do not merge the fixed
# paddle links into the hand (``paddle_tip`` and ``paddle_handle`` stay bodies).
_MUJOCO_URDF_OPTIONS = (
    '<mujoco><compiler strippath="false" fusestatic="false" discardvisual="false" '
    'balanceinertia="true"/></mujoco>'
)


def mujoco_urdf(paddle: PaddleGeometry | None = None) -> str:
    """The composed URDF, made loadable by MuJoCo: no DAE visuals (MuJoCo reads
    only the arm's STL collision meshes), absolute mesh paths, and the fixed
    paddle links kept as bodies (``fusestatic="false"``)."""
    xml = compose_urdf(paddle, mesh_paths="absolute")
    xml = re.sub(r"<visual>.*?</visual>", "", xml, flags=re.DOTALL)
    return re.sub(r"(<robot [^>]*>)", r"\1" + _MUJOCO_URDF_OPTIONS, xml, count=1)


#: MuJoCo's URDF extension (its URDF parser reads ``<mujoco><compiler .../></mujoco>``
#: inside ``<robot>``; other URDF readers ignore it): keep the fixed links as bodies
#: (``paddle_tip``, ``paddle_handle``: MuJoCo's default ``fusestatic`` merges them into
#: the hand), keep the mesh paths as written (the default ``strippath`` drops their
#: folders), and skip the visual geometry (the Panda's visual meshes are DAE, which
#: MuJoCo cannot read; the STL collision meshes remain).
MUJOCO_COMPILER_HINT = (
    '<mujoco><compiler fusestatic="false" discardvisual="true" strippath="false" '
    'balanceinertia="true"/></mujoco>'
)


def with_mujoco_hint(xml: str) -> str:
    """The URDF with :data:`MUJOCO_COMPILER_HINT` as the first element of ``<robot>``."""
    return re.sub(r"(<robot [^>]*>)", lambda m: m.group(1) + MUJOCO_COMPILER_HINT, xml, count=1)


def mesh_filenames(xml: str) -> list[str]:
    """The distinct mesh ``filename`` attributes of a URDF, in order of appearance."""
    return list(dict.fromkeys(re.findall(r'<mesh[^>]*\sfilename="([^"]+)"', xml)))


def write_urdf(path: str | Path, paddle: PaddleGeometry | None = None,
               mesh_paths: str = "absolute") -> Path:
    """Write the composed URDF (with :data:`MUJOCO_COMPILER_HINT`) to ``path`` and return it."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text(with_mujoco_hint(compose_urdf(paddle, mesh_paths)))
    return path
