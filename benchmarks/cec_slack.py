"""CEC's unsafe runs in a bench folder, replayed: for the steps before each run's first
sample collision, the status, the control, the plan's stage-0 slacks (one for each point
the rows read: centre, nose, midpoint) and the stage-0 rows they cover (below zero without).

    .venv/bin/python benchmarks/cec_slack.py runs/tune-cec-0 [--steps 6] [--out results/cec_slack.md]

The folder is one that `trajtrack bench --controllers cec` wrote (its cells under runs/);
its family maps are drawn again from their seeds (random_scenario), and each unsafe run is
replayed with CEC's library defaults on this machine, step by step from the run's states.
"""

from __future__ import annotations

import argparse
import json
import warnings
from pathlib import Path

import numpy as np

from provenance import emit, provenance


def unsafe_runs(folder: Path) -> list[tuple[int, int]]:
    """(map seed, noise seed) of every unsafe CEC run of a bench folder's family maps."""
    out = []
    for cell in sorted((folder / "runs").glob("family-*-cec-*.json")):
        data = json.loads(cell.read_text())
        for run in data["runs"]:
            if run["collisions"] or run["path_collisions"] or run.get("out_of_bounds", 0):
                out.append((int(data["map"].split("-")[-1]), int(run["seed"])))
    return out


def replay(map_seed: int, seed: int, steps: int) -> list[str]:
    """Table rows for the ``steps`` steps before the run's first sample collision (or one
    row saying it had none)."""
    from trajtrack import simulate
    from trajtrack.controllers import make_controller
    from trajtrack.controllers.cec_nlp import path_constraints, row_points
    from trajtrack.scenarios import random_scenario

    sc = random_scenario(map_seed)
    ctrl = make_controller("cec", sc)
    run = simulate(sc, ctrl, seed=seed)
    clear = np.array([o.distance(run.states[:, :2], sc.robot_radius) for o in sc.obstacles]).min(axis=0)
    hit = np.flatnonzero(clear < 0)
    if not len(hit):
        return [f"| {map_seed} | {seed} | – | no sample collision (path {run.metrics.path_collisions}, "
                f"workspace {run.metrics.out_of_bounds}) | | | | |"]
    k = int(hit[0])
    nose, midpoint = bool(ctrl.design.nose_length), ctrl.settings.midpoint
    points = row_points(nose, midpoint)
    constraints = path_constraints(sc, nose, midpoint)
    names = [f"{type(r.shape).__name__.lower()} {r.row} {r.point}" for r in constraints]
    kind = np.array([points.index(r.point) for r in constraints])
    rows = []
    ctrl.reset()
    for t in range(k):
        u = ctrl(t, run.states[t].copy())
        if t < k - steps or ctrl._guess is None:
            continue
        _, p = ctrl._step_parameters(t, run.states[t])
        slack = ctrl.layout.slacks(ctrl._guess)[0]
        raw = ctrl._first_rows(ctrl._guess, p[:ctrl._n_p]).full().ravel()[3:] - slack[kind]
        covered = ", ".join(f"{names[i]} {raw[i]:+.3f}" for i in np.argsort(raw)[:3] if raw[i] < 0) or "–"
        slacks = ", ".join(f"{point} {s:.3f}" for point, s in zip(points, slack))
        rows.append(f"| {map_seed} | {seed} | {t} | {ctrl.status} | {u[0]:.2f}, {u[1]:+.2f} | {clear[t]:.3f} "
                    f"| {slacks} | {covered} |")
    return rows + [f"| {map_seed} | {seed} | {k} | **sample collision** | | {clear[k]:.3f} | | |"]


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("folder", type=Path)
    ap.add_argument("--steps", type=int, default=6)
    ap.add_argument("--out", type=Path)
    args = ap.parse_args()
    warnings.simplefilter("ignore")
    cases = unsafe_runs(args.folder)
    lines = ["# CEC's unsafe runs, replayed: the stage-0 slack before each collision", "", *provenance(),
             f"folder: `{args.folder}` ({len(cases)} unsafe CEC runs); clearance: of the robot's centre "
             "from the nearest obstacle grown by its radius, at the step's state (m); slack: the plan's "
             "stage-0 slacks, each added to the stage-0 rows at its point; covered: the stage-0 rows "
             "below zero without their slack (the three lowest)", "",
             "| map | seed | step | status | v, ω | clearance m | slacks | rows covered (row − slack) |",
             "| --- | --- | --- | --- | --- | --- | --- | --- |"]
    for map_seed, seed in cases:
        lines += replay(map_seed, seed, args.steps)
    emit(lines, args.out)


if __name__ == "__main__":
    main()
