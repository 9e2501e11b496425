"""One BLAS thread while the planner runs.

The planner's rollouts run on numba's threads, one per core. Its few matrix
products are large enough for OpenBLAS to split them over threads of its own,
which then spin for a while after the product and take the cores from the
rollouts that follow: on a 2-core machine that doubled a plan's time. Inside
:func:`one_blas_thread` BLAS runs on the calling thread; the limit is lifted
on the way out, so a user's own numpy code keeps its threads.

The BLAS libraries are found once (threadpoolctl's scan of the loaded libraries)
and their thread counts then read and set directly: threadpoolctl's own ``limit``
context queried every library anew, ~35 us a plan.
"""

from __future__ import annotations

import contextlib

from threadpoolctl import ThreadpoolController

_blas: list | None = None  # threadpoolctl's controllers of the loaded BLAS libraries


@contextlib.contextmanager
def one_blas_thread():
    """A context manager: BLAS on one thread inside (a few microseconds to enter and
    leave)."""
    global _blas
    if _blas is None:  # scans the loaded libraries once (numpy's BLAS is loaded by now)
        _blas = list(ThreadpoolController().select(user_api="blas").lib_controllers)
    before = [lib.get_num_threads() for lib in _blas]
    for lib, n in zip(_blas, before):
        if n is not None and n != 1:
            lib.set_num_threads(1)
    try:
        yield
    finally:
        for lib, n in zip(_blas, before):
            if n is not None and n != 1:
                lib.set_num_threads(n)


__all__ = ["one_blas_thread"]
