"""Running controllers and writing what a run produced."""

from __future__ import annotations

from pathlib import Path
from typing import Any

import matplotlib.pyplot as plt

from . import plots
from .controllers import make_controller
from .fileio import write_json
from .scenario import Scenario
from .simulate import SimResult, simulate


def run(scenario: Scenario, controller: str, seed: int = 0, noise: bool = True,
        options: dict[str, Any] | None = None, progress: bool = False) -> SimResult:
    """Build the registered controller ``controller`` with ``options`` and simulate one run."""
    ctrl = make_controller(controller, scenario, **(options or {}))
    return simulate(scenario, ctrl, seed=seed, noise=noise, progress=progress)


def write_run(scenario: Scenario, result: SimResult, out: str | Path, gif: bool = False,
              options: dict[str, Any] | None = None) -> list[Path]:
    """Write metrics.json, trajectory.png, errors.png (and run.gif) into ``out``; returns the paths."""
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    doc = {**result.metrics, "options": options or {}, "scenario": scenario.to_dict()}
    paths = [write_json(out / "metrics.json", doc)]
    for name, fig in (("trajectory.png", plots.plot_trajectory(scenario, result)),
                      ("errors.png", plots.plot_errors(scenario, result))):
        fig.savefig(out / name, dpi=110, bbox_inches="tight")
        plt.close(fig)
        paths.append(out / name)
    if gif:
        paths.append(plots.save_gif(scenario, result, out / "run.gif"))
    return paths
