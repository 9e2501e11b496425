"""Planning-time benchmark: the batched planner against the per-candidate loop, same run.

    python benchmarks/run.py [--repeats N] [--loop-repeats M] [--json]

Prints, per named scenario, the median (and p95) planning time of stage 0 with
batched rollouts and with the per-candidate Python loop, measured in the same
run, and their ratio. Timing lives here, never in the tests.
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import statistics
import time

import numpy as np

from paddlecatch.ball.scenarios import NAMED_SCENARIOS
from paddlecatch.configure import build_system
from paddlecatch.planning.intercept import plan_intercept
from paddlecatch.planning.rollout import rollout, rollout_each


def time_plans(system, ball, rollout_fn, repeats: int) -> tuple[list[float], object]:
    times, result = [], None
    for _ in range(repeats):
        tic = time.perf_counter()
        result = plan_intercept(system, ball, rollout_fn=rollout_fn)
        times.append(1e3 * (time.perf_counter() - tic))
    return times, result


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeats", type=int, default=5, help="repeats of the batched planner")
    parser.add_argument("--loop-repeats", type=int, default=1, help="repeats of the loop")
    parser.add_argument("--json", action="store_true", help="print one JSON object instead")
    args = parser.parse_args()
    system = build_system()
    rows = []
    for name, scenario in NAMED_SCENARIOS.items():
        ball = scenario.initial_state()
        fast, res_fast = time_plans(system, ball, rollout, args.repeats)
        slow, res_slow = time_plans(system, ball, rollout_each, args.loop_repeats)
        same = (res_fast.plan is None and res_slow.plan is None) or (
            res_fast.plan.t_c == res_slow.plan.t_c)
        rows.append({
            "scenario": name, "candidates": res_fast.counts.get("candidates", 0),
            "batched_ms_median": statistics.median(fast),
            "batched_ms_p95": float(np.percentile(fast, 95)),
            "loop_ms_median": statistics.median(slow),
            "speedup": statistics.median(slow) / statistics.median(fast),
            "same_choice": bool(same),
        })
    machine = {"machine": platform.machine(), "processor": platform.processor() or "unknown",
               "cpus": os.cpu_count(), "python": platform.python_version()}
    if args.json:
        print(json.dumps({"machine": machine, "planning": rows}, indent=2))
        return
    print(f"stage-0 planning time, {machine['cpus']} CPUs, {machine['machine']}, "
          f"Python {machine['python']}; median of {args.repeats} (batched) / "
          f"{args.loop_repeats} (loop) runs")
    print(f"{'scenario':<12}{'cands':>7}{'batched ms':>12}{'p95 ms':>9}{'loop ms':>10}"
          f"{'loop/batched':>14}{'same':>6}")
    for r in rows:
        print(f"{r['scenario']:<12}{r['candidates']:>7}{r['batched_ms_median']:>12.1f}"
              f"{r['batched_ms_p95']:>9.1f}{r['loop_ms_median']:>10.1f}{r['speedup']:>13.1f}x"
              f"{'yes' if r['same_choice'] else 'NO':>6}")


if __name__ == "__main__":
    main()
