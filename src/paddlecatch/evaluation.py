"""``evaluate``: many random throws in parallel processes, as ``paddlecatch eval`` runs them.

Checks the arguments (each error names the field and its valid range), then
runs :func:`paddlecatch.evaluate.evaluate` - the module's function, which this
one wraps - and optionally writes ``report.json``.
"""

from __future__ import annotations

from pathlib import Path

from paddlecatch.eval_backends import BACKENDS, import_ray
from paddlecatch.evaluate import evaluate as _evaluate
from paddlecatch.exceptions import ConfigError


def _count(name: str, value, low: int) -> int:
    if isinstance(value, bool) or not isinstance(value, int) or value < low:
        raise ConfigError(name, f"got {value!r}", f"an integer >= {low}")
    return value


def evaluate(n: int = 200, *, seed: int = 0, robot: str = "ideal", throws: str = "human",
             jobs: int | None = None, slowdown: float | None = None, crosscheck: bool = False,
             progress: bool = False, out_dir: str | Path | None = None,
             backend: str = "processes", address: str | None = None) -> dict:
    """Run the random throws of seeds ``seed .. seed + n - 1`` and return the report.

    Args:
        n: number of throws; seed: the first seed.
        robot: ``ideal`` or ``panda``; throws: ``human``, ``gentle`` or ``toss``.
        jobs: worker processes (default: one per core).
        slowdown: a fixed slowdown T_s [s] (default: the planner chooses).
        crosscheck: also replay every episode in MuJoCo (the report's ``crosscheck`` block).
        progress: draw a progress bar on stderr.
        out_dir: also write ``report.json``, ``throws.csv`` and ``report.html`` there.
        backend: ``processes`` (default) or ``ray`` (the ``ray`` extra); address: a Ray
            cluster's (default: a local Ray instance).

    Returns:
        The ``report.json`` dict: ``counts`` per outcome, ``share_caught``, the contact
        figures, ``failures`` and ``per_throw`` (README, *Evaluation*).

    Raises:
        ConfigError: a bad argument (named, with its valid range).
    """
    from paddlecatch.ball.scenarios import THROW_DISTRIBUTIONS
    from paddlecatch.configure import build_system

    _count("n", n, 1)
    _count("seed", seed, 0)
    if jobs is not None:
        _count("jobs", jobs, 1)
    if throws not in THROW_DISTRIBUTIONS:
        raise ConfigError("throws", f"unknown distribution {throws!r}",
                          ", ".join(THROW_DISTRIBUTIONS))
    build_system(robot, slowdown)  # the profile and the slowdown, before any worker starts
    if backend not in BACKENDS:
        raise ConfigError("backend", f"unknown backend {backend!r}", ", ".join(BACKENDS))
    if address and backend != "ray":
        raise ConfigError("address", "joins a Ray cluster: give it with backend ray", "ray")
    if backend == "ray":
        import_ray()
    if crosscheck:
        from paddlecatch.mujoco_world import import_mujoco

        import_mujoco()
    report = _evaluate(n, seed, jobs, robot, slowdown, progress=progress, throws=throws,
                       crosscheck=crosscheck, backend=backend, address=address)
    if out_dir is not None:
        from paddlecatch.eval_outputs import write_eval_outputs

        Path(out_dir).mkdir(parents=True, exist_ok=True)
        write_eval_outputs(report, out_dir)
    return report


__all__ = ["evaluate"]
