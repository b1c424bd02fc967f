"""Safety benchmark (issue #9): every controller × shipped scenario on held-out seeds.

    python benchmarks/bench_safety.py [--seeds 1000] [--seed-start 1000] [--scenarios ...]
        [--controllers simple cec gpi hybrid] [--frontier-seeds 200] [--estimate] [--out benchmarks/results/safety.md]

Per controller × scenario: unsafe runs (trajtrack.metrics.is_unsafe: a sample in a disc or
outside the workspace, or a step whose segment meets a disc or leaves it) with the exact
Clopper–Pearson interval and one-sided 95 % upper bound; path collisions; min-clearance
quantiles; aligned and official error_trans and mean stage cost (means with 95 % bootstrap
intervals); median / p99 step time, wall clock and process CPU. Then paired CEC − GPI
differences, CEC's frontier (aligned error against unsafe rate and predicted risk for
each design and risk level, docs/figures/safety_frontier.png) and its calibration (the
predicted risk of each step taken, trajtrack.metrics.step_risk, against the observed
sample collisions). Runs are cached per (controller, design, scenario, 50 seeds) and
written atomically (safety_runs.py): an interrupted run resumes; run it scenario by
scenario (--scenarios) to split it.
"""

from __future__ import annotations

import argparse
import os
import platform
import sys
import time

import numpy as np

from safety_runs import CHOICES, ROOT, SCENARIOS, aggregate, cell, column, mean_cell
from trajtrack.fileio import atomic_write, write_json
from trajtrack.statistics import paired, rate_ci, rate_upper

# controller -> options of the benchmarked default; CEC's frontier designs
CONTROLLERS = {"simple": {}, "cec": {}, "gpi": {"progress": False}, "hybrid": {"progress": False}}
FRONTIER = {"fixed": {"risk": None, "nose": 0.03, "midpoint": False, "guard": 0.0},   # the CEC before issue #9
            "tube2": {"nose": 0.03, "guard": 0.0},                                     # risk tube, no reaction nose
            "noguard": {"guard": 0.0},                                                 # + the reaction nose
            "default": {}}                                                             # + the first step's guard
RISKS = (1e-3, 1e-4)                                                          # besides "auto" for default
SECONDS_PER_RUN = {"simple": 0.05, "cec": 0.35, "gpi": 0.15, "hybrid": 0.4}
BUILD_S = {"simple": 0.0, "cec": 1.0, "gpi": 60.0, "hybrid": 5.0}
BINS = (0.0, 1e-8, 1e-6, 1e-5, 1e-4, 1e-3, 1e-2, 1e-1, 1.0001)


def _pct(x: float) -> str:
    return f"{100 * x:.3g} %"


def main_row(controller: str, scenario: str, data: dict) -> str:
    n, k = len(data["seeds"]), int(column(data, "unsafe").sum())
    ci, up = rate_ci(k, n), rate_upper(k, n)
    clear = np.quantile(column(data, "min_clearance"), [0.0, 0.01, 0.05, 0.5])
    return (f"| {controller} | {scenario} | {n} | {k} [{_pct(ci.low)}, {_pct(ci.high)}] | ≤ {_pct(up)} "
            f"| {int(column(data, 'path_collisions').sum())} | " + " / ".join(f"{c:.3f}" for c in clear)
            + f" | {mean_cell(column(data, 'aligned.error_trans'))} | {mean_cell(column(data, 'official.error_trans'))} "
            f"| {mean_cell(column(data, 'mean_stage_cost'), 3)} | {np.median(data['ms']):.2f} / {np.percentile(data['ms'], 99):.2f} "
            f"| {np.median(data['cpu_ms']):.2f} / {np.percentile(data['cpu_ms'], 99):.2f} |")


def calibration_rows(name: str, data: dict) -> list[str]:
    p, hit = data["risk"].ravel(), data["hit"].ravel()
    rows = []
    for lo, hi in zip(BINS[:-1], BINS[1:]):
        m = (p >= lo) & (p < hi)
        if m.any():
            rows.append(f"| {name} | [{lo:g}, {hi:.3g}) | {int(m.sum())} | {p[m].sum():.3g} | {int(hit[m].sum())} |")
    rows.append(f"| {name} | all | {p.size} | {p.sum():.3g} | {int(hit.sum())} |")
    return rows


def frontier_figure(points: list[dict], path) -> None:
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    scenarios = sorted({p["scenario"] for p in points}, key=CHOICES.index)
    fig, axes = plt.subplots(1, len(scenarios), figsize=(4 * len(scenarios), 3.6), squeeze=False)
    for ax, sc in zip(axes[0], scenarios):
        for p in (q for q in points if q["scenario"] == sc):
            x = max(p["pred_per_run"], 1e-7)
            ax.scatter(x, p["aligned"], marker="o" if p["unsafe"] == 0 else "x", s=40,
                       color={"fixed": "C3", "tube2": "C0", "noguard": "C1", "default": "C2"}[p["design"]])
            ax.annotate(f"{p['design']} {p['risk']}\n{p['unsafe']}/{p['n']}", (x, p["aligned"]), fontsize=6)
        ax.set_xscale("log")
        ax.set_title(sc)
        ax.set_xlabel("predicted sample collisions per run")
    axes[0][0].set_ylabel("aligned error_trans (mean)")
    fig.suptitle("CEC frontier, held-out seeds (o: no unsafe run, x: some)")
    fig.tight_layout()
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=120)


def estimate(args) -> float:
    total = sum(BUILD_S[c] + SECONDS_PER_RUN[c] * _seeds(args, c) for c in args.controllers) * len(args.scenarios)
    if "cec" in args.controllers and args.frontier_seeds:
        total += SECONDS_PER_RUN["cec"] * args.frontier_seeds * (len(FRONTIER) + len(RISKS)) * len(args.scenarios)
    return total


def _seeds(args, controller: str) -> int:
    return args.simple_seeds if controller == "simple" and args.simple_seeds else args.seeds


def collect(args, bar) -> tuple[dict, list[dict]]:
    """Every cell's runs (from the cache where present), then the frontier points."""
    main = {(c, s): cell(c, "default", CONTROLLERS[c], s, args.seed_start, _seeds(args, c), bar)
            for s in args.scenarios for c in args.controllers}
    points = []
    if "cec" in args.controllers and args.frontier_seeds:
        variants = [(d, None, o) for d, o in FRONTIER.items()] + [("default", r, {"risk": r}) for r in RISKS]
        for s in args.scenarios:
            for design, risk, options in variants:
                data = main[("cec", s)] if (design, risk) == ("default", None) and args.frontier_seeds <= args.seeds \
                    else cell("cec", f"{design}-{risk}", options, s, args.seed_start, args.frontier_seeds, bar)
                data = {k: v[:args.frontier_seeds] for k, v in data.items()}
                points.append({"design": design, "risk": risk or ("auto" if design != "fixed" else "-"),
                               "scenario": s, **aggregate(data), "data": data})
    return main, points


def report(args, main: dict, points: list[dict], wall_s: float) -> str:
    lines = ["# Safety benchmark (issue #9)", "",
             f"Machine: {platform.machine()}, {os.cpu_count()} cores (shared with other jobs: wall-clock step "
             f"times include time other processes held the core; CPU time is this process's own), Python "
             f"{platform.python_version()}.  ",
             f"Command: `python benchmarks/bench_safety.py {' '.join(sys.argv[1:])}` ({wall_s / 60:.0f} min of "
             f"new runs; cached runs are read back).  ",
             f"Held-out seeds {args.seed_start}–{args.seed_start + args.seeds - 1} (the defaults were tuned on "
             f"0–99). Every controller with its defaults"
             + (f"; the simple baseline on the first {args.simple_seeds} of them." if args.simple_seeds else ".") , "",
             "| controller | scenario | runs | unsafe runs [95 % CP] | 95 % upper | path collisions "
             "| min clearance m: min / 1 % / 5 % / median | aligned err [95 %] | official err [95 %] "
             "| mean stage cost [95 %] | wall ms median / p99 | CPU ms median / p99 |",
             "|" + " --- |" * 12]
    lines += [main_row(c, s, d) for (c, s), d in main.items()]
    if "cec" in args.controllers and "gpi" in args.controllers:
        lines += ["", "## Paired differences CEC − GPI (same seeds; mean [95 %], Wilcoxon p)", "",
                  "| scenario | aligned err | official err | mean stage cost | min clearance |", "|" + " --- |" * 5]
        for s in args.scenarios:
            a, b = main[("cec", s)], main[("gpi", s)]
            cells = []
            for key in ("aligned.error_trans", "official.error_trans", "mean_stage_cost", "min_clearance"):
                p = paired(column(a, key), column(b, key))
                cells.append(f"{p.difference.estimate:+.3f} [{p.difference.low:+.3f}, {p.difference.high:+.3f}], "
                             f"p = {p.p_value:.2g}")
            lines.append(f"| {s} | " + " | ".join(cells) + " |")
    if points:
        lines += ["", f"## CEC frontier (held-out seeds {args.seed_start}–{args.seed_start + args.frontier_seeds - 1})",
                  "", "fixed: the 0.12 m margin before issue #9; tube2: risk tube capped at two steps, midpoint "
                  "rows, gap cap, 3 cm nose; noguard: tube2 with the reaction nose; default: noguard with the "
                  "first step's guard. Predicted: Σ_t p_t per run.", "",
                  "| design | risk ε | scenario | unsafe [95 % upper] | aligned | official | predicted / run "
                  "| observed sample hits / run | CPU p99 ms |", "|" + " --- |" * 9]
        for p in points:
            lines.append(f"| {p['design']} | {p['risk']} | {p['scenario']} | {p['unsafe']}/{p['n']} "
                         f"[≤ {_pct(rate_upper(p['unsafe'], p['n']))}] | {p['aligned']:.2f} | {p['official']:.2f} "
                         f"| {p['pred_per_run']:.2e} | {p['obs_per_run']:.2e} | {p['cpu_p99_ms']:.2f} |")
        lines += ["", "![frontier](../../docs/figures/safety_frontier.png)", "",
                  "## Calibration: predicted risk of each step taken against observed sample collisions", "",
                  "| design (all scenarios) | p_t bin | steps | expected Σ p_t | observed |", "|" + " --- |" * 5]
        for key in dict.fromkeys((p["design"], p["risk"]) for p in points):
            ds = [p["data"] for p in points if (p["design"], p["risk"]) == key]
            pooled = {k: np.concatenate([d[k] for d in ds]) for k in ("risk", "hit")}
            lines += calibration_rows(f"{key[0]} {key[1]}", pooled)
    return "\n".join(lines) + "\n"


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--seeds", type=int, default=1000)
    ap.add_argument("--seed-start", type=int, default=1000)
    ap.add_argument("--controllers", nargs="+", default=["simple", "cec", "gpi"], choices=list(CONTROLLERS))
    ap.add_argument("--scenarios", nargs="+", default=list(SCENARIOS), choices=list(CHOICES))
    ap.add_argument("--simple-seeds", type=int, default=0, help="seeds for the simple baseline (0: --seeds)")
    ap.add_argument("--frontier-seeds", type=int, default=200, help="held-out seeds per frontier design (0: none)")
    ap.add_argument("--estimate", action="store_true", help="print the estimated time of new runs and exit")
    ap.add_argument("--out", default=str(ROOT / "benchmarks" / "results" / "safety.md"))
    args = ap.parse_args()
    if args.seed_start < 1000:
        print("note: seeds below 1000 are not held out (tuning used 0–99)", file=sys.stderr)
    print(f"estimated {estimate(args) / 60:.0f} min if nothing is cached", file=sys.stderr)
    if args.estimate:
        return
    from tqdm import tqdm

    total = sum(_seeds(args, c) for c in args.controllers) * len(args.scenarios)
    if "cec" in args.controllers and args.frontier_seeds:
        total += len(args.scenarios) * (len(FRONTIER) - 1 + len(RISKS)) * args.frontier_seeds
    t0 = time.perf_counter()
    with tqdm(total=total, desc="safety", unit="run", file=sys.stderr) as bar:
        main_cells, points = collect(args, bar)
    text = report(args, main_cells, points, time.perf_counter() - t0)
    if points:
        frontier_figure(points, ROOT / "docs" / "figures" / "safety_frontier.png")
    atomic_write(args.out, text)
    write_json(os.path.splitext(args.out)[0] + ".json",
               {"seed_start": args.seed_start, "seeds": args.seeds,
                "cells": [{"controller": c, "scenario": s, **aggregate(d)} for (c, s), d in main_cells.items()],
                "frontier": [{k: v for k, v in p.items() if k != "data"} for p in points]})
    print(text)


if __name__ == "__main__":
    main()
