"""report.html: one self-contained page that opens offline: tables that sort by a click on
a column head, figures embedded as images (PNG or SVG), the trajectory viewer
(:mod:`trajtrack.viewer`) and preformatted blocks (the scenario, the environment).

:func:`write_html` is what ``compare``, ``sweep``, ``tune`` and ``bench`` call."""

from __future__ import annotations

import base64
import html
import re
from pathlib import Path
from typing import Any, Mapping, Sequence

from .fileio import atomic_write
from .plots import plot_trials, plt, render
from .scenario import Scenario
from .simulate import SimResult

Table = str | tuple[Sequence[str], Sequence[Sequence[Any]]]   # a Markdown table, or (header, rows)

STYLE = """
body{font-family:system-ui,-apple-system,"Segoe UI",sans-serif;margin:2rem auto;max-width:1200px;padding:0 1rem;
color:#222;line-height:1.4}
h1{font-size:1.6rem}h2{font-size:1.25rem;margin-top:2rem;border-bottom:1px solid #ddd}
table{border-collapse:collapse;font-size:.85rem;margin:.5rem 0;display:block;overflow-x:auto}
th,td{border:1px solid #ccc;padding:.25rem .5rem;text-align:left;white-space:nowrap}
th{background:#f3f3f3;cursor:pointer;user-select:none}th:hover{background:#e6e6e6}
th[aria-sort=ascending]::after{content:" \\25B2"}th[aria-sort=descending]::after{content:" \\25BC"}
tbody tr:nth-child(even){background:#fafafa}figure{margin:1rem 0}img{max-width:100%;height:auto}
figcaption,.muted{color:#666;font-size:.85rem}pre{background:#f6f6f6;padding:.75rem;overflow-x:auto;font-size:.8rem}
.viewer-controls{display:flex;gap:.75rem;align-items:center}#viewer-slider{flex:1}
"""

# Click (or Enter on) a column head: sort the rows by it, numbers by the number a cell starts with.
SORT_SCRIPT = """
(function () {
  const num = /^\\s*[-+\\u2212]?(\\d+\\.?\\d*|\\.\\d+)(e[-+]?\\d+)?/i;
  function key(td) {
    const text = td.dataset.sort !== undefined ? td.dataset.sort : td.textContent;
    const m = text.match(num);
    return m ? parseFloat(m[0].replace("\\u2212", "-")) : text.trim().toLowerCase();
  }
  function order(a, b) {
    if (typeof a === typeof b) return a < b ? -1 : a > b ? 1 : 0;
    return typeof a === "number" ? -1 : 1;
  }
  function sortBy(table, i, th) {
    const up = th.getAttribute("aria-sort") !== "ascending";
    table.querySelectorAll("th").forEach((h) => h.removeAttribute("aria-sort"));
    th.setAttribute("aria-sort", up ? "ascending" : "descending");
    const body = table.tBodies[0];
    Array.from(body.rows).sort((a, b) => (up ? 1 : -1) * order(key(a.cells[i]), key(b.cells[i])))
      .forEach((r) => body.appendChild(r));
  }
  document.querySelectorAll("table.sortable").forEach((table) => {
    table.querySelectorAll("thead th").forEach((th, i) => {
      th.tabIndex = 0;
      th.addEventListener("click", () => sortBy(table, i, th));
      th.addEventListener("keydown", (e) => { if (e.key === "Enter" || e.key === " ") {
        e.preventDefault(); sortBy(table, i, th); } });
    });
  });
})();
"""


def markdown_rows(text: str) -> tuple[list[str], list[list[str]]] | None:
    """(header, rows) of the first Markdown pipe table in ``text``, or None if it has none."""
    lines = [ln.strip() for ln in text.splitlines() if ln.strip().startswith("|")]
    if len(lines) < 2 or not re.fullmatch(r"\|(\s*:?-+:?\s*\|)+", lines[1].replace(" ", "")):
        return None
    cells = [[c.strip() for c in ln.strip("|").split("|")] for ln in lines]
    return cells[0], cells[2:]


def _cell(value: Any, head: bool = False) -> str:
    """A table cell: text escaped, `code` spans kept as code."""
    text = re.sub(r"`([^`]*)`", r"<code>\1</code>", html.escape(str(value), quote=False))
    return f"<th scope=\"col\">{text}</th>" if head else f"<td>{text}</td>"


def table_html(caption: str, table: Table) -> str:
    """A section with a sortable table (or, for text that holds no table, a paragraph)."""
    parsed = markdown_rows(table) if isinstance(table, str) else (list(table[0]), [list(r) for r in table[1]])
    if parsed is None:
        return f"<h2>{html.escape(caption)}</h2>\n<p>{html.escape(str(table))}</p>"
    header, rows = parsed
    body = "\n".join("<tr>" + "".join(_cell(c) for c in row) + "</tr>" for row in rows)
    return (f"<h2>{html.escape(caption)}</h2>\n<table class=\"sortable\"><thead><tr>"
            + "".join(_cell(h, head=True) for h in header) + f"</tr></thead>\n<tbody>\n{body}\n</tbody></table>")


def image_html(name: str, image: bytes | str | Path | plt.Figure) -> str:
    """A figure embedded as a data URI: PNG or SVG bytes, a .png or .svg file, or a
    Matplotlib figure (drawn as PNG at 150 dpi; the caller closes it)."""
    if isinstance(image, plt.Figure):
        image = render(image, "png", 150)
    elif isinstance(image, (str, Path)):
        image = Path(image).read_bytes()
    kind = "png" if image[:8] == b"\x89PNG\r\n\x1a\n" else "svg+xml" if b"<svg" in image[:2048] else None
    if kind is None:
        raise ValueError(f"figure {name!r}: expected PNG or SVG data")
    uri = f"data:image/{kind};base64," + base64.b64encode(image).decode("ascii")
    return f'<figure><img src="{uri}" alt="{html.escape(name)}"><figcaption>{html.escape(name)}</figcaption></figure>'


def page(title: str, tables: Mapping[str, Table], figures: Mapping[str, Any], runs: Mapping[str, SimResult] | None = None,
         scenario: Scenario | None = None, notes: Sequence[str] = (), blocks: Mapping[str, str] | None = None) -> str:
    """The HTML of :func:`write_html`."""
    parts = [f"<h1>{html.escape(title)}</h1>"] + [f"<p>{html.escape(n)}</p>" for n in notes]
    parts += [table_html(caption, t) for caption, t in tables.items()]
    if figures:
        parts += ["<h2>Figures</h2>"] + [image_html(name, im) for name, im in figures.items()]
    if runs:
        from .viewer import viewer_html

        if scenario is None:
            raise ValueError("the viewer needs the runs' scenario")
        parts += ["<h2>Trajectory viewer</h2>", viewer_html(scenario, runs)]
    for caption, text in (blocks or {}).items():
        parts.append(f"<details><summary>{html.escape(caption)}</summary><pre>{html.escape(text)}</pre></details>")
    return ("<!DOCTYPE html>\n<html lang=\"en\"><head><meta charset=\"utf-8\">"
            "<meta name=\"viewport\" content=\"width=device-width, initial-scale=1\">"
            f"<title>{html.escape(title)}</title><style>{STYLE}</style></head>\n<body>\n"
            + "\n".join(parts) + f"\n<script>{SORT_SCRIPT}</script>\n</body></html>\n")


def write_html(path: str | Path, title: str, tables: Mapping[str, Table], figures: Mapping[str, Any],
               runs: Mapping[str, SimResult] | None = None, scenario: Scenario | None = None,
               notes: Sequence[str] = (), blocks: Mapping[str, str] | None = None) -> Path:
    """Write a self-contained report page at ``path`` (whole or not at all); returns it.

    ``tables``: caption -> a Markdown pipe table or (header, rows), each shown sortable;
    ``figures``: name -> PNG or SVG bytes, a .png/.svg file or a Matplotlib figure;
    ``runs``: name -> one run of ``scenario`` each, shown in the trajectory viewer (with
    plotly.js inside the page: about 5 MB); ``notes``: paragraphs under the title;
    ``blocks``: caption -> preformatted text, folded (the scenario's TOML, the environment)."""
    return atomic_write(path, page(title, tables, figures, runs, scenario, notes, blocks))


def write_tune_html(result: Any, path: str | Path) -> Path:
    """The page of a tuning search (a :class:`~trajtrack.tuning.TuneResult`): the best
    against the defaults (tuning and held-out seeds), every trial as a sortable table, and
    the figure of the metric against each sampled parameter."""
    trials, metric = result.trials, result.metric
    keys = list(trials[0]["config"]) if trials else []
    header = ["trial", *keys, f"mean {metric}", "unsafe steps", "kept"]
    rows = [[i, *(f"{t['config'][k]:.4g}" for k in keys), f"{t['value']:.4f}", t["unsafe"],
             "yes" if t["score"] != float("inf") else t.get("error", "no: an unsafe run")]
            for i, t in enumerate(trials)]
    named = {"best": result.best, "defaults": result.baseline, **result.held_out}
    scores = ([" ", f"mean {metric}", "seeds", "unsafe steps"],
              [[n, f"{r.value:.4f}", f"{r.seeds[0]}–{r.seeds[1] - 1}", r.unsafe] for n, r in named.items() if r])
    fig = plot_trials(trials, metric)
    try:
        image = render(fig, "png", 150)
    finally:
        plt.close(fig)
    notes = [f"{len(trials)} trials of {result.controller}; best options: "
             + ", ".join(f"{k} = {v}" for k, v in result.best_options.items()) + "."]
    return write_html(path, f"trajtrack tune {result.controller}",
                      {"The best against the defaults": scores, "Trials": (header, rows)},
                      {"trials.png": image}, notes=notes)
