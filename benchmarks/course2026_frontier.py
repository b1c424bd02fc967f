"""The course's 2026 edition (issue 11): tracking error against unsafe-run rate, per setting.

    nice -n 10 .venv/bin/python benchmarks/course2026_frontier.py --controller gpi \
        --setting 'p100={}' --setting 'p4400_m0.1={"collision_penalty": 4400, "margin": 0.1}' \
        [--seeds 100] [--seed-start 0] [--out benchmarks/results/course2026_frontier.md]

One process, one setting after another (a GPI solve per setting, cached under
$TRAJTRACK_CACHE_DIR), ``--seeds`` runs each from ``--seed-start``. A run is *unsafe* when a
sample p_t (t ≥ 1) lies in an inflated disc (radius + robot radius) or outside the
workspace (metrics "collisions" / "out_of_bounds"), or when the segment p_t → p_{t+1}
(t ≥ 0) enters an inflated disc or leaves the workspace (computed here from the states;
the workspace is convex, so a segment leaves it only if an end does). Error: the aligned
mean per-step position error ‖p_t − r_t‖ (metrics aligned.error_trans / steps). Step times:
the median over runs of each run's median and p99 controller time. With ``--held-out``
the row also gives the one-sided 95 % Clopper–Pearson upper bound on the unsafe rate and
a 95 % bootstrap interval on the mean error.
"""

from __future__ import annotations

import argparse
import json
import os
import sys
import time
from pathlib import Path

import numpy as np

os.environ.setdefault("TRAJTRACK_CACHE_DIR", "/tmp/course-cache")

SCENARIO = Path(__file__).resolve().parent.parent / "examples" / "scenarios" / "course2026.toml"


def segment_hits(scenario, states: np.ndarray) -> tuple[bool, bool]:
    """(a segment p_t → p_{t+1} enters an inflated disc, a segment leaves the workspace)."""
    from trajtrack.problem import obstacle_arrays, outside_workspace

    p = states[:, :2]
    a, b = p[:-1], p[1:]
    d = b - a
    centers, radii = obstacle_arrays(scenario)
    disc = False
    for c, r in zip(centers, radii):
        L2 = np.einsum("ij,ij->i", d, d)
        s = np.clip(np.einsum("ij,ij->i", c - a, d) / np.where(L2 > 0, L2, 1.0), 0.0, 1.0)
        closest = a + s[:, None] * d
        disc |= bool(np.any(np.linalg.norm(closest - c, axis=1) < r))
    return disc, bool(np.any(outside_workspace(scenario, p)))


def measure(scenario, ctrl, seeds: range, label: str) -> dict:
    from tqdm import tqdm

    from trajtrack import simulate

    err, sample_unsafe, path_unsafe, med, p99 = [], [], [], [], []
    for s in tqdm(seeds, desc=label, leave=False):
        res = simulate(scenario, ctrl, seed=s)
        m = res.metrics
        err.append(m["aligned"]["error_trans"] / m["steps"])
        at_samples = m["collisions"] + m["out_of_bounds"] > 0
        disc, box = segment_hits(scenario, res.states)
        sample_unsafe.append(at_samples)
        path_unsafe.append(at_samples or disc or box)
        med.append(m["step_time_ms"]["median"])
        p99.append(m["step_time_ms"]["p99"])
    return {"n": len(err), "error": float(np.mean(err)), "errors": err,
            "unsafe_samples": int(np.sum(sample_unsafe)), "unsafe": int(np.sum(path_unsafe)),
            "step_ms_median": float(np.median(med)), "step_ms_p99": float(np.median(p99))}


def build(name: str, scenario, opts: dict):
    from trajtrack.controllers import CEC, GPI

    t0 = time.perf_counter()
    if name == "gpi":
        ctrl = GPI(scenario, progress=False, **opts)
        st = ctrl.solution.stats
        solve = st["time_s"]["solve"] if st.get("cache") != "hit" else st["time_s"].get("solve", float("nan"))
        return ctrl, float(solve), st.get("cache", "off")
    ctrl = CEC(scenario, **opts)
    return ctrl, time.perf_counter() - t0, "-"


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--controller", choices=("gpi", "cec"), default="gpi")
    ap.add_argument("--setting", action="append", default=[], metavar="LABEL=JSON",
                    help="a label and the controller's options as a JSON object")
    ap.add_argument("--seeds", type=int, default=100)
    ap.add_argument("--seed-start", type=int, default=0)
    ap.add_argument("--held-out", action="store_true", help="add the rate bound and error interval")
    ap.add_argument("--out", type=Path, default=None, help="append the rows to this Markdown file")
    ap.add_argument("--json", type=Path, default=None, help="append one JSON line per setting")
    args = ap.parse_args(argv)

    from trajtrack import Scenario
    from trajtrack.statistics import mean_ci, rate_upper

    sc = Scenario.from_toml(SCENARIO)
    seeds = range(args.seed_start, args.seed_start + args.seeds)
    rows = []
    for spec in args.setting or ["defaults={}"]:
        label, _, js = spec.partition("=")
        opts = json.loads(js or "{}")
        ctrl, solve_s, cache = build(args.controller, sc, opts)
        r = measure(sc, ctrl, seeds, label)
        row = (f"| {args.controller} | {label} | `{json.dumps(opts)}` | {r['error']:.3f} | "
               f"{r['unsafe']}/{r['n']} | {r['unsafe_samples']}/{r['n']} | "
               f"{r['step_ms_median']:.2f} / {r['step_ms_p99']:.2f} | {solve_s:.1f} ({cache}) |")
        if args.held_out:
            ci = mean_ci(np.asarray(r["errors"]))
            row += f" ≤ {100 * rate_upper(r['unsafe'], r['n']):.2f} % | [{ci.low:.4f}, {ci.high:.4f}] |"
        print(row, flush=True)
        rows.append(row)
        if args.json:
            with args.json.open("a") as f:
                f.write(json.dumps({"controller": args.controller, "label": label, "options": opts,
                                    "seeds": [seeds.start, seeds.stop], "solve_s": solve_s,
                                    **{k: v for k, v in r.items() if k != "errors"}}) + "\n")
    if args.out:
        with args.out.open("a") as f:
            f.write("\n".join(rows) + "\n")
    return 0


if __name__ == "__main__":
    sys.exit(main())
