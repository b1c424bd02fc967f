"""Hybrid benchmark (issue #10): CEC with GPI's value as its tail against CEC and GPI.

    python benchmarks/bench_hybrid.py [--seeds 200] [--seed-start 1000] [--scenarios ...]
        [--out benchmarks/results/hybrid.md]

Per shipped scenario and variant (CEC at T = 10, GPI, the hybrid at its default T = 5
and at T = 3, ``hybrid_cecw``: the hybrid at T = 5 in CEC's default weights, its value
solved in them too, like for like with CEC; and the ablation ``no_value``: the hybrid's
NLP with CEC's terminal guess w_T = 5 in place of the value; defaults otherwise, over the
scenario file's ``[controller.NAME]`` options where it has them, as ``trajtrack compare
--config`` runs them: course2026.toml), on the same held-out seeds: unsafe runs with the
one-sided 95 % Clopper–Pearson bound, mean stage cost (scenario weights) and aligned
error_trans with 95 % bootstrap intervals, step time (wall clock and process CPU, median
and p99 over all steps), and the build time (cache off: GPI solve, spline fit, NLP; and
with the GPI policy cached). Then the paired differences on the same seeds (hybrid −
CEC, hybrid − GPI, hybrid T = 3 − CEC, hybrid_cecw − CEC, hybrid − no_value), mean with
95 % interval and Wilcoxon p, and issue #10's targets per scenario, each met or not with
the figures that decide it (target_row). Then the hybrid compiled against the same on
CasADi's virtual machine (bench_cec.compiled_rows). Runs are cached in chunks
(safety_runs.cell), so an interrupted benchmark resumes.
"""

from __future__ import annotations

import argparse
import time

import numpy as np

from bench_cec import COMPILED_HEADER, compiled_rows
from hybrid_study import cec_weights
from provenance import provenance
from safety_runs import ROOT, cell, column, file_options, load_scenario, mean_cell
from trajtrack.controllers import make_controller
from trajtrack.fileio import atomic_write
from trajtrack.statistics import paired, rate_upper

SCENARIOS = ("default", "circle", "waypoints", "cluttered", "figure8_discs", "course2026")
VARIANTS = {"cec": ("cec", {}), "gpi": ("gpi", {"progress": False}),
            "hybrid": ("hybrid", {"progress": False}), "hybrid_T3": ("hybrid", {"progress": False, "horizon": 3}),
            "hybrid_cecw": ("hybrid", {"progress": False}),   # and CEC's weights at T = 5: variant_options
            # the ablation: the hybrid's NLP (T = 5, scenario weights) with CEC's terminal guess, no value
            "no_value": ("hybrid", {"progress": False, "value_weight": 0.0, "terminal_weight": 5.0})}
PAIRS = (("hybrid", "cec"), ("hybrid", "gpi"), ("hybrid_T3", "cec"), ("hybrid_cecw", "cec"), ("hybrid", "no_value"))
SHORT = {"hybrid": "T = 5", "hybrid_T3": "T = 3", "hybrid_cecw": "T = 5 in CEC's weights"}   # target_row


def variant_options(name: str, scenario: str) -> tuple[str, dict]:
    """The controller and options of variant ``name`` on ``scenario``."""
    controller, options = VARIANTS[name]
    return controller, ({**options, **cec_weights(scenario, 5)} if name == "hybrid_cecw" else options)


def build_times(scenario: str) -> dict[str, float]:
    """Build seconds: GPI and hybrid with the cache off, then the hybrid with GPI's policy cached."""
    sc = load_scenario(scenario)
    out = {}
    for label, name, opts in (("gpi", "gpi", {"cache": False}), ("hybrid", "hybrid", {"cache": False}),
                              ("hybrid cached", "hybrid", {})):
        t0 = time.perf_counter()
        make_controller(name, sc, **file_options(scenario, name, progress=False, **opts))
        out[label] = time.perf_counter() - t0
    return out


def variant_row(scenario: str, name: str, data: dict) -> str:
    n, k = len(data["seeds"]), int(column(data, "unsafe").sum())
    return (f"| {scenario} | {name} | {n} | {k} (≤ {100 * rate_upper(k, n):.2g} %) "
            f"| {mean_cell(column(data, 'mean_stage_cost'), 4)} | {mean_cell(column(data, 'aligned.error_trans'), 2)} "
            f"| {np.median(data['ms']):.2f} / {np.percentile(data['ms'], 99):.2f} "
            f"| {np.median(data['cpu_ms']):.2f} / {np.percentile(data['cpu_ms'], 99):.2f} |")


def safety_row(scenario: str, start: int, n: int) -> str:
    """The hybrid's unsafe runs on n seeds from ``start`` (cached chunks shared with the main table)."""
    controller, options = VARIANTS["hybrid"]
    data = cell(controller, "hybrid", options, scenario, start, n)
    unsafe = column(data, "unsafe")
    k = int(unsafe.sum())
    seeds = ", ".join(str(int(s)) for s, u in zip(data["seeds"], unsafe) if u) or "–"
    row = (f"| {scenario} | {n} | {k} (≤ {100 * rate_upper(k, n):.2g} %) | {seeds} "
           f"| {int(column(data, 'path_collisions').sum())} | {mean_cell(column(data, 'mean_stage_cost'), 4)} |")
    print(row, flush=True)
    return row


def paired_on(runs: dict, a: str, b: str, metric: str):
    """The paired comparison a − b of ``metric`` on the same seeds (statistics.paired)."""
    return paired(column(runs[a], metric), column(runs[b], metric))


def paired_row(scenario: str, a: str, b: str, runs: dict) -> str:
    cells = []
    for metric, d in (("mean_stage_cost", 4), ("aligned.error_trans", 2)):
        p = paired_on(runs, a, b, metric)
        ci = p.difference
        cells.append(f"{ci.estimate:+.{d}f} [{ci.low:+.{d}f}, {ci.high:+.{d}f}] (p = {p.p_value:.2g})")
    return f"| {scenario} | {a} − {b} | " + " | ".join(cells) + " |"


def target_row(scenario: str, runs: dict) -> str:
    """Issue #10's targets on one scenario, each "met" or "not met" with what decides it:
    a lower mean stage cost than CEC and GPI (the upper ends of the paired 95 % intervals of
    hybrid − CEC and hybrid − GPI, both below 0); no more unsafe runs than GPI; at T = 5
    or 3 (or at T = 5 in CEC's weights) at least as good as CEC at T = 10 (mean paired
    differences of stage cost and aligned error ≤ 0) and a faster median step; the median
    step ≤ 1.5 ms and p99 ≤ 5 ms at T = 5 (wall clock, all steps)."""
    def diff(a: str, b: str, metric: str):
        return paired_on(runs, a, b, metric).difference

    def verdict(ok: bool) -> str:
        return "met" if ok else "not met"

    cost = [diff("hybrid", b, "mean_stage_cost").high for b in ("cec", "gpi")]
    unsafe = {name: int(column(runs[name], "unsafe").sum()) for name in ("hybrid", "gpi")}
    cec_ms = np.median(runs["cec"]["ms"])
    short, cells = False, []
    for name, label in SHORT.items():
        dc, da = diff(name, "cec", "mean_stage_cost").estimate, diff(name, "cec", "aligned.error_trans").estimate
        ms = np.median(runs[name]["ms"])
        short = short or (dc <= 0 and da <= 0 and ms < cec_ms)
        cells.append(f"{label} {dc:+.4f} / {da:+.2f} / {ms:.2f}")
    steps = runs["hybrid"]["ms"]
    median, p99 = np.median(steps), np.percentile(steps, 99)
    return (f"| {scenario} | {verdict(max(cost) < 0)}: {cost[0]:+.4f}, {cost[1]:+.4f} "
            f"| {verdict(unsafe['hybrid'] <= unsafe['gpi'])}: {unsafe['hybrid']} against {unsafe['gpi']} "
            f"| {verdict(short)}: {', '.join(cells)}, CEC {cec_ms:.2f} ms "
            f"| {verdict(median <= 1.5 and p99 <= 5.0)}: {median:.2f} / {p99:.2f} ms |")


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--seeds", type=int, default=200)
    ap.add_argument("--seed-start", type=int, default=1000)
    ap.add_argument("--scenarios", nargs="+", default=list(SCENARIOS))
    ap.add_argument("--safety-seeds", type=int, default=1000,
                    help="the hybrid alone on this many seeds from --seed-start, for its unsafe rate (0: skip)")
    ap.add_argument("--safety-scenarios", nargs="*", default=["default", "cluttered"])
    ap.add_argument("--compiled-seeds", type=int, default=10,
                    help="seeds from --seed-start of the compiled-against-VM table per scenario (0: none)")
    ap.add_argument("--out", default=str(ROOT / "benchmarks" / "results" / "hybrid.md"))
    a = ap.parse_args()
    rows, pairs, targets, builds, compiled = [], [], [], [], []
    for scenario in a.scenarios:
        runs = {}
        for name in VARIANTS:
            controller, options = variant_options(name, scenario)
            runs[name] = cell(controller, name, options, scenario, a.seed_start, a.seeds)
            rows.append(variant_row(scenario, name, runs[name]))
            print(rows[-1], flush=True)
        pairs += [paired_row(scenario, x, y, runs) for x, y in PAIRS]
        targets.append(target_row(scenario, runs))
        b = build_times(scenario)
        builds.append(f"| {scenario} | {b['gpi']:.2f} | {b['hybrid']:.2f} | {b['hybrid cached']:.2f} |")
        print(pairs[-len(PAIRS):], builds[-1], flush=True)
        if a.compiled_seeds:
            compiled.append(compiled_rows(scenario, range(a.seed_start, a.seed_start + a.compiled_seeds), "hybrid"))
            print(compiled[-1], flush=True)
    safety = [safety_row(scenario, a.seed_start, a.safety_seeds) for scenario in a.safety_scenarios] \
        if a.safety_seeds else []
    seeds = f"{a.seed_start}–{a.seed_start + a.seeds - 1}"
    text = "\n".join([
        "# Hybrid benchmark (CEC with GPI's value as its tail, issue #10)", "",
        *provenance(),
        f"held-out seeds {seeds}, the same for every variant; mean stage cost in the scenario's weights.", "",
        "| scenario | variant | runs | unsafe (95 % upper) | mean stage cost [95 %] | aligned error_trans [95 %] "
        "| step ms median / p99 | CPU ms median / p99 |",
        "| --- | --- | --- | --- | --- | --- | --- | --- |", *rows, "",
        "## Paired differences on the same seeds (negative: the first is better)", "",
        "| scenario | pair | mean stage cost [95 %] | aligned error_trans [95 %] |",
        "| --- | --- | --- | --- |", *pairs, "",
        "## Issue #10's targets on these seeds (target_row)", "",
        "Lower stage cost: the upper ends of the paired 95 % intervals of hybrid − CEC and hybrid − GPI (both "
        "below 0 to meet it). Unsafe runs: the hybrid's against GPI's. Short horizon: the mean paired "
        "differences hybrid − CEC of stage cost / aligned error, and the hybrid's median step ms, at T = 5, "
        "T = 3 and T = 5 in CEC's weights, against CEC's median step at T = 10 (met when one horizon has both differences ≤ 0 and the "
        "faster step). Step: the hybrid's median / p99 step ms at T = 5, against 1.5 / 5 ms. The build is "
        "in the last table.", "",
        "| scenario | lower stage cost than CEC and GPI | no more unsafe runs than GPI "
        "| T = 5 or 3 as good as CEC at T = 10, and faster | step ≤ 1.5 ms median, ≤ 5 ms p99 |",
        "| --- | --- | --- | --- | --- |", *targets, "",
        *([f"## The hybrid's unsafe runs on {a.safety_seeds:,} seeds from {a.seed_start} "
           "(CEC's and GPI's on the same seeds: benchmarks/results/safety.md and gpi_safety.md)", "",
           "| scenario | runs | unsafe (95 % upper) | unsafe seeds | path collisions | mean stage cost [95 %] |",
           "| --- | --- | --- | --- | --- | --- |", *safety, ""] if safety else []),
        *(["## The hybrid compiled against CasADi's virtual machine (VM)", "",
            f"Seeds {a.seed_start}–{a.seed_start + a.compiled_seeds - 1}, the two alternating seed by seed; "
            "compiled: the whole NLP, its value by the C kernel (the default where a C compiler is found, as in "
            "the tables above); VM: the value by CasADi's B-spline Functions. The same values to rounding; over a "
            "run's 1,000 closed-loop steps those roundings can change an iterate and part the runs (max abs Δ "
            "state). Columns as in cec.md; build s: VM / first "
            "compiled build with an empty cache for compiled code / compiled from that cache (GPI's policy cached "
            "in all three).", "", *COMPILED_HEADER, *compiled, ""] if compiled else []),
        "## Build time (s; one build each, this machine)", "",
        "| scenario | GPI, cache off | hybrid, cache off | hybrid, GPI cached |", "| --- | --- | --- | --- |", *builds, ""])
    atomic_write(a.out, text.encode())
    print(f"wrote {a.out}")


if __name__ == "__main__":
    main()
