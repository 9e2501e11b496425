"""``report.html``: an evaluation's report as one self-contained page.

Four plots (base64 PNG, ids in :data:`PLOTS`): the share caught against the ball's
speed where it arrives (the planned intercept, or the predicted path's closest
approach to the paddle), a map of where throws arrive (top and side views) coloured
by outcome, the counts per outcome, and the distribution of planning times; then
the summary, the parameters (with the config file) and the failing throws.
"""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np

from paddlecatch.viz.html_page import figure_png, img, plt, pre, table, write_page

REPORT_HTML = "report.html"
PLOTS = ("catch_rate_vs_speed", "arrival_map", "outcome_counts", "planning_time")
OUTCOME_COLOURS = {"caught": "tab:green", "blocked": "tab:red", "dropped": "tab:orange",
                   "missed": "tab:purple", "unreachable": "tab:gray", "infeasible": "tab:blue",
                   "released": "tab:cyan", "collided": "tab:brown"}
SPEED_BINS = 8  # bins of the catch-rate plot


def _colour(outcome: str) -> str:
    return OUTCOME_COLOURS.get(outcome, "black")


def _catch_rate_vs_speed(throws: list[dict]):
    rows = [(t["arrival_speed"], t["outcome"] == "caught") for t in throws
            if t.get("arrival_speed") is not None]
    fig, ax = plt.subplots(figsize=(5.5, 3.6))
    if rows:
        speed = np.array([r[0] for r in rows])
        caught = np.array([r[1] for r in rows], dtype=float)
        lo, hi = float(speed.min()), float(speed.max())
        edges = np.linspace(lo, hi if hi > lo else lo + 1e-3, SPEED_BINS + 1)
        k = np.clip(np.digitize(speed, edges) - 1, 0, SPEED_BINS - 1)
        counts = np.bincount(k, minlength=SPEED_BINS)
        share = np.bincount(k, weights=caught, minlength=SPEED_BINS) / np.maximum(counts, 1)
        mid, width = 0.5 * (edges[1:] + edges[:-1]), np.diff(edges)
        used = counts > 0
        ax.bar(mid[used], 100 * share[used], width=0.9 * width[used], color="tab:green")
        for x, s, c in zip(mid[used], share[used], counts[used]):
            ax.text(x, 100 * s + 2, f"n={c}", ha="center", fontsize=7)
    ax.set_ylim(0, 110)
    ax.set_xlabel("ball speed at the intercept (or closest approach) [m/s]")
    ax.set_ylabel("caught [%]")
    ax.set_title("catch rate against arrival speed")
    return fig


def _arrival_map(throws: list[dict]):
    fig, (top, side) = plt.subplots(1, 2, figsize=(9, 4))
    seen = set()
    for t in throws:
        p = t.get("arrival_p")
        if p is None:
            continue
        label = t["outcome"] if t["outcome"] not in seen else None
        seen.add(t["outcome"])
        marker = "o" if t.get("arrival") == "intercept" else "x"
        top.scatter(p[0], p[1], c=_colour(t["outcome"]), s=14, marker=marker, label=label)
        side.scatter(np.hypot(p[0], p[1]), p[2], c=_colour(t["outcome"]), s=14, marker=marker)
    reach = np.linspace(0, 2 * np.pi, 200)
    top.plot(0.855 * np.cos(reach), 0.855 * np.sin(reach), color="0.6", lw=0.8)
    side.plot(0.855 * np.cos(reach[:100] / 2), 0.855 * np.sin(reach[:100] / 2), color="0.6",
              lw=0.8)
    top.set(xlabel="x [m]", ylabel="y [m]", title="where throws arrive (top)", aspect="equal")
    side.set(xlabel="distance from the base [m]", ylabel="z [m]", title="(side)",
             aspect="equal")
    if seen:
        fig.legend(loc="upper center", bbox_to_anchor=(0.5, 0.0), ncol=len(seen) + 1,
                   fontsize=8, title="o: at the intercept, x: closest approach (none planned)",
                   title_fontsize=8)
    return fig


def _outcome_counts(report: dict):
    counts = report["counts"]
    fig, ax = plt.subplots(figsize=(5, 3.2))
    names = list(counts)
    ax.bar(names, [counts[k] for k in names], color=[_colour(k) for k in names])
    for i, k in enumerate(names):
        ax.text(i, counts[k], str(counts[k]), ha="center", va="bottom", fontsize=8)
    ax.set_ylabel("throws")
    ax.set_title(f"outcomes of {report['n']} throws")
    return fig


def _planning_time(throws: list[dict]):
    ms = np.array([t["planning_ms"] for t in throws if t.get("planning_ms") is not None])
    fig, ax = plt.subplots(figsize=(5, 3.2))
    if len(ms):
        lo, hi = max(float(ms.min()), 1e-3), max(float(ms.max()), 2e-3)
        ax.hist(ms, bins=np.geomspace(lo, hi * 1.001, min(30, max(5, len(ms) // 4)) + 1),
                color="tab:blue")
        ax.set_xscale("log")
        ax.axvline(np.median(ms), color="k", lw=1, ls="--", label=f"median {np.median(ms):.1f} ms")
        ax.legend(fontsize=8)
    ax.set_xlabel("planning time [ms]")
    ax.set_ylabel("throws")
    ax.set_title("planning-time distribution")
    return fig


def _summary_rows(r: dict) -> list[tuple]:
    rows = [("throws", f"{r['n']} ({r['throws']}, seeds {r['first_seed']}.."
                       f"{r['first_seed'] + r['n'] - 1})"),
            ("robot", r["robot"]), ("caught", f"{100 * r['share_caught']:.1f} %"),
            ("worst limit ratio", f"{r['max_limit_ratio']:.3g} (Franka's table)")]
    for key, label, scale, unit in (("contact_mismatch", "contact mismatch", 1.0, "m/s"),
                                    ("contact_offset", "contact offset", 1e3, "mm"),
                                    ("planning_ms", "planning time", 1.0, "ms")):
        st = r.get(key)
        if st:
            rows.append((label, f"median {scale * st['median']:.4g} {unit}, "
                                f"p95 {scale * st['p95']:.4g} {unit} (n={st['n']})"))
    rows += [("version", r.get("version")), ("date (UTC)", r.get("date_utc")),
             ("wall time", f"{r['wall_s']:.1f} s")]
    if r.get("partial"):
        rows.insert(0, ("PARTIAL", f"interrupted after {r['n']} of {r['n_requested']} throws"))
    return rows


def write_report_html(report: dict, folder: str | Path) -> Path:
    """Write ``report.html`` for ``report`` (the ``report.json`` dict) into ``folder``."""
    throws = report["per_throw"]
    figs = {"catch_rate_vs_speed": (_catch_rate_vs_speed(throws), "share caught against the "
                                    "ball's speed at the intercept"),
            "arrival_map": (_arrival_map(throws), "where throws arrive, coloured by outcome"),
            "outcome_counts": (_outcome_counts(report), "throws per outcome"),
            "planning_time": (_planning_time(throws), "planning time per throw")}
    body = [table(_summary_rows(report))]
    body += [img(figure_png(fig), name, caption) for name, (fig, caption) in figs.items()]
    params = dict(report.get("parameters") or {})
    config_text = params.pop("config", None)
    body += ["<h2>Parameters</h2>", pre(json.dumps(params, indent=2))]
    if config_text:
        body += [f"<h3>Config file {params.get('config_file') or ''}</h3>", pre(config_text)]
    failures = report.get("failures") or []
    if failures:
        body += ["<h2>Not caught</h2>",
                 table([(f["seed"], f["outcome"], f["reason"]) for f in failures[:200]],
                       ("seed", "outcome", "reason"))]
    title = f"paddlecatch evaluation: {100 * report['share_caught']:.1f} % caught"
    return write_page(Path(folder) / REPORT_HTML, title, body)
