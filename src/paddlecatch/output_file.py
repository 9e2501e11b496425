"""One output file, checked before any work and written whole.

:func:`staged_file` checks that ``path`` can be written (its folder is created,
a temporary file made in it) and yields that temporary file's path; when the
block succeeds the file is renamed onto ``path``, otherwise it is deleted (and
the folders created for it, when still empty).
"""

from __future__ import annotations

import contextlib
import os
import tempfile
from collections.abc import Iterator
from pathlib import Path

from paddlecatch.exceptions import ConfigError
from paddlecatch.output_folder import make_missing_folders, remove_if_empty
from paddlecatch.shutdown import signals_deferred

VALID = "a file path in a folder you can write"


def _umask() -> int:
    mask = os.umask(0o022)
    os.umask(mask)
    return mask


@contextlib.contextmanager
def staged_file(path: str | Path, option: str = "--out") -> Iterator[Path]:
    """Check ``path`` and yield a temporary file beside it, renamed onto it on success.

    Raises:
        ConfigError: ``path`` is a folder or its folder cannot be written (naming
            ``option``, the path and what is wrong); nothing is left behind.
    """
    path = Path(path).expanduser()
    if path.is_dir():
        raise ConfigError(option, f"{path} is a folder", VALID)
    folder = Path(os.path.realpath(path.parent))
    created: list[Path] = []
    with signals_deferred():
        try:
            created = make_missing_folders(folder)
            fd, tmp_name = tempfile.mkstemp(prefix=f".{path.name}.", suffix=".tmp", dir=folder)
            os.close(fd)
            os.chmod(tmp_name, 0o666 & ~_umask())  # as a plain open() would create it
        except OSError as exc:
            remove_if_empty(created)
            raise ConfigError(option, f"cannot write into {path.parent} "
                              f"({exc.strerror or exc})", VALID) from None
    tmp = Path(tmp_name)
    done = False
    try:
        yield tmp
        with signals_deferred():
            os.replace(tmp, folder / path.name)
            done = True
    finally:
        if not done:
            with signals_deferred():
                tmp.unlink(missing_ok=True)
                remove_if_empty(created)
