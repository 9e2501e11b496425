"""Paired speed comparison of the real-time planner: this tree against a git revision.

    python benchmarks/compare.py --base REV [--robot ideal|panda] [--n 100]
                                 [--throws toss,gentle,human] [--named side,drop-down]

The machine this project runs on is a shared virtual machine whose speed drifts by
30-60 % within minutes, so two benchmark runs minutes apart cannot tell a 5 % change.
Here two worker processes - one importing ``paddlecatch`` from a checkout of ``REV``
(a temporary git worktree), one from this tree - plan the same throw one right after
the other, the order alternating from throw to throw, in two passes; each throw counts
at its faster pass in each tree. The table gives each tree's median and p95 per
family, the median of the per-throw ratios (this tree / ``REV``) and how many plans
chose the same intercept (same candidate time) - a change meant to be pure speed
should keep them all.

The base worktree compiles its kernels on first use (a minute or two); it is removed
at the end. Timing lives here, never in the tests.
"""

from __future__ import annotations

import argparse
import os
import subprocess
import sys
import tempfile
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parent.parent
FAMILIES = ("human", "gentle", "toss")
NAMED_REPEATS = 10  # plans of each named scenario


def worker(robot: str) -> None:
    """Plan throws named on stdin (``family seed``, or ``scenario repeat``), one per line, and
    print each plan's time [ms] and intercept time [s] (-1 without a plan)."""
    from paddlecatch.ball.scenarios import NAMED_SCENARIOS, get_scenario
    from paddlecatch.configure import build_system
    from paddlecatch.episode import with_start_pose
    from paddlecatch.planning.realtime import plan_realtime

    base = build_system(robot)
    cases: dict = {}

    def case(name: str, seed: int):
        key = (name, 0 if name in NAMED_SCENARIOS else seed)  # a named one: seed = repeat
        if key not in cases:
            sc = (NAMED_SCENARIOS[name] if name in NAMED_SCENARIOS
                  else get_scenario("random", seed, name))
            cases[key] = (with_start_pose(base, sc), sc.initial_state())
        return cases[key]

    for name in FAMILIES:  # the kernels loaded (or compiled), the caches built
        for seed in range(3):
            plan_realtime(*case(name, seed))
    print("ready", flush=True)
    for line in sys.stdin:
        name, seed = line.split()
        result = plan_realtime(*case(name, int(seed)))
        t_c = result.plan.t_c if result.plan is not None else -1.0
        print(f"{result.planning_ms:.5f} {t_c:.6f}", flush=True)


def _start(src: Path, robot: str) -> subprocess.Popen:
    env = dict(os.environ, PYTHONPATH=str(src))
    proc = subprocess.Popen([sys.executable, __file__, "--worker", robot], stdin=subprocess.PIPE,
                            stdout=subprocess.PIPE, text=True, env=env)
    if proc.stdout.readline().strip() != "ready":
        raise SystemExit(f"the worker on {src} did not start")
    return proc


def _ask(proc: subprocess.Popen, name: str, seed: int) -> tuple[float, float]:
    proc.stdin.write(f"{name} {seed}\n")
    proc.stdin.flush()
    ms, t_c = proc.stdout.readline().split()
    return float(ms), float(t_c)


def compare(base_src: Path, head_src: Path, robot: str, jobs: list[tuple[str, int]]) -> dict:
    """{tree: {(name, seed): [ms per pass]}} and the plans' intercept times of the first
    pass, for ``"base"`` and ``"head"``."""
    procs = {"base": _start(base_src, robot), "head": _start(head_src, robot)}
    times = {k: {} for k in procs}
    t_c = {k: {} for k in procs}
    try:
        for rep in range(2):
            for i, job in enumerate(jobs):
                order = ("base", "head") if (i + rep) % 2 == 0 else ("head", "base")
                for k in order:
                    ms, tc = _ask(procs[k], *job)
                    times[k].setdefault(job, []).append(ms)
                    t_c[k].setdefault(job, tc)
    finally:
        for proc in procs.values():
            proc.kill()
            proc.wait()
    return {"times": times, "t_c": t_c}


def _parse(argv=None) -> argparse.Namespace:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--base", help="the git revision to compare against (required)")
    parser.add_argument("--robot", choices=("ideal", "panda"), default="ideal")
    parser.add_argument("--n", type=int, default=100, help="random throws per family (default 100)")
    parser.add_argument("--throws", default="toss,gentle,human",
                        help="throw families, comma-separated (default toss,gentle,human)")
    parser.add_argument("--named", default="side,drop-down,other-side",
                        help=f"named scenarios, {NAMED_REPEATS} plans each (default the report's demos)")
    parser.add_argument("--worker", help=argparse.SUPPRESS)
    args = parser.parse_args(argv)
    if args.worker is None and args.base is None:
        parser.error("--base REV is required")
    if args.worker is None and not 1 <= args.n <= 1000:
        parser.error(f"--n must be in [1, 1000], got {args.n}")
    return args


def main(argv=None) -> None:
    args = _parse(argv)
    if args.worker is not None:
        worker(args.worker)
        return
    throws = [t for t in args.throws.split(",") if t]
    named = [t for t in args.named.split(",") if t]
    jobs = [(t, s) for t in throws for s in range(args.n)] + [(n, r) for n in named
                                                               for r in range(NAMED_REPEATS)]
    rev = subprocess.run(["git", "-C", str(ROOT), "rev-parse", "--short", args.base],
                         capture_output=True, text=True)
    if rev.returncode:
        raise SystemExit(f"--base: not a revision of this repository: {args.base!r}")
    with tempfile.TemporaryDirectory(prefix="paddlecatch-base-") as tmp:
        tree = Path(tmp) / "tree"
        subprocess.run(["git", "-C", str(ROOT), "worktree", "add", "--detach", "-q", str(tree),
                        args.base], check=True)
        try:
            out = compare(tree / "src", ROOT / "src", args.robot, jobs)
        finally:
            subprocess.run(["git", "-C", str(ROOT), "worktree", "remove", "--force", str(tree)],
                           check=False)
    _table(out, throws + named, rev.stdout.strip(), args.robot)


def _table(out: dict, groups: list[str], rev: str, robot: str) -> None:
    times, t_c = out["times"], out["t_c"]
    best = {k: {job: min(v) for job, v in times[k].items()} for k in times}
    print(f"paddlecatch planner, {robot}: this tree (head) against {rev} (base), paired, ms")
    print(f"{'throws':<12}{'plans':>6}{'base med':>10}{'p95':>8}{'head med':>10}{'p95':>8}"
          f"{'head/base':>11}{'same':>7}")
    rows = [(g, [job for job in best["base"] if job[0] == g]) for g in groups]
    rows.append(("all", list(best["base"])))
    for name, jobs in rows:
        if not jobs:
            continue
        b = np.array([best["base"][j] for j in jobs])
        h = np.array([best["head"][j] for j in jobs])
        same = sum(abs(t_c["base"][j] - t_c["head"][j]) < 1e-9 for j in jobs)
        print(f"{name:<12}{len(jobs):>6}{np.median(b):>10.2f}{np.percentile(b, 95):>8.2f}"
              f"{np.median(h):>10.2f}{np.percentile(h, 95):>8.2f}{np.median(h / b):>11.3f}"
              f"{same:>4}/{len(jobs):<3}")


if __name__ == "__main__":
    main()
