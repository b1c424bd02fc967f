"""The interactive trajectory viewer of a report.html: the map, each run's path, and the
robots and the reference point at the step a time slider picks (Plotly, with plotly.js
inside the page so that it opens offline)."""

from __future__ import annotations

import html
import json
from typing import Any, Mapping

import numpy as np

from .plots.scene import collision_steps
from .plots.style import colors
from .scenario import Scenario
from .shapes import Disc
from .simulate import SimResult

DIV = "trajectory-viewer"

# Runs before the plot is made (it defines trajtrackViewer); init() is Plotly's post_script.
SCRIPT = """
window.trajtrackViewer = (function () {
  let gd = null, D = null, timer = null;
  const el = (id) => document.getElementById(id);
  function show(k) {
    const traces = [], xs = [], ys = [], angles = [];
    D.runs.forEach((r) => { const j = Math.min(k, r.x.length - 1);
      traces.push(r.trail); xs.push(r.x.slice(0, j + 1)); ys.push(r.y.slice(0, j + 1)); angles.push(0);
      traces.push(r.robot); xs.push([r.x[j]]); ys.push([r.y[j]]); angles.push(r.a[j]); });
    const j = Math.min(k, D.ref.x.length - 1);
    traces.push(D.target); xs.push([D.ref.x[j]]); ys.push([D.ref.y[j]]); angles.push(0);
    Plotly.restyle(gd, {x: xs, y: ys, "marker.angle": angles}, traces);
    el("viewer-time").value = "t = " + (k * D.dt).toFixed(1) + " s";
    gd.dataset.step = String(k);
  }
  function toggle() {
    const s = el("viewer-slider"), b = el("viewer-play");
    if (timer !== null) { clearInterval(timer); timer = null; b.textContent = "\\u25B6 play"; return; }
    if (+s.value >= +s.max) s.value = 0;
    b.textContent = "\\u23F8 pause";
    timer = setInterval(() => { s.value = +s.value + 1; show(+s.value);
      if (+s.value >= +s.max) toggle(); }, 1000 / 12);
  }
  function init(id) {
    if (document.readyState === "loading") {   // the controls come after the plot
      document.addEventListener("DOMContentLoaded", () => init(id)); return; }
    gd = el(id); D = JSON.parse(el("viewer-data").textContent);
    el("viewer-slider").addEventListener("input", (e) => show(+e.target.value));
    el("viewer-play").addEventListener("click", toggle);
    show(+el("viewer-slider").value);
  }
  return {init, show, data: () => D};
})();
"""


def _shapes(scenario: Scenario) -> list[dict[str, Any]]:
    """Plotly layout shapes: the workspace box and each obstacle (a circle or its outline)."""
    x0, x1, y0, y1 = scenario.workspace
    out = [{"type": "rect", "x0": x0, "x1": x1, "y0": y0, "y1": y1, "line": {"color": "#555", "width": 1.5}}]
    for ob in scenario.obstacles:
        style = {"fillcolor": "rgba(150,150,150,0.8)", "line": {"width": 0}, "layer": "between"}
        if isinstance(ob, Disc):
            (cx, cy), r = ob.center, ob.radius
            out.append({"type": "circle", "x0": cx - r, "x1": cx + r, "y0": cy - r, "y1": cy + r, **style})
        else:
            pts = np.asarray(ob.outline())
            out.append({"type": "path", "path": "M " + " L ".join(f"{x:.4f},{y:.4f}" for x, y in pts) + " Z",
                        **style})
    return out


def _run_traces(name: str, r: SimResult, scenario: Scenario, first: int,
                color: str) -> tuple[list[dict], dict[str, Any]]:
    """A run's traces (whole path faint, trail, collisions, robot) and its data for the
    slider (positions (m), heading as Plotly's marker angle (degrees clockwise from up),
    and the indices of its trail and robot traces, the first being ``first``)."""
    s = r.states
    traces = [{"type": "scatter", "x": s[:, 0].tolist(), "y": s[:, 1].tolist(), "mode": "lines", "name": name,
               "legendgroup": name, "line": {"color": color, "width": 1}, "opacity": 0.35, "hoverinfo": "skip"},
              {"type": "scatter", "x": [], "y": [], "mode": "lines", "legendgroup": name, "showlegend": False,
               "line": {"color": color, "width": 2.5}, "hoverinfo": "skip"}]
    hits = collision_steps(scenario, s)
    if len(hits):
        traces.append({"type": "scatter", "x": s[hits, 0].tolist(), "y": s[hits, 1].tolist(), "mode": "markers",
                       "name": f"{name}: collision", "legendgroup": name,
                       "marker": {"symbol": "x", "size": 10, "color": color, "line": {"color": "black", "width": 1}}})
    traces.append({"type": "scatter", "x": [s[0, 0]], "y": [s[0, 1]], "mode": "markers", "legendgroup": name,
                   "showlegend": False, "name": name,
                   "marker": {"symbol": "triangle-up", "size": 16, "color": color, "line": {"color": "black", "width": 1}}})
    data = {"name": name, "x": np.round(s[:, 0], 4).tolist(), "y": np.round(s[:, 1], 4).tolist(),
            "a": np.round(90 - np.degrees(s[:, 2]), 1).tolist(), "trail": first + 1, "robot": first + len(traces) - 1}
    return traces, data


def viewer_figure(scenario: Scenario, runs: Mapping[str, SimResult]) -> tuple[dict[str, Any], dict[str, Any]]:
    """The Plotly figure (as a dict) of the runs by name, and the slider's data."""
    ref = scenario.reference_table
    traces = [{"type": "scatter", "x": ref[:, 0].tolist(), "y": ref[:, 1].tolist(), "mode": "lines+markers",
               "name": "reference", "line": {"color": "black", "width": 1, "dash": "dash"}, "marker": {"size": 3}}]
    data: dict[str, Any] = {"dt": scenario.dt, "runs": []}
    cmap = colors(runs)
    for name, r in runs.items():
        more, d = _run_traces(name, r, scenario, len(traces), cmap[name])
        traces += more
        data["runs"].append(d)
    refs = next(iter(runs.values())).refs
    data["ref"] = {"x": np.round(refs[:, 0], 4).tolist(), "y": np.round(refs[:, 1], 4).tolist()}
    data["target"] = len(traces)
    traces.append({"type": "scatter", "x": [refs[0, 0]], "y": [refs[0, 1]], "mode": "markers",
                   "name": "reference now", "marker": {"symbol": "circle-open", "size": 14, "color": "black",
                                                       "line": {"width": 2}}})
    x0, x1, y0, y1 = scenario.workspace
    pad = 0.05 * max(x1 - x0, y1 - y0)
    layout = {"shapes": _shapes(scenario), "height": 640, "margin": {"l": 50, "r": 20, "t": 30, "b": 40},
              "xaxis": {"range": [x0 - pad, x1 + pad], "title": {"text": "x [m]"}, "zeroline": False},
              "yaxis": {"range": [y0 - pad, y1 + pad], "title": {"text": "y [m]"}, "scaleanchor": "x",
                        "scaleratio": 1, "zeroline": False},
              "legend": {"orientation": "h", "y": 1.06}, "plot_bgcolor": "white", "uirevision": "viewer"}
    return {"data": traces, "layout": layout}, data


def viewer_html(scenario: Scenario, runs: Mapping[str, SimResult]) -> str:
    """The viewer as an HTML fragment with plotly.js inside: the plot, a time slider over
    steps 0..N, a play button and the time shown."""
    import plotly.io as pio

    figure, data = viewer_figure(scenario, runs)
    steps = max(len(d["x"]) for d in data["runs"]) - 1
    blob = json.dumps(data, separators=(",", ":")).replace("</", "<\\/")
    plot = pio.to_html(figure, include_plotlyjs=True, full_html=False, div_id=DIV, validate=False,
                       post_script="trajtrackViewer.init('{plot_id}');",
                       config={"displaylogo": False, "responsive": True})
    return (f'<script>{SCRIPT}</script>\n<script type="application/json" id="viewer-data">{blob}</script>\n'
            f'{plot}\n<div class="viewer-controls"><button type="button" id="viewer-play">&#9654; play</button>\n'
            f'<input type="range" id="viewer-slider" min="0" max="{steps}" value="0" step="1" '
            f'aria-label="time step">\n<output id="viewer-time">t = 0.0 s</output>'
            f' <span class="muted">{html.escape(", ".join(runs))}</span></div>')
