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


def evaluate(sc: Scenario, seeds: range, **options) -> dict[str, float]:
    ctrl = CEC(sc, **options)
    ms = [simulate(sc, ctrl, seed=s).metrics for s in seeds]
    return {"official": float(np.mean([m["official"]["error_trans"] for m in ms])),
            "aligned": float(np.mean([m["aligned"]["error_trans"] for m in ms])),
            "collisions": sum(m["collisions"] for m in ms), "out_of_bounds": sum(m["out_of_bounds"] for m in ms),
            "median_ms": float(np.median([m["step_time_ms"]["median"] for m in ms])),
            "retried": sum(m["solver"]["retried"] for m in ms)}


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--seeds", type=int, default=5)
    ap.add_argument("--first-seed", type=int, default=0)
    ap.add_argument("--horizon", type=int, default=10)
    args = ap.parse_args()
    sc = Scenario.default()
    W = sc.weights
    # the defaults came from this grid at 20 seeds (Q×8, q×¼, margin 0.12, lookahead 0.03,
    # lag 0.03, restart off: aligned 19.99, official 65.77, no collision at T = 5, 10, 20)
    grid = itertools.product([6, 8], [0.25, 0.5], [0.115, 0.12], [0.03, 0.05, 0.08], [0.0, 0.03], [False, True])
    seeds = range(args.first_seed, args.first_seed + args.seeds)
    for qm, qq, margin, lookahead, lag, restart in grid:
        w = dataclasses.replace(W, Q=tuple(qm * v for v in W.Q), q=qq * W.q, R=tuple(v / 10 for v in W.R))
        r = evaluate(sc, seeds, horizon=args.horizon, weights=w, margin=margin, lookahead=lookahead, lag=lag,
                     restart=restart)
        print(f"Q×{qm} q×{qq} margin={margin} lookahead={lookahead} lag={lag} restart={restart}: "
              + ", ".join(f"{k} {v:.3f}" if isinstance(v, float) else f"{k} {v}" for k, v in r.items()), flush=True)


if __name__ == "__main__":
    main()
