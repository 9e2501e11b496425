"""``throws.csv``: an evaluation's per-throw table, one row per throw, units in the headers.

Columns (:data:`COLUMNS`; an empty cell: no value, e.g. no contact, no intercept):

* ``seed``; ``outcome`` and ``reason`` (README, *Outputs*); ``contacts``, ``bounces``;
* ``p0_x_m`` .. ``p0_z_m``, ``v0_x_m_s`` .. ``v0_z_m_s``: the ball's initial state
  (world frame), ``speed0_m_s`` its speed;
* ``arrival``: ``intercept`` (the planned meeting point) or ``closest`` (none planned:
  the predicted path's closest approach to the paddle's start centre);
  ``arrival_x_m`` .. ``arrival_z_m`` that point, ``arrival_speed_m_s`` the ball's speed
  there; ``intercept_t_s`` the planned contact time;
* ``mismatch_m_s``: the ball-paddle velocity at first contact; ``offset_m``: its distance
  from the disc centre; ``planning_ms``: the first plan's wall time;
  ``worst_limit_ratio``: the worst ratio to Franka's table over every joint and kind;
  ``physics_bound_m_s`` (``panda``): the least relative normal speed at contact any
  motion within Franka's limits looked at reaches (empty: none reaches the ball in
  time, or another profile; :mod:`paddlecatch.planning.physics_bound`);
* with the crosscheck: ``mujoco_outcome``, ``mujoco_agrees``.
"""

from __future__ import annotations

import csv
import math
import os
from pathlib import Path

THROWS_NAME = "throws.csv"
COLUMNS = ("seed", "outcome", "reason", "contacts", "bounces",
           "p0_x_m", "p0_y_m", "p0_z_m", "v0_x_m_s", "v0_y_m_s", "v0_z_m_s", "speed0_m_s",
           "arrival", "arrival_x_m", "arrival_y_m", "arrival_z_m", "arrival_speed_m_s",
           "intercept_t_s", "mismatch_m_s", "offset_m", "planning_ms", "worst_limit_ratio",
           "physics_bound_m_s")
CROSSCHECK_COLUMNS = ("mujoco_outcome", "mujoco_agrees")


def _xyz(values) -> list:
    return list(values) if values is not None else [None, None, None]


def row(throw: dict) -> list:
    """One ``per_throw`` entry (or a worker's result) as a row of :data:`COLUMNS`."""
    v0 = throw["v0"]
    cells = [throw["seed"], throw["outcome"], throw["reason"], throw["contacts"],
             throw["bounces"], *_xyz(throw["p0"]), *_xyz(v0), math.hypot(*v0),
             throw["arrival"], *_xyz(throw["arrival_p"]), throw["arrival_speed"],
             throw["intercept_t"], throw["mismatch"], throw["offset"], throw["planning_ms"],
             throw["limits"], throw.get("physics_bound")]
    if "mujoco_outcome" in throw:
        cells += [throw["mujoco_outcome"], throw["mujoco_agrees"]]
    return cells


def _cell(value) -> str:
    if value is None:
        return ""
    if isinstance(value, float):
        return repr(value)  # round-trips exactly
    return str(value)


def write_throws(results: list[dict], folder: str | Path) -> Path:
    """Write ``throws.csv`` (atomically) from a report's ``per_throw``, in seed order."""
    path = Path(folder) / THROWS_NAME
    tmp = path.with_name(f".{THROWS_NAME}.tmp")
    header = list(COLUMNS)
    if results and "mujoco_outcome" in results[0]:
        header += CROSSCHECK_COLUMNS
    with open(tmp, "w", newline="") as f:
        writer = csv.writer(f)
        writer.writerow(header)
        for throw in results:
            writer.writerow([_cell(c) for c in row(throw)])
    os.replace(tmp, path)
    return path


def read_throws(path: str | Path) -> list[dict]:
    """``throws.csv`` back as dicts of strings (for tests and notebooks)."""
    with open(path, newline="") as f:
        return list(csv.DictReader(f))
