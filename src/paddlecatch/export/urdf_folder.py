"""The composed robot as a URDF that travels: its meshes copied beside it, under relative paths.

``paddlecatch urdf --out DIR`` writes::

    DIR/panda_paddle.urdf        arm + hand + fingers locked on the handle + paddle
    DIR/meshes/visual/*.dae      the Panda's visual meshes (Collada, coloured)
    DIR/meshes/collision/*.stl   its collision meshes
    DIR/meshes/LICENSE           the meshes' licence (example-robot-data's panda_description)

Every mesh ``filename`` is relative to the URDF (``meshes/visual/link0.dae``), so
the folder can be moved, zipped or shared. The URDF carries MuJoCo's compiler
extension (:data:`paddlecatch.robot.urdf.MUJOCO_COMPILER_HINT`): MuJoCo keeps
``paddle_tip`` a body and loads the STL collision meshes (it cannot read the DAE
visuals, which it skips). Loading:

* MuJoCo: ``mujoco.MjModel.from_xml_path("DIR/panda_paddle.urdf")``;
* yourdfpy: ``yourdfpy.URDF.load("DIR/panda_paddle.urdf")`` (relative to the file);
* Pinocchio: ``pin.buildModelsFromUrdf("DIR/panda_paddle.urdf", package_dirs=["DIR"])``
  (it resolves relative mesh paths against its package directories).

``--out FILE.urdf`` keeps the single file of before (absolute or ``package://``
mesh paths), or with ``--mesh-paths relative`` copies the meshes beside it as above.
"""

from __future__ import annotations

import os
import shutil
from pathlib import Path

from paddlecatch.exceptions import ConfigError
from paddlecatch.robot.paddle import PaddleGeometry
from paddlecatch.robot.urdf import (
    PACKAGE_PREFIX,
    compose_urdf,
    example_robot_data_dir,
    mesh_filenames,
    with_mujoco_hint,
    write_urdf,
)

URDF_NAME = "panda_paddle.urdf"
MESH_DIR = "meshes"
MESH_SOURCE = "robots/panda_description/meshes/"  # under example-robot-data
LICENSE_SOURCE = "robots/panda_description/LICENSE"
MESH_PATHS = ("absolute", "package", "relative")


def _local_path(uri: str) -> str:
    """``package://example-robot-data/robots/panda_description/meshes/visual/x.dae`` ->
    ``meshes/visual/x.dae``."""
    return f"{MESH_DIR}/{uri.removeprefix(PACKAGE_PREFIX).removeprefix(MESH_SOURCE)}"


def write_urdf_with_meshes(path: str | Path, paddle: PaddleGeometry | None = None) -> Path:
    """Write the URDF to ``path`` and its meshes under ``path.parent/meshes/``; return ``path``.

    Raises:
        ConfigError: ``path`` cannot be written (field ``--out``).
    """
    path = Path(path)
    root = example_robot_data_dir()
    xml = compose_urdf(paddle, mesh_paths="package")
    try:
        path.parent.mkdir(parents=True, exist_ok=True)
        for uri in mesh_filenames(xml):
            if not uri.startswith(PACKAGE_PREFIX):
                continue  # not one of example-robot-data's meshes
            local = _local_path(uri)
            target = path.parent / local
            target.parent.mkdir(parents=True, exist_ok=True)
            shutil.copyfile(root / uri[len(PACKAGE_PREFIX):], target)
            xml = xml.replace(f'filename="{uri}"', f'filename="{local}"')
        if (root / LICENSE_SOURCE).is_file():
            shutil.copyfile(root / LICENSE_SOURCE, path.parent / MESH_DIR / "LICENSE")
        tmp = path.with_name(f".{path.name}.tmp")
        try:
            tmp.write_text(with_mujoco_hint(xml))
            os.replace(tmp, path)
        finally:
            if tmp.exists():
                tmp.unlink()
    except OSError as exc:
        raise ConfigError("--out", f"cannot write {path} ({exc.strerror or exc})") from None
    return path


def export_urdf(out: str | Path, mesh_paths: str | None = None,
                paddle: PaddleGeometry | None = None) -> Path:
    """Write the robot URDF: a single file when ``out`` ends in ``.urdf``, else a folder.

    Args:
        out: ``FILE.urdf`` or a folder (``folder/panda_paddle.urdf`` + ``folder/meshes/``).
        mesh_paths: for a file ``absolute`` (default), ``package`` or ``relative``
            (meshes copied beside it); for a folder ``relative`` only (the default).

    Returns:
        The URDF's path.

    Raises:
        ConfigError: an unknown ``mesh_paths``, one a folder cannot hold, or an
            ``out`` that is a file where a folder is meant.
    """
    out = Path(out)
    if mesh_paths is not None and mesh_paths not in MESH_PATHS:
        raise ConfigError("--mesh-paths", f"unknown value {mesh_paths!r}", ", ".join(MESH_PATHS))
    if out.suffix.lower() == ".urdf" and not out.is_dir():
        if mesh_paths == "relative":
            return write_urdf_with_meshes(out, paddle)
        try:
            return write_urdf(out, paddle, mesh_paths or "absolute")
        except OSError as exc:
            raise ConfigError("--out", f"cannot write {out} ({exc.strerror or exc})") from None
    if mesh_paths not in (None, "relative"):
        raise ConfigError("--mesh-paths", f"{mesh_paths} applies to a single .urdf file; a "
                                          "folder holds its meshes under relative paths",
                          "relative, or --out FILE.urdf with absolute or package")
    if out.exists() and not out.is_dir():
        raise ConfigError("--out", f"{out} is a file, not a folder",
                          "a folder, or a path ending in .urdf")
    return write_urdf_with_meshes(out / URDF_NAME, paddle)
