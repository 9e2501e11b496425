"""Say once that the numba kernels are being compiled (the first run of an install).

The kernels are compiled with ``cache=True``: numba keeps them next to the
package (``__pycache__``) or, where that is read-only (a system-wide install),
in the user's cache (``~/.cache/numba``), so only the first run compiles.
That run is silent for a long while, so the commands that plan say it first.

"First run" is a marker file in the user's cache folder
(``~/.cache/paddlecatch/compiled/``, ``$XDG_CACHE_HOME`` honoured) whose name
hashes what numba's cache depends on: the package's version and location, the
source of every module with compiled kernels (a changed one makes the package
delete its cached kernels: :mod:`paddlecatch.kernel_cache`), numba's and Python's
versions and ``NUMBA_CACHE_DIR``. A new install, an upgrade or
an edited kernel module therefore announces its compile again; deleting numba's
cache without the marker does not (it then compiles silently).
"""

from __future__ import annotations

import hashlib
import os
import sys
from pathlib import Path

from paddlecatch.kernel_cache import kernel_sources as _kernel_sources
from paddlecatch.kernel_cache import sources_key

PACKAGE_DIR = Path(__file__).resolve().parent
COMPILE_S = (40, 100)  # s: measured first runs on 2 cores, idle and shared (README)
MESSAGE = ("paddlecatch: compiling the numba kernels (first run only: about "
           f"{COMPILE_S[0]}-{COMPILE_S[1]} s on 2 cores; later runs load them from the cache)")


def user_cache_dir() -> Path:
    """The user's cache folder for paddlecatch (per platform conventions)."""
    if sys.platform == "win32":
        base = Path(os.environ.get("LOCALAPPDATA") or Path.home() / "AppData" / "Local")
    elif sys.platform == "darwin":
        base = Path.home() / "Library" / "Caches"
    else:
        base = Path(os.environ.get("XDG_CACHE_HOME") or Path.home() / ".cache")
    return base / "paddlecatch"


def package_version() -> str:
    """The installed package's version (its metadata), or "unknown" when not installed."""
    from importlib.metadata import PackageNotFoundError, version

    try:
        return version("paddlecatch")
    except PackageNotFoundError:
        return "unknown"


def kernel_sources() -> list[Path]:
    """The package's modules that define compiled kernels."""
    return _kernel_sources(PACKAGE_DIR)


def cache_key() -> str:
    """A hash of everything numba's cache of these kernels depends on: the kernel
    sources with numba's and Python's versions (:func:`paddlecatch.kernel_cache.sources_key`),
    the package's version and location, and ``NUMBA_CACHE_DIR``."""
    h = hashlib.sha256()
    for part in (package_version(), str(PACKAGE_DIR), os.environ.get("NUMBA_CACHE_DIR", ""),
                 sources_key(PACKAGE_DIR)):
        h.update(part.encode() + b"\0")
    return h.hexdigest()[:24]


def marker() -> Path:
    """The marker file that says this install's kernels were compiled."""
    return user_cache_dir() / "compiled" / cache_key()


def first_run() -> bool:
    """True when this install's kernels have not been compiled yet (as far as known)."""
    try:
        return not marker().exists()
    except OSError:
        return False


def announce(stream=None) -> bool:
    """Print :data:`MESSAGE` on stderr on a first run; return whether it did."""
    if not first_run():
        return False
    print(MESSAGE, file=stream or sys.stderr, flush=True)
    return True


def mark_compiled() -> None:
    """Record that the kernels are compiled (quietly skipped where the cache is read-only)."""
    try:
        path = marker()
        path.parent.mkdir(parents=True, exist_ok=True)
        path.write_text(f"paddlecatch {package_version()} at {PACKAGE_DIR}\n")
    except OSError:
        pass
