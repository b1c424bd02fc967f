"""CEC, GPI and the hybrid on the shipped maps, held-out seeds: unsafe runs, aligned error
and the least clearance, per controller and map.

    python benchmarks/shipped_check.py [--controllers cec,hybrid] [--maps course2026,default] [--seeds 1000]
                                       [--seed-start 1000] [--out results/shipped_check.md]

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
    """(controller, map, table, seed, unsafe, aligned error, least clearance) per seed."""
    from trajtrack.controllers import make_controller

    controller, name, table, start, n = job
    sc = load_scenario(name)
    options = file_options(name, controller) if table else {}
    quiet = {"progress": False} if controller == "gpi" else {}
    ctrl = make_controller(controller, sc, **quiet, **options)
    rows = []
    for seed in range(start, start + n):
        m = simulate(sc, ctrl, seed=seed).metrics
        rows.append((controller, name, table, seed, bool(m.unsafe), m.aligned.error_trans, m.min_clearance))
    return rows


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--seeds", type=int, default=1000)
    ap.add_argument("--seed-start", type=int, default=1000)
    ap.add_argument("--controllers", default="cec,hybrid")
    ap.add_argument("--maps", default=",".join(CHOICES), help="comma-separated shipped maps (default: all)")
    ap.add_argument("--out", help="results file (relative to benchmarks/)")
    args = ap.parse_args()
    maps = args.maps.split(",")
    if not set(maps) <= set(CHOICES):
        ap.error(f"--maps: unknown {sorted(set(maps) - set(CHOICES))}; choose from {', '.join(CHOICES)}")
    cells = [(c, name, table, HYBRID_SEEDS.get(name, args.seeds) if c == "hybrid" else args.seeds)
             for c in args.controllers.split(",") for name in maps
             for table in TABLES.get((c, name), (False,))]
    jobs = [(c, name, table, args.seed_start + k, min(CHUNK, n - k))
            for c, name, table, n in cells for k in range(0, n, CHUNK)]
    rows: list[tuple] = []
    with Pool(2) as pool:
        for chunk in tqdm(pool.imap_unordered(_chunk, jobs), total=len(jobs), desc="chunks"):
            rows += chunk
    lines = ["# The shipped maps: unsafe runs and tracking on held-out seeds", "",
             *provenance(), "",
             f"Held-out seeds from {args.seed_start}; library defaults, or the file's table where the map says so. "
             "Least clearance: of the robot's centre from the nearest obstacle grown by its radius, over the "
             "cell's runs (m).", "",
             "| controller | map | runs | unsafe [95 % CP], 95 % upper | aligned error [95 %] | least clearance m |",
             "| --- | --- | --- | --- | --- | --- |"]
    for c, name, table, n in cells:
        cell = [r for r in rows if r[:3] == (c, name, table)]
        k = sum(r[4] for r in cell)
        ci, err = rate_ci(k, len(cell)), mean_ci(np.array([r[5] for r in cell]))
        lines.append(f"| {c} | {name}{' (file table)' if table else ''} | {len(cell)} | {k} [{100 * ci.low:.3g} %, "
                     f"{100 * ci.high:.3g} %], ≤ {100 * rate_upper(k, len(cell)):.3g} % | {err.estimate:.2f} "
                     f"[{err.low:.2f}, {err.high:.2f}] | {min(r[6] for r in cell):.3f} |")
    unsafe = sorted((r[0], r[1] + (" (file table)" if r[2] else ""), r[3]) for r in rows if r[4])
    lines += ["", "Unsafe runs (controller, map, seed): " + (", ".join(map(str, unsafe)) if unsafe else "none") + "."]
    emit(lines, args.out)


if __name__ == "__main__":
    main()
