"""Figures: the map stays on the workspace whatever a run does."""

import numpy as np

from trajtrack import Scenario, simulate
from trajtrack.controllers import SimpleController
from trajtrack.plots import exit_steps, plot_trajectory


def test_a_run_that_leaves_does_not_rescale_the_map_and_is_marked():
    sc = Scenario.default()
    r = simulate(sc, SimpleController(sc), seed=0)
    assert np.abs(r.states[:, :2]).max() > 4.0           # it goes far outside the 6 m box
    exits = exit_steps(sc, r.states)
    assert len(exits) > 0 and r.metrics["out_of_bounds"] > 0
    ax = plot_trajectory(sc, r).axes[0]
    (x0, x1), (y0, y1) = ax.get_xlim(), ax.get_ylim()
    assert -3.5 < x0 < -3.0 and 3.0 < x1 < 3.5 and -3.5 < y0 < -3.0 and 3.0 < y1 < 3.5
    crosses = [line for line in ax.lines if line.get_marker() == "x"]
    assert len(crosses) == len(exits)
    assert any("leaves at" in t.get_text() for t in ax.texts)


# --- figures for a paper: colours, legend, markers, panels -------------------------------

import subprocess
import sys

import pytest
from matplotlib.colors import to_hex

from trajtrack.plots import (FORMATS, SWEEP_METRICS, collision_steps, color_of, colors, plot_errors, plot_sweep,
                             plot_trajectories, render)
from trajtrack.plots.style import FIXED_COLORS, PALETTE
from trajtrack.study import Study, Variant


@pytest.fixture(scope="module")
def tiny():
    """The default map for 20 steps with a robot radius: the simple controller hits the disc at (1, 2)."""
    return Scenario.default().replace(steps=20, robot_radius=0.1)


def _study(scenario, variants, seeds=2):
    return Study(scenario, variants, list(range(seeds))).run(progress=False)


def _path_colors(fig):
    """Label -> colour of every labelled line in the figure's axes."""
    return {line.get_label(): to_hex(line.get_color()) for ax in fig.axes for line in ax.lines
            if not line.get_label().startswith("_")}


def _legend_texts(fig):
    legends = [ax.get_legend() for ax in fig.axes if ax.get_legend()] + list(fig.legends)
    return {t.get_text() for legend in legends for t in legend.get_texts()}


def test_a_collision_is_marked_and_every_marker_is_in_the_legend(tiny):
    r = simulate(tiny, SimpleController(tiny), seed=0)
    assert r.metrics.collisions > 0
    fig = plot_trajectory(tiny, r)
    ax = fig.axes[0]
    (marks,) = [line for line in ax.lines if line.get_gid() == "collision"]
    hits = collision_steps(tiny, r.states)
    assert len(hits) == r.metrics.collisions
    np.testing.assert_allclose(np.column_stack(marks.get_data()), r.states[hits, :2])
    texts = _legend_texts(fig)
    assert {"simple", "reference", "start", "end", "collision (sample in an obstacle)",
            "robot body (every few steps)"} <= texts
    assert "leaves the workspace" not in texts           # only the markers drawn are named
    assert len(ax.patches) > 2 * 20 // 2                  # the body along the path, not only at start and end


def test_an_exit_is_in_the_legend_and_the_reference_is_on_top():
    sc = Scenario.default()
    r = simulate(sc, SimpleController(sc), seed=0)
    fig = plot_trajectory(sc, r)
    assert "leaves the workspace" in _legend_texts(fig)
    ax = fig.axes[0]
    (ref,) = [line for line in ax.lines if line.get_label() == "reference"]
    path = [line for line in ax.lines if line.get_label() == "simple"][0]
    assert ref.get_zorder() > path.get_zorder() and ref.get_linestyle() == "--" and to_hex(ref.get_color()) == "#000000"


def test_a_controller_keeps_its_colour_across_figures_and_studies(tiny):
    a = _study(tiny, [Variant("simple", "simple"), Variant("mine", "simple", {"k_v": 0.5})])
    b = _study(tiny, [Variant("fast", "simple", {"k_v": 2.0}), Variant("mine", "simple", {"k_v": 0.5}),
                      Variant("simple", "simple"), Variant("other", "simple", {"k_omega": 3.0})])
    shown = {name: runs[0] for name, runs in b.results.items()}
    figures = [plot_trajectories(tiny, {n: rs[0] for n, rs in a.results.items()}),
               plot_trajectories(tiny, shown), plot_errors(tiny, a.results), plot_errors(tiny, b.results)]
    seen = [_path_colors(f) for f in figures]
    for name in ("simple", "mine"):
        assert len({s[name] for s in seen}) == 1, name
    assert seen[0]["simple"] == FIXED_COLORS["simple"]
    assert seen[1]["mine"] == color_of("mine") and color_of("mine") in PALETTE
    assert len(set(seen[1].values()) - {"#000000"}) == 4        # four names, four colours
    assert not set(PALETTE) & set(FIXED_COLORS.values())
    assert len(figures[1].axes) == 4                            # small multiples: one panel each


def test_colours_do_not_depend_on_the_process():
    code = "from trajtrack.plots import colors; print(colors(['zeta', 'mine', 'cec']))"
    runs = {subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True,
                           env={"PYTHONHASHSEED": seed, "PATH": ""}).stdout for seed in ("1", "2")}
    assert len(runs) == 1 and repr(colors(["zeta", "mine", "cec"])) in runs.pop()


def test_the_sweep_figure_has_one_labelled_panel_per_metric(tiny):
    st = _study(tiny, [Variant(n, "simple", {"k_v": v}) for n, v in (("a", 0.5), ("b", 1.0), ("c", 2.0))])
    fig = plot_sweep(st.summary(), seeds=2)
    assert len(fig.axes) == len(SWEEP_METRICS)
    for ax, (_, label) in zip(fig.axes, SWEEP_METRICS):
        assert ax.get_xlabel() == label and ax.has_data()
    assert [t.get_text() for t in fig.axes[0].get_yticklabels()] == ["a", "b", "c"]   # top to bottom


@pytest.mark.parametrize("fmt, magic", [("png", b"\x89PNG"), ("pdf", b"%PDF"), ("svg", b"<svg")])
def test_figures_render_in_each_format(tiny, fmt, magic):
    r = simulate(tiny, SimpleController(tiny), seed=0)
    assert fmt in FORMATS and magic in render(plot_trajectory(tiny, r), fmt, 60)[:400]
