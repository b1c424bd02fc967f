"""A noise-free lower bound on course2026's mean per-step position error (issue 11).

    python benchmarks/course2026_bound.py [--margin 0.178] [--cell 0.025]

Any path p_0 = x_0, p_1, …, p_N that keeps ``--margin`` m off every inflated disc (radius +
robot radius) and the workspace border and moves at most v_max·Δ a step has mean
‖p_t − r_t‖ over t = 0..N at least the value this prints, up to the grid's resolution:
dynamic programming over the positions of a grid of ``--cell`` m, V_t(p) = ‖p − r_t‖ +
min over reachable p' of V_{t+1}(p') (a minimum filter with a disc footprint). It is a
relaxation (no heading, turn rate, v_min or noise; only the samples are kept clear), so a
unicycle cannot do better; it is not loose by a jump across the neck where two discs'
margins meet once the margin is 0.1 m or more (the neck is then 0.72 m wide, a step 0.5 m).
0.178 m is CEC's first-stage tube on this map, z·σ.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

import numpy as np
from scipy.ndimage import minimum_filter

from trajtrack import Scenario
from trajtrack.problem import unsafe_positions

SCENARIO = Path(__file__).resolve().parent.parent / "examples" / "scenarios" / "course2026.toml"


def bound(sc: Scenario, margin: float, cell: float) -> float:
    """The bound (m) for scenario ``sc``: mean over the N + 1 samples of the best path."""
    x0, x1, y0, y1 = sc.workspace
    xs, ys = np.arange(x0 + cell / 2, x1, cell), np.arange(y0 + cell / 2, y1, cell)
    X, Y = np.meshgrid(xs, ys, indexing="ij")
    free = ~unsafe_positions(sc, np.stack([X, Y], axis=-1), margin)
    reach = sc.v_max * sc.dt / cell
    k = int(reach)
    i, j = np.mgrid[-k:k + 1, -k:k + 1]
    footprint = i ** 2 + j ** 2 <= reach ** 2
    refs = sc.ref(np.arange(sc.steps + 1))
    V = np.where(free, np.hypot(X - refs[-1, 0], Y - refs[-1, 1]), np.inf)
    for t in range(sc.steps - 1, -1, -1):
        V = np.hypot(X - refs[t, 0], Y - refs[t, 1]) + minimum_filter(V, footprint=footprint, mode="constant",
                                                                      cval=np.inf)
        if t:                                        # p_0 = x_0 wherever it lies
            V[~free] = np.inf
    a, b = np.argmin(np.abs(xs - sc.x0[0])), np.argmin(np.abs(ys - sc.x0[1]))
    return float(V[a, b]) / (sc.steps + 1)


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--margin", type=float, nargs="+", default=[0.1, 0.178])
    ap.add_argument("--cell", type=float, default=0.025)
    args = ap.parse_args(argv)
    sc = Scenario.from_toml(SCENARIO)
    print("| margin m | cell m | lower bound on the mean per-step error m |\n| --- | --- | --- |")
    for m in args.margin:
        print(f"| {m:g} | {args.cell:g} | {bound(sc, m, args.cell):.4f} |", flush=True)
    return 0


if __name__ == "__main__":
    sys.exit(main())
