"""``sweep.csv``: one row per grid point of a sweep, units in the headers.

Columns: ``point`` (its number; its report is in ``points/NNN/``), one column per
axis (named as in the ``[sweep]`` table: ``physics.stickiness``, a range as
``low;high``), ``n``, ``share_caught``, ``count_<outcome>`` for every outcome seen in
the sweep, ``caught_contacts_median`` (touches of a catch), ``mismatch_median_m_s`` and
``mismatch_p95_m_s`` (first contact),
``offset_median_m``, ``planning_median_ms``, ``planning_p95_ms``,
``worst_limit_ratio``, ``wall_s`` and ``report`` (the point's report.json, relative).
"""

from __future__ import annotations

import csv
import os
from pathlib import Path


def _value(value) -> object:
    if isinstance(value, list):
        return ";".join(str(v) for v in value)
    return value


def _stat(report: dict, key: str, which: str):
    st = report.get(key)
    return st[which] if st else None


def sweep_row(point, report: dict) -> dict:
    """The table's row of one point (``point``: a :class:`paddlecatch.sweep.SweepPoint`)."""
    row = {"point": point.index, **{n: _value(v) for n, v in point.values}, "n": report["n"],
           "share_caught": report["share_caught"]}
    row.update({f"count_{k}": v for k, v in report["counts"].items()})
    contacts = sorted(t["contacts"] for t in report["per_throw"] if t["outcome"] == "caught")
    row.update({
        "caught_contacts_median": contacts[len(contacts) // 2] if contacts else None,
        "mismatch_median_m_s": _stat(report, "contact_mismatch", "median"),
        "mismatch_p95_m_s": _stat(report, "contact_mismatch", "p95"),
        "offset_median_m": _stat(report, "contact_offset", "median"),
        "planning_median_ms": _stat(report, "planning_ms", "median"),
        "planning_p95_ms": _stat(report, "planning_ms", "p95"),
        "worst_limit_ratio": report["max_limit_ratio"], "wall_s": report["wall_s"],
        "report": f"{point.folder}/report.json",
    })
    return row


def columns(rows: list[dict], axes: list[str]) -> list[str]:
    """The header: point, the axes, n, share_caught, the counts, then the figures."""
    counts = sorted({k for r in rows for k in r if k.startswith("count_")})
    rest = [k for k in rows[0] if k not in ("point", "n", "share_caught", *axes)
            and not k.startswith("count_")] if rows else []
    return ["point", *axes, "n", "share_caught", *counts, *rest]


def write_sweep_csv(rows: list[dict], axes: list[str], path: str | Path) -> Path:
    """Write ``sweep.csv`` (atomically); a count an outcome never reached is 0."""
    path = Path(path)
    tmp = path.with_name(f".{path.name}.tmp")
    header = columns(rows, axes)
    with open(tmp, "w", newline="") as f:
        writer = csv.writer(f)
        writer.writerow(header)
        for r in rows:
            writer.writerow(["" if r.get(k, 0 if k.startswith("count_") else None) is None
                             else r.get(k, 0) for k in header])
    os.replace(tmp, path)
    return path
