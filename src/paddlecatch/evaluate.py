"""Evaluation over many random throws, in worker processes or on Ray (eval_backends.py).

``evaluate(n, seed)`` runs the ``random`` throws of seeds seed .. seed + n - 1
and reports counts per outcome, the share caught, the median and 95th
percentile of the contact mismatch, the contact offset and the planning time,
and the failing seeds with their reasons. With ``crosscheck=True`` each worker also
replays its episode in MuJoCo (:mod:`paddlecatch.crosscheck`) and the report
gains a ``crosscheck`` block (:func:`crosscheck_block`).
"""

from __future__ import annotations

import json
import os
import sys
import time
from collections import Counter
from datetime import datetime, timezone
from pathlib import Path

import numpy as np

from paddlecatch.ball.scenarios import START_POSES
from paddlecatch.eval_backends import (  # noqa: F401 - available_cores, worker_count: API
    WORKERS_STOP_S,
    available_cores,
    open_backend,
    stop_workers,
    worker_count,
)
from paddlecatch.eval_worker import PER_THROW, WorkerSetup, freeze_overrides, thaw_overrides
from paddlecatch.exceptions import ConfigError
from paddlecatch.throw_family import Ranges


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


def _stats(values: list[float]) -> dict | None:
    vals = np.array([v for v in values if v is not None], dtype=float)
    if not len(vals):
        return None
    return {"median": float(np.median(vals)), "p95": float(np.percentile(vals, 95)),
            "n": len(vals)}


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


def evaluate(n: int = 200, seed: int = 0, jobs: int | None = None, robot: str = "ideal",
             slowdown: float | None = None, progress: bool = False, throws: str = "human",
             crosscheck: bool = False, partial_on_interrupt: bool = False, *,
             throw_ranges: Ranges = (), overrides: dict[str, dict] | None = None,
             backend: str = "processes", address: str | None = None,
             config: dict | None = None, sensing=None, drag: bool | None = None,
             start: str | None = None) -> dict:
    """Run ``n`` random throws of distribution ``throws`` and return the report dict
    (with a ``crosscheck`` block when ``crosscheck``: MuJoCo replays every episode).

    ``jobs`` workers (default and at most :func:`available_cores`, at most ``n``) on
    ``backend`` (:mod:`paddlecatch.eval_backends`: ``processes`` or ``ray``, ``address``
    a Ray cluster's). ``throw_ranges`` replace the family's ranges (checked by
    :func:`paddlecatch.throw_family.check_ranges`), ``overrides`` the physics,
    controller and paddle fields; ``config`` (the config file's path and text) goes
    into the report's ``parameters``. ``sensing`` (a
    :class:`~paddlecatch.sensing.config.SensingConfig`; None: perfect) is how every
    throw's catcher sees the ball, handed to the workers (:class:`WorkerSetup`); ``drag``
    (None: as the overrides say) sets the world's drag. Both go into ``parameters``, as
    does ``start``: the arm's start pose for every throw (``ready``, ``paddle-up``; None:
    the family's own).
    On a KeyboardInterrupt (SIGINT, or SIGTERM under
    :func:`paddlecatch.shutdown.signals_as_interrupts`) the workers are ended at once;
    with ``partial_on_interrupt`` and at least one throw done, the report of the throws
    done (seeds ``seed`` .. ``seed + k - 1``, in order) is returned with
    ``partial: true`` and ``n_requested``, otherwise the interrupt propagates.
    """
    jobs = worker_count(jobs, n)
    if drag is not None:
        overrides = {**(overrides or {})}
        overrides["physics"] = {**overrides.get("physics", {}), "drag": bool(drag)}
    if sensing is not None and sensing.mode == "perfect":
        sensing = None  # the report's default: the workers see the true ball
    if start is not None and start not in START_POSES:
        raise ConfigError("start", f"got {start!r}", ", ".join(START_POSES))
    setup = WorkerSetup(robot, slowdown, throws, tuple(throw_ranges),
                        freeze_overrides(overrides), crosscheck, sensing, start)
    runner = open_backend(backend, jobs, address)
    try:
        return run_evaluation(runner, setup, n, seed, progress, partial_on_interrupt, config)
    finally:
        runner.close()


def run_evaluation(runner, setup: WorkerSetup, n: int, seed: int, progress: bool = False,
                   partial_on_interrupt: bool = False, config: dict | None = None) -> dict:
    """:func:`evaluate` on an open backend ``runner`` (a sweep shares one over its points)."""
    from paddlecatch.compile_notice import mark_compiled
    from paddlecatch.shutdown import acknowledge, cleanup_on_exit, received

    seeds = list(range(seed, seed + n))
    start = time.perf_counter()
    results: list[dict] = []
    bar = _Progress(n, start) if progress else None
    try:
        with cleanup_on_exit(lambda: runner.abort(1.0)):
            for i, res in enumerate(runner.map(setup, seeds), start=1):
                results.append(res)
                if i == 1:
                    mark_compiled()
                if bar:
                    bar.show(i)
    except BaseException as exc:
        if received() is not None:
            acknowledge()  # in hand: stopping the workers may take a few seconds
        runner.abort()
        if bar:
            bar.end_line()
        interrupted = isinstance(exc, KeyboardInterrupt) or received() is not None
        if not (interrupted and partial_on_interrupt and results):
            raise
    report = _report(results, setup, seed, time.perf_counter() - start)
    report["parameters"] = parameters(setup, n, seed, runner, config)
    if len(results) < n:
        report["partial"] = True
        report["n_requested"] = n
    if setup.crosscheck:
        report["crosscheck"] = crosscheck_block(results)
    return report


FORMAT_VERSION = 2  # 2: schema, units, version, date_utc, parameters; per_throw's states
SCHEMA = "paddlecatch-eval-report"
UNITS = {  # report.json's figures: the unit of each (README, Evaluation)
    "slowdown": "s", "wall_s": "s", "max_limit_ratio": "1 (to Franka's table)",
    "contact_mismatch": "m/s", "contact_offset": "m", "planning_ms": "ms",
    "per_throw": {"mismatch": "m/s", "offset": "m", "planning_ms": "ms",
                  "limits": "1 (worst ratio to Franka's table)", "p0": "m", "v0": "m/s",
                  "arrival_p": "m", "arrival_speed": "m/s", "intercept_t": "s",
                  "physics_bound": "m/s"},
    "physics_bound": {"thresholds_m_s": "m/s", "ms": "ms"},
}


def parameters(setup: WorkerSetup, n: int, seed: int, runner, config: dict | None) -> dict:
    """What produced a report: every input, with the throw family's full ranges."""
    from paddlecatch.throw_family import range_fields

    ranges = {**range_fields(setup.throws), **dict(setup.throw_ranges)}
    return {
        "robot": setup.robot, "throws": setup.throws, "n": n, "first_seed": seed,
        "slowdown_s": setup.slowdown_s,
        "throw_ranges": {k: list(v) for k, v in sorted(ranges.items())},
        "throw_ranges_changed": sorted(k for k, _ in setup.throw_ranges),
        "overrides": thaw_overrides(setup.overrides), "crosscheck": setup.crosscheck,
        "sensing": sensing_parameters(setup.sensing), "start": setup.start,
        "backend": runner.name, "jobs": runner.jobs,
        "config_file": (config or {}).get("path"), "config": (config or {}).get("text"),
    }


def sensing_parameters(sensing) -> dict:
    """report.json's ``parameters.sensing``: the mode and, for the camera, its camera,
    estimator and replanning settings (the camera's seed: plus each throw's)."""
    import dataclasses

    if sensing is None:
        return {"mode": "perfect"}
    return {"mode": sensing.mode, **{k: v for k, v in dataclasses.asdict(sensing).items()
                                     if k != "mode"}}


def _per_throw(result: dict) -> dict:
    out = {k: result[k] for k in PER_THROW if k in result}
    if "crosscheck" in result:
        out["mujoco_outcome"] = result["crosscheck"]["outcome"]
        out["mujoco_agrees"] = result["crosscheck"]["agrees"]
    return out


def _report(results: list[dict], setup: WorkerSetup, seed: int, wall_s: float) -> dict:
    from paddlecatch.compile_notice import package_version

    n = len(results)
    counts = Counter(r["outcome"] for r in results)
    return {
        "format_version": FORMAT_VERSION, "schema": SCHEMA, "version": package_version(),
        "date_utc": datetime.now(timezone.utc).isoformat(timespec="seconds"),
        "units": UNITS,
        "robot": setup.robot, "throws": setup.throws, "n": n, "first_seed": seed,
        "slowdown": setup.slowdown_s,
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
        "per_throw": [_per_throw(r) for r in results],
        "wall_s": wall_s,
        **({"physics_bound": physics_bound_block(results, setup)}
           if results and "physics_bound_ms" in results[0] else {}),
    }


def physics_bound_block(results: list[dict], setup: WorkerSetup) -> dict:
    """report.json's ``physics_bound`` (``panda``): how many throws the per-throw bound
    allows - at most the planner's catch-again cap (``catch_again``) or the stickiness
    (``one_contact``) - and how many of those the planner caught; ``reached`` the share
    caught of ``catch_again``; ``caught_beyond``: caught throws the bound does not allow
    (a bound that is not one would show here); the bound's own time per throw [ms]."""
    from paddlecatch.planning.physics_bound import thresholds

    limits = thresholds(setup.build_system())
    out: dict = {"thresholds_m_s": limits}
    caught = [r["outcome"] == "caught" for r in results]
    for name, value in limits.items():
        allowed = [r["physics_bound"] is not None and r["physics_bound"] <= value
                   for r in results]
        out[name] = {"allowed": sum(allowed),
                     "caught": sum(a and c for a, c in zip(allowed, caught))}
    again = out["catch_again"]
    out["reached"] = again["caught"] / again["allowed"] if again["allowed"] else None
    out["caught_beyond"] = sum(c for c, r in zip(caught, results)
                               if r["physics_bound"] is None
                               or r["physics_bound"] > limits["catch_again"])
    out["unreachable"] = sum(r["physics_bound"] is None for r in results)
    out["ms"] = _stats([r["physics_bound_ms"] for r in results])
    return out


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
    sensing = (r.get("parameters") or {}).get("sensing") or {"mode": "perfect"}
    seen = "" if sensing["mode"] == "perfect" else (
        f", camera {sensing['camera']['rate_hz']:g} Hz, {1e3 * sensing['camera']['noise_m']:g} mm, "
        f"{1e3 * sensing['camera']['latency_s']:g} ms")
    lines += [f"{r['n']} random throws ({r.get('throws', 'human')}, seeds {r['first_seed']}.."
             f"{r['first_seed'] + r['n'] - 1}), robot {r['robot']}{seen}: "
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
    if r.get("physics_bound"):
        lines += ["", *format_physics_bound_block(r["physics_bound"], r["n"])]
    if r.get("crosscheck"):
        lines += ["", *format_crosscheck_block(r["crosscheck"])]
    return "\n".join(lines)


def format_physics_bound_block(b: dict, n: int) -> list[str]:
    """Lines of the report's physics-bound block."""
    limits, again, one = b["thresholds_m_s"], b["catch_again"], b["one_contact"]
    lines = [(f"physics bound (least relative normal speed within Franka's limits): "
              f"{again['allowed']} of {n} throws at most {limits['catch_again']:g} m/s "
              f"(caught after a bounce), {one['allowed']} at most {limits['one_contact']:g} "
              f"m/s (one contact); {b['unreachable']} not reachable in time at all"),
             (f"the planner caught {again['caught']} of the {again['allowed']} it allows "
              f"({_share(b['reached'])}), {one['caught']} of the {one['allowed']} one-contact "
              f"ones; caught beyond the bound: {b['caught_beyond']}")]
    if b["ms"]:
        lines.append(f"bound time per throw: median {b['ms']['median']:.0f} ms, "
                     f"p95 {b['ms']['p95']:.0f} ms")
    return lines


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
