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
