"""Where an evaluation's throws run: worker processes on this machine, or Ray.

A backend maps a :class:`~paddlecatch.eval_worker.WorkerSetup` over seeds and
yields each throw's figures *in seed order*; the same seeds give the same
figures on either backend (each throw is deterministic; only the planning time,
a wall time, differs). :meth:`abort` ends the workers at once (an interrupt),
:meth:`close` in order. A backend serves several setups in a row (a sweep)
with the same workers.

* ``processes`` (default): a pool of ``jobs`` spawned processes, one throw per task.
* ``ray``: a local Ray instance with ``jobs`` CPUs, or the cluster at ``address``;
  one task per chunk of throws. Ray is an optional extra, imported only here
  (``pip install 'paddlecatch[ray]'``); on a cluster every node needs paddlecatch
  installed.
"""

from __future__ import annotations

import math
import os
import time
from collections.abc import Iterator
from concurrent.futures import ProcessPoolExecutor
from itertools import repeat

from paddlecatch.eval_worker import WorkerSetup, run_chunk, run_throw, start_process_worker
from paddlecatch.exceptions import ConfigError, MissingDependency

BACKENDS = ("processes", "ray")
RAY_INSTALL = "pip install 'paddlecatch[ray]'"
WORKERS_STOP_S = 5.0  # s: an interrupted evaluation ends its workers within this
RAY_CHUNKS_PER_CPU = 4  # Ray tasks per CPU: small enough for a progress bar, few enough to be cheap
RAY_MAX_CHUNK = 25  # throws in one Ray task, at most
RAY_POLL_S = 0.5  # s: how often the driver looks up from ray.wait (so a signal gets through)


def available_cores() -> int:
    """The cores this process may run on."""
    if hasattr(os, "process_cpu_count"):  # Python >= 3.13
        return os.process_cpu_count() or 1
    if hasattr(os, "sched_getaffinity"):
        return len(os.sched_getaffinity(0)) or 1
    return os.cpu_count() or 1


def worker_count(jobs: int | None, n: int) -> int:
    """Worker processes for ``n`` throws: ``jobs`` (default the cores), at most the cores
    and at most ``n``."""
    cores = available_cores()
    return max(1, min(jobs or cores, cores, n))


def stop_workers(pool: ProcessPoolExecutor, timeout_s: float = WORKERS_STOP_S) -> None:
    """End ``pool``'s worker processes now (SIGTERM, then SIGKILL), dropping their work."""
    processes = list((getattr(pool, "_processes", None) or {}).values())
    pool.shutdown(wait=False, cancel_futures=True)
    for proc in processes:
        if proc.is_alive():
            proc.terminate()
    deadline = time.monotonic() + 0.6 * timeout_s
    for proc in processes:
        proc.join(max(0.0, deadline - time.monotonic()))
    for proc in processes:
        if proc.is_alive():
            proc.kill()
            proc.join(0.2 * timeout_s)


class ProcessBackend:
    """A pool of ``jobs`` spawned worker processes (spawn, not fork: the compiled planner
    runs its own threads, which a fork would not carry)."""

    name = "processes"

    def __init__(self, jobs: int) -> None:
        import multiprocessing

        self.jobs = jobs
        self.pool = ProcessPoolExecutor(max_workers=jobs, initializer=start_process_worker,
                                        mp_context=multiprocessing.get_context("spawn"))

    def map(self, setup: WorkerSetup, seeds: list[int]) -> Iterator[dict]:
        from paddlecatch.shutdown import sigint_ignored

        with sigint_ignored():  # the workers inherit it: a Ctrl-C reaches the parent only
            return self.pool.map(run_throw, repeat(setup), seeds, chunksize=1)

    def abort(self, timeout_s: float = WORKERS_STOP_S) -> None:
        stop_workers(self.pool, timeout_s)

    def close(self) -> None:
        self.pool.shutdown()


def import_ray():
    """The ``ray`` module, or :class:`MissingDependency` naming the extra."""
    try:
        import ray
    except ImportError:
        raise MissingDependency("ray", RAY_INSTALL) from None
    return ray


class RayBackend:
    """Ray: a local instance with ``jobs`` CPUs, or the cluster at ``address``."""

    name = "ray"

    def __init__(self, jobs: int, address: str | None = None) -> None:
        import logging
        import signal

        from paddlecatch.shutdown import SIGNALS, cleanup_on_exit

        ray = import_ray()
        os.environ.setdefault("RAY_USAGE_STATS_ENABLED", "0")  # no network: no usage report
        previous = {s: signal.getsignal(s) for s in SIGNALS}
        quiet = {"log_to_driver": False, "logging_level": logging.WARNING}
        try:  # an interrupt while Ray starts: shut down what started
            with cleanup_on_exit(ray.shutdown):
                if address:
                    ray.init(address=address, **quiet)
                    self.jobs = max(1, int(ray.cluster_resources().get("CPU", 1)))
                else:
                    ray.init(num_cpus=jobs, include_dashboard=False, **quiet)
                    self.jobs = jobs
        except BaseException:
            ray.shutdown()
            raise
        finally:
            for s, handler in previous.items():  # ray.init installs its own SIGTERM handler
                signal.signal(s, handler)
        self.ray = ray
        self.task = ray.remote(num_cpus=1)(run_chunk)
        self.pending: list = []

    def _chunks(self, seeds: list[int]) -> list[list[int]]:
        size = max(1, min(RAY_MAX_CHUNK, math.ceil(len(seeds) / (RAY_CHUNKS_PER_CPU * self.jobs))))
        return [seeds[i:i + size] for i in range(0, len(seeds), size)]

    def map(self, setup: WorkerSetup, seeds: list[int]) -> Iterator[dict]:
        refs = [self.task.remote(setup, chunk) for chunk in self._chunks(seeds)]
        self.pending = list(refs)
        return self._in_order(refs)

    def _in_order(self, refs: list) -> Iterator[dict]:
        ray, done, k = self.ray, {}, 0
        while k < len(refs):
            if refs[k] not in done:
                ready, self.pending = ray.wait(self.pending, num_returns=1, timeout=RAY_POLL_S)
                for ref in ready:
                    done[ref] = ray.get(ref)
                continue
            yield from done.pop(refs[k])
            k += 1

    def abort(self, timeout_s: float = WORKERS_STOP_S) -> None:
        for ref in self.pending:
            try:
                self.ray.cancel(ref, force=True)
            except Exception:  # noqa: BLE001 - already done or gone: nothing to cancel
                pass
        self.pending = []
        self.ray.shutdown()

    def close(self) -> None:
        self.ray.shutdown()


def open_backend(name: str, jobs: int, address: str | None = None):
    """A :class:`ProcessBackend` or a :class:`RayBackend` (``address``: Ray only)."""
    if name not in BACKENDS:
        raise ConfigError("backend", f"unknown backend {name!r}", ", ".join(BACKENDS))
    if address and name != "ray":
        raise ConfigError("address", "joins a Ray cluster: give it with backend ray", "ray")
    if name == "ray":
        return RayBackend(jobs, address)
    return ProcessBackend(jobs)
