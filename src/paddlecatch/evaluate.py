"""Evaluation over many random throws, in parallel processes.

``evaluate(n, seed)`` runs the ``random`` throws of seeds seed .. seed + n - 1
and reports counts per outcome, the share caught, the median and 95th
percentile of the contact mismatch, the contact offset and the planning time,
and the failing seeds with their reasons.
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


def _init(robot: str, slowdown: float | None, throws: str = "human") -> None:
    """Worker setup: one compiled-kernel thread per process (the processes already
    fill the cores), and a warm-up plan so no throw's planning time includes
    loading the compiled kernels."""
    global _SYSTEM, _THROWS
    import numba

    from paddlecatch.ball.scenarios import get_scenario
    from paddlecatch.configure import build_system
    from paddlecatch.planning.realtime import plan_realtime

    numba.set_num_threads(1)
    _THROWS = throws
    _SYSTEM = build_system(robot, slowdown)
    plan_realtime(_SYSTEM, get_scenario("side").initial_state())


def run_seed(seed: int) -> dict:
    """One throw: its outcome and figures (in a worker process)."""
    from paddlecatch.ball.scenarios import get_scenario
    from paddlecatch.episode import run_episode
    from paddlecatch.outcome import summarize

    s = summarize(run_episode(_SYSTEM, get_scenario("random", seed, _THROWS)))
    m = s["contact_velocity_mismatch"]
    return {
        "seed": seed, "outcome": s["outcome"], "reason": s["reason"],
        "mismatch": m["total"] if m else None, "offset": s["contact_offset"],
        "planning_ms": s["planning_ms"], "bounces": s["bounces"], "contacts": s["contacts"],
        "limits": max(u["ratio"] for u in s["limits"].values()),
    }


def _stats(values: list[float]) -> dict | None:
    vals = np.array([v for v in values if v is not None], dtype=float)
    if not len(vals):
        return None
    return {"median": float(np.median(vals)), "p95": float(np.percentile(vals, 95)),
            "n": int(len(vals))}


def _progress(done: int, total: int, start: float) -> None:
    width = 30
    filled = int(width * done / total)
    elapsed = time.perf_counter() - start
    sys.stderr.write(f"\r[{'#' * filled}{'.' * (width - filled)}] {done}/{total} {elapsed:5.0f} s")
    if done == total:
        sys.stderr.write("\n")
    sys.stderr.flush()


def evaluate(n: int = 200, seed: int = 0, jobs: int | None = None, robot: str = "ideal",
             slowdown: float | None = None, progress: bool = False, throws: str = "human") -> dict:
    """Run ``n`` random throws of distribution ``throws`` and return the report dict."""
    jobs = jobs or os.cpu_count() or 1
    seeds = list(range(seed, seed + n))
    start = time.perf_counter()
    results = []
    # spawn, not fork: the compiled planner runs its own threads, which a fork would not carry
    context = multiprocessing.get_context("spawn")
    with ProcessPoolExecutor(max_workers=jobs, initializer=_init, initargs=(robot, slowdown, throws),
                             mp_context=context) as pool:
        for i, res in enumerate(pool.map(run_seed, seeds, chunksize=1), start=1):
            results.append(res)
            if progress:
                _progress(i, n, start)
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
        "wall_s": time.perf_counter() - start,
    }


def write_report(report: dict, out_dir: str | Path) -> Path:
    """Write ``report.json`` into ``out_dir`` (atomically)."""
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    path = out / "report.json"
    tmp = out / ".report.json.tmp"
    tmp.write_text(json.dumps(report, indent=2) + "\n")
    os.replace(tmp, path)
    return path


def format_report(r: dict) -> str:
    """The report as a text table."""
    lines = [f"{r['n']} random throws ({r.get('throws', 'human')}, seeds {r['first_seed']}.."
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
    return "\n".join(lines)
