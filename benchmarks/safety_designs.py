"""CEC designs on the tuning seeds (0–99 only; held-out numbers come from bench_safety.py).

    python benchmarks/safety_designs.py --designs fixed tube2 reaction --scenarios default cluttered [--seeds 100]

One row per design × scenario: unsafe runs (trajtrack.metrics.is_unsafe), sample / path
collisions, min clearance, mean aligned and official error, pooled median / p99 step time,
retries / fallbacks, and the predicted sample collisions per run (Σ_t p_t of the step
taken, trajtrack.metrics.step_risk) against the observed: the finer comparison where the
counts are all 0. Runs are cached (safety_runs.py).
"""

from __future__ import annotations

import argparse

from safety_runs import SCENARIOS, aggregate, cell

# design -> CEC options (the rest are CEC's defaults)
FIXED = {"risk": None, "cap_steps": 2, "midpoint": False, "nose": 0.03, "guard": 0.0}
DESIGNS: dict[str, dict] = {
    "fixed": FIXED,                                                 # the fixed 0.12 m margin before issue #9
    "tube2": {"nose": 0.03, "guard": 0.0},                          # risk tube capped at 2 steps, midpoints
    "noguard": {"guard": 0.0},                                      # + the reaction nose
    "reaction": {},                                                 # + the first step's guard (the default)
}


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--designs", nargs="+", default=list(DESIGNS))
    ap.add_argument("--scenarios", nargs="+", default=list(SCENARIOS))
    ap.add_argument("--seeds", type=int, default=100)
    ap.add_argument("--set", nargs="*", default=[], help="extra CEC options key=value (a TOML value)")
    args = ap.parse_args()
    if args.seeds > 100:
        ap.error("designs are tuned on seeds 0–99 only; held-out seeds are bench_safety.py's")
    import tomllib
    extra = {k: tomllib.loads(f"v = {v}")["v"] for k, v in (kv.split("=", 1) for kv in args.set)}
    print("| design | scenario | unsafe | sample/path | min clr | aligned | official | med ms | p99 ms "
          "| retried/fallback | predicted/run | observed/run |")
    print("|" + " --- |" * 12)
    for design in args.designs:
        options = {**DESIGNS.get(design, {}), **extra}
        tag = design + "".join(f"-{k}={v}" for k, v in extra.items())
        for scenario in args.scenarios:
            a = aggregate(cell("cec", tag, options, scenario, 0, args.seeds))
            print(f"| {tag} | {scenario} | {a['unsafe']}/{a['n']} | {a['sample']}/{a['path_collisions']} "
                  f"| {a['min_clearance']:.3f} | {a['aligned']:.2f} | {a['official']:.2f} | {a['median_ms']:.2f} "
                  f"| {a['p99_ms']:.2f} ({a['cpu_p99_ms']:.2f} cpu) | {a['retried']}/{a['fallback']} | {a['pred_per_run']:.2e} "
                  f"| {a['obs_per_run']:.2e} | {a['unsafe_seeds'][:5]}", flush=True)


if __name__ == "__main__":
    main()
