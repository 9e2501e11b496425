"""An output folder holds one result: a run (``paddlecatch run``) or a report (``eval``).

:func:`staged` checks the folder *before* any work, then hands out a temporary
sibling (``.paddlecatch-*``) to write into; :meth:`Stage.commit` swaps it in
whole (the old folder is renamed away, the new one renamed in, the old one
deleted), so a reused folder never mixes two runs and a failed or interrupted
run leaves the old folder as it was and no temporary files behind.

Only a folder paddlecatch wrote is ever replaced: a new path, an empty folder,
or one holding nothing but paddlecatch's own files (:data:`OWN_FILES`) with a
run's or a report's data among them. Anything else (``--out ~``) is refused.
"""

from __future__ import annotations

import contextlib
import os
import shutil
import tempfile
from collections.abc import Iterator
from pathlib import Path

from paddlecatch.exceptions import ConfigError
from paddlecatch.shutdown import Interrupted, cleanup_on_exit, received, signals_deferred

#: what paddlecatch writes into a run or report folder (a test checks the writers' names)
RUN_DATA = ("episode.npz", "summary.json")
REPORT_DATA = ("report.json", "sweep.csv")  # an evaluation's, a sweep's
OWN_FILES = frozenset({*RUN_DATA, *REPORT_DATA, "episode.csv", "ball.png", "velocity.png",
                       "joints.png", "replay.html", "episode.mp4", "throws.csv", "report.html",
                       "sweep.html"})
OWN_FOLDERS = frozenset({"points"})  # a sweep's evaluations, one folder per grid point
#: left behind by other programs, harmless to delete with the folder
FOREIGN_NOISE = frozenset({".DS_Store", "Thumbs.db", "desktop.ini"})
STAGE_PREFIX = ".paddlecatch-"
VALID = "a new folder, an empty one, or one written by paddlecatch run or eval"


def _own_leftover(name: str) -> bool:
    """A temporary file of paddlecatch's atomic writes (``.episode.npz.tmp``...)."""
    if name == ".episode.partial.mp4":
        return True
    return name.startswith(".") and name.endswith(".tmp") and name[1:-4] in OWN_FILES


def check_replaceable(target: Path, option: str = "--out") -> None:
    """Raise :class:`ConfigError` unless ``target`` may be (re)placed by an output folder.

    Args:
        target: the output folder (need not exist).
        option: the command-line option or field that named it (for the message).
    """
    if not target.exists():
        if target.is_symlink():
            raise ConfigError(option, f"{target} is a broken symbolic link", VALID)
        return
    if not target.is_dir():
        raise ConfigError(option, f"{target} exists and is not a folder", VALID)
    real = Path(os.path.realpath(target))
    if real.parent == real:
        raise ConfigError(option, f"{target} is the root folder", VALID)
    with contextlib.suppress(OSError):
        cwd = Path(os.path.realpath(Path.cwd()))
        if cwd == real or real in cwd.parents:
            raise ConfigError(option, f"{target} is or contains the current folder", VALID)
    try:
        names = [p.name for p in real.iterdir()]
    except OSError as exc:
        raise ConfigError(option, f"cannot read the folder {target} ({exc.strerror})",
                          VALID) from None
    names = [n for n in names if n not in FOREIGN_NOISE]
    if not names:
        return
    foreign = sorted(n for n in names if n not in OWN_FILES and not _own_leftover(n)
                     and not (n in OWN_FOLDERS and (real / n).is_dir()))
    if foreign:
        shown = ", ".join(foreign[:3]) + (f" and {len(foreign) - 3} more" if len(foreign) > 3
                                          else "")
        raise ConfigError(option, f"{target} holds files paddlecatch did not write ({shown}); "
                          "it would replace the whole folder", VALID)
    if not any(n in names for n in (*RUN_DATA, *REPORT_DATA)):
        raise ConfigError(option, f"{target} holds no run (summary.json, episode.npz) and no "
                          "report (report.json, sweep.csv)", VALID)


def make_missing_folders(folder: Path) -> list[Path]:
    """Create ``folder`` and its missing ancestors; return the ones created (deepest last)."""
    missing = []
    probe = folder
    while not probe.exists() and probe.parent != probe:
        missing.append(probe)
        probe = probe.parent
    created = []
    for path in reversed(missing):
        path.mkdir()
        created.append(path)
    return created


def remove_if_empty(created: list[Path]) -> None:
    for path in reversed(created):
        with contextlib.suppress(OSError):
            path.rmdir()  # only if still empty


class Stage:
    """A temporary sibling of the output folder; :meth:`commit` swaps it in.

    Attributes:
        target: the output folder (absolute, symbolic links resolved).
        path: the temporary folder to write into.
    """

    def __init__(self, target: Path, path: Path, created: list[Path], option: str) -> None:
        self.target, self.path = target, path
        self._created, self._option = created, option
        self.committed = False

    def commit(self, interrupted_too: bool = False) -> None:
        """Put the staged folder in place of the target, whole.

        Args:
            interrupted_too: commit even after a SIGINT or SIGTERM (a partial result
                that says so); otherwise an interrupted command never commits.

        Raises:
            ConfigError: the target changed since :func:`staged` checked it and may no
                longer be replaced.
            Interrupted: a signal arrived (and ``interrupted_too`` is false).
        """
        with signals_deferred():  # never half-swapped
            if received() is not None and not interrupted_too:
                raise Interrupted(received())
            check_replaceable(self.target, self._option)
            old = self.path.with_name(self.path.name + "-old")
            had_old = self.target.exists()
            if had_old:
                os.rename(self.target, old)
            try:
                os.rename(self.path, self.target)
            except BaseException:
                if had_old:
                    os.rename(old, self.target)
                raise
            self.committed = True
            if had_old:
                shutil.rmtree(old, ignore_errors=True)

    def discard(self) -> None:
        """Delete the staged folder and the parents :func:`staged` created (when empty)."""
        with signals_deferred():
            shutil.rmtree(self.path, ignore_errors=True)
            if not self.committed:
                remove_if_empty(self._created)


@contextlib.contextmanager
def staged(out: str | Path, option: str = "--out") -> Iterator[Stage]:
    """Check ``out`` and yield a :class:`Stage` beside it; discarded unless committed.

    Raises:
        ConfigError: ``out`` may not be replaced or its parent cannot be written
            (naming ``option``, the path and what is wrong); nothing is left behind.
    """
    out = Path(out).expanduser()
    check_replaceable(out, option)
    target = Path(os.path.realpath(out))
    created: list[Path] = []
    with signals_deferred():
        try:
            created = make_missing_folders(target.parent)
            path = Path(tempfile.mkdtemp(prefix=STAGE_PREFIX + target.name + "-",
                                         dir=target.parent))
        except OSError as exc:
            remove_if_empty(created)
            raise ConfigError(option, f"cannot write into {out.parent} "
                              f"({exc.strerror or exc})", VALID) from None
    stage = Stage(target, path, created, option)
    try:
        with cleanup_on_exit(stage.discard):
            yield stage
    finally:
        stage.discard()
