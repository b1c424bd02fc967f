"""One option of the hybrid on the tuning seeds (issue #10), beside CEC on the same seeds:

- ``risk_weight`` λ: does CEC's smooth risk cost λ·Φ(−clearance/σ_k) keep the hybrid's
  distance where its one unsafe run in 1,000 on default and cluttered stood in the margin?
- ``horizon`` T: what a longer or shorter plan before the value tail buys in clearance,
  cost, tracking and step time;
- ``slack_weight`` ρ: the price of a metre of margin against the value tail, whose slope
  near the discs (up to about 2·10⁵ a metre on the default grid) exceeds the default 10⁴;
- ``value_weight`` w_V: a heavier value tail, whose cliffs are GPI's expected cost of the
  collisions under the noise;
- ``Q_scale``: the scenario's Q × s for the hybrid and its value (CEC's default weights
  have Q × 8): how much tracking a heavier position weight buys, at what stage cost;
- ``cec_weights_T``: the hybrid in CEC's default weights (default_weights: Q × 8, q × ¼,
  R × ⅒; the value solved in them too) at horizon T: like for like with CEC at T = 10,
  what the value tail gives a shorter plan.

    python benchmarks/hybrid_study.py [--option risk_weight] [--values 0 10 100 1000]
        [--seeds 100] [--scenarios ...] [--out benchmarks/results/hybrid_risk.md]
    python benchmarks/hybrid_study.py --option horizon --values 3 4 5 6 7 \
        --out benchmarks/results/hybrid_horizon.md
    python benchmarks/hybrid_study.py --option cec_weights_T --values 3 5 7 \
        --out benchmarks/results/hybrid_cec_weights.md

Per scenario and value, on seeds 0..N−1 (tuning seeds: a default would be chosen here
and checked on held-out ones), the hybrid's defaults but that option: unsafe runs and
their seeds, mean stage cost (scenario weights) and aligned error_trans with 95 %
bootstrap intervals, the least clearance over each run (m): its minimum, 1 % and 5 %
quantiles and median over the runs, and the step's process CPU time (median / p99 over
all steps). Runs are cached in chunks (safety_runs.cell).
"""

from __future__ import annotations

import argparse
import dataclasses

import numpy as np

from provenance import provenance
from safety_runs import ROOT, SCENARIOS, cell, column, load_scenario, mean_cell
from trajtrack.controllers.cec_settings import default_weights
from trajtrack.fileio import atomic_write


def _q_scale(scenario: str, value: float) -> dict:
    """The scenario's weights with Q × value (q, R and γ kept): the value is solved in them too."""
    w = load_scenario(scenario).weights
    return {"weights": dataclasses.replace(w, Q=tuple(value * q for q in w.Q))}


def cec_weights(scenario: str, value: float) -> dict:
    """CEC's default weights of the scenario (the value is solved in them too) at horizon T = value."""
    return {"weights": default_weights(load_scenario(scenario).weights), "horizon": int(value)}


# option: (symbol, cell label, the hybrid's options for (scenario, value))
OPTIONS = {"risk_weight": ("λ", "risk", lambda scenario, v: {"risk_weight": v}),
           "horizon": ("T", "T", lambda scenario, v: {"horizon": int(v)}),
           "slack_weight": ("ρ", "rho", lambda scenario, v: {"slack_weight": v}),
           "value_weight": ("w_V", "vw", lambda scenario, v: {"value_weight": v}),
           "Q_scale": ("Q ×", "Q", _q_scale),
           "cec_weights_T": ("T", "cecwT", cec_weights)}


def row(scenario: str, value: float | str, data: dict) -> str:
    unsafe = column(data, "unsafe")
    seeds = ", ".join(str(int(s)) for s, u in zip(data["seeds"], unsafe) if u) or "–"
    q = np.quantile(column(data, "min_clearance"), [0.0, 0.01, 0.05, 0.5])
    label = value if isinstance(value, str) else f"{value:g}"
    return (f"| {scenario} | {label} | {int(unsafe.sum())}/{len(unsafe)} | {seeds} "
            f"| {mean_cell(column(data, 'mean_stage_cost'), 4)} | {mean_cell(column(data, 'aligned.error_trans'), 2)} "
            f"| {' / '.join(f'{v:.3f}' for v in q)} "
            f"| {np.median(data['cpu_ms']):.2f} / {np.percentile(data['cpu_ms'], 99):.2f} |")


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--option", default="risk_weight", choices=list(OPTIONS))
    ap.add_argument("--values", type=float, nargs="+", default=[0.0, 10.0, 100.0, 1000.0])
    ap.add_argument("--seeds", type=int, default=100, help="seeds 0..N-1 (at most 100: tuning seeds only)")
    ap.add_argument("--scenarios", nargs="+", default=list(SCENARIOS), choices=list(SCENARIOS))
    ap.add_argument("--out", default=str(ROOT / "benchmarks" / "results" / "hybrid_risk.md"))
    a = ap.parse_args()
    if not 0 < a.seeds <= 100:
        ap.error("--seeds: must be 1 to 100 (the tuning seeds 0-99)")
    symbol, label, options = OPTIONS[a.option]
    rows = []
    for scenario in a.scenarios:
        rows.append(row(scenario, "CEC, T = 10", cell("cec", "cec", {}, scenario, 0, a.seeds)))
        for value in a.values:
            data = cell("hybrid", f"{label}{value:g}", {"progress": False, **options(scenario, value)}, scenario, 0, a.seeds)
            rows.append(row(scenario, value, data))
            print(rows[-1], flush=True)
    text = "\n".join([
        f"# The hybrid's `{a.option}` on the example scenarios (issue #10, tuning seeds)", "",
        *provenance(),
        f"seeds 0–{a.seeds - 1} (tuning seeds); the hybrid's defaults but `{a.option}` {symbol}; least clearance per "
        "run in m, its min / 1 % / 5 % / median over the runs; step CPU ms, median / p99 over all steps; CEC "
        "with its defaults on the same seeds first.", "",
        f"| scenario | {symbol} | unsafe | unsafe seeds | mean stage cost [95 %] | aligned error_trans [95 %] "
        "| least clearance m: min / 1 % / 5 % / median | CPU ms median / p99 |",
        "| --- | --- | --- | --- | --- | --- | --- | --- |", *rows, ""])
    atomic_write(a.out, text.encode())
    print(f"wrote {a.out}")


if __name__ == "__main__":
    main()
