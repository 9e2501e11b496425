"""ROS 2 message definitions (``.msg`` text) of the exported topics, as MCAP ``ros2msg`` schemas.

An MCAP ``ros2msg`` schema is the type's own definition followed by every type
it depends on, each after a line of 80 ``=`` and a ``MSG: package/Type`` line
(what rosbag2 writes). The definitions are those of ROS 2 Humble and later
(field lines only; CDR depends on the fields, not the comments).
"""

from __future__ import annotations

import re

PRIMITIVES = frozenset({
    "bool", "byte", "char", "float32", "float64", "int8", "uint8", "int16", "uint16",
    "int32", "uint32", "int64", "uint64", "string", "wstring",
})
SEPARATOR = "=" * 80

#: "package/Type" -> the .msg text of the type
DEFINITIONS: dict[str, str] = {
    "builtin_interfaces/Time": "int32 sec\nuint32 nanosec\n",
    "builtin_interfaces/Duration": "int32 sec\nuint32 nanosec\n",
    "std_msgs/Header": "builtin_interfaces/Time stamp\nstring frame_id\n",
    "std_msgs/String": "string data\n",
    "std_msgs/ColorRGBA": "float32 r\nfloat32 g\nfloat32 b\nfloat32 a\n",
    "geometry_msgs/Vector3": "float64 x\nfloat64 y\nfloat64 z\n",
    "geometry_msgs/Point": "float64 x\nfloat64 y\nfloat64 z\n",
    "geometry_msgs/Quaternion": "float64 x 0\nfloat64 y 0\nfloat64 z 0\nfloat64 w 1\n",
    "geometry_msgs/Pose": "Point position\nQuaternion orientation\n",
    "geometry_msgs/Transform": "Vector3 translation\nQuaternion rotation\n",
    "geometry_msgs/TransformStamped":
        "std_msgs/Header header\nstring child_frame_id\nTransform transform\n",
    "tf2_msgs/TFMessage": "geometry_msgs/TransformStamped[] transforms\n",
    "sensor_msgs/JointState": "std_msgs/Header header\nstring[] name\nfloat64[] position\n"
                              "float64[] velocity\nfloat64[] effort\n",
    "sensor_msgs/CompressedImage": "std_msgs/Header header\nstring format\nuint8[] data\n",
    "visualization_msgs/UVCoordinate": "float32 u\nfloat32 v\n",
    "visualization_msgs/MeshFile": "string filename\nuint8[] data\n",
    "visualization_msgs/Marker": """int32 ARROW=0
int32 CUBE=1
int32 SPHERE=2
int32 CYLINDER=3
int32 LINE_STRIP=4
int32 LINE_LIST=5
int32 CUBE_LIST=6
int32 SPHERE_LIST=7
int32 POINTS=8
int32 TEXT_VIEW_FACING=9
int32 MESH_RESOURCE=10
int32 TRIANGLE_LIST=11
int32 ADD=0
int32 MODIFY=0
int32 DELETE=2
int32 DELETEALL=3
std_msgs/Header header
string ns
int32 id
int32 type
int32 action
geometry_msgs/Pose pose
geometry_msgs/Vector3 scale
std_msgs/ColorRGBA color
builtin_interfaces/Duration lifetime
bool frame_locked
geometry_msgs/Point[] points
std_msgs/ColorRGBA[] colors
string texture_resource
sensor_msgs/CompressedImage texture
UVCoordinate[] uv_coordinates
string text
string mesh_resource
MeshFile mesh_file
bool mesh_use_embedded_materials
""",
    "visualization_msgs/MarkerArray": "Marker[] markers\n",
}


def short_name(msgtype: str) -> str:
    """``package/msg/Type`` or ``package/Type`` -> ``package/Type``."""
    parts = msgtype.split("/")
    return f"{parts[0]}/{parts[-1]}"


def dependencies(name: str) -> list[str]:
    """The types a definition's fields use, resolved to ``package/Type``, in field order."""
    package = name.split("/")[0]
    found = []
    for line in DEFINITIONS[name].splitlines():
        tokens = line.split()
        if len(tokens) < 2 or "=" in tokens[1]:
            continue  # a blank line or a constant
        base = re.sub(r"\[.*\]$", "", tokens[0])
        if base in PRIMITIVES:
            continue
        found.append(base if "/" in base else f"{package}/{base}")
    return found


def schema_text(msgtype: str) -> str:
    """The ``ros2msg`` schema of a type: its definition, then each dependency once (depth first)."""
    root = short_name(msgtype)
    order: list[str] = []

    def visit(name: str) -> None:
        for dep in dependencies(name):
            if dep not in order:
                order.append(dep)
                visit(dep)

    visit(root)
    parts = [DEFINITIONS[root]]
    parts += [f"{SEPARATOR}\nMSG: {dep}\n{DEFINITIONS[dep]}" for dep in order]
    return "".join(parts)
