"""The route's NLPs with the nose's speed gate as in CEC's plan, max(0, a) (the baseline),
and with the route's smooth gate (trajtrack.controllers.route.smooth_gate, the library):
per family map whose reference crosses a gap CEC's first-stage margin closes (the maps its
design routes; those it routes after a lost rehearsal are not planned here), each ipopt
solve's status and iterations and the CPU time of the whole route (cycle and first
period), both in this process.

    python benchmarks/route_gate.py --map-seed 8344 --maps 100 [--out results/FILE.md]

Prints a table per map and a summary: the cycles and first periods that converge, the
route's CPU time (median and largest over the maps) and its ratio to the baseline's.
Machine: whatever runs it (the statuses do not depend on it; the times do).
"""

from __future__ import annotations

import argparse
import sys
import time
import warnings
from contextlib import contextmanager
from pathlib import Path

import numpy as np

from provenance import emit, provenance
from trajtrack.controllers import CEC, cec_design, route
from trajtrack.controllers.cec_nlp import hinge
from trajtrack.controllers.cec_settings import CECSettings
from trajtrack.scenarios import random_scenario

GATES = {"max(0, a)": hinge, "smooth": route.smooth_gate}


@contextmanager
def gate_and_solves(gate, solves: list):
    """The route's stage with ``gate``; every route NLP built meanwhile appended to ``solves``."""
    kept, nlpsol = cec_design.smooth_gate, route.ca.nlpsol

    def recorded(*args, **kwargs):
        solves.append(nlpsol(*args, **kwargs))
        return solves[-1]

    cec_design.smooth_gate, route.ca.nlpsol = gate, recorded
    try:
        yield
    finally:
        cec_design.smooth_gate, route.ca.nlpsol = kept, nlpsol


def design(seed: int) -> tuple | None:
    """Family map ``seed``, CEC's default settings there and their design; None where the
    design does not route the map."""
    sc = random_scenario(seed)
    s = CECSettings.make(None, sc)
    d = cec_design.resolve(sc, s)
    return (sc, s, d) if d.routed else None


def plan(sc, s, d, gate) -> tuple[str, str, float]:
    """The route of scenario ``sc`` under settings ``s`` and design ``d`` with ``gate``: its
    NLPs' outcomes ("ok" or the iterations where ipopt stopped), whether the first period
    converged, and the CPU seconds."""
    solves: list = []
    with gate_and_solves(gate, solves), warnings.catch_warnings():
        warnings.simplefilter("ignore")
        t0 = time.process_time()
        planned = cec_design.plan_design_route(sc, s, d, CEC.weights_of(sc, s))
        seconds = time.process_time() - t0
    outcomes = " ".join("ok" if x.stats()["success"] else f"stop@{x.stats()['iter_count']}" for x in solves)
    first = "yes" if planned is not None and planned[1] is not planned[0] else "no"
    return outcomes, first, seconds


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--map-seed", type=int, required=True)
    parser.add_argument("--maps", type=int, required=True)
    parser.add_argument("--out", type=Path, help="also write the report here (relative to benchmarks/)")
    args = parser.parse_args(argv)
    names = list(GATES)
    lines = [f"# The route's NLPs: the nose's gate max(0, a) against the smooth gate, maps "
             f"{args.map_seed}–{args.map_seed + args.maps - 1}", "", *provenance(), "",
             "Per map whose reference crosses a closed gap (CEC's design routes it), each gate: "
             "the route's NLPs in order (cycle, a second start where the first finds none, first "
             "period; ok: converged, stop@n: ipopt stopped at iteration n), whether the first "
             "period from x_0 converged, the route's CPU seconds.", "",
             "| map | " + " | ".join(f"{g}: NLPs | {g}: first | {g}: s" for g in names) + " |",
             "| --- |" + " --- | --- | --- |" * len(names)]
    times: dict[str, list[float]] = {g: [] for g in names}
    firsts = {g: 0 for g in names}
    cycles = {g: 0 for g in names}
    for seed in range(args.map_seed, args.map_seed + args.maps):
        routed = design(seed)
        if routed is None:
            continue
        got = {g: plan(*routed, GATES[g]) for g in names}
        cells = []
        for g in names:
            outcomes, first, seconds = got[g]
            times[g].append(seconds)
            firsts[g] += first == "yes"
            cycles[g] += outcomes.split()[0] == "ok"
            cells += [outcomes, first, f"{seconds:.1f}"]
        lines.append(f"| family-{seed} | " + " | ".join(cells) + " |")
        print(lines[-1], flush=True)
    n = len(times[names[0]])
    base = np.array(times[names[0]])
    lines += ["", f"{n} of the {args.maps} maps cross a closed gap.", "",
              "| gate | cycle NLPs converged | first periods converged | route CPU s: median | largest | total "
              "| ratio to max(0, a) |",
              "| --- | --- | --- | --- | --- | --- | --- |"]
    for g in names:
        t = np.array(times[g])
        lines.append(f"| {g} | {cycles[g]}/{n} | {firsts[g]}/{n} | {np.median(t):.1f} | {t.max():.1f} | "
                     f"{t.sum():.0f} | {t.sum() / base.sum():.2f} |")
    emit(lines, args.out)
    return 0


if __name__ == "__main__":
    sys.exit(main())
