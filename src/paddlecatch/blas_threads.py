"""One BLAS thread while the planner runs.

The planner's rollouts run on numba's threads, one per core. Its few matrix
products are large enough for OpenBLAS to split them over threads of its own,
which then spin for a while after the product and take the cores from the
rollouts that follow: on a 2-core machine that doubled a plan's time. Inside
:func:`one_blas_thread` BLAS runs on the calling thread; the limit is lifted
on the way out, so a user's own numpy code keeps its threads.
"""

from __future__ import annotations

from threadpoolctl import ThreadpoolController

_controller: ThreadpoolController | None = None


def one_blas_thread():
    """A context manager: BLAS on one thread inside (about 7 us to enter and leave)."""
    global _controller
    if _controller is None:  # scans the loaded libraries once (numpy's BLAS is loaded by now)
        _controller = ThreadpoolController()
    return _controller.limit(limits=1, user_api="blas")


__all__ = ["one_blas_thread"]
