"""The hybrid's plan with and without GPI's value as its tail, near a disc (issue #10).

    .venv/bin/python docs/figures/hybrid_plans.py [--seed 1000] [--out docs/figures/hybrid_plans.png]

Runs the hybrid (T = 5) on the default scenario and, along that run, the two plans it is
compared with; picks the step within 0.6 m of a disc at which the hybrid's plan ends
farthest from the plan without the value, and draws at that state: the hybrid's plan; the same NLP without the value
(value_weight 0 and CEC's terminal guess, terminal_weight 5); CEC's plan at T = 10; and
as background the value slice V(t + T, ·) at the hybrid's planned terminal heading error,
drawn in the world frame around r_{t+T}. Each plan is warm-started along the same run.
"""

from __future__ import annotations

import argparse
import math
from pathlib import Path

import numpy as np

from trajtrack import Scenario, simulate
from trajtrack.controllers import CEC, Hybrid
from trajtrack.controllers.value_tail import value_spline
from trajtrack.plots import draw_robot, draw_scene, plt, save_figure
from trajtrack.problem import obstacle_arrays

HERE = Path(__file__).resolve().parent


def clearance(sc: Scenario, states: np.ndarray) -> np.ndarray:
    """Distance (m) from each state's position to the nearest disc's edge, (N,)."""
    centers, radii = obstacle_arrays(sc)
    return (np.linalg.norm(states[:, None, :2] - centers[None], axis=-1) - radii[None]).min(axis=1)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--seed", type=int, default=1000)
    ap.add_argument("--out", default=str(HERE / "hybrid_plans.png"))
    a = ap.parse_args()
    sc = Scenario.default()
    hybrid = Hybrid(sc, progress=False)
    run = simulate(sc, hybrid, seed=a.seed)
    ctrls = {"hybrid (value tail)": hybrid,
             "without the value (w_T = 5)": Hybrid(sc, progress=False, value_weight=0.0, terminal_weight=5.0),
             "CEC, T = 10": CEC(sc)}
    plans = {label: [] for label in ctrls}
    for label, ctrl in ctrls.items():               # each warm-started along the hybrid's run
        ctrl.reset()
        for t in range(sc.steps):
            ctrl(t, run.states[t])
            plans[label].append(ctrl.plan.states)
    near = clearance(sc, run.states[:-1]) < 0.6
    apart = [np.linalg.norm(a[-1, :2] - b[-1, :2]) for a, b in zip(*list(plans.values())[:2])]
    k = int(np.argmax(np.where(near, apart, -1.0)))
    plans = {label: p[k] for label, p in plans.items()}
    fig, ax = plt.subplots(figsize=(7.5, 6.5))
    draw_scene(ax, sc, reference=False)
    T = hybrid.settings.cec.horizon
    r_T = sc.ref(k + T)
    d = float(plans["hybrid (value tail)"][-1, 2] - r_T[2])
    e_th = math.atan2(math.sin(d), math.cos(d))
    ext = 2.0
    xs, ys = np.linspace(-ext, ext, 161), np.linspace(-ext, ext, 161)
    X, Y = np.meshgrid(xs, ys, indexing="xy")
    tau = (k + T) % sc.period_steps
    pts = np.stack([np.full(X.size, e_th), X.ravel(),
                    Y.ravel() + tau * hybrid.pitch])
    spline, _ = value_spline(hybrid.solution)         # the kernel's spline as a CasADi Function
    V = np.asarray(spline.map(X.size)(pts)).reshape(X.shape)
    im = ax.pcolormesh(X + r_T[0], Y + r_T[1], np.log10(V), cmap="viridis", alpha=0.55, shading="auto", zorder=1)
    fig.colorbar(im, ax=ax, label=f"log10 V(t+T, p = r_(t+T) + p̃), θ̃ = {e_th:.2f} rad (the hybrid's plan's)")
    window = sc.reference_table[[(k + i) % sc.period_steps for i in range(-4, 12)]]
    ax.plot(window[:, 0], window[:, 1], ".--", color="tab:red", ms=5, label="reference r_t … r_(t+11)", zorder=3)
    ax.plot(*r_T[:2], "*", color="tab:red", ms=13, zorder=6, label="r_(t+T), T = 5")
    for (label, plan), color in zip(plans.items(), ("tab:blue", "tab:orange", "tab:purple")):
        ax.plot(plan[:, 0], plan[:, 1], "o-", color=color, ms=4, lw=1.8, label=label, zorder=7)
    draw_robot(ax, sc, run.states[k], "white")
    lo = run.states[k, :2] - 1.3
    ax.set_xlim(lo[0], lo[0] + 2.6)
    ax.set_ylim(lo[1], lo[1] + 2.6)
    ax.set_title(f"default scenario, seed {a.seed}, step {k}: plans from the same state")
    ax.legend(loc="lower left", fontsize=8)
    save_figure(fig, a.out)
    print(f"step {k}: wrote {a.out}")


if __name__ == "__main__":
    main()
