"""An evaluation's folder: ``report.json``, ``throws.csv`` and ``report.html``; a sweep's:
``sweep.csv``, ``sweep.html`` and every point's evaluation folder in ``points/NNN/``.

Written into the staged output folder (:mod:`paddlecatch.output_folder`), so a failed
or interrupted command leaves nothing half-written.
"""

from __future__ import annotations

from pathlib import Path

from paddlecatch.eval_table import write_throws
from paddlecatch.evaluate import write_report


def write_eval_outputs(report: dict, folder: str | Path) -> list[Path]:
    """Write the report's three files into ``folder``."""
    from paddlecatch.viz.eval_report import write_report_html

    return [write_report(report, folder), write_throws(report["per_throw"], folder),
            write_report_html(report, folder)]


def write_sweep_outputs(sweep, rows: list[dict], folder: str | Path) -> list[Path]:
    """Write ``sweep.csv`` and ``sweep.html`` (``sweep``: a :class:`paddlecatch.sweep.Sweep`)."""
    from paddlecatch.sweep import SWEEP_CSV, SWEEP_HTML
    from paddlecatch.sweep_table import write_sweep_csv
    from paddlecatch.viz.sweep_report import write_sweep_html

    folder = Path(folder)
    axes = [name for name, _ in sweep.axes]
    return [write_sweep_csv(rows, axes, folder / SWEEP_CSV),
            write_sweep_html(sweep, rows, folder / SWEEP_HTML)]
