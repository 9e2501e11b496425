"""Parameter sweeps: an evaluation at every point of a grid (``paddlecatch sweep``).

A sweep file is an evaluation config file (:mod:`paddlecatch.eval_config`) with a
``[sweep]`` table of axes, each a list of values; the grid is their product::

    [eval]
    n = 100
    throws = "gentle"

    [sweep]
    physics.stickiness = [0.05, 0.1]      # any [physics], [controller], [paddle] key
    controller.slowdown = [0.3, 0.5]      # s (``slowdown = [...]`` for short)
    # robot = ["ideal", "panda"]          # [eval] keys robot, throws, n, seed
    # throws.flight_time_range = [[0.2, 0.3], [0.25, 0.35]]   # a family's ranges

Every point is checked before the first throw (its values as if written in the
file). The points run one after another on one backend (its workers kept), in the
order of the product (the last axis fastest).
"""

from __future__ import annotations

import itertools
from dataclasses import dataclass
from pathlib import Path

from paddlecatch.eval_config import (
    EvalConfig,
    config_from_doc,
    parse_toml,
    read_text,
    with_value,
)
from paddlecatch.exceptions import ConfigError
from paddlecatch.scenario_file import OPTIONAL_TABLES

MAX_POINTS = 256  # grid points, at most
SWEEP_EVAL_KEYS = ("robot", "throws", "n", "seed")  # [eval] keys that may be axes
SHORT_AXES = {"slowdown": "controller.slowdown"}
SWEEP_CSV, SWEEP_HTML, POINTS_DIR = "sweep.csv", "sweep.html", "points"


@dataclass(frozen=True)
class SweepPoint:
    """One grid point: its number, its axis values and its evaluation."""

    index: int
    values: tuple[tuple[str, object], ...]
    config: EvalConfig

    @property
    def folder(self) -> str:
        return f"{POINTS_DIR}/{self.index:03d}"


@dataclass(frozen=True)
class Sweep:
    """A parsed sweep file: the base evaluation, the axes and every point."""

    base: EvalConfig
    axes: tuple[tuple[str, tuple], ...]
    points: tuple[SweepPoint, ...]


def _axes(table) -> list[tuple[str, list]]:
    valid_tables = ("throws", *OPTIONAL_TABLES)
    valid = ", ".join([*SWEEP_EVAL_KEYS, *SHORT_AXES, *(f"{t}.<key>" for t in valid_tables)])
    if not isinstance(table, dict) or not table:
        raise ConfigError("sweep", "missing or empty table [sweep]", f"axes: {valid}")
    axes = []
    for key, value in table.items():
        if isinstance(value, dict) and key in valid_tables:
            axes += [(f"{key}.{k}", v) for k, v in value.items()]
        elif key in SWEEP_EVAL_KEYS:
            axes.append((f"eval.{key}", value))
        elif key in SHORT_AXES:
            axes.append((SHORT_AXES[key], value))
        else:
            raise ConfigError(f"sweep.{key}", "not an axis", valid)
    for name, values in axes:
        if not isinstance(values, list) or not values:
            raise ConfigError(f"sweep.{name}", f"got {values!r}", "a non-empty list of values")
    return axes


def parse_sweep(text: str, source: str = "<sweep>") -> Sweep:
    """Parse and validate a sweep file: every point's evaluation is checked."""
    doc = parse_toml(text, source)
    axes = _axes(doc.get("sweep"))
    base_doc = {k: v for k, v in doc.items() if k != "sweep"}
    base = config_from_doc(base_doc, source, text)
    size = 1
    for _, values in axes:
        size *= len(values)
    if size > MAX_POINTS:
        raise ConfigError("sweep", f"{size} grid points", f"at most {MAX_POINTS}")
    points = []
    for index, combo in enumerate(itertools.product(*(values for _, values in axes))):
        point_doc = base_doc
        for (name, _), value in zip(axes, combo):
            point_doc = with_value(point_doc, name, value)
        try:
            config = config_from_doc(point_doc, source, text)
        except ConfigError as exc:  # name the axis: the value came from the [sweep] table
            field = exc.field if exc.field.startswith("sweep.") else f"sweep.{exc.field}"
            raise ConfigError(field, exc.message, exc.valid) from None
        points.append(SweepPoint(index, tuple((n, v) for (n, _), v in zip(axes, combo)), config))
    return Sweep(base, tuple((n, tuple(v)) for n, v in axes), tuple(points))


def load_sweep(path: str | Path) -> Sweep:
    return parse_sweep(read_text(path), str(path))


def with_flags(sweep: Sweep, **flags) -> Sweep:
    """Every point with the command line's flags (not None) in place of the file's."""
    points = tuple(SweepPoint(p.index, p.values, p.config.with_flags(**flags))
                   for p in sweep.points)
    return Sweep(sweep.base.with_flags(**flags), sweep.axes, points)


def run_sweep(sweep: Sweep, folder: Path, progress: bool = False) -> list[dict]:
    """Evaluate every point on one backend; write each point's report into
    ``folder/points/NNN/`` and return the sweep table's rows (:mod:`paddlecatch.sweep_table`)."""
    import sys

    from paddlecatch.eval_backends import open_backend, worker_count
    from paddlecatch.eval_outputs import write_eval_outputs
    from paddlecatch.evaluate import run_evaluation
    from paddlecatch.sweep_table import sweep_row

    base = sweep.base
    jobs = worker_count(base.jobs, max(p.config.n for p in sweep.points))
    runner = open_backend(base.backend, jobs, base.address)
    rows = []
    try:
        for point in sweep.points:
            if progress:
                shown = ", ".join(f"{n} = {v}" for n, v in point.values)
                print(f"point {point.index + 1}/{len(sweep.points)}: {shown}", file=sys.stderr)
            c = point.config
            report = run_evaluation(runner, c.worker_setup(), c.n, c.seed, progress,
                                    config={"path": c.source, "text": c.text})
            report["parameters"]["sweep_point"] = {n: v for n, v in point.values}
            out = folder / point.folder
            out.mkdir(parents=True)
            write_eval_outputs(report, out)
            rows.append(sweep_row(point, report))
    finally:
        runner.close()
    return rows
