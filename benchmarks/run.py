"""Speed benchmark: stage-0 planning, the controller tick and whole episodes.

    python benchmarks/run.py [--robot ideal|panda|both] [--repeats N] [--random N]
                             [--load N,N,...] [--quick] [--json]

Everything is measured in the same run on this machine:

1. per named scenario, and over N random throws: the real-time planner
   (``plan_realtime``) against the exhaustive search (every 1 ms candidate
   unrolled whole, compiled) - median and p95, their ratio, and whether they
   choose the same intercept (same candidate time within 2 ms, or a condition
   number within 2 %); a random throw counts at the faster of two passes
   (:func:`planning_rows`); the ``all plans`` row pools every plan of the table;
2. the numpy reference: the batched exhaustive planner against the
   per-candidate Python loop (skipped with ``--quick``: it takes minutes);
3. one controller tick (stage 1 or 2) and a whole episode (plan + 1.5 s
   simulated) as a real-time factor;
4. shared cores: the real-time planner on the same throws with N busy processes
   beside it (``--load``, default 0, 1 and 2 - a robot's computer runs cameras,
   drivers and loggers beside the planner), its median and p95 per row, with the
   planning thread at its default real-time priority (where the process may
   raise it: :mod:`paddlecatch.planner_priority`) and at the normal priority.

Both robot profiles by default. For ``panda`` the exhaustive search is the same
full-velocity-match search under the limits; the real-time planner's partial
matches (which the exhaustive search does not make) count as agreeing when the
exhaustive search finds no full match either.

Timing lives here, never in the tests.
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import os
import platform
import subprocess
import sys
import time

import numpy as np

from paddlecatch.ball.scenarios import NAMED_SCENARIOS, get_scenario
from paddlecatch.configure import build_system
from paddlecatch.control import catcher as catcher_module
from paddlecatch.episode import run_episode, with_start_pose
from paddlecatch.planner_priority import can_raise
from paddlecatch.planning.fast_rollout import fast_rollout
from paddlecatch.planning.intercept import plan_intercept
from paddlecatch.planning.realtime import plan_realtime
from paddlecatch.planning.rollout import rollout, rollout_each
from paddlecatch.sensing.config import sensing_config

REPORT_DEMOS = ("drop-down", "side", "other-side")  # the numpy loop takes ~1 min each
REPLAN_LOBS = 12  # gentle lobs (seeds 0..) whose camera episodes give the replan row


def agrees(exhaustive, fast) -> bool:
    """Same full-match choice: both none, or the same candidate time within 2 ms,
    or a condition number within 2 % (a partial match counts as no full match)."""
    full = fast.plan if fast.plan is None or fast.plan.match == 1.0 else None
    if exhaustive.plan is None or full is None:
        return exhaustive.plan is None and full is None
    return (abs(exhaustive.plan.t_c - full.t_c) <= 0.002 + 1e-9
            or full.condition_number <= 1.02 * exhaustive.plan.condition_number)


def timed(fn, *args, **kwargs):
    tic = time.perf_counter()
    out = fn(*args, **kwargs)
    return 1e3 * (time.perf_counter() - tic), out


def stats(values) -> dict:
    return {"median": float(np.median(values)), "p95": float(np.percentile(values, 95))}


def planning_rows(base, repeats: int, n_random: int) -> list[dict]:
    """Planning times. The machine's speed drifts (a shared virtual machine), so the
    named scenarios are measured round after round, each round over all of them,
    and every row sees the same mix of fast and slow moments. Each planner runs in
    its own rounds (and its own loop over the random throws): the exhaustive
    search between two real-time plans would leave the caches cold. Each random
    throw is planned in two passes over all of them and counted at its faster
    time, so that a stall of the virtual machine (a plan taking 10-40 ms once in a
    few hundred, at any throw) is not taken for a slow throw; the named rows keep
    every repeat."""
    rows = []
    named = [(name, with_start_pose(base, sc), sc.initial_state())
             for name, sc in NAMED_SCENARIOS.items()]
    fast = {name: [] for name, _, _ in named}
    full = {name: [] for name, _, _ in named}
    for _ in range(repeats):
        for name, system, ball in named:
            fast[name].append(timed(plan_realtime, system, ball))
    for _ in range(repeats):
        for name, system, ball in named:
            full[name].append(timed(plan_intercept, system, ball, rollout_fn=fast_rollout))
    pooled_fast, pooled_full, pooled_agree = [], [], []
    for name, _, _ in named:
        rows.append(_row(name, [f[0] for f in fast[name]], [f[0] for f in full[name]],
                         [agrees(full[name][0][1], fast[name][0][1])]))
        pooled_fast.extend(f[0] for f in fast[name])
        pooled_full.extend(f[0] for f in full[name])
        pooled_agree.extend([agrees(full[name][0][1], fast[name][0][1])] * len(fast[name]))
    for throws in ("human", "gentle", "toss"):
        scs = [get_scenario("random", seed, throws) for seed in range(n_random)]
        systems = [with_start_pose(base, sc) for sc in scs]
        fast = [[timed(plan_realtime, sy, sc.initial_state()) for sy, sc in zip(systems, scs)]
                for _ in range(2)]
        full = [[timed(plan_intercept, sy, sc.initial_state(), rollout_fn=fast_rollout)
                 for sy, sc in zip(systems, scs)] for _ in range(2)]
        fast_ms = np.minimum(*([f[0] for f in one] for one in fast))
        full_ms = np.minimum(*([f[0] for f in one] for one in full))
        fast, full = fast[0], full[0]
        agree = [agrees(e[1], f[1]) for e, f in zip(full, fast)]
        if n_random:
            rows.append(_row(f"{throws} x{n_random}", fast_ms, full_ms, agree))
            pooled_fast.extend(fast_ms)
            pooled_full.extend(full_ms)
            pooled_agree.extend(agree)
    # every plan above pooled: what a controller planning these throws sees
    rows.append(_row("all plans", pooled_fast, pooled_full, pooled_agree))
    return rows


def replan_rows(base, repeats: int) -> dict:
    """The replans of the camera's catcher (100 Hz, 3 mm, 20 ms, no drag; every plan
    after an episode's first: from the estimate in flight, while the arm waits or
    from a moving arm):
    their inputs are recorded in the camera episodes of the report's demos and of
    ``REPLAN_LOBS`` gentle lobs, then each is timed as the random throws are, at the
    faster of ``repeats`` passes (at least 2) over all of them."""
    from paddlecatch import sensed_catch

    calls = []
    original = sensed_catch.plan_realtime

    def recording(system, ball, t_now=0.0, q_now=None, **kwargs):
        calls.append((system, ball, t_now, q_now, kwargs))
        return original(system, ball, t_now, q_now, **kwargs)

    scenarios = [NAMED_SCENARIOS[name] for name in REPORT_DEMOS] + [
        get_scenario("random", seed, "gentle") for seed in range(REPLAN_LOBS)]
    replans = []
    sensed_catch.plan_realtime = recording
    try:
        for seed, sc in enumerate(scenarios):
            calls.clear()
            # drag off, as for the demos (with drag the side throws have no intercept)
            run_episode(base, sc, sensing=sensing_config("camera", seed=seed, world_drag=False))
            replans.extend(calls[1:])  # the first plan is the planning rows' business
    finally:
        sensed_catch.plan_realtime = original
    if not replans:
        return {"replans": 0, "episodes": len(scenarios)}
    timings = [[timed(plan_realtime, sy, ball, t, q, **kw) for sy, ball, t, q, kw in replans]
               for _ in range(max(2, repeats))]
    times = np.min([[ms for ms, _ in one] for one in timings], axis=0)
    found = np.array([result.plan is not None for _, result in timings[0]])
    moving = np.array(["dq_now" in kw for *_, kw in replans])
    out = {"replans": len(replans), "episodes": len(scenarios), "all": stats(times)}
    for name, mask in (("found", found), ("from_moving_arm", moving),
                       ("while_waiting", ~moving)):
        out[name] = {"count": int(mask.sum()), **(stats(times[mask]) if mask.any() else {})}
    return out


def busy_processes(n: int) -> list[subprocess.Popen]:
    """``n`` processes that keep a core busy each (a pure Python loop)."""
    return [subprocess.Popen([sys.executable, "-c", "while True: pass"]) for _ in range(n)]


def load_rows(base, loads, repeats: int, n_random: int) -> list[dict]:
    """The real-time planner's times with ``N`` busy processes beside it, for each N
    of ``loads``: the named scenarios (``repeats`` rounds) and ``n_random`` throws
    of each family (each at the faster of two passes, as :func:`planning_rows`)."""
    named = [(name, with_start_pose(base, sc), sc.initial_state())
             for name, sc in NAMED_SCENARIOS.items()]
    families = {}
    for throws in ("human", "gentle", "toss"):
        scs = [get_scenario("random", seed, throws) for seed in range(n_random)]
        families[throws] = [(with_start_pose(base, sc), sc.initial_state()) for sc in scs]
    out = []
    for n in loads:
        for priority in ("realtime", "normal"):
            procs = busy_processes(n)
            try:
                time.sleep(0.5)  # the busy processes are running
                times = {name: [] for name, _, _ in named}
                for _ in range(repeats):
                    for name, system, ball in named:
                        times[name].append(timed(plan_realtime, _at(system, priority), ball)[0])
                for throws, cases in families.items():
                    if cases:
                        times[f"{throws} x{n_random}"] = np.minimum(*(
                            [timed(plan_realtime, _at(sy, priority), b)[0] for sy, b in cases]
                            for _ in range(2)))
            finally:
                for proc in procs:
                    proc.kill()
                    proc.wait()
            # every plan above pooled: what a controller planning these throws sees
            times["all plans"] = np.concatenate([np.asarray(v, float) for v in times.values()])
            out.append({"load": n, "priority": priority,
                        "rows": {k: stats(v) for k, v in times.items()}})
    return out


def _at(system, priority: str):
    """``system`` planning at its default real-time priority, or at the normal one."""
    if priority == "realtime":
        return system
    planner = dataclasses.replace(system.planner, realtime_priority=0)
    return dataclasses.replace(system, planner=planner)


def _row(name, fast_ms, full_ms, agree) -> dict:
    f, e = stats(fast_ms), stats(full_ms)
    return {"scenario": name, "realtime_ms": f, "exhaustive_ms": e,
            "speedup": e["median"] / f["median"], "agree": float(np.mean(agree))}


def numpy_rows(system) -> list[dict]:
    rows = []
    for name in REPORT_DEMOS:
        ball = NAMED_SCENARIOS[name].initial_state()
        t_batched, batched = timed(plan_intercept, system, ball, rollout_fn=rollout)
        t_loop, loop = timed(plan_intercept, system, ball, rollout_fn=rollout_each)
        rows.append({"scenario": name, "candidates": batched.counts.get("candidates", 0),
                     "batched_ms": t_batched, "loop_ms": t_loop,
                     "speedup": t_loop / t_batched, "agree": agrees(loop, batched)})
    return rows


def controller_tick_us(system, scenario: str = "side") -> dict:
    """Median and p95 time of one Catcher.tick in stages 1-2 of ``scenario`` [us]."""
    samples = []
    original = catcher_module.Catcher.tick

    def tick(self, *args):
        tic = time.perf_counter()
        out = original(self, *args)
        if self.phase in (1, 2):
            samples.append(1e6 * (time.perf_counter() - tic))
        return out

    catcher_module.Catcher.tick = tick
    try:
        run_episode(system, NAMED_SCENARIOS[scenario])
    finally:
        catcher_module.Catcher.tick = original
    return stats(samples)


def episode_rtf(system, repeats: int) -> dict:
    """Real-time factor of plan + 1.5 s simulated (median over repeats, per named
    scenario; round after round over the scenarios, as the planning times)."""
    walls = {name: [] for name in NAMED_SCENARIOS}
    for _ in range(repeats):
        for name, sc in NAMED_SCENARIOS.items():
            walls[name].append(timed(run_episode, system, sc, max_duration=1.5)[0] / 1e3)
    return {name: 1.5 / float(np.median(w)) for name, w in walls.items()}


def profile_report(robot: str, args) -> dict:
    system = build_system(robot)
    plan_realtime(system, NAMED_SCENARIOS["side"].initial_state())  # compile / load kernels
    run_episode(system, NAMED_SCENARIOS["side"], max_duration=0.1)
    return {
        "robot": robot,
        "planning": planning_rows(system, args.repeats, args.random),
        "replans": replan_rows(system, 3),
        "controller_tick_us": controller_tick_us(system, "side" if robot == "ideal" else "short-drop"),
        "episode_realtime_factor": episode_rtf(system, 9),
        "numpy_reference": [] if args.quick or robot != "ideal" else numpy_rows(system),
        "shared_cores": load_rows(system, args.load, max(1, args.repeats // 2), args.random),
    }


def _loads(text: str) -> tuple[int, ...]:
    try:
        loads = tuple(int(x) for x in text.split(","))
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected N or N,N,... such as 0,1,2, got {text!r}") \
            from None
    if any(n < 0 or n > 64 for n in loads):
        raise argparse.ArgumentTypeError(f"each N must be in [0, 64], got {text!r}")
    return loads


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--robot", choices=("ideal", "panda", "both"), default="both",
                        help="robot profile(s) to measure (default both)")
    parser.add_argument("--repeats", type=int, default=40, help="repeats per named scenario")
    parser.add_argument("--random", type=int, default=200,
                        help="random throws to plan, per throw distribution")
    parser.add_argument("--load", type=_loads, default=(0, 1, 2),
                        help="busy processes beside the planner, one row each (default 0,1,2)")
    parser.add_argument("--quick", action="store_true", help="skip the numpy per-candidate loop")
    parser.add_argument("--json", action="store_true", help="print one JSON object instead")
    args = parser.parse_args()
    robots = ("ideal", "panda") if args.robot == "both" else (args.robot,)
    report = {
        "machine": {"machine": platform.machine(), "cpus": os.cpu_count(),
                    "python": platform.python_version(), "processor": platform.processor()},
        "profiles": [profile_report(robot, args) for robot in robots],
    }
    if args.json:
        print(json.dumps(report, indent=2))
    else:
        m = report["machine"]
        print(f"paddlecatch benchmark - {m['cpus']} CPUs {m['machine']}, Python {m['python']}")
        for r in report["profiles"]:
            print_table(r, args)


def print_table(r: dict, args) -> None:
    print(f"\n== robot {r['robot']}")
    print("stage 0 (ms): real-time planner vs exhaustive search (compiled), same run")
    print(f"{'scenario':<13}{'rt median':>10}{'rt p95':>9}{'exh median':>12}{'exh p95':>9}"
          f"{'exh/rt':>8}{'agree':>8}")
    for row in r["planning"]:
        f, e = row["realtime_ms"], row["exhaustive_ms"]
        print(f"{row['scenario']:<13}{f['median']:>10.2f}{f['p95']:>9.2f}{e['median']:>12.2f}"
              f"{e['p95']:>9.2f}{row['speedup']:>7.1f}x{100 * row['agree']:>7.0f}%")
    rp = r["replans"]
    if rp["replans"]:
        print(f"\nreplans in flight (every plan after an episode's first; camera 100 Hz, 3 mm, "
              f"20 ms, no drag; the report's demos and {REPLAN_LOBS} gentle lobs, "
              f"{rp['episodes']} episodes), ms")
        print(f"{'replans':<22}{'count':>6}{'median':>9}{'p95':>8}")
        for key, label in (("all", "all"), ("found", "found an intercept"),
                           ("from_moving_arm", "from a moving arm"),
                           ("while_waiting", "while the arm waits")):
            row = rp[key]
            count = rp["replans"] if key == "all" else row["count"]
            cells = (f"{row['median']:>9.2f}{row['p95']:>8.2f}" if "median" in row
                     else f"{'-':>9}{'-':>8}")
            print(f"{label:<22}{count:>6}{cells}")
    tick = r["controller_tick_us"]
    print(f"\ncontroller tick (stage 1-2): median {tick['median']:.1f} us, p95 {tick['p95']:.1f} us")
    rtf = ", ".join(f"{k} {v:.1f}x" for k, v in r["episode_realtime_factor"].items())
    print(f"episode (plan + 1.5 s simulated), real-time factor: {rtf}")
    if r["shared_cores"]:
        loads = r["shared_cores"]
        allowed = "allowed" if can_raise() else "NOT allowed here: both rows at normal priority"
        print("\nstage 0 (ms) on shared cores: N busy processes beside the real-time planner;"
              f" rt = its threads at real-time priority ({allowed}), nrm = normal priority")
        print(f"{'scenario':<13}" + "".join(
            f"{'N=' + str(x['load']) + (' rt' if x['priority'] == 'realtime' else ' nrm'):>11}"
            f"{'p95':>7}" for x in loads))
        for name in loads[0]["rows"]:
            cells = "".join(f"{x['rows'][name]['median']:>11.2f}{x['rows'][name]['p95']:>7.2f}"
                            for x in loads)
            print(f"{name:<13}{cells}")
    if r["numpy_reference"]:
        print("\nnumpy reference (ms): batched exhaustive planner vs per-candidate loop")
        print(f"{'scenario':<13}{'cands':>6}{'batched':>10}{'loop':>10}{'loop/batched':>14}{'same':>6}")
        for row in r["numpy_reference"]:
            print(f"{row['scenario']:<13}{row['candidates']:>6}{row['batched_ms']:>10.0f}"
                  f"{row['loop_ms']:>10.0f}{row['speedup']:>13.1f}x{'yes' if row['agree'] else 'NO':>6}")


if __name__ == "__main__":
    main()
