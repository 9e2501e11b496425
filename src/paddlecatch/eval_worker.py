"""One evaluation throw, in a worker (a process of the pool, or a Ray worker).

A worker builds the catch system of a :class:`WorkerSetup` once (and plans one
warm-up throw, so no throw's planning time includes loading the compiled
kernels), keeps it while the setups it is handed stay the same, and runs throws
by seed: :func:`run_throw` returns the figures of one throw (SI units; the
keys of ``report.json``'s ``per_throw`` and more, see :data:`PER_THROW`).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from paddlecatch.throw_family import Ranges

# ((table, ((key, value), ...)), ...)
Overrides = tuple[tuple[str, tuple[tuple[str, object], ...]], ...]


def freeze_overrides(overrides: dict[str, dict] | None) -> Overrides:
    """{"physics": {...}, ...} as a hashable, ordered tuple (empty tables dropped)."""
    return tuple((table, tuple(sorted(values.items())))
                 for table, values in sorted((overrides or {}).items()) if values)


def thaw_overrides(overrides: Overrides) -> dict[str, dict]:
    return {table: dict(values) for table, values in overrides}


@dataclass(frozen=True)
class WorkerSetup:
    """What every throw of one evaluation shares (hashable: a worker caches by it).

    Attributes:
        robot: profile name (``ideal``, ``panda``).
        slowdown_s: fixed slowdown T_s [s], or None for the planner's choice.
        throws: the throw family (``human``, ``gentle``, ``toss``).
        throw_ranges: the family's ranges replaced (:mod:`paddlecatch.throw_family`).
        overrides: physics / controller / paddle field overrides (:func:`freeze_overrides`).
        crosscheck: also replay each episode in MuJoCo.
        sensing: None (``perfect``, the report's) or the
            :class:`~paddlecatch.sensing.config.SensingConfig` every throw's catcher
            sees the ball with; the camera's seed is its own plus the throw's (each
            throw its own measurements, the same ones on any backend).
        start: the arm's start pose for every throw, a name of
            :data:`~paddlecatch.ball.scenarios.START_POSES` (None: the family's own -
            paddle-up for the gentle lobs, the ready pose for the others).
    """

    robot: str = "ideal"
    slowdown_s: float | None = None
    throws: str = "human"
    throw_ranges: Ranges = ()
    overrides: Overrides = ()
    crosscheck: bool = False
    sensing: object = None
    start: str | None = None

    def sensing_of(self, seed: int):
        """The sensing configuration of throw ``seed`` (None: perfect sensing)."""
        if self.sensing is None or self.sensing.mode == "perfect":
            return None
        import dataclasses

        camera = dataclasses.replace(self.sensing.camera, seed=self.sensing.camera.seed + seed)
        return dataclasses.replace(self.sensing, camera=camera)

    def build_system(self):
        from paddlecatch.configure import build_system

        return build_system(self.robot, self.slowdown_s, None, thaw_overrides(self.overrides))


PER_THROW = ("seed", "outcome", "reason", "contacts", "bounces", "mismatch", "offset",
             "planning_ms", "limits", "p0", "v0", "arrival", "arrival_p", "arrival_speed",
             "intercept_t", "physics_bound")  # report.json per_throw: each throw's figures (SI, see README)

_WORKER: dict = {"setup": None, "system": None}


def start_process_worker() -> None:
    """A pool process's setup: SIGINT ignored (the parent ends the workers, shutdown.py)
    and one compiled-kernel thread (the processes already fill the cores)."""
    import signal

    signal.signal(signal.SIGINT, signal.SIG_IGN)
    _one_kernel_thread()


def _one_kernel_thread() -> None:
    import numba

    numba.set_num_threads(1)


def prepare(setup: WorkerSetup):
    """The catch system of ``setup``, built and warmed up on its first use in this worker."""
    if _WORKER["setup"] != setup:
        from paddlecatch.ball.scenarios import get_scenario
        from paddlecatch.planning.realtime import warm_up

        system = setup.build_system()
        warm_up(system, [get_scenario("side").initial_state()])
        if setup.crosscheck:  # build (and cache) the MuJoCo model before the first throw
            from paddlecatch.mujoco_world import world_for

            world_for(system.robot.paddle, system.physics)
        _WORKER.update(setup=setup, system=system)
    return _WORKER["system"]


def _arrival(episode, plan) -> tuple[str, list[float] | None, float | None]:
    """Where and how fast the ball arrives: at the planned intercept, or (none planned)
    at the predicted path's closest approach to the paddle's start centre."""
    if plan is not None:
        return "intercept", [float(x) for x in plan.p_ball], float(np.linalg.norm(plan.v_ball))
    path = np.asarray(episode.plan.path)
    if not len(path):
        return "none", None, None
    k = int(np.argmin(np.linalg.norm(path[:, :3] - np.asarray(episode.tip_pos[0]), axis=1)))
    return "closest", [float(x) for x in path[k, :3]], float(np.linalg.norm(path[k, 3:6]))


def run_throw(setup: WorkerSetup, seed: int) -> dict:
    """One throw of ``setup``: its outcome and figures."""
    from paddlecatch.ball.scenarios import from_start
    from paddlecatch.episode import run_episode
    from paddlecatch.outcome import summarize
    from paddlecatch.throw_family import draw_throw

    system = prepare(setup)
    scenario = from_start(draw_throw(setup.throws, seed, setup.throw_ranges), setup.start)
    episode = run_episode(system, scenario, sensing=setup.sensing_of(seed))
    s = summarize(episode)
    m = s["contact_velocity_mismatch"]
    plan = episode.plan.plan
    kind, p_arrival, speed = _arrival(episode, plan)
    out = {
        "seed": seed, "outcome": s["outcome"], "reason": s["reason"],
        "mismatch": m["total"] if m else None, "offset": s["contact_offset"],
        "planning_ms": s["planning_ms"], "bounces": s["bounces"], "contacts": s["contacts"],
        "limits": max(u["ratio"] for u in s["limits"].values()),
        "p0": list(scenario.p_world), "v0": list(scenario.v_world),
        "arrival": kind, "arrival_p": p_arrival, "arrival_speed": speed,
        "intercept_t": float(plan.t_c) if plan is not None else None,
    }
    bound = s.get("physics_bound")
    if bound is not None:  # panda: the least relative normal speed within the limits
        speed = bound["best_normal_speed_m_s"]
        out["physics_bound"] = speed  # None: no motion looked at reaches the ball in time
        out["physics_bound_ms"] = 1e3 * bound["elapsed_s"]
    if setup.crosscheck:
        from paddlecatch.crosscheck import crosscheck_episode

        out["crosscheck"] = crosscheck_episode(episode).as_dict()
    return out


def run_chunk(setup: WorkerSetup, seeds: list[int]) -> list[dict]:
    """Several throws in a row (a Ray task): one kernel thread, as in the pool."""
    _one_kernel_thread()
    return [run_throw(setup, seed) for seed in seeds]
