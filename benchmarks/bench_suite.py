"""Wall time of a bench's cells on a local Ray instance: the builds in the driver, one cell
after another, each cell's runs then on Ray (the reference), against
``trajtrack.distributed.run_cells``, where the builds are tasks too; and in this process.

    .venv/bin/python benchmarks/bench_suite.py [--maps 3] [--map-seed 0] [--seeds 5] [--repeats 2]
        [--out results/suite.md]

Every mode starts each repeat from an empty cache (GPI policies, compiled CEC code), the
modes interleaved; the runs of every mode are checked equal to the first's (states).
Prints a Markdown table: median wall time, its ratio to the reference, the builds' total
and longest time.
"""

from __future__ import annotations

import argparse
import os
import shutil
import statistics
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

from provenance import emit, provenance

CONTROLLERS = ("cec", "gpi", "hybrid")


def driver_builds(cells) -> list[list]:
    """The reference: each cell built here, then its runs as Ray tasks, cell after cell."""
    import ray

    from trajtrack.simulate import simulate

    task = ray.remote(lambda sc, ctrl, seed: simulate(sc, ctrl, seed=seed))
    out = []
    for c in cells:
        ref = ray.put(c.build())
        out.append(ray.get([task.remote(c.scenario, ref, seed) for seed in c.seeds]))
    return out


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--maps", type=int, default=3, help="family maps M..M+K-1")
    p.add_argument("--map-seed", type=int, default=0, help="first map seed M")
    p.add_argument("--seeds", type=int, default=5, help="noise seeds 1000..1000+N-1 per cell")
    p.add_argument("--repeats", type=int, default=2)
    p.add_argument("--out", type=Path, default=None, help="also write the table here (relative to benchmarks/)")
    args = p.parse_args()

    cache = Path(tempfile.mkdtemp())
    os.environ["TRAJTRACK_CACHE_DIR"] = str(cache)         # before Ray starts: its workers share it
    from trajtrack.bench import family_maps
    from trajtrack.controllers import controller_class
    from trajtrack.distributed import Cell, connect, run_cells

    connect(num_cpus=os.cpu_count())
    seeds = list(range(1000, 1000 + args.seeds))
    cells = [Cell(f"{m.name} {c}", m.scenario, controller_class(c), {},
                  seeds) for m in family_maps(args.maps, args.map_seed) for c in CONTROLLERS]
    modes = {"builds in the driver, runs on Ray": driver_builds,
             "run_cells on Ray (builds as tasks)": lambda cs: run_cells(cs, use_ray=True, progress=False),
             "run_cells in this process": lambda cs: run_cells(cs, progress=False)}
    walls: dict[str, list[float]] = {m: [] for m in modes}
    builds: dict[str, list[float]] = {m: [] for m in modes}
    reference = None
    for r in range(args.repeats):
        for name, run in modes.items():
            shutil.rmtree(cache)
            cache.mkdir()
            t0 = time.perf_counter()
            results = run(cells)
            walls[name].append(time.perf_counter() - t0)
            builds[name] = [res[0].metrics.build_time_s for res in results]
            states = [[res.states for res in cell] for cell in results]
            if reference is None:
                reference = states
            for a, b in zip(reference, states, strict=True):
                for x, y in zip(a, b, strict=True):
                    np.testing.assert_array_equal(x, y)
            print(f"repeat {r}: {name}: {walls[name][-1]:.1f} s", file=sys.stderr)
    base = statistics.median(walls["builds in the driver, runs on Ray"])
    lines = ["# A bench's cells on Ray: builds in the driver or as tasks", "", *provenance(),
             f"cells: {args.maps} family maps from map seed {args.map_seed} × {', '.join(CONTROLLERS)} (library "
             f"defaults), {args.seeds} noise seeds each ({len(cells) * args.seeds} runs); Ray local with "
             f"{os.cpu_count()} CPUs; every mode from an empty cache; median of {args.repeats} repeats; the runs "
             "of every mode equal (states)", "",
             "| mode | **wall s** | × the reference | builds s (sum, last repeat) | longest build s |",
             "| --- | --- | --- | --- | --- |"]
    for name in modes:
        w = statistics.median(walls[name])
        lines.append(f"| {name} | **{w:.1f}** | {w / base:.2f} | {sum(builds[name]):.1f} | {max(builds[name]):.1f} |")
    emit(lines, args.out)


if __name__ == "__main__":
    main()
