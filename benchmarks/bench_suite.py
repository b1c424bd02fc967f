"""Wall time of a bench's cells: the builds in the driver, one cell after another, each
cell's runs then on a local Ray (the reference), against ``trajtrack.distributed.run_cells``
on Ray (the builds are tasks too) and in this process.

    .venv/bin/python benchmarks/bench_suite.py [--maps 2] [--map-seed 1000] [--seeds 5] [--repeats 2]
        [--out results/suite.md]

Each (mode, repeat) runs in a child process of its own, from an empty cache (GPI policies,
compiled CEC code; no NLP built earlier in the process), the modes interleaved; wall time
from Ray's start (not counted) to the last run. The runs of every mode are checked equal
(states). Prints a Markdown table: median wall time, its ratio to the reference, the
builds' total and longest time.
"""

from __future__ import annotations

import argparse
import hashlib
import json
import os
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

from provenance import emit, provenance

CONTROLLERS = ("cec", "gpi", "hybrid")
MODES = {"driver": "builds in the driver, runs on Ray", "ray": "run_cells on Ray (builds as tasks)",
         "serial": "run_cells in this process"}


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


def child(mode: str, maps: int, map_seed: int, seeds: int) -> dict:
    """One mode's wall time (s), builds (s) and a digest of every run's states."""
    os.environ["TRAJTRACK_CACHE_DIR"] = tempfile.mkdtemp()     # before Ray starts: its workers share it
    from trajtrack.bench import family_maps
    from trajtrack.controllers import controller_class
    from trajtrack.distributed import Cell, connect, run_cells

    cells = [Cell(f"{m.name} {c}", m.scenario, controller_class(c), {}, list(range(1000, 1000 + seeds)))
             for m in family_maps(maps, map_seed) for c in CONTROLLERS]
    if mode != "serial":
        connect(num_cpus=os.cpu_count())
    t0 = time.perf_counter()
    results = driver_builds(cells) if mode == "driver" else run_cells(cells, use_ray=mode == "ray", progress=False)
    wall = time.perf_counter() - t0
    digest = hashlib.sha256(b"".join(r.states.tobytes() for cell in results for r in cell)).hexdigest()
    return {"wall": wall, "builds": [cell[0].metrics.build_time_s for cell in results], "states": digest}


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--maps", type=int, default=2, help="family maps M..M+K-1")
    p.add_argument("--map-seed", type=int, default=1000, help="first map seed M (default: held out from tuning)")
    p.add_argument("--seeds", type=int, default=5, help="noise seeds 1000..1000+N-1 per cell")
    p.add_argument("--repeats", type=int, default=2)
    p.add_argument("--out", type=Path, default=None, help="also write the table here (relative to benchmarks/)")
    p.add_argument("--child", choices=MODES, help=argparse.SUPPRESS)
    args = p.parse_args()
    if args.child:
        print(json.dumps(child(args.child, args.maps, args.map_seed, args.seeds)))
        return
    runs: dict[str, list[dict]] = {m: [] for m in MODES}
    for r in range(args.repeats):
        for mode in MODES:
            out = subprocess.run([sys.executable, __file__, "--child", mode, "--maps", str(args.maps), "--map-seed",
                                  str(args.map_seed), "--seeds", str(args.seeds)],
                                 capture_output=True, text=True, check=True)
            runs[mode].append(json.loads(out.stdout.strip().splitlines()[-1]))
            print(f"repeat {r}: {MODES[mode]}: {runs[mode][-1]['wall']:.1f} s", file=sys.stderr)
    digests = {run["states"] for rs in runs.values() for run in rs}
    assert len(digests) == 1, "the modes' runs differ"
    base = statistics.median(run["wall"] for run in runs["driver"])
    lines = ["# A bench's cells: builds in the driver, as Ray tasks, or in one process", "", *provenance(),
             f"cells: {args.maps} family maps from map seed {args.map_seed} × {', '.join(CONTROLLERS)} (library "
             f"defaults), {args.seeds} noise seeds each ({args.maps * len(CONTROLLERS) * args.seeds} runs); Ray local "
             f"with {os.cpu_count()} CPUs; each mode and repeat a process of its own from an empty cache; median of "
             f"{args.repeats} repeats; the runs of every mode equal (states)", "",
             "| mode | **wall s** | × the reference | builds s (sum, median) | longest build s |",
             "| --- | --- | --- | --- | --- |"]
    for mode, name in MODES.items():
        w = statistics.median(run["wall"] for run in runs[mode])
        total = statistics.median(sum(run["builds"]) for run in runs[mode])
        longest = statistics.median(max(run["builds"]) for run in runs[mode])
        lines.append(f"| {name} | **{w:.1f}** | {w / base:.2f} | {total:.1f} | {longest:.1f} |")
    emit(lines, args.out)


if __name__ == "__main__":
    main()
