"""How many threads the planner's compiled rollouts run on, and at what priority.

numba runs a batch of rollouts on its thread pool, one thread per core, and the
batch ends when its slowest thread ends. When another process is running, the
scheduler shares the cores by time slices of a few milliseconds: the thread that
shares a core with it is descheduled for a slice and the other waits at the end
of every batch - a plan is a few dozen batches. Measured on a 2-core machine
(``benchmarks/run.py --load N``, ideal arm): the named scenarios took 4.0 ms
median idle on two threads, 5.7 ms on one; beside one busy process, 12 ms median
and 170 ms at the 95th percentile on two threads, 5.6 / 7.8 ms on one.

So each plan (:func:`rollout_threads`) counts the tasks that are running at that
moment (the fourth field of ``/proc/loadavg``) less this process's own (numba's
workers spin for a while after a batch) and uses the cores left over, at least one
and at most numba's current setting (an evaluation's worker processes set one thread
each). A load that starts during a plan is not seen; a plan takes milliseconds, so
it is seen by the next one. Where ``/proc/loadavg`` is missing (not Linux) every
core is used.

Where the plan runs at a real-time priority (:mod:`paddlecatch.planner_priority`),
numba's worker threads are raised to it too for the plan (:func:`pool_thread_ids`
finds them) and the plan uses every core of numba's setting: no other process's
time slice then stops a worker in the middle of a batch. Beside two busy processes
on 2 cores (ideal arm, the named scenarios and 40 tosses) that took the plans from
10.4 / 19.2 ms (median / p95, one thread) to 7.7 / 12.7 ms; idle, nothing changes.
Other processes wait for the plan, a few milliseconds, as they wait for the
planning thread already.
"""

from __future__ import annotations

import contextlib
import ctypes
import os
import sys
import threading

import numba
import numpy as np

LOADAVG = "/proc/loadavg"


class _ProcFiles:
    """``/proc`` files kept open and re-read with ``pread`` (the kernel regenerates
    them at offset 0): a plan reads the load and each of this process's threads'
    states, and opening them anew cost ~115 us a plan, ~15 % of a short one.
    Reopened in a forked child (a thread's file names the task it was opened for)
    and for threads that are new; closed for those that are gone."""

    def __init__(self):
        self.pid = -1
        self.fds: dict[str, int] = {}

    def _reset_if_forked(self) -> None:
        if self.pid != os.getpid():
            self.fds = {}  # the parent's descriptors: not this process's files
            self.pid = os.getpid()

    def read(self, path: str, size: int = 4096) -> bytes:
        """The file's contents now (``OSError`` as :func:`open` would raise)."""
        if not path.startswith("/proc/"):  # a file that may be replaced: read it anew
            with open(path, "rb") as f:
                return f.read(size)
        self._reset_if_forked()
        fd = self.fds.get(path)
        if fd is None:
            fd = os.open(path, os.O_RDONLY | getattr(os, "O_CLOEXEC", 0))
            self.fds[path] = fd
        try:
            return os.pread(fd, size, 0)
        except OSError:  # the task has ended: its file is gone
            self.close(path)
            raise

    def close(self, path: str) -> None:
        fd = self.fds.pop(path, None)
        if fd is not None:
            with contextlib.suppress(OSError):
                os.close(fd)

    def keep_only(self, prefix: str, paths: set[str]) -> None:
        """Close the files under ``prefix`` that are not in ``paths``."""
        for path in [p for p in self.fds if p.startswith(prefix) and p not in paths]:
            self.close(path)


_PROC = _ProcFiles()


def running_tasks(path: str = LOADAVG) -> int | None:
    """Tasks running or ready to run on this machine now, the caller included (None
    where the kernel does not say)."""
    try:
        field = _PROC.read(path, 256).split()[3]  # b"running/total"
        return int(field.split(b"/")[0])
    except (OSError, IndexError, ValueError):
        return None


def own_running_threads(task_dir: str = "/proc/self/task") -> int:
    """This process's threads that are running or ready to run now (the caller's
    included): numba's workers spin for a while after a batch, and are not load."""
    count = 0
    try:
        tids = os.listdir(task_dir)
    except OSError:
        return 1
    paths = {f"{task_dir}/{tid}/stat" for tid in tids}
    _PROC.keep_only(task_dir + "/", paths)
    for path in paths:
        try:
            state = _PROC.read(path, 512).rsplit(b")", 1)[1].split()[0]
        except (OSError, IndexError):
            continue
        count += state == b"R"
    return max(count, 1)


def free_cores(cpus: int | None = None, running: int | None = None,
               own: int | None = None) -> int:
    """Cores no other process is running on (at least 1): ``cpus`` (default this
    process's) less the tasks running that are not this process's threads
    (``running`` and ``own`` default to the kernel's counts now)."""
    if cpus is None:
        cpus = (len(os.sched_getaffinity(0)) if hasattr(os, "sched_getaffinity")
                else os.cpu_count() or 1)
    running = running_tasks() if running is None else running
    if running is None:
        return cpus
    own = own_running_threads() if own is None else own
    return max(1, min(cpus, cpus - max(running - own, 0)))


def threads_for_plan(setting: int = 0) -> int:
    """The rollout threads of one plan: ``setting`` when > 0 (at most numba's pool),
    else the free cores, at most numba's current setting."""
    ceiling = numba.get_num_threads()
    if setting > 0:
        return min(setting, numba.config.NUMBA_NUM_THREADS)
    return min(ceiling, free_cores())


@contextlib.contextmanager
def rollout_threads(setting: int = 0, priority: int = 0):
    """Run the enclosed plan's rollouts on :func:`threads_for_plan` threads (numba's
    setting is restored on the way out). Yields the number of threads.

    ``priority`` > 0 (the calling thread runs at ``SCHED_FIFO`` at it): numba's other
    pool threads are raised to it as well for the block, and with ``setting`` 0 the
    rollouts take every thread of numba's setting (see the module docstring); where
    a worker cannot be raised, the free cores as without."""
    before = numba.get_num_threads()
    raised: list[int] = []
    workers = pool_thread_ids() if priority > 0 and before > 1 else None
    if workers is not None:
        mine = threading.get_native_id()
        done = _raise_threads([t for t in workers if t != mine], priority)
        if done is not None:
            raised = done
            setting = setting if setting > 0 else before
    n = threads_for_plan(setting)
    numba.set_num_threads(n)
    try:
        yield n
    finally:
        numba.set_num_threads(before)
        for tid in raised:
            with contextlib.suppress(OSError):
                os.sched_setscheduler(tid, os.SCHED_OTHER, os.sched_param(0))


def _raise_threads(tids: list[int], priority: int) -> list[int] | None:
    """Raise ``tids`` to ``SCHED_FIFO`` ``priority``: the list raised, or None (and
    none left raised) where one could not be. A thread at ``SCHED_FIFO`` already is
    left as it is (a pool started inside a plan inherits the planning thread's
    policy); one at another policy that is not the default is not ours to change."""
    done = []
    try:
        for tid in tids:
            policy = os.sched_getscheduler(tid)
            if policy == os.SCHED_FIFO:
                continue
            if policy != os.SCHED_OTHER:
                raise OSError("a worker with its own scheduling policy")
            os.sched_setscheduler(tid, os.SCHED_FIFO, os.sched_param(int(priority)))
            done.append(tid)
    except (OSError, AttributeError):
        for tid in done:
            with contextlib.suppress(OSError):
                os.sched_setscheduler(tid, os.SCHED_OTHER, os.sched_param(0))
        return None
    return done


def _libc_gettid():
    """libc's ``gettid`` as a ctypes function (glibc 2.30 and later), or None."""
    try:
        fn = ctypes.CDLL(None).gettid
    except (OSError, AttributeError):
        return None
    fn.restype = ctypes.c_int
    fn.argtypes = []
    return fn


_GETTID = _libc_gettid()


_POOL: dict[tuple[int, int, int], list[int] | None] = {}


def pool_thread_ids() -> list[int] | None:
    """The kernel thread ids of numba's pool (the calling thread, which takes part in
    a batch, included), found once per process, calling thread (OpenMP gives each
    thread that starts parallel work its own team) and pool size by a compiled loop
    that records the thread each of its iterations runs on; None where they cannot
    be found (no ``gettid`` in libc, or the loop did not reach every thread)."""
    if _GETTID is None or not sys.platform.startswith("linux"):
        return None
    size = numba.config.NUMBA_NUM_THREADS
    key = (os.getpid(), threading.get_native_id(), size)
    if key not in _POOL:
        before = numba.get_num_threads()
        numba.set_num_threads(size)
        try:
            out = np.zeros(8 * size, dtype=np.int64)
            _probe()(out)
        finally:
            numba.set_num_threads(before)
        tids = sorted(set(out.tolist()))
        _POOL[key] = tids if len(tids) == size and 0 not in tids else None
    return _POOL[key]


_PROBE = None


def _probe():
    """The compiled loop of :func:`pool_thread_ids` (compiled on first use; not
    cached on disk: it holds the address of libc's function)."""
    global _PROBE
    if _PROBE is None:
        gettid = _GETTID

        @numba.njit(parallel=True, cache=False)
        def probe(out):
            for i in numba.prange(out.shape[0]):
                out[i] = gettid()

        _PROBE = probe
    return _PROBE


__all__ = ["free_cores", "own_running_threads", "pool_thread_ids", "rollout_threads",
           "running_tasks", "threads_for_plan"]
