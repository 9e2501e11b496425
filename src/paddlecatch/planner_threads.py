"""How many threads the planner's compiled rollouts run on: the cores no one else uses.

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
"""

from __future__ import annotations

import contextlib
import os

import numba

LOADAVG = "/proc/loadavg"


def running_tasks(path: str = LOADAVG) -> int | None:
    """Tasks running or ready to run on this machine now, the caller included (None
    where the kernel does not say)."""
    try:
        with open(path, "rb") as f:
            field = f.read().split()[3]  # b"running/total"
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
    for tid in tids:
        try:
            with open(f"{task_dir}/{tid}/stat", "rb") as f:
                state = f.read().rsplit(b")", 1)[1].split()[0]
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
def rollout_threads(setting: int = 0):
    """Run the enclosed plan's rollouts on :func:`threads_for_plan` threads (numba's
    setting is restored on the way out). Yields the number of threads."""
    before = numba.get_num_threads()
    n = threads_for_plan(setting)
    numba.set_num_threads(n)
    try:
        yield n
    finally:
        numba.set_num_threads(before)


__all__ = ["free_cores", "own_running_threads", "rollout_threads", "running_tasks",
           "threads_for_plan"]
