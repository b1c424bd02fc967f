"""What a controller did before its first unsafe step: runs of family maps replayed, and
for each the 20 steps before its first step whose segment meets an obstacle or the
workspace's border: how many it stood (v < 0.01 m/s), how often ω changed sign, and the
least and largest clearance while it stood, against its first stage's least margin.

    python benchmarks/standing.py --controller cec 6132/1001 6166/1005 [--out FILE]

Each run is MAP/SEED: family map MAP (trajtrack.scenarios.random_scenario) with noise seed
SEED and the controller's library defaults. Machine: whatever runs it (the runs do not
depend on it).
"""

from __future__ import annotations

import argparse
import warnings

import numpy as np

from provenance import emit, provenance
from trajtrack import simulate
from trajtrack.controllers import make_controller
from trajtrack.problem import segment_clearance
from trajtrack.scenarios import random_scenario

BEFORE = 20         # steps looked at before the first unsafe one
STANDING = 0.01     # m/s: a step slower than this stands


def first_margin(ctrl) -> float:
    """The least first-stage margin of the obstacles (m) of a CEC or a hybrid's CEC."""
    design = getattr(ctrl, "design", None)
    n = len(ctrl.scenario.obstacles)
    return float(np.min(design.margins[:n, 0])) if design is not None and n else float("nan")


def row(controller: str, item: str) -> str:
    """One table row for run ``item`` (MAP/SEED)."""
    k, s = (int(x) for x in item.split("/"))
    sc = random_scenario(k)
    ctrl = make_controller(controller, sc)
    r = simulate(sc, ctrl, seed=s)
    p = r.states[:, :2]
    clear = segment_clearance(sc, p[:-1], p[1:])
    bad = np.flatnonzero(clear < 0)
    if not len(bad):
        return f"| {k}/{s} | safe (least clearance {clear.min():.3f} m) | | | | |"
    k0 = int(bad[0])
    a = max(0, k0 - BEFORE)
    v, om, c = r.controls[a:k0, 0], r.controls[a:k0, 1], clear[a:k0]
    stand = v < STANDING
    flips = int(np.sum(np.sign(om[1:]) * np.sign(om[:-1]) < 0))
    span = f"{c[stand].min():.3f}–{c[stand].max():.3f}" if stand.any() else "–"
    return (f"| {k}/{s} | {k0} | {int(stand.sum())} of {len(v)} | {flips} | {span} | "
            f"{first_margin(ctrl):.3f} |")


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--controller", default="cec")
    ap.add_argument("runs", nargs="+", help="MAP/SEED")
    ap.add_argument("--out", help="results file (relative to benchmarks/)")
    args = ap.parse_args()
    warnings.simplefilter("ignore")
    lines = [f"# Before the first unsafe step: {args.controller}", "", *provenance(), "",
             f"| run | first unsafe step | steps standing (v < {STANDING} m/s) of the {BEFORE} before | "
             "ω sign changes | clearance standing (m) | first-stage margin (m) |",
             "| --- | --- | --- | --- | --- | --- |"]
    lines += [row(args.controller, item) for item in args.runs]
    emit(lines, args.out)


if __name__ == "__main__":
    main()
