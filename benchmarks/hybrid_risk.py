"""The hybrid's risk cost on the example scenarios (issue #10), on the tuning seeds: does
CEC's smooth risk cost λ·Φ(−clearance/σ_k) (``risk_weight``, 1000 in course2026.toml's
hybrid table) make the hybrid keep its distance where its one unsafe run in 1,000
(seed 1030 on default and cluttered) stood in the margin?

    python benchmarks/hybrid_risk.py [--seeds 100] [--weights 0 10 100 1000]
        [--out benchmarks/results/hybrid_risk.md]

Per scenario and λ, on seeds 0..N−1 (tuning seeds: a default would be chosen here and
checked on held-out ones): unsafe runs and their seeds, mean stage cost (scenario
weights) and aligned error_trans with 95 % bootstrap intervals, and the least clearance
over each run (m): its minimum, 1 % and 5 % quantiles and median over the runs. Runs are
cached in chunks (safety_runs.cell).
"""

from __future__ import annotations

import argparse
import os
import platform
import sys
import time

import numpy as np

from safety_runs import ROOT, SCENARIOS, cell, column, mean_cell
from trajtrack.fileio import atomic_write


def row(scenario: str, weight: float, data: dict) -> str:
    unsafe = column(data, "unsafe")
    seeds = ", ".join(str(int(s)) for s, u in zip(data["seeds"], unsafe) if u) or "–"
    q = np.quantile(column(data, "min_clearance"), [0.0, 0.01, 0.05, 0.5])
    return (f"| {scenario} | {weight:g} | {int(unsafe.sum())}/{len(unsafe)} | {seeds} "
            f"| {mean_cell(column(data, 'mean_stage_cost'), 4)} | {mean_cell(column(data, 'aligned.error_trans'), 2)} "
            f"| {' / '.join(f'{v:.3f}' for v in q)} |")


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--seeds", type=int, default=100, help="seeds 0..N-1 (at most 100: tuning seeds only)")
    ap.add_argument("--weights", type=float, nargs="+", default=[0.0, 10.0, 100.0, 1000.0])
    ap.add_argument("--scenarios", nargs="+", default=list(SCENARIOS), choices=list(SCENARIOS))
    ap.add_argument("--out", default=str(ROOT / "benchmarks" / "results" / "hybrid_risk.md"))
    a = ap.parse_args()
    if not 0 < a.seeds <= 100:
        ap.error("--seeds: must be 1 to 100 (the tuning seeds 0-99)")
    rows = []
    for scenario in a.scenarios:
        for weight in a.weights:
            data = cell("hybrid", f"risk{weight:g}", {"progress": False, "risk_weight": weight}, scenario, 0, a.seeds)
            rows.append(row(scenario, weight, data))
            print(rows[-1], flush=True)
    text = "\n".join([
        "# The hybrid's risk cost on the example scenarios (issue #10, tuning seeds)", "",
        f"machine: {platform.machine()}, {os.cpu_count()} cores, {platform.python_version()}, "
        f"{time.strftime('%Y-%m-%d %H:%M')}  ",
        f"command: `.venv/bin/python benchmarks/hybrid_risk.py {' '.join(sys.argv[1:])}`".rstrip() + "  ",
        f"seeds 0–{a.seeds - 1} (tuning seeds); the hybrid's defaults but `risk_weight` λ; least clearance per "
        "run in m, its min / 1 % / 5 % / median over the runs.", "",
        "| scenario | λ | unsafe | unsafe seeds | mean stage cost [95 %] | aligned error_trans [95 %] "
        "| least clearance m: min / 1 % / 5 % / median |",
        "| --- | --- | --- | --- | --- | --- | --- |", *rows, ""])
    atomic_write(a.out, text.encode())
    print(f"wrote {a.out}")


if __name__ == "__main__":
    main()
