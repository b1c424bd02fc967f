"""A controller's safety per scenario (issue 9): unsafe runs (metrics.is_unsafe: a sample or
a path segment p_t → p_{t+1} in an inflated disc or outside the workspace), mean aligned
error, mean stage cost, the least clearances, and the steps its risk guard could not keep
within ε (GPI's "over_risk"), for settings of the controller (the given options over the
scenario file's ``[controller.NAME]`` table, where it has one, over the defaults).

    TRAJTRACK_CACHE_DIR=/tmp/gpisafe-cache .venv/bin/python benchmarks/safety_check.py \
        [--controller gpi] --setting 'auto_m0={"collision_penalty": "auto"}' [--setting NAME=JSON ...] \
        [--scenarios default circle ...] [--seeds 100] [--seed-start 0] [--held-out] [--out FILE]

With ``--held-out`` each row also gives the one-sided 95 % Clopper–Pearson upper bound on
the unsafe rate (statistics.rate_upper) and a 95 % BCa interval on the error (mean_ci).
The last column lists the unsafe runs' seeds. Prints a Markdown table; one process, runs
one after another; ``--out FILE`` also writes it there, under the machine and command
lines (provenance.py).
"""

from __future__ import annotations

import argparse
import json
import os
import sys
import time

import numpy as np

os.environ.setdefault("TRAJTRACK_CACHE_DIR", "/tmp/gpisafe-cache")

from provenance import provenance  # noqa: E402
from safety_runs import CHOICES, SCENARIOS, file_options, load_scenario  # noqa: E402 (after the cache directory)
from trajtrack.fileio import atomic_write  # noqa: E402


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--controller", default="gpi", choices=("gpi", "cec", "hybrid"))
    ap.add_argument("--setting", action="append", default=[], help="NAME=JSON options")
    ap.add_argument("--scenarios", nargs="+", default=list(SCENARIOS), choices=list(CHOICES))
    ap.add_argument("--seeds", type=int, default=100)
    ap.add_argument("--seed-start", type=int, default=0)
    ap.add_argument("--held-out", action="store_true")
    ap.add_argument("--out", help="also write the table to this Markdown file")
    a = ap.parse_args()
    from trajtrack import simulate
    from trajtrack.controllers import make_controller
    from trajtrack.metrics import is_unsafe
    from trajtrack.statistics import mean_ci, rate_upper

    settings = [s.partition("=")[::2] for s in a.setting] or [("defaults", "{}")]
    for label, js in settings:
        try:
            json.loads(js)
        except json.JSONDecodeError as exc:
            ap.error(f"--setting {label}={js}: not NAME=JSON ({exc.msg}); a NAME may not contain '='")
    tail = " mean stage cost | min clearance m: min / 1 % | over-risk steps | time s | unsafe seeds |"
    head = "| scenario | setting | unsafe | error (m) |" + tail
    if a.held_out:
        head = "| scenario | setting | unsafe | 95 % upper bound | error (m) [95 % CI] |" + tail
    lines = [head, "|" + " --- |" * (head.count("|") - 1)]
    print(*lines, sep="\n")
    for name in a.scenarios:
        sc = load_scenario(name)
        for label, js in settings:
            t0 = time.perf_counter()
            quiet = {} if a.controller == "cec" else {"progress": False}
            opts = json.loads(js)   # a "weights" table is read over the scenario's by the controller
            ctrl = make_controller(a.controller, sc, **file_options(name, a.controller, **quiet, **opts))
            unsafe, err, cost, clear, over, seeds = 0, [], [], [], 0, []
            for s in range(a.seed_start, a.seed_start + a.seeds):
                m = simulate(sc, ctrl, seed=s).metrics
                if is_unsafe(m):
                    unsafe += 1
                    seeds.append(str(s))
                err.append(m["aligned"]["error_trans"] / m["steps"])
                cost.append(m["mean_stage_cost"])
                clear.append(m["min_clearance"])
                over += m["solver"].get("over_risk", 0)
            dt = time.perf_counter() - t0
            n = a.seeds
            rest = (f"{np.mean(cost):.4f} | {np.min(clear):.3f} / {np.quantile(clear, 0.01):.3f} | {over} | {dt:.0f} | "
                    f"{', '.join(seeds) or '–'} |")
            if a.held_out:
                ci = mean_ci(np.array(err))
                row = (f"| {name} | {label} | {unsafe}/{n} | ≤ {100 * rate_upper(unsafe, n):.2f} % | "
                       f"{ci.estimate:.4f} [{ci.low:.4f}, {ci.high:.4f}] | {rest}")
            else:
                row = f"| {name} | {label} | {unsafe}/{n} | {np.mean(err):.4f} | {rest}"
            print(row, flush=True)
            lines.append(row)
    if a.out:
        atomic_write(a.out, "\n".join([*provenance(), "", *lines, ""]))


if __name__ == "__main__":
    sys.exit(main())
