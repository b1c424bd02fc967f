"""GPI's safety per scenario (issue 9): unsafe runs (metrics.is_unsafe: a sample or a path
segment p_t → p_{t+1} in an inflated disc or outside the workspace), mean aligned error and
mean stage cost, for GPI settings (defaults except the given options).

    TRAJTRACK_CACHE_DIR=/tmp/gpisafe-cache .venv/bin/python benchmarks/gpi_safety.py \
        --setting 'auto_m0={"collision_penalty": "auto"}' [--setting NAME=JSON ...] \
        [--scenarios default circle ...] [--seeds 100] [--seed-start 0] [--held-out]

With ``--held-out`` each row also gives the one-sided 95 % Clopper–Pearson upper bound on
the unsafe rate (statistics.rate_upper) and a 95 % BCa interval on the error (mean_ci).
Prints a Markdown table; one process, runs one after another.
"""

from __future__ import annotations

import argparse
import json
import os
import sys
import time
from pathlib import Path

import numpy as np

os.environ.setdefault("TRAJTRACK_CACHE_DIR", "/tmp/gpisafe-cache")

SCENARIOS = Path(__file__).resolve().parent.parent / "examples" / "scenarios"
NAMES = ("default", "circle", "waypoints", "cluttered", "figure8_discs")


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--setting", action="append", default=[], help="NAME=JSON options")
    ap.add_argument("--scenarios", nargs="+", default=list(NAMES))
    ap.add_argument("--seeds", type=int, default=100)
    ap.add_argument("--seed-start", type=int, default=0)
    ap.add_argument("--held-out", action="store_true")
    a = ap.parse_args()
    from trajtrack import Scenario, simulate
    from trajtrack.controllers.gpi import GPI
    from trajtrack.metrics import is_unsafe
    from trajtrack.statistics import mean_ci, rate_upper

    settings = [s.split("=", 1) for s in a.setting] or [["defaults", "{}"]]
    head = "| scenario | setting | unsafe | error (m) | mean stage cost | time s |"
    if a.held_out:
        head = "| scenario | setting | unsafe | 95 % upper bound | error (m) [95 % CI] | mean stage cost | time s |"
    print(head)
    print("|" + " --- |" * (head.count("|") - 1))
    for name in a.scenarios:
        sc = Scenario.from_toml(SCENARIOS / f"{name}.toml")
        for label, js in settings:
            t0 = time.perf_counter()
            ctrl = GPI(sc, progress=False, **json.loads(js))
            unsafe, err, cost = 0, [], []
            for s in range(a.seed_start, a.seed_start + a.seeds):
                m = simulate(sc, ctrl, seed=s).metrics
                unsafe += is_unsafe(m)
                err.append(m["aligned"]["error_trans"] / m["steps"])
                cost.append(m["mean_stage_cost"])
            dt = time.perf_counter() - t0
            n = a.seeds
            if a.held_out:
                ci = mean_ci(np.array(err))
                row = (f"| {name} | {label} | {unsafe}/{n} | ≤ {100 * rate_upper(unsafe, n):.2f} % | "
                       f"{ci.estimate:.4f} [{ci.low:.4f}, {ci.high:.4f}] | {np.mean(cost):.4f} | {dt:.0f} |")
            else:
                row = f"| {name} | {label} | {unsafe}/{n} | {np.mean(err):.4f} | {np.mean(cost):.4f} | {dt:.0f} |"
            print(row, flush=True)


if __name__ == "__main__":
    sys.exit(main())
