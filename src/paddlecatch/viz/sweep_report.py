"""``sweep.html``: a sweep's table and plots on one self-contained page.

The plots (ids ``share_caught``, ``mismatch``): the share caught and the median
first-contact mismatch against the first axis, one line per combination of the
other axes' values.
"""

from __future__ import annotations

from pathlib import Path

from paddlecatch.viz.html_page import figure_png, img, plt, pre, table, write_page

PLOTS = ("share_caught", "mismatch")


def _label(value) -> str:
    return ";".join(str(v) for v in value) if isinstance(value, list) else str(value)


def _cell(value) -> str:
    if value is None:
        return ""
    return f"{value:.4g}" if isinstance(value, float) else str(value)


def _lines(sweep, rows: list[dict], key: str, scale: float, ylabel: str):
    (first, xs), *others = sweep.axes
    fig, ax = plt.subplots(figsize=(6, 3.8))
    numeric = all(isinstance(x, (int, float)) and not isinstance(x, bool) for x in xs)
    groups: dict[tuple, list[tuple]] = {}
    for point, row in zip(sweep.points, rows):
        rest = tuple((n, _label(v)) for n, v in point.values[1:])
        x = point.values[0][1]
        groups.setdefault(rest, []).append((x if numeric else xs.index(x), row.get(key)))
    for rest, pts in groups.items():
        pts = [(x, y) for x, y in pts if y is not None]
        label = ", ".join(f"{n} = {v}" for n, v in rest) or None
        ax.plot([x for x, _ in pts], [scale * y for _, y in pts], "o-", label=label)
    if not numeric:
        ax.set_xticks(range(len(xs)), [_label(x) for x in xs])
    if key == "share_caught":
        ax.set_ylim(-5, 105)
    ax.set_xlabel(first)
    ax.set_ylabel(ylabel)
    if others:
        ax.legend(fontsize=7)
    return fig


def write_sweep_html(sweep, rows: list[dict], path: str | Path) -> Path:
    """Write the page for ``sweep`` (a :class:`paddlecatch.sweep.Sweep`) and its ``rows``."""
    header = list(rows[0]) if rows else []
    body = [img(figure_png(_lines(sweep, rows, "share_caught", 100.0, "caught [%]")),
                "share_caught", "share caught at each grid point"),
            img(figure_png(_lines(sweep, rows, "mismatch_median_m_s", 1.0,
                                  "first-contact mismatch, median [m/s]")),
                "mismatch", "median first-contact mismatch at each grid point"),
            "<h2>Grid points</h2>",
            table([tuple(_cell(r.get(k)) for k in header) for r in rows], tuple(header))]
    if sweep.base.text:
        body += [f"<h2>Sweep file {sweep.base.source}</h2>", pre(sweep.base.text)]
    return write_page(path, f"paddlecatch sweep: {len(rows)} points", body)
