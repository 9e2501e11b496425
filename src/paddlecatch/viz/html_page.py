"""A self-contained HTML page of figures and tables: matplotlib figures embedded as base64
PNG, no script, no network (the evaluation's ``report.html``, the sweep's ``sweep.html``)."""

from __future__ import annotations

import base64
import html
import io
import os
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt

DPI = 100  # px per inch of the embedded figures
STYLE = ("body{font-family:sans-serif;margin:1.5em;max-width:1100px;color:#222}"
         "table{border-collapse:collapse;margin:0.5em 0 1em}"
         "td,th{border:1px solid #ccc;padding:2px 8px;text-align:left;font-size:90%}"
         "figure{display:inline-block;margin:0.5em}img{max-width:100%}"
         "pre{background:#f4f4f4;padding:0.5em;font-size:85%;overflow-x:auto}")


def figure_png(fig) -> str:
    """``fig`` as a base64 PNG (and closed)."""
    buf = io.BytesIO()
    fig.savefig(buf, format="png", dpi=DPI, bbox_inches="tight")
    plt.close(fig)
    return base64.b64encode(buf.getvalue()).decode("ascii")


def img(png_b64: str, name: str, caption: str) -> str:
    """A ``<figure>`` with the embedded image (``id`` = ``name``)."""
    return (f'<figure><img id="{html.escape(name)}" alt="{html.escape(caption)}" '
            f'src="data:image/png;base64,{png_b64}"><figcaption>{html.escape(caption)}'
            "</figcaption></figure>")


def table(rows: list[tuple], header: tuple | None = None) -> str:
    """An HTML table of ``rows`` (cells escaped)."""
    out = ["<table>"]
    if header:
        out.append("<tr>" + "".join(f"<th>{html.escape(str(c))}</th>" for c in header) + "</tr>")
    for r in rows:
        out.append("<tr>" + "".join(f"<td>{html.escape(str(c))}</td>" for c in r) + "</tr>")
    out.append("</table>")
    return "".join(out)


def pre(text: str) -> str:
    return f"<pre>{html.escape(text)}</pre>"


def write_page(path: str | Path, title: str, body: list[str]) -> Path:
    """Write the page (atomically)."""
    path = Path(path)
    tmp = path.with_name(f".{path.name}.tmp")
    page = (f"<!DOCTYPE html><html><head><meta charset=\"utf-8\"><title>{html.escape(title)}"
            f"</title><style>{STYLE}</style></head><body><h1>{html.escape(title)}</h1>"
            + "\n".join(body) + "</body></html>\n")
    tmp.write_text(page, encoding="utf-8")
    os.replace(tmp, path)
    return path
