"""GPI solve time on the default grid, the fine grid and course2026's 61 × 61 uniform grid
(the grid its file gives GPI and the hybrid), against the NumPy reference kernels on the
same tables and sweeps, in the same process.

    python benchmarks/bench_gpi_speed.py [--repeats 3] [--slices 3] [--family N [--map-seed M]]
        [--out results/gpi_speed.md]

Each case is solved --repeats times (cache off, Numba's JIT warmed up first): wall and CPU
seconds (this process's threads), median. The reference is timed on --slices time slices of
one improvement and one evaluation backup and projected to the solve's sweep counts.
--family N adds the first N maps of the scenario family from --map-seed on whose plant is
exact (the model whose position factors are nv·nω), each with GPI's defaults (no target).
"""

from __future__ import annotations

import argparse
import hashlib
import statistics
import time
from pathlib import Path

import numpy as np

from provenance import emit, provenance

ROOT = Path(__file__).resolve().parents[1]
TARGETS = {"default": 1.0, "fine": 8.0, "course2026": 15.0}


def cases(family: int = 0, map_seed: int = 1000):
    """(name, scenario, solver options) of each case: the three with targets, then the first
    ``family`` exact-plant maps of the family from ``map_seed`` on."""
    from trajtrack import Scenario
    from trajtrack.config import load_config
    from trajtrack.scenarios import random_scenario

    course, tables = load_config(ROOT / "examples" / "scenarios" / "course2026.toml")
    out = [("default", Scenario.default(), {"grid": "default"}),
           ("fine", Scenario.default(), {"grid": "fine"}),
           ("course2026", course, dict(tables["gpi"]))]
    seed = map_seed
    while family > 0:
        scenario = random_scenario(seed)
        if scenario.model == "exact":
            out.append((f"family-{seed}", scenario, {}))
            family -= 1
        seed += 1
    return out


def reference_s(scenario, options, sweeps: dict, slices: int) -> float:
    """The NumPy reference kernels' projected solve: precompute + per-slice backup time × nt ×
    each kind's sweep count, from ``slices`` timed slices of each kind."""
    from trajtrack.controllers.gpi import SolverSettings, build_model
    from trajtrack.controllers.gpi.kernels import NumpyKernel

    s = SolverSettings.make(None, scenario, **options)
    t0 = time.perf_counter()
    model = build_model(scenario, s.grid, s.transitions, s.weights, s.collision_penalty, s.margin)
    precompute = time.perf_counter() - t0
    kernel = NumpyKernel(model)
    nt, na = model.shape[:2]
    rng = np.random.default_rng(0)
    V = rng.random(model.shape)
    policy = rng.integers(0, model.n_controls, model.shape).astype(np.int32)
    ts = np.linspace(0, nt - 1, slices).astype(int)
    per = {}
    for kind in ("improve", "evaluate"):
        t0 = time.perf_counter()
        for t in ts:
            if kind == "improve":
                kernel.improve(t, V[(t + 1) % nt], np.arange(na), policy[t])
            else:
                kernel.evaluate(t, V[(t + 1) % nt], np.arange(na), policy[t])
        per[kind] = (time.perf_counter() - t0) / slices
    return precompute + nt * sum(per[k] * sweeps[k] for k in per)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeats", type=int, default=3)
    ap.add_argument("--slices", type=int, default=3, help="time slices the reference is timed on")
    ap.add_argument("--family", type=int, default=0, help="exact-plant family maps to add")
    ap.add_argument("--map-seed", type=int, default=1000, help="the family's first map seed")
    ap.add_argument("--out", type=Path, help="results file (relative to benchmarks/)")
    args = ap.parse_args()
    from trajtrack.controllers.gpi.solve import solve_policy, warm_up

    jit = warm_up("numba")
    lines = ["# GPI solve time", "", *provenance(), "",
             f"Cache off; Numba's JIT warmed up first ({jit:.1f} s, not counted). Median of {args.repeats} solves; "
             "CPU is this process's time over all its threads. The reference: the NumPy kernels (the "
             f"implementation the tests check the Numba ones against) on the same tables, timed on {args.slices} "
             "time slices of each backup and projected to the same sweeps.", "",
             "| case | states × controls | sweeps improve/eval | precompute s | improve s | evaluate s | "
             "**solve s** (min–max) | CPU s | target s | NumPy reference s | ratio | policy digest |",
             "| --- | --- | --- | --- | --- | --- | --- | --- | --- | --- | --- | --- |"]
    for name, scenario, options in cases(args.family, args.map_seed):
        runs = []
        for _ in range(args.repeats):
            cpu = time.process_time()
            sol = solve_policy(scenario, cache=False, progress=False, **options)
            runs.append((sol.stats.time_s, time.process_time() - cpu,
                         hashlib.sha256(sol.policy.tobytes()).hexdigest()[:12]))
        digests = {r[2] for r in runs}
        assert len(digests) == 1, f"{name}: repeats differ"
        med = {k: statistics.median(getattr(r[0], k) for r in runs) for k in ("precompute", "improve", "evaluate", "solve")}
        walls = [r[0].solve for r in runs]
        sweeps = sol.stats.sweeps
        ref = reference_s(scenario, options, sweeps, args.slices)
        lines.append(f"| {name} | {sol.V.size:,} × {len(sol.v) * len(sol.omega)} | {sweeps['improve']}/{sweeps['evaluate']} | "
                     f"{med['precompute']:.2f} | {med['improve']:.2f} | {med['evaluate']:.2f} | **{med['solve']:.2f}** "
                     f"({min(walls):.2f}–{max(walls):.2f}) | {statistics.median(r[1] for r in runs):.2f} | "
                     f"{'≤ %g' % TARGETS[name] if name in TARGETS else '–'} | {ref:.0f} | {ref / med['solve']:.0f}× | `{digests.pop()}` |")
        print(lines[-1], flush=True)
    emit(lines, args.out)


if __name__ == "__main__":
    main()
