"""The planner's rollout threads: the cores no other process is running on."""

import os
import subprocess
import sys
import time

import numba
import pytest

from paddlecatch.planner_threads import (
    free_cores,
    own_running_threads,
    rollout_threads,
    running_tasks,
    threads_for_plan,
)


def test_running_tasks_reads_the_kernels_count(tmp_path):
    f = tmp_path / "loadavg"
    f.write_text("0.50 0.40 0.30 3/128 4242\n")
    assert running_tasks(str(f)) == 3
    f.write_text("garbage\n")
    assert running_tasks(str(f)) is None
    assert running_tasks(str(tmp_path / "missing")) is None


@pytest.mark.parametrize("cpus, running, own, free", [
    (2, 1, 1, 2),  # idle: only the caller runs
    (2, 3, 3, 2),  # numba's two workers still spinning after a batch: not load
    (2, 2, 1, 1),  # one other process
    (2, 4, 1, 1),  # three others: still one thread
    (8, 3, 1, 6),
])
def test_free_cores_leaves_out_the_other_processes(cpus, running, own, free):
    assert free_cores(cpus, running, own) == free


def test_unknown_load_uses_every_core(monkeypatch):
    monkeypatch.setattr("paddlecatch.planner_threads.running_tasks", lambda: None)
    assert free_cores(4) == 4


def test_a_busy_process_takes_a_core_from_the_plan():
    if not sys.platform.startswith("linux"):
        pytest.skip("/proc/loadavg is Linux's")
    busy = subprocess.Popen([sys.executable, "-c", "while True: pass"])
    try:
        time.sleep(0.5)
        assert own_running_threads() >= 1
        # the kernel's count and this process's are read at two instants: a pool thread
        # of this process still spinning after an earlier test's kernel can be in one and
        # not the other, so a few samples, over the pool's spin time
        seen = []
        for _ in range(20):
            seen.append(free_cores(2))
            if seen[-1] == 1:
                break
            time.sleep(0.05)
        assert seen[-1] == 1, seen
    finally:
        busy.kill()
        busy.wait()


def test_rollout_threads_sets_and_restores_numbas_setting():
    before = numba.get_num_threads()
    with rollout_threads(1) as n:
        assert n == 1 and numba.get_num_threads() == 1
    assert numba.get_num_threads() == before
    assert threads_for_plan(0) <= before  # auto never exceeds the current setting
    assert threads_for_plan(10 ** 3) == numba.config.NUMBA_NUM_THREADS


@pytest.mark.parametrize("bad", [-1, 1.5, 65])
def test_rollout_threads_setting_is_checked(bad):
    from paddlecatch.exceptions import ConfigError
    from paddlecatch.planning.config import PlannerConfig

    with pytest.raises(ConfigError, match="planner.rollout_threads"):
        PlannerConfig(rollout_threads=bad)


def test_kept_proc_files_are_this_processs_after_a_fork():
    """The thread-state files stay open between plans; a forked child (an evaluation's
    worker) must read its own threads', not its parent's (a file names its task)."""
    if not sys.platform.startswith("linux") or not hasattr(os, "fork"):
        pytest.skip("/proc and fork are Linux's")
    from paddlecatch.planner_threads import _PROC

    own_running_threads()  # the parent's files opened
    parent_tids = set(os.listdir("/proc/self/task"))
    read, write = os.pipe()
    pid = os.fork()
    if pid == 0:  # the child: report the tasks its kept files describe
        try:
            own_running_threads()
            tids = {_PROC.read(p, 512).split()[0].decode() for p in _PROC.fds if "/task/" in p}
            ok = tids and tids <= set(os.listdir("/proc/self/task")) and not tids & parent_tids
            os.write(write, b"ok" if ok else repr(sorted(tids)).encode())
        finally:
            os._exit(0)
    os.close(write)
    os.waitpid(pid, 0)
    with os.fdopen(read, "rb") as f:
        assert f.read() == b"ok"


def test_pool_thread_ids_are_numbas_threads():
    from paddlecatch.planner_threads import pool_thread_ids

    if not sys.platform.startswith("linux"):
        pytest.skip("thread ids are read on Linux")
    tids = pool_thread_ids()
    assert tids is not None
    assert len(set(tids)) == numba.config.NUMBA_NUM_THREADS
    assert {str(t) for t in tids} <= set(os.listdir("/proc/self/task"))


def test_a_realtime_plan_raises_the_pool_and_takes_every_core():
    """At a real-time priority the plan's rollouts take every thread of numba's setting
    even beside a busy process, each at SCHED_FIFO for the plan, each restored after."""
    from paddlecatch.planner_priority import can_raise, realtime_priority
    from paddlecatch.planner_threads import pool_thread_ids

    if not sys.platform.startswith("linux") or not can_raise(10) or numba.get_num_threads() < 2:
        pytest.skip("needs SCHED_FIFO and two threads")
    tids = pool_thread_ids()
    before = {t: os.sched_getscheduler(t) for t in tids}
    busy = subprocess.Popen([sys.executable, "-c", "while True: pass"])
    try:
        time.sleep(0.5)
        with realtime_priority(10) as raised:
            assert raised
            with rollout_threads(0, 10) as n:
                assert n == numba.get_num_threads() >= 2
                assert all(os.sched_getscheduler(t) == os.SCHED_FIFO for t in tids)
    finally:
        busy.kill()
        busy.wait()
    assert {t: os.sched_getscheduler(t) for t in tids} == before


def test_a_pool_that_cannot_be_raised_plans_on_the_free_cores(monkeypatch):
    import threading

    from paddlecatch.planner_threads import pool_thread_ids

    if not sys.platform.startswith("linux") or numba.get_num_threads() < 2:
        pytest.skip("needs two threads")
    tids = pool_thread_ids()
    policies = {t: os.sched_getscheduler(t) for t in tids}
    real = os.sched_setscheduler

    def refuse(tid, policy, param):
        if tid != threading.get_native_id() and policy == os.SCHED_FIFO:
            raise PermissionError("not allowed")
        return real(tid, policy, param)

    monkeypatch.setattr(os, "sched_getscheduler", lambda tid: os.SCHED_OTHER)
    monkeypatch.setattr(os, "sched_setscheduler", refuse)
    monkeypatch.setattr("paddlecatch.planner_threads.free_cores", lambda: 1)
    with rollout_threads(0, 10) as n:
        assert n == 1
    monkeypatch.undo()
    assert {t: os.sched_getscheduler(t) for t in tids} == policies


def test_one_blas_thread_limits_blas_inside_and_restores_it():
    """Inside the block every BLAS library numpy loaded runs one thread; on the way out
    (also on an exception) each gets its count back."""
    from threadpoolctl import threadpool_info

    from paddlecatch.blas_threads import one_blas_thread

    def blas_threads():
        return [lib["num_threads"] for lib in threadpool_info() if lib["user_api"] == "blas"]

    before = blas_threads()
    assert before  # numpy's BLAS is loaded
    with one_blas_thread():
        assert blas_threads() == [1] * len(before)
    assert blas_threads() == before
    with pytest.raises(RuntimeError), one_blas_thread():
        raise RuntimeError("inside")
    assert blas_threads() == before
