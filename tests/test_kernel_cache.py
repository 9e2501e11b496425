"""The package's numba cache is deleted when any kernel module's source changes."""

import subprocess
import sys
import textwrap

from paddlecatch import kernel_cache

CALLEE = """
from numba import njit


@njit(cache=True)
def step(x):
    return x + {increment}
"""
CALLER = """
from numba import njit

from pkg.callee import step


@njit(cache=True)
def twice(x):
    return 10 * step(x)
"""
RUN = """
import sys
sys.path.insert(0, {root!r})
from pathlib import Path
from paddlecatch import kernel_cache
if {refresh}:
    kernel_cache.refresh(Path({root!r}) / "pkg")
from pkg.caller import twice
print(twice(1))
"""


def _package(root, increment):
    pkg = root / "pkg"
    pkg.mkdir(exist_ok=True)
    (pkg / "__init__.py").write_text("")
    (pkg / "callee.py").write_text(CALLEE.format(increment=increment))
    (pkg / "caller.py").write_text(CALLER)
    return pkg


def _twice(root, refresh):
    code = textwrap.dedent(RUN.format(root=str(root), refresh=refresh))
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                         check=True, timeout=120)
    return int(out.stdout.split()[-1])


def test_an_edited_callee_is_not_served_stale_from_the_callers_cache(tmp_path):
    """numba alone serves the caller's cached code after its callee changed (20, not
    30); with the refresh the caller is compiled again against the new callee."""
    stale, fresh = tmp_path / "stale", tmp_path / "fresh"
    for root in (stale, fresh):
        root.mkdir()
        _package(root, 1)
        assert _twice(root, refresh=root is fresh) == 20  # compiled and cached
        _package(root, 2)  # the callee's file alone changes
    assert _twice(stale, refresh=False) == 20  # numba's own cache: stale
    assert _twice(fresh, refresh=True) == 30


def test_refresh_deletes_the_cache_only_when_a_kernel_source_changes(tmp_path):
    pkg = _package(tmp_path, 1)
    (pkg / "plain.py").write_text("X = 1\n")  # no kernel: not part of the key
    cache = pkg / "__pycache__"
    cache.mkdir()
    files = [cache / "callee.step-5.py311.nbi", cache / "callee.step-5.py311.1.nbc"]
    for f in files:
        f.write_bytes(b"x")
    assert kernel_cache.refresh(pkg)  # no stamp yet: built from unknown sources
    assert not any(f.exists() for f in files)
    for f in files:
        f.write_bytes(b"x")
    assert not kernel_cache.refresh(pkg)  # the same sources: kept
    (pkg / "plain.py").write_text("X = 2\n")
    assert not kernel_cache.refresh(pkg) and all(f.exists() for f in files)
    (pkg / "caller.py").write_text(CALLER + "\n# edited\n")
    assert kernel_cache.refresh(pkg) and not any(f.exists() for f in files)
    assert (cache / kernel_cache.STAMP).read_text().strip() == kernel_cache.sources_key(pkg)


def test_refresh_of_a_folder_it_cannot_write_is_quiet(tmp_path):
    pkg = _package(tmp_path, 1)
    (pkg / "__pycache__").write_text("a file where the cache folder would be")
    assert not kernel_cache.refresh(pkg)


def test_importing_the_package_stamps_its_cache_with_the_current_sources():
    stamp = kernel_cache.PACKAGE_DIR / "__pycache__" / kernel_cache.STAMP
    assert stamp.read_text().strip() == kernel_cache.sources_key()
    assert any(p.name == "fast_rollout.py" for p in kernel_cache.kernel_sources())
