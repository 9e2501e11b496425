"""The kinematic tree of a URDF as ROS transforms: one per joint, parent link -> child link.

The transform of a joint is its ``<origin>`` followed by its motion: a rotation
by the joint angle about ``<axis>`` (revolute, continuous) or none (fixed).
Positions in metres, quaternions in ROS order ``(x, y, z, w)``; a link's frame is
its joint's frame, as URDF defines it (what ``robot_state_publisher`` publishes).
"""

from __future__ import annotations

import xml.etree.ElementTree as ET
from dataclasses import dataclass

import numpy as np

from paddlecatch.exceptions import ModelError
from paddlecatch.export.quaternions import quat_from_axis_angle, quat_from_rpy, quat_multiply

ROTATING = ("revolute", "continuous")


@dataclass(frozen=True)
class UrdfJoint:
    """One joint: ``p_parent_child`` [m] and ``q_parent_origin`` of its origin, its axis
    (unit, in the joint frame) and kind (``fixed``, ``revolute``, ``continuous``)."""

    name: str
    kind: str
    parent: str
    child: str
    p_parent_child: np.ndarray
    q_parent_origin: np.ndarray
    axis: np.ndarray

    def rotation(self, angle_rad: np.ndarray) -> np.ndarray:
        """Quaternions (N, 4) parent <- child at joint angles (N,) [rad]."""
        return quat_multiply(self.q_parent_origin, quat_from_axis_angle(self.axis, angle_rad))


def _floats(text: str | None, default: str, what: str) -> np.ndarray:
    try:
        values = np.array([float(v) for v in (text or default).split()])
    except ValueError:
        raise ModelError(f"URDF {what} is not three numbers: {text!r}") from None
    if values.shape != (3,):
        raise ModelError(f"URDF {what} is not three numbers: {text!r}")
    return values


def urdf_joints(xml: str) -> tuple[UrdfJoint, ...]:
    """The joints of a URDF string, in file order.

    Raises:
        ModelError: a joint of another kind (prismatic, floating, planar) or malformed.
    """
    robot = ET.fromstring(xml)
    joints = []
    for joint in robot.iter("joint"):
        name, kind = joint.get("name", ""), joint.get("type", "")
        if kind != "fixed" and kind not in ROTATING:
            raise ModelError(f"URDF joint {name} is {kind!r}: only fixed and revolute are exported")
        parent, child, origin = joint.find("parent"), joint.find("child"), joint.find("origin")
        if parent is None or child is None:
            raise ModelError(f"URDF joint {name} lacks its parent or child link")
        xyz = _floats(origin.get("xyz") if origin is not None else None, "0 0 0", f"{name} xyz")
        rpy = _floats(origin.get("rpy") if origin is not None else None, "0 0 0", f"{name} rpy")
        axis_el = joint.find("axis")
        axis = _floats(axis_el.get("xyz") if axis_el is not None else None, "1 0 0", f"{name} axis")
        joints.append(UrdfJoint(name, kind, parent.get("link", ""), child.get("link", ""), xyz,
                                quat_from_rpy(*rpy), axis / np.linalg.norm(axis)))
    return tuple(joints)


def root_link(joints: tuple[UrdfJoint, ...]) -> str:
    """The one link that is no joint's child."""
    children = {j.child for j in joints}
    roots = sorted({j.parent for j in joints} - children)
    if len(roots) != 1:
        raise ModelError(f"URDF has {len(roots)} root links ({', '.join(roots)}), not one")
    return roots[0]
