"""CEC, GPI and the hybrid on the shipped maps, held-out seeds: unsafe runs, aligned error,
and the runs the latest rule can have changed: for CEC and the hybrid those with a solve
from a cold guess that the primary solver would not have converged within ``max_iter``
(the first step's, the same in every run of a map, or one after failed warm solves:
status "restarted"), for GPI those with a step whose mean successor left the grid (where
the value's extension off the grid enters). Every other run takes the same controls as
without the rule, seed for seed, since a run is deterministic in its seed.

    python benchmarks/shipped_check.py [--controllers cec,hybrid] [--seeds 1000] [--seed-start 1000]
                                       [--out results/shipped_check.md]

Library defaults on every map, but on course2026 the hybrid with the file's
``[controller.hybrid]`` table (as the README's table) and GPI both ways. Runs in two
processes, chunks of 100 seeds.
"""

from __future__ import annotations

import argparse
from multiprocessing import Pool

import numpy as np
from tqdm import tqdm

from provenance import emit, provenance
from safety_runs import CHOICES, file_options, load_scenario
from trajtrack import simulate
from trajtrack.statistics import mean_ci, rate_ci, rate_upper

CHUNK = 100
HYBRID_SEEDS = {"circle": 200, "waypoints": 200, "figure8_discs": 200}   # as the README's table
TABLES = {("hybrid", "course2026"): (True,), ("gpi", "course2026"): (False, True)}   # with the file's table?


def _chunk(job: tuple[str, str, bool, int, int]) -> list[tuple]:
    """(controller, map, table, seed, unsafe, aligned error, steps the rule can have changed) per seed."""
    from trajtrack.controllers import CEC, GPI, Hybrid

    controller, name, table, start, n = job
    sc = load_scenario(name)
    touched = [0]
    options = file_options(name, controller) if table else {}
    if controller == "gpi":
        inner = GPI(sc, progress=False, **options)

        def ctrl(t, x):           # the lookahead's buffer of off-grid costs, filled every step
            u = inner(t, x)
            touched[0] += inner._look.windows[10].max() > 0
            return u
        first = 0
    else:
        ctrl = (CEC if controller == "cec" else Hybrid)(sc, **options)
        cec = ctrl if controller == "cec" else ctrl.cec
        x0 = np.array(sc.x0, dtype=float)
        _, p = cec._step_parameters(0, x0)
        first = int(not cec._solvers[0](cec._cold_guess(x0), p)[2])   # the primary at max_iter, cold
    rows = []
    for seed in range(start, start + n):
        touched[0] = first
        m = simulate(sc, ctrl, seed=seed).metrics
        touched[0] += m.solver.get("restarted", 0)
        rows.append((controller, name, table, seed, bool(m.unsafe), m.aligned.error_trans, touched[0]))
    return rows


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--seeds", type=int, default=1000)
    ap.add_argument("--seed-start", type=int, default=1000)
    ap.add_argument("--controllers", default="cec,hybrid")
    ap.add_argument("--out", help="results file (relative to benchmarks/)")
    args = ap.parse_args()
    cells = [(c, name, table, HYBRID_SEEDS.get(name, args.seeds) if c == "hybrid" else args.seeds)
             for c in args.controllers.split(",") for name in CHOICES
             for table in TABLES.get((c, name), (False,))]
    jobs = [(c, name, table, args.seed_start + k, min(CHUNK, n - k))
            for c, name, table, n in cells for k in range(0, n, CHUNK)]
    rows: list[tuple] = []
    with Pool(2) as pool:
        for chunk in tqdm(pool.imap_unordered(_chunk, jobs), total=len(jobs), desc="chunks"):
            rows += chunk
    lines = ["# The shipped maps: CEC's cold solves (CEC, hybrid) and the value off the grid (GPI)", "",
             *provenance(), "",
             f"Held-out seeds from {args.seed_start}; library defaults, or the file's table where the map says so. "
             "A run the rule never touched takes the controls it took before the rule, so only the touched runs "
             "can differ from the results files of before.", "",
             "| controller | map | runs | unsafe [95 % CP], 95 % upper | aligned error [95 %] | runs touched |",
             "| --- | --- | --- | --- | --- | --- |"]
    for c, name, table, n in cells:
        cell = [r for r in rows if r[:3] == (c, name, table)]
        k = sum(r[4] for r in cell)
        ci, err = rate_ci(k, len(cell)), mean_ci(np.array([r[5] for r in cell]))
        lines.append(f"| {c} | {name}{' (file table)' if table else ''} | {len(cell)} | {k} [{100 * ci.low:.3g} %, "
                     f"{100 * ci.high:.3g} %], ≤ {100 * rate_upper(k, len(cell)):.3g} % | {err.estimate:.2f} "
                     f"[{err.low:.2f}, {err.high:.2f}] | {sum(r[6] > 0 for r in cell)} |")
    unsafe = sorted((r[0], r[1] + (" (file table)" if r[2] else ""), r[3]) for r in rows if r[4])
    lines += ["", "Unsafe runs (controller, map, seed): " + (", ".join(map(str, unsafe)) if unsafe else "none") + "."]
    emit(lines, args.out)


if __name__ == "__main__":
    main()
