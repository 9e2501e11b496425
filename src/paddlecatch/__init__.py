"""paddlecatch: a simulated Franka Panda with a paddle that catches a thrown tennis ball.

The public API (docs/api.md)::

    import paddlecatch

    episode = paddlecatch.simulate("drop-down")          # the built-in planner and catcher
    print(episode.outcome, episode.summary()["contacts"])
    episode.save("runs/api")                              # episode.npz, episode.csv, summary.json
    episode.plot("runs/api")                              # ball.png, velocity.png, joints.png

* :func:`simulate` - one throw -> :class:`Episode` (summary, files, plots, replay, arrays);
* :func:`evaluate` - many random throws in parallel -> the ``report.json`` dict;
* :class:`Controller` - the interface of a controller run by :func:`simulate` in place
  of the built-in catcher (:mod:`paddlecatch.controller`);
* the Gymnasium environment ``paddlecatch/Catch-v0`` is registered by
  ``import paddlecatch.envs`` (the ``gym`` extra).

Everything but :func:`simulate` and :func:`evaluate` is imported when first used,
so ``import paddlecatch`` stays light. (:func:`evaluate` wraps the function of the
same name in the module :mod:`paddlecatch.evaluate`; ``from paddlecatch.evaluate
import ...`` still reaches that module.)
"""

from __future__ import annotations

import importlib

from paddlecatch import kernel_cache

kernel_cache.refresh()  # before any kernel loads: a cache built from other sources is stale

from paddlecatch.evaluation import evaluate
from paddlecatch.exceptions import ConfigError, PaddlecatchError, ScenarioError
from paddlecatch.sensing import SENSING_MODES
from paddlecatch.simulation import simulate

__version__ = "0.1.0"

_LAZY = {
    "Episode": "paddlecatch.episode_view",
    "Controller": "paddlecatch.controller",
    "ArmKinematics": "paddlecatch.control.tracking",
    "Scenario": "paddlecatch.ball.scenarios",
    "scenario_names": "paddlecatch.ball.scenarios",
}


def __getattr__(name: str):
    if name in _LAZY:
        value = getattr(importlib.import_module(_LAZY[name]), name)
        globals()[name] = value
        return value
    raise AttributeError(f"module 'paddlecatch' has no attribute {name!r}")


def __dir__() -> list[str]:
    return sorted(set(globals()) | set(_LAZY))


__all__ = [
    "SENSING_MODES",
    "ArmKinematics",
    "ConfigError",
    "Controller",
    "Episode",
    "PaddlecatchError",
    "Scenario",
    "ScenarioError",
    "__version__",
    "evaluate",
    "scenario_names",
    "simulate",
]
