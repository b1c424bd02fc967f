"""The optimisation level of CasADi's generated NLP code: compile and build time with an
empty cache, and step time, at the library's level (trajtrack.controllers.compiled.GENERATED)
against a baseline level, for CEC and the hybrid with their library defaults on every
shipped map (but the MuJoCo one) and on K maps of the family.

    .venv/bin/python benchmarks/bench_compile.py [--levels -O1 -Og] [--maps 4] [--map-seed 8000]
        [--seeds 3] [--repeats 2] [--controllers cec hybrid] [--out results/compile.md]

Each (map, controller, repeat) is a child process of its own with an empty cache (a process
keeps the NLPs it built, and a compile is timed only from an empty cache): it builds the
controller at each level in turn (the order reversed every other repeat), then runs the
noise seeds from 1000 seed by seed, the levels alternating. The first level is the
baseline. Per cell: the median over repeats of each level's compile seconds, the median
over seeds and repeats of each run's median and p99 step time, their ratios to the
baseline, and whether every level gives the same runs (a hash of the states). The hybrid's
first build also solves its GPI value, which the later builds load from the cache.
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
from pathlib import Path

from provenance import emit, provenance



def child(name: str, controller: str, levels: list[str], seeds: int) -> dict:
    """One cell from an empty cache, built at each of ``levels`` in turn: per level, the
    compile and build seconds, each run's median and p99 step time (ms), and a hash of every
    run's states."""
    os.environ["TRAJTRACK_CACHE_DIR"] = tempfile.mkdtemp()
    import numpy as np

    from safety_runs import load_scenario
    from trajtrack import simulate
    from trajtrack.controllers import cec_problem, compiled, make_controller
    from trajtrack.scenarios import random_scenario

    scenario = random_scenario(int(name)) if name.isdigit() else load_scenario(name)
    ctrls, out = {}, {}
    for level in levels:
        compiled.GENERATED = level
        cec_problem._BUILT.clear()            # build this level's NLP, not the last one's
        spent = compiled.compile_seconds()
        ctrls[level] = make_controller(controller, scenario)
        out[level] = {"compiled": bool(ctrls[level].report()["compiled"]),
                      "compile_s": compiled.compile_seconds() - spent, "build_s": float(ctrls[level].build_time_s),
                      "median_ms": [], "p99_ms": [], "digest": hashlib.sha256()}
    for seed in range(1000, 1000 + seeds):
        for level in levels:
            run = simulate(scenario, ctrls[level], seed=seed)
            cell = out[level]
            cell["digest"].update(np.ascontiguousarray(run.states).tobytes())
            cell["median_ms"].append(float(np.median(run.step_time_s)) * 1e3)
            cell["p99_ms"].append(float(np.percentile(run.step_time_s, 99)) * 1e3)
    for cell in out.values():
        cell["states"] = cell.pop("digest").hexdigest()[:12]
    return out


def run_child(name: str, controller: str, levels: list[str], seeds: int) -> dict:
    out = subprocess.run([sys.executable, __file__, "--child", name, controller, str(seeds), *levels],
                         capture_output=True, text=True, check=True, env={**os.environ, "TRAJTRACK_COMPILE": "1"})
    return json.loads(out.stdout.strip().splitlines()[-1])


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--levels", nargs="+", default=["-O1", "-Og"])
    ap.add_argument("--maps", type=int, default=4)
    ap.add_argument("--map-seed", type=int, default=8000)
    ap.add_argument("--seeds", type=int, default=3)
    ap.add_argument("--repeats", type=int, default=2)
    ap.add_argument("--controllers", nargs="+", default=["cec", "hybrid"])
    ap.add_argument("--out", type=Path)
    args = ap.parse_args()
    from tqdm import tqdm

    from safety_runs import CHOICES

    names = [*sorted(CHOICES), *(str(args.map_seed + i) for i in range(args.maps))]
    cells = [(n, c) for n in names for c in args.controllers]
    results: dict[tuple, list[dict]] = {}
    with tqdm(total=len(cells) * args.repeats, desc="cells", unit="process") as bar:
        for name, controller in cells:
            for r in range(args.repeats):
                order = args.levels if r % 2 == 0 else args.levels[::-1]
                for level, cell in run_child(name, controller, order, args.seeds).items():
                    results.setdefault((name, controller, level), []).append(cell)
                bar.update()
    base = args.levels[0]

    def med(cell: list[dict], key: str) -> float:
        values = [x for run in cell for x in (run[key] if isinstance(run[key], list) else [run[key]])]
        return statistics.median(values)

    head = " | ".join(f"{lv} compile s / build s / step ms median, p99" for lv in args.levels)
    lines = ["# The optimisation level of the generated NLP code", "", *provenance(),
             f"maps: the shipped maps but course2026_mujoco, and family maps {args.map_seed}–"
             f"{args.map_seed + args.maps - 1}; CEC and the hybrid with their library defaults; noise seeds "
             f"1000–{1000 + args.seeds - 1}; {args.repeats} repeats, each a process of its own with an empty cache "
             f"that builds every level, then runs them seed by seed; baseline {base}; medians over repeats "
             f"(and seeds); build s: the hybrid's first build includes its GPI solve",
             "", f"| map | controller | {head} | compile × {base} | step median × {base} | same runs |",
             "| --- | --- | " + " | ".join("---" for _ in args.levels) + " | --- | --- | --- |"]
    totals = {lv: [] for lv in args.levels}
    for name, controller in cells:
        row, cell = [], {lv: results[(name, controller, lv)] for lv in args.levels}
        for lv in args.levels:
            row.append(f"{med(cell[lv], 'compile_s'):.1f} / {med(cell[lv], 'build_s'):.1f} / "
                       f"{med(cell[lv], 'median_ms'):.3f}, {med(cell[lv], 'p99_ms'):.2f}")
            totals[lv].append(cell[lv])
        last = args.levels[-1]
        same = len({run["states"] for lv in args.levels for run in cell[lv]}) == 1
        compiled = all(run["compiled"] for lv in args.levels for run in cell[lv])
        lines.append(f"| {name} | {controller} | " + " | ".join(row) +
                     f" | {med(cell[last], 'compile_s') / med(cell[base], 'compile_s'):.2f} | "
                     f"{med(cell[last], 'median_ms') / med(cell[base], 'median_ms'):.3f} | "
                     f"{'yes' if same else '**no**'}{'' if compiled else ' (not compiled)'} |")
    lines += ["", "| level | compile s (sum of cells) | largest build s | step median ms (median of cells) |",
              "| --- | --- | --- | --- |"]
    for lv in args.levels:
        lines.append(f"| {lv} | {sum(med(c, 'compile_s') for c in totals[lv]):.1f} | "
                     f"{max(med(c, 'build_s') for c in totals[lv]):.1f} | "
                     f"{statistics.median(med(c, 'median_ms') for c in totals[lv]):.3f} |")
    emit(lines, args.out)


if __name__ == "__main__":
    if len(sys.argv) > 1 and sys.argv[1] == "--child":
        print(json.dumps(child(sys.argv[2], sys.argv[3], sys.argv[5:], int(sys.argv[4]))))
    else:
        main()
