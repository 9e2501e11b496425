"""The robot's exact collision geometry for the ball: the collision meshes' convex hulls.

The capsules of :mod:`paddlecatch.robot.collision` contain the meshes and are
fast, so the engine and the planner test against them; but they stand up to a
few cm proud of a link's hull at its ends, where a ball can graze a capsule and
miss the link. When a capsule reports a touch, :class:`RobotHulls` decides it
against the part itself: the convex hull of its collision mesh (what MuJoCo
collides with; the Panda's collision STLs are nearly convex), or its boxes
(fingers, handle), posed with Pinocchio and measured with Coal's signed
sphere distance (GJK / EPA). World = robot base frame, SI units.
"""

from __future__ import annotations

from functools import cached_property, lru_cache

import coal
import numpy as np
import pinocchio as pin

from paddlecatch.robot import collision_table
from paddlecatch.robot.collision import HANDLE_NAME, CollisionModel
from paddlecatch.robot.model import RobotModel
from paddlecatch.robot.paddle import PaddleGeometry
from paddlecatch.robot.urdf import package_dirs


class RobotHulls:
    """Convex hulls and boxes of the robot's parts, by capsule index.

    Args:
        robot: the robot (its paddle sizes the handle).
        collision: its capsule model (the part indices).
    """

    def __init__(self, robot: RobotModel, collision: CollisionModel) -> None:
        self.robot, self.collision = robot, collision
        self.model = robot.pin_model
        self.data = self.model.createData()
        self.geom = pin.buildGeomFromUrdfString(self.model, robot.urdf,
                                                pin.GeometryType.COLLISION,
                                                package_dirs=package_dirs())
        self.geom_data = pin.GeometryData(self.geom)
        self._q = None

    @cached_property
    def part_objects(self) -> tuple[tuple[int, ...], ...]:
        """The geometry objects (indices) of each capsule's part."""
        link_of = {name: link for name, link, *_ in collision_table.CAPSULES}
        link_of[HANDLE_NAME] = HANDLE_NAME
        frames = self.model.frames
        objects = []
        for name in self.collision.names:
            link = link_of[name]
            objects.append(tuple(i for i, obj in enumerate(self.geom.geometryObjects)
                                 if frames[obj.parentFrame].name == link))
            if not objects[-1]:
                raise ValueError(f"no collision geometry for {name!r} ({link})")
        return tuple(objects)

    @cached_property
    def shapes(self) -> tuple:
        """Each geometry object's Coal shape: a mesh's convex hull, a box as it is."""
        out = []
        for obj in self.geom.geometryObjects:
            shape = obj.geometry
            if isinstance(shape, coal.BVHModelBase):
                shape.buildConvexHull(True, "Qt")
                shape = shape.convex
            out.append(shape)
        return tuple(out)

    def pose(self, q: np.ndarray) -> None:
        """Place every part at configuration ``q`` (7,) [rad]."""
        q = np.asarray(q, dtype=float)
        if self._q is not None and np.array_equal(q, self._q):
            return
        pin.forwardKinematics(self.model, self.data, q)
        pin.updateGeometryPlacements(self.model, self.data, self.geom, self.geom_data)
        self._q = q.copy()

    def sphere_contact(self, part: int, p_world: np.ndarray, radius: float
                       ) -> tuple[float, np.ndarray, np.ndarray]:
        """A sphere at ``p_world`` [m] with ``radius`` [m] against capsule ``part``'s
        geometry at the pose of the last :meth:`pose`.

        Returns:
            the signed distance between the surfaces [m] (< 0: overlap), the
            unit normal from the part toward the sphere, and the part's surface
            point nearest the sphere (its deepest point when they overlap) [m].
        """
        sphere = coal.Sphere(float(radius))
        at = coal.Transform3s(np.eye(3), np.asarray(p_world, dtype=float))
        best = (np.inf, np.zeros(3), np.zeros(3))
        request = coal.DistanceRequest()
        for i in self.part_objects[part]:
            M = self.geom_data.oMg[i]
            result = coal.DistanceResult()
            d = coal.distance(sphere, at, self.shapes[i], coal.Transform3s(M.rotation,
                                                                            M.translation),
                              request, result)
            if d < best[0]:
                normal = -np.asarray(result.normal, dtype=float)  # Coal's runs sphere -> part
                best = (float(d), normal / np.linalg.norm(normal),
                        np.asarray(result.getNearestPoint2(), dtype=float).copy())
        return best


@lru_cache(maxsize=8)
def hulls_for(paddle: PaddleGeometry) -> RobotHulls:
    """The robot's hulls with ``paddle`` (built once per paddle: the kinematics do not
    depend on the start pose; :meth:`RobotHulls.pose` places them)."""
    robot = RobotModel(paddle=paddle)
    return RobotHulls(robot, CollisionModel.from_robot(robot))


__all__ = ["RobotHulls", "hulls_for"]
