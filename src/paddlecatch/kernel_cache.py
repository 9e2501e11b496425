"""numba's cache of the package's kernels, kept consistent when one kernel module changes.

numba keys each cached function on its own source file only, not on the files of
the kernels it calls and compiles into itself: after an edit of
``robot/collision_kernels.py``, the rollout kernel of ``planning/fast_rollout.py``
(which compiles the collision checks into itself) still loads from its cache with
the old checks, and so does every kernel that steps the ball when
``ball/kernels.py`` changes. A kernel that runs yesterday's physics is worse than
a slow first run. So, when the package is imported (before any kernel is), a hash
of every kernel module's source and of numba's and Python's versions is compared
with the one the cache was built from (a stamp file beside it); when they differ,
the package's cached kernels (``__pycache__/*.nbi``, ``*.nbc``) are deleted and
compile again on first use.

Only a cache inside the package is refreshed: where the package's folder is
read-only (a system-wide install) numba caches in the user's folder instead, and
such an install changes only as a whole (numba then sees every file change).
"""

from __future__ import annotations

import hashlib
import sys
from importlib.metadata import PackageNotFoundError, version
from pathlib import Path

PACKAGE_DIR = Path(__file__).resolve().parent
STAMP = "paddlecatch-kernels.stamp"  # in the package's top __pycache__


def kernel_sources(package_dir: Path = PACKAGE_DIR) -> list[Path]:
    """The modules under ``package_dir`` that define compiled kernels."""
    return sorted(p for p in package_dir.rglob("*.py") if b"njit" in p.read_bytes())


def sources_key(package_dir: Path = PACKAGE_DIR) -> str:
    """A hash of what every cached kernel depends on: all kernel modules' sources
    (with their paths), numba's version and Python's."""
    try:
        numba_version = version("numba")
    except PackageNotFoundError:
        numba_version = "unknown"
    h = hashlib.sha256()
    for part in (numba_version, sys.version):
        h.update(part.encode() + b"\0")
    for path in kernel_sources(package_dir):
        h.update(str(path.relative_to(package_dir)).encode() + b"\0" + path.read_bytes())
    return h.hexdigest()[:24]


def refresh(package_dir: Path = PACKAGE_DIR) -> bool:
    """Delete the cached kernels under ``package_dir`` if they were built from other
    sources than the current ones (see the module docstring); returns whether it did.
    Quietly does nothing where the package's folder cannot be written."""
    stamp = package_dir / "__pycache__" / STAMP
    try:
        key = sources_key(package_dir)
        if stamp.is_file() and stamp.read_text().strip() == key:
            return False
        stamp.parent.mkdir(exist_ok=True)
        for path in [*package_dir.rglob("*.nbi"), *package_dir.rglob("*.nbc")]:
            path.unlink(missing_ok=True)
        stamp.write_text(key + "\n")
    except OSError:
        return False
    return True


__all__ = ["kernel_sources", "refresh", "sources_key"]
