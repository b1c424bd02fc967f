"""Quick search of CEC options on the default scenario with noise (few seeds, T = 10).

    python benchmarks/tune_cec_defaults.py [--seeds 20] [--first-seed 0] [--horizon 10]

Other options (terminal weight 5, obstacle form "distance") stay at their defaults.
``--first-seed 20`` scores a configuration on seeds it was not chosen on.

Prints, per configuration, official and aligned error_trans (means over seeds), total
collisions and out-of-bounds steps, median step time and fatrop→ipopt retries. Confirm a
candidate on 20 seeds and all horizons (bench_cec.py) before changing a default.
"""

from __future__ import annotations

import argparse
import dataclasses
import itertools

import numpy as np

from trajtrack import Scenario, simulate
from trajtrack.controllers import CEC
from trajtrack.study import summarize_metrics


def evaluate(sc: Scenario, seeds: range, **options) -> dict[str, float]:
    ctrl = CEC(sc, **options)
    ms = [simulate(sc, ctrl, seed=s).metrics for s in seeds]
    s = summarize_metrics(ms)
    m, n = s["metrics"], s["runs"]
    return {"official": m["official.error_trans"]["mean"], "aligned": m["aligned.error_trans"]["mean"],
            "collisions": round(m["collisions"]["mean"] * n), "out_of_bounds": round(m["out_of_bounds"]["mean"] * n),
            "median_ms": float(np.median([r["step_time_ms"]["median"] for r in ms])),
            "retried": s["solver"]["retried"]}


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--seeds", type=int, default=5)
    ap.add_argument("--first-seed", type=int, default=0)
    ap.add_argument("--horizon", type=int, default=10)
    args = ap.parse_args()
    sc = Scenario.default()
    W = sc.weights
    # the defaults (Q×8, q×¼, margin 0.12, nose 0.03, lag 0.03, restart off) came from this
    # grid at 20 seeds; benchmarks/results/cec.md has their numbers
    grid = itertools.product([6, 8], [0.25, 0.5], [0.115, 0.12], [0.03, 0.05, 0.08], [0.0, 0.03], [False, True])
    seeds = range(args.first_seed, args.first_seed + args.seeds)
    for qm, qq, margin, nose, lag, restart in grid:
        w = dataclasses.replace(W, Q=tuple(qm * v for v in W.Q), q=qq * W.q, R=tuple(v / 10 for v in W.R))
        r = evaluate(sc, seeds, horizon=args.horizon, weights=w, margin=margin, nose=nose, lag=lag,
                     restart=restart)
        print(f"Q×{qm} q×{qq} margin={margin} nose={nose} lag={lag} restart={restart}: "
              + ", ".join(f"{k} {v:.3f}" if isinstance(v, float) else f"{k} {v}" for k, v in r.items()), flush=True)


if __name__ == "__main__":
    main()
