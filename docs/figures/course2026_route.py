"""CEC's route on course2026 (issue #9): the reference, the route CEC tracks instead where
the reference crosses a gap its margins close, and one held-out run along it.

    .venv/bin/python docs/figures/course2026_route.py [--seed 1000] [--out docs/figures/course2026_route.png]
"""

from __future__ import annotations

import argparse
from pathlib import Path

import matplotlib.patches as mpatches

from trajtrack import Scenario, simulate
from trajtrack.controllers import CEC
from trajtrack.plots import draw_scene, plt, save_figure
from trajtrack.problem import obstacle_arrays

HERE = Path(__file__).resolve().parent
COURSE = HERE.parents[1] / "examples" / "scenarios" / "course2026.toml"


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--seed", type=int, default=1000)
    ap.add_argument("--out", default=str(HERE / "course2026_route.png"))
    a = ap.parse_args()
    sc = Scenario.from_toml(COURSE)
    ctrl = CEC(sc)
    run = simulate(sc, ctrl, seed=a.seed)
    fig, ax = plt.subplots(figsize=(7.5, 6.5))
    draw_scene(ax, sc, reference=False)
    tube = ctrl.margins.max(axis=1)
    for (center, radius), margin in zip(zip(*obstacle_arrays(sc)), tube):
        ax.add_patch(mpatches.Circle(center, radius + margin, fill=False, ls=":", color="0.3", zorder=2))
    ref = sc.reference_table
    ax.plot(ref[:, 0], ref[:, 1], "--", color="tab:red", lw=1.2, label="reference", zorder=3)
    route = ctrl.route
    ax.plot(route[:, 0], route[:, 1], "o-", color="tab:blue", ms=2.5, lw=1.4, label="CEC's route (one period)", zorder=4)
    ax.plot(run.states[:, 0], run.states[:, 1], "-", color="tab:green", lw=0.8, alpha=0.8,
            label=f"CEC, held-out seed {a.seed}", zorder=5)
    ax.plot([], [], ":", color="0.3", label="the plan's largest margins (inflated discs + tube)")
    ax.set_title("course2026: the route around the closed 5 cm gaps")
    ax.legend(loc="lower right", fontsize=8)
    ax.set_aspect("equal")
    save_figure(fig, a.out)
    print(f"wrote {a.out}")


if __name__ == "__main__":
    main()
