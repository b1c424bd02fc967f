"""Where CEC's course2026 runs failed with a full-speed route and the two-step tube (issue
#9): the route's turn back at the top of the right lobe, and the run from it into the
corridor, sampled many times on their own.

    python benchmarks/course2026_turn.py [--seeds 100]
        [--variants default route_speed=1.0,cap_steps=2 cap_steps=2 route_speed=1.0]
        [--out benchmarks/results/course2026_turn.md]

``route_speed=1.0,cap_steps=2`` is the route before its speed reserve and reaction-time
tube (the former default, 5 unsafe runs in 2,000 held-out), the next two each without one
of them.

A full run passes the turn about 2.4 times, so 100 runs say little about a risk of 1e-3.
Here each window starts CEC cold on its route at step ``start`` and runs ``steps`` steps
with a slice of the noise of the tuning seeds 0..N−1 (240 steps each, cut into windows),
so one seed gives 240 // steps windows. Per window: the predicted collisions, the sum of
``metrics.step_risk`` (the expected sample collisions given the states and controls);
unsafe windows (a path segment meeting a disc or leaving the workspace); the least
clearance. Mean with its 95 % bootstrap interval; the estimate is heavy-tailed (a few
windows hold most of it), so compare variants within a factor of a few only.
"""

from __future__ import annotations

import argparse
import ast
import platform
import sys
import time
from pathlib import Path

import numpy as np

from trajtrack import Scenario
from trajtrack.controllers import CEC
from trajtrack.fileio import atomic_write
from trajtrack.metrics import step_risk
from trajtrack.plants import make_plant
from trajtrack.problem import segment_clearance
from trajtrack.simulate import noise_sequence
from trajtrack.statistics import mean_ci

ROOT = Path(__file__).resolve().parents[1]
COURSE = ROOT / "examples" / "scenarios" / "course2026.toml"
WINDOWS = {"turn back (steps 8–23)": (8, 16), "turn back and into the corridor (steps 8–27)": (8, 20)}


def options(variant: str) -> dict:
    """``default`` or KEY=VALUE,… as CEC keyword options."""
    if variant == "default":
        return {}
    return {k: ast.literal_eval(v) for k, v in (kv.split("=", 1) for kv in variant.split(","))}


def windows(sc: Scenario, ctrl: CEC, start: int, steps: int, seeds: range) -> np.ndarray:
    """(windows, 3): predicted collisions, unsafe (0/1), least clearance (m) per window."""
    out = []
    for seed in seeds:
        w = noise_sequence(sc, seed, sc.steps)
        for j in range(sc.steps // steps):
            x = ctrl.route[start % sc.period_steps].copy()
            plant = make_plant(sc.replace(x0=tuple(x)))
            ctrl.reset()
            X, U = [x], []
            for k in range(steps):
                u = np.clip(ctrl(start + k, X[-1].copy()), sc.u_min, sc.u_max)
                X.append(plant.step(u, w[j * steps + k]))
                U.append(u)
            X, U = np.array(X), np.array(U)
            clear = float(segment_clearance(sc, X[:-1, :2], X[1:, :2]).min())
            out.append((float(step_risk(sc, X, U).sum()), float(clear < 0), clear))
    return np.array(out)


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--seeds", type=int, default=100, help="tuning seeds 0..N-1 whose noise is cut into windows")
    ap.add_argument("--variants", nargs="+", default=["default", "route_speed=1.0,cap_steps=2", "cap_steps=2",
                                                       "route_speed=1.0"])
    ap.add_argument("--out", default=str(ROOT / "benchmarks" / "results" / "course2026_turn.md"))
    a = ap.parse_args(argv)
    sc = Scenario.from_toml(COURSE)
    t0 = time.perf_counter()
    lines = ["# course2026: CEC at its route's turn back, sampled on its own (issue #9)", "",
             f"machine: {platform.machine()}, Python {platform.python_version()}; "
             f"command: `python benchmarks/course2026_turn.py {' '.join(sys.argv[1:] if argv is None else argv)}`",
             f"noise of the tuning seeds 0–{a.seeds - 1}, cut into windows; CEC cold on its route at the window's start", "",
             "| window | variant | windows | predicted collisions a window [95 %] | unsafe windows | least clearance m: min / 0.1 % / 1 % |",
             "| --- | --- | --- | --- | --- | --- |"]
    for variant in a.variants:
        ctrl = CEC(sc, **options(variant))
        for label, (start, steps) in WINDOWS.items():
            r = windows(sc, ctrl, start, steps, range(a.seeds))
            ci = mean_ci(r[:, 0])
            c = r[:, 2]
            lines.append(f"| {label} | {variant} | {len(r)} | {ci.estimate:.2e} [{ci.low:.2e}, {ci.high:.2e}] | "
                         f"{int(r[:, 1].sum())} | {c.min():.3f} / {np.percentile(c, 0.1):.3f} / {np.percentile(c, 1):.3f} |")
            print(lines[-1], flush=True)
    lines += ["", f"Total wall time {time.perf_counter() - t0:.0f} s."]
    atomic_write(a.out, "\n".join(lines) + "\n")
    print(f"wrote {a.out}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
