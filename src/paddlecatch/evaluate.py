"""Evaluation over many random throws, in parallel processes.

``evaluate(n, seed)`` runs the ``random`` throws of seeds seed .. seed + n - 1
and reports counts per outcome, the share caught, the median and 95th
percentile of the contact mismatch, the contact offset and the planning time,
and the failing seeds with their reasons. With ``crosscheck=True`` each worker also
replays its episode in MuJoCo (:mod:`paddlecatch.crosscheck`) and the report
gains a ``crosscheck`` block (:func:`crosscheck_block`).
"""

from __future__ import annotations

import json
import multiprocessing
import os
import sys
import time
from collections import Counter
from concurrent.futures import ProcessPoolExecutor
from pathlib import Path

import numpy as np

_SYSTEM = None
_THROWS = "human"
_CROSSCHECK = False


def _init(robot: str, slowdown: float | None, throws: str = "human",
          crosscheck: bool = False) -> None:
    """Worker setup: one compiled-kernel thread per process (the processes already
    fill the cores), and a warm-up plan so no throw's planning time includes
    loading the compiled kernels."""
    global _SYSTEM, _THROWS, _CROSSCHECK
    import signal

    import numba

    from paddlecatch.ball.scenarios import get_scenario
    from paddlecatch.configure import build_system
    from paddlecatch.planning.realtime import plan_realtime

    signal.signal(signal.SIGINT, signal.SIG_IGN)  # the parent ends the workers (shutdown.py)
    numba.set_num_threads(1)
    _THROWS = throws
    _SYSTEM = build_system(robot, slowdown)
    plan_realtime(_SYSTEM, get_scenario("side").initial_state())
    _CROSSCHECK = crosscheck
    if crosscheck:  # build (and cache) the MuJoCo model before the first throw
        from paddlecatch.mujoco_world import world_for

        world_for(_SYSTEM.robot.paddle, _SYSTEM.physics)


def run_seed(seed: int) -> dict:
    """One throw: its outcome and figures (in a worker process)."""
    from paddlecatch.ball.scenarios import get_scenario
    from paddlecatch.episode import run_episode
    from paddlecatch.outcome import summarize

    episode = run_episode(_SYSTEM, get_scenario("random", seed, _THROWS))
    s = summarize(episode)
    m = s["contact_velocity_mismatch"]
    out = {
        "seed": seed, "outcome": s["outcome"], "reason": s["reason"],
        "mismatch": m["total"] if m else None, "offset": s["contact_offset"],
        "planning_ms": s["planning_ms"], "bounces": s["bounces"], "contacts": s["contacts"],
        "limits": max(u["ratio"] for u in s["limits"].values()),
    }
    if _CROSSCHECK:
        from paddlecatch.crosscheck import crosscheck_episode

        out["crosscheck"] = crosscheck_episode(episode).as_dict()
    return out


def _worst(values) -> float | None:
    vals = [v for v in values if v is not None]
    return max(vals) if vals else None


def crosscheck_block(results: list[dict]) -> dict:
    """Agreement of the program's outcomes with MuJoCo's over ``results`` (from
    :func:`run_seed` with the crosscheck on): the rate overall and over the
    program's catches, the confusion counts (program outcome -> MuJoCo outcome ->
    count), the worst penetrations and lowest robot point over the caught
    episodes, the disagreeing seeds and the time per crosscheck."""
    checks = [(r["seed"], r["crosscheck"]) for r in results]
    caught = [c for _, c in checks if c["program_outcome"] == "caught"]
    confusion: dict[str, dict[str, int]] = {}
    for _, c in checks:
        row = confusion.setdefault(c["program_outcome"], {})
        row[c["outcome"]] = row.get(c["outcome"], 0) + 1
    return {
        "n": len(checks),
        "agreement": sum(c["agrees"] for _, c in checks) / len(checks) if checks else None,
        "agreement_caught": sum(c["agrees"] for c in caught) / len(caught) if caught else None,
        "n_caught": len(caught),
        "confusion": {k: dict(sorted(v.items())) for k, v in sorted(confusion.items())},
        "caught_max_ball_penetration": _worst(c["max_ball_penetration"] for c in caught),
        "caught_max_self_penetration": _worst(c["max_self_penetration"] for c in caught),
        "caught_max_paddle_penetration": _worst(c.get("max_paddle_penetration", 0.0)
                                                for c in caught),
        "caught_min_robot_height": min((c["min_robot_height"] for c in caught), default=None),
        "max_first_contact_dt": _worst(abs(c["first_contact_dt"]) for _, c in checks
                                       if c["first_contact_dt"] is not None),
        "disagree": [{"seed": seed, "program": c["program_outcome"], "mujoco": c["outcome"],
                      "reason": c["reason"]} for seed, c in checks if not c["agrees"]],
        "ms_per_episode": _stats([1e3 * c["wall_s"] for _, c in checks]),
    }


PER_THROW = ("seed", "outcome", "reason", "contacts", "bounces", "mismatch", "offset",
             "planning_ms", "limits")  # report.json per_throw: each throw's figures (SI)


def _stats(values: list[float]) -> dict | None:
    vals = np.array([v for v in values if v is not None], dtype=float)
    if not len(vals):
        return None
    return {"median": float(np.median(vals)), "p95": float(np.percentile(vals, 95)),
            "n": int(len(vals))}


class _Progress:
    """The progress bar on stderr, one line rewritten in place."""

    WIDTH = 30

    def __init__(self, total: int, start: float) -> None:
        self.total, self.start, self.open = total, start, False

    def show(self, done: int) -> None:
        filled = int(self.WIDTH * done / self.total)
        elapsed = time.perf_counter() - self.start
        sys.stderr.write(f"\r[{'#' * filled}{'.' * (self.WIDTH - filled)}] {done}/{self.total} "
                         f"{elapsed:5.0f} s")
        self.open = done < self.total
        if not self.open:
            sys.stderr.write("\n")
        sys.stderr.flush()

    def end_line(self) -> None:
        """End an unfinished bar's line (before anything else is printed)."""
        if self.open:
            sys.stderr.write("\n")
            sys.stderr.flush()
            self.open = False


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


WORKERS_STOP_S = 5.0  # s: an interrupted evaluation ends its workers within this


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


def evaluate(n: int = 200, seed: int = 0, jobs: int | None = None, robot: str = "ideal",
             slowdown: float | None = None, progress: bool = False, throws: str = "human",
             crosscheck: bool = False, partial_on_interrupt: bool = False) -> dict:
    """Run ``n`` random throws of distribution ``throws`` and return the report dict
    (with a ``crosscheck`` block when ``crosscheck``: MuJoCo replays every episode).

    ``jobs`` worker processes (default and at most :func:`available_cores`, at most
    ``n``). On a KeyboardInterrupt (SIGINT, or SIGTERM under
    :func:`paddlecatch.shutdown.signals_as_interrupts`) the workers are ended at once;
    with ``partial_on_interrupt`` and at least one throw done, the report of the throws
    done (seeds ``seed`` .. ``seed + k - 1``, in order) is returned with
    ``partial: true`` and ``n_requested``, otherwise the interrupt propagates.
    """
    from paddlecatch.compile_notice import mark_compiled
    from paddlecatch.shutdown import acknowledge, cleanup_on_exit, received, sigint_ignored

    jobs = worker_count(jobs, n)
    seeds = list(range(seed, seed + n))
    start = time.perf_counter()
    results = []
    bar = _Progress(n, start) if progress else None
    # spawn, not fork: the compiled planner runs its own threads, which a fork would not carry
    context = multiprocessing.get_context("spawn")
    pool = ProcessPoolExecutor(max_workers=jobs, initializer=_init,
                               initargs=(robot, slowdown, throws, crosscheck), mp_context=context)
    try:
        with cleanup_on_exit(lambda: stop_workers(pool, 1.0)):
            with sigint_ignored():  # the workers inherit it: a Ctrl-C reaches the parent only
                it = pool.map(run_seed, seeds, chunksize=1)
            for i, res in enumerate(it, start=1):
                results.append(res)
                if i == 1:
                    mark_compiled()
                if bar:
                    bar.show(i)
    except BaseException as exc:
        if received() is not None:
            acknowledge()  # in hand: stopping the workers may take a few seconds
        stop_workers(pool)
        if bar:
            bar.end_line()
        interrupted = isinstance(exc, KeyboardInterrupt) or received() is not None
        if not (interrupted and partial_on_interrupt and results):
            raise
    else:
        pool.shutdown()
    report = _report(results, robot, throws, seed, slowdown, time.perf_counter() - start)
    if len(results) < n:
        report["partial"] = True
        report["n_requested"] = n
    if crosscheck:
        report["crosscheck"] = crosscheck_block(results)
    return report


def _report(results: list[dict], robot: str, throws: str, seed: int, slowdown: float | None,
            wall_s: float) -> dict:
    n = len(results)
    counts = Counter(r["outcome"] for r in results)
    return {
        "format_version": 1,
        "robot": robot, "throws": throws, "n": n, "first_seed": seed, "slowdown": slowdown,
        "counts": dict(sorted(counts.items())),
        "share_caught": counts.get("caught", 0) / n,
        "caught_by_contacts": dict(sorted(Counter(
            r["contacts"] for r in results if r["outcome"] == "caught").items())),
        "max_limit_ratio": max(r["limits"] for r in results),
        "contact_mismatch": _stats([r["mismatch"] for r in results]),
        "contact_offset": _stats([r["offset"] for r in results]),
        "planning_ms": _stats([r["planning_ms"] for r in results]),
        "failures": [{"seed": r["seed"], "outcome": r["outcome"], "reason": r["reason"]}
                     for r in results if r["outcome"] != "caught"],
        "per_throw": [{k: r[k] for k in PER_THROW if k in r} for r in results],
        "wall_s": wall_s,
    }


REPORT_NAME = "report.json"


def write_report(report: dict, out_dir: str | Path) -> Path:
    """Write ``report.json`` into ``out_dir`` (atomically)."""
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    path = out / REPORT_NAME
    tmp = out / f".{REPORT_NAME}.tmp"
    tmp.write_text(json.dumps(report, indent=2) + "\n")
    os.replace(tmp, path)
    return path


def format_report(r: dict) -> str:
    """The report as a text table."""
    lines = []
    if r.get("partial"):
        lines += [f"PARTIAL: interrupted after {r['n']} of {r['n_requested']} throws", ""]
    lines += [f"{r['n']} random throws ({r.get('throws', 'human')}, seeds {r['first_seed']}.."
             f"{r['first_seed'] + r['n'] - 1}), robot {r['robot']}: "
             f"{100 * r['share_caught']:.1f} % caught", "",
             f"{'outcome':<14}{'count':>7}{'share':>9}"]
    for k, v in r["counts"].items():
        lines.append(f"{k:<14}{v:>7}{100 * v / r['n']:>8.1f}%")
    by = r.get("caught_by_contacts") or {}
    if by:
        lines.append("caught after " + ", ".join(
            f"{k} contact{'s' if int(k) > 1 else ''}: {v}" for k, v in by.items()))
    lines.append(f"worst limit ratio over all runs: {r['max_limit_ratio']:.2f} (Franka's table)")
    lines += ["", f"{'figure':<28}{'median':>10}{'p95':>10}"]
    for key, label, scale in (("contact_mismatch", "contact mismatch [m/s]", 1.0),
                              ("contact_offset", "contact offset [mm]", 1e3),
                              ("planning_ms", "planning time [ms]", 1.0)):
        st = r[key]
        if st:
            lines.append(f"{label:<28}{scale * st['median']:>10.4g}{scale * st['p95']:>10.4g}")
    if r["failures"]:
        lines += ["", "not caught:"]
        for f in r["failures"][:40]:
            lines.append(f"  seed {f['seed']:>5}  {f['outcome']:<12} {f['reason']}")
        if len(r["failures"]) > 40:
            lines.append(f"  ... and {len(r['failures']) - 40} more in report.json")
    if r.get("crosscheck"):
        lines += ["", *format_crosscheck_block(r["crosscheck"])]
    return "\n".join(lines)


def _mm(value) -> str:
    return "-" if value is None else f"{1e3 * value:.1f} mm"


def _share(value) -> str:
    return "-" if value is None else f"{100 * value:.1f} %"


def format_crosscheck_block(c: dict) -> list[str]:
    """Lines of the report's crosscheck block."""
    ms = c["ms_per_episode"]
    lines = [f"MuJoCo crosscheck: {_share(c['agreement'])} agree ({c['n']} episodes), "
             f"{_share(c['agreement_caught'])} of the {c['n_caught']} caught"
             + (f"; {ms['median']:.0f} ms per episode (median)" if ms else ""),
             f"  {'program -> MuJoCo':<20}counts"]
    for program, row in c["confusion"].items():
        lines.append(f"  {program:<20}" + ", ".join(f"{k} {v}" for k, v in row.items()))
    lines.append(f"  over the caught: ball penetration <= {_mm(c['caught_max_ball_penetration'])}, "
                 f"paddle side into the arm <= {_mm(c.get('caught_max_paddle_penetration'))}, "
                 f"any self penetration <= {_mm(c['caught_max_self_penetration'])}, lowest robot "
                 f"point {_mm(c['caught_min_robot_height'])}")
    if c["max_first_contact_dt"] is not None:
        lines.append(f"  first contact times differ by <= {1e3 * c['max_first_contact_dt']:.0f} ms")
    for d in c["disagree"][:40]:
        lines.append(f"  seed {d['seed']:>5}  {d['program']:<10} -> {d['mujoco']:<10} {d['reason']}")
    return lines
