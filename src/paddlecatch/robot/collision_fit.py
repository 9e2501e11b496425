"""Fit the capsule table of the robot's collision geometry and write it as a module.

Run ``python -m paddlecatch.robot.collision_fit`` to regenerate
``collision_table.py`` (a minute: it searches the split planes). Runs never
refit: :class:`paddlecatch.robot.collision.CollisionModel` reads the table;
``tests/test_collision.py`` refits with the table's split planes and checks
the table to 1 mm.

Every capsule is stored in its *link's* frame (the URDF link that carries the
collision geometry: ``panda_link0..7``, ``panda_hand``, the fingers), so the
table does not depend on the paddle: the fingers' opening and the hand's
mounting enter through the Pinocchio frame placements at load time. The
paddle's handle (a box sized by :class:`PaddleGeometry`) is fitted at load time
in closed form (:func:`box_capsule`) and the disc stays an exact cylinder.
"""

from __future__ import annotations

import sys
from dataclasses import dataclass
from importlib import metadata
from pathlib import Path

import numpy as np
import pinocchio as pin

from paddlecatch.robot.capsule_fit import (
    Capsule,
    box_corners,
    clip_hull,
    fit_capsule,
    principal_axes,
)
from paddlecatch.robot.model import RobotModel
from paddlecatch.robot.urdf import package_dirs

#: Mesh parts (URDF link names) fitted with one capsule each.
SINGLE_PARTS: tuple[str, ...] = tuple(f"panda_link{i}" for i in range(8))
#: Parts fitted with two capsules, one either side of a plane (measured: only the
#: hand gains much, 17 % of volume and 49 -> 32 mm radius; link0, link6, link7
#: gain 1-4 %, link5 nothing).
SPLIT_PARTS: dict[str, tuple[str, str]] = {"panda_hand": ("panda_hand_base", "panda_hand_palm")}
#: Box parts: all boxes of the link inside one capsule.
BOX_PARTS: tuple[str, ...] = ("panda_leftfinger", "panda_rightfinger")

TABLE_PATH = Path(__file__).with_name("collision_table.py")


@dataclass(frozen=True)
class TableEntry:
    """One fitted capsule in its link's frame.

    Attributes:
        name: capsule name (the link's name, or a piece of a split link).
        link: URDF link whose frame holds the endpoints.
        a_link, b_link: (3,) segment endpoints in the link frame [m].
        radius: [m].
    """

    name: str
    link: str
    a_link: tuple[float, float, float]
    b_link: tuple[float, float, float]
    radius: float


def collision_geometry(robot: RobotModel) -> pin.GeometryModel:
    """The robot's collision GeometryModel (Coal meshes and primitives)."""
    return pin.buildGeomFromUrdfString(
        robot.pin_model, robot.urdf, pin.GeometryType.COLLISION, package_dirs=package_dirs()
    )


def object_points(obj: pin.GeometryObject) -> np.ndarray:
    """(N, 3) vertices (mesh) or corners (box) of a geometry object in its own frame [m]."""
    geometry = obj.geometry
    if hasattr(geometry, "vertices"):
        return np.asarray(geometry.vertices(), dtype=float) * np.asarray(obj.meshScale)
    if hasattr(geometry, "halfSide"):
        return box_corners(np.asarray(geometry.halfSide))
    raise TypeError(f"{obj.name}: no vertices for a {type(geometry).__name__}")


def link_points(robot: RobotModel, geom: pin.GeometryModel, link: str) -> np.ndarray:
    """(N, 3) vertices/corners of every collision object of ``link``, in the link frame [m]."""
    model = robot.pin_model
    frame = model.frames[model.getFrameId(link)]
    out = []
    for obj in geom.geometryObjects:
        if model.frames[obj.parentFrame].name == link:
            M = frame.placement.inverse() * obj.placement
            out.append(object_points(obj) @ M.rotation.T + M.translation)
    if not out:
        raise ValueError(f"link {link!r} has no collision geometry")
    return np.vstack(out)


def search_split(points: np.ndarray, offsets: int = 15) -> tuple[np.ndarray, float]:
    """Plane (unit normal (3,), offset [m]) that minimises the summed volume of the
    two capsules around the halves of the hull; normals: the principal axes and
    the link's axes, offsets: quantiles 0.15..0.85 of the points along it."""
    _, axes = principal_axes(points)
    best = (np.inf, np.array([0.0, 0.0, 1.0]), 0.0)
    for normal in [*axes, *np.eye(3)]:
        for offset in np.quantile(points @ normal, np.linspace(0.15, 0.85, offsets)):
            low, high = clip_hull(points, normal, float(offset))
            total = fit_capsule(low).volume + fit_capsule(high).volume
            if total < best[0]:
                best = (total, normal, float(offset))
    return best[1], best[2]


def fit_table(robot: RobotModel | None = None,
              splits: dict[str, tuple[tuple[float, ...], float]] | None = None
              ) -> tuple[tuple[TableEntry, ...], dict[str, tuple[tuple[float, ...], float]]]:
    """Fit every capsule of the table.

    Args:
        robot: the robot (its paddle does not matter).
        splits: split plane (normal, offset [m], in the link frame) per split part;
            None searches them (:func:`search_split`).

    Returns:
        The entries and the split planes used.
    """
    robot = robot or RobotModel()
    geom = collision_geometry(robot)
    entries: list[TableEntry] = []
    planes: dict[str, tuple[tuple[float, ...], float]] = {}

    def add(name: str, link: str, cap: Capsule) -> None:
        entries.append(TableEntry(name, link, tuple(map(float, cap.a_F)),
                                  tuple(map(float, cap.b_F)), float(cap.radius)))

    for link in SINGLE_PARTS:
        add(link, link, fit_capsule(link_points(robot, geom, link)))
    for link, names in SPLIT_PARTS.items():
        points = link_points(robot, geom, link)
        if splits is None:
            normal, offset = search_split(points)
        else:
            normal, offset = np.asarray(splits[link][0]), splits[link][1]
        planes[link] = (tuple(map(float, normal)), float(offset))
        for name, half in zip(names, clip_hull(points, normal, offset)):
            add(name, link, fit_capsule(half))
    for link in BOX_PARTS:
        add(link, link, fit_capsule(link_points(robot, geom, link)))
    return tuple(entries), planes


def render_table(entries: tuple[TableEntry, ...],
                 planes: dict[str, tuple[tuple[float, ...], float]]) -> str:
    """Source text of ``collision_table.py``."""
    try:
        erd = metadata.version("example-robot-data")
    except metadata.PackageNotFoundError:  # pragma: no cover
        erd = "unknown"
    lines = [
        '"""Fitted collision capsules of the Panda + hand (GENERATED - do not edit).',
        "",
        "Regenerate with ``python -m paddlecatch.robot.collision_fit``; fitted to the",
        f"collision meshes of example-robot-data {erd}. Each row: capsule name, the",
        "link whose frame holds it, endpoints a and b in that frame [m], radius [m].",
        '"""',
        "",
        "# (name, link, a_link [m], b_link [m], radius [m])",
        "CAPSULES = (",
    ]
    for e in entries:
        lines.append(f"    ({e.name!r}, {e.link!r},")
        lines.append(f"     ({e.a_link[0]!r}, {e.a_link[1]!r}, {e.a_link[2]!r}),")
        lines.append(f"     ({e.b_link[0]!r}, {e.b_link[1]!r}, {e.b_link[2]!r}),")
        lines.append(f"     {e.radius!r}),")
    lines += [")", "", "# split parts: link -> (plane normal in the link frame, offset [m])",
              "SPLITS = {"]
    for link, (normal, offset) in planes.items():
        lines.append(f"    {link!r}: (({normal[0]!r}, {normal[1]!r}, {normal[2]!r}), {offset!r}),")
    lines += ["}", ""]
    return "\n".join(lines)


def main(argv: list[str] | None = None) -> int:
    """Refit (searching the split planes) and write the table; prints the rows."""
    argv = sys.argv[1:] if argv is None else argv
    path = Path(argv[0]) if argv else TABLE_PATH
    entries, planes = fit_table()
    path.write_text(render_table(entries, planes))
    for e in entries:
        print(f"{e.name:18s} in {e.link:18s} r = {e.radius * 1e3:6.1f} mm, "
              f"|b - a| = {np.linalg.norm(np.subtract(e.b_link, e.a_link)) * 1e3:6.1f} mm")
    print(f"wrote {path}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
