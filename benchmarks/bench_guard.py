"""What CEC's first-step guard costs (issue #9): the default CEC against the same with
``guard=0``, interleaved seed by seed in one process, on each example scenario.

    python benchmarks/bench_guard.py [--seeds 20] [--seed-start 1000] [--out benchmarks/results/guard.md]

Per scenario: process CPU time per step (median and p99 over all steps, each the median of
the per-seed values), the ratio guard / no guard, the guarded steps, and the mean aligned
error of both. Held-out seeds (the guard has no tuned constant: κ = 3 and the 21 speeds
were fixed before any run); the safety numbers are in safety.md.
"""

from __future__ import annotations

import argparse
import os
import platform
import sys

import numpy as np

from safety_runs import SCENARIOS, CPUTimed, load_scenario
from trajtrack import simulate
from trajtrack.controllers import CEC
from trajtrack.fileio import atomic_write


def measure(scenario: str, seeds: range) -> dict[str, dict]:
    """Per variant: per-seed CPU median and p99 (ms), aligned errors, guarded and all steps."""
    sc = load_scenario(scenario)
    variants = {"guard": CPUTimed(CEC(sc)), "no guard": CPUTimed(CEC(sc, guard=0.0))}
    out = {name: {"median": [], "p99": [], "aligned": [], "guarded": 0, "steps": 0} for name in variants}
    for seed in seeds:
        order = list(variants) if seed % 2 else list(variants)[::-1]
        for name in order:                           # interleaved, alternating: both see the same load
            ctrl = variants[name]
            m = simulate(sc, ctrl, seed=seed).metrics
            cpu = np.asarray(ctrl.cpu_ms)
            out[name]["median"].append(np.median(cpu))
            out[name]["p99"].append(np.percentile(cpu, 99))
            out[name]["aligned"].append(m["aligned"]["error_trans"])
            out[name]["guarded"] += m["solver"].get("guarded", 0)
            out[name]["steps"] += m["steps"]
    return out


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--seeds", type=int, default=20)
    ap.add_argument("--seed-start", type=int, default=1000)
    ap.add_argument("--scenarios", nargs="+", default=list(SCENARIOS))
    ap.add_argument("--out", default=None)
    a = ap.parse_args()
    seeds = range(a.seed_start, a.seed_start + a.seeds)
    lines = ["# CEC's first-step guard: cost", "",
             f"Machine: {platform.machine()}, {os.cpu_count()} cores, Python {platform.python_version()}.  ",
             f"Command: `python benchmarks/bench_guard.py {' '.join(sys.argv[1:])}`  ",
             f"Seeds {seeds.start}–{seeds.stop - 1}, the two variants interleaved per seed (in alternating order) in one process; "
             "CPU ms per step, the median over seeds of each run's median and p99.", "",
             "| scenario | CPU median: guard / none (ratio) | CPU p99: guard / none (ratio) | guarded steps "
             "| aligned err: guard / none |", "|" + " --- |" * 5]
    for scenario in a.scenarios:
        r = measure(scenario, seeds)
        g, n = r["guard"], r["no guard"]
        med = [float(np.median(v["median"])) for v in (g, n)]
        p99 = [float(np.median(v["p99"])) for v in (g, n)]
        lines.append(f"| {scenario} | {med[0]:.3f} / {med[1]:.3f} ({med[0] / med[1]:.2f}) "
                     f"| {p99[0]:.2f} / {p99[1]:.2f} ({p99[0] / p99[1]:.2f}) | {g['guarded']} of {g['steps']} "
                     f"| {np.mean(g['aligned']):.2f} / {np.mean(n['aligned']):.2f} |")
        print(lines[-1], flush=True)
    text = "\n".join(lines) + "\n"
    if a.out:
        atomic_write(a.out, text)
    print(text)


if __name__ == "__main__":
    main()
