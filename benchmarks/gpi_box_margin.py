"""GPI's automatic margin past boxes against the margin that took a box's corners as points,
on the family's maps with a box, in the same process.

    python benchmarks/gpi_box_margin.py [--maps 200] [--map-seed 7000] [--seeds 10] [--seed-start 1000]
                                        [--out results/gpi_box_margin.md]

Per map with a box among ``--maps`` from ``--map-seed``: GPI with its library defaults
(margin "auto": :func:`~trajtrack.controllers.gpi.model.auto_margin`, each obstacle's
``step_dip``) and with ``margin`` set to the point bound √(r² + (v_max·Δ)²/4) − r of the least
corner radius r (a box's: the robot's radius) plus 1.5 σ, the margin before ``step_dip``;
both on the same noise seeds. Unsafe runs (Clopper–Pearson) and the per-step error
(aligned.error_trans / steps), pooled and paired per map (bootstrap over maps).
Two processes, one map each at a time.
"""

from __future__ import annotations

import argparse
import os
from multiprocessing import Pool

os.environ.setdefault("NUMBA_NUM_THREADS", "1")   # two processes on two cores: one Numba thread each

import numpy as np  # noqa: E402
from tqdm import tqdm  # noqa: E402

from provenance import emit, provenance  # noqa: E402
from trajtrack.statistics import rate_ci  # noqa: E402


def point_margin(sc) -> float:
    """The margin before Box.step_dip: every obstacle's bound as a disc of its corner radius
    (Shape.step_dip's; a box's corners as points grown by the robot's radius), plus 1.5 σ."""
    from trajtrack.shapes import Shape

    dip = max(Shape.step_dip(o, sc.v_max * sc.dt, sc.robot_radius) for o in sc.obstacles)
    return dip + 1.5 * float(max(sc.sigma[0], sc.sigma[1]))


def _map(job: tuple[int, int, int]) -> dict | None:
    """Both margins' runs on map ``seed`` (None: no box there)."""
    from trajtrack import simulate
    from trajtrack.controllers import GPI
    from trajtrack.controllers.gpi.model import auto_margin
    from trajtrack.scenarios import random_scenario
    from trajtrack.shapes import Disc

    seed, start, n = job
    sc = random_scenario(seed)
    if all(isinstance(o, Disc) for o in sc.obstacles):
        return None
    row = {"map": seed, "margin": {"point": point_margin(sc), "step_dip": auto_margin(sc)}}
    for name, options in (("point", {"margin": point_margin(sc)}), ("step_dip", {})):
        ctrl = GPI(sc, progress=False, cache=False, **options)
        runs = [simulate(sc, ctrl, seed=s).metrics for s in range(start, start + n)]
        row[name] = {"unsafe": sum(bool(m.unsafe) for m in runs),
                     "per_step": float(np.mean([m.aligned.error_trans / m.steps for m in runs]))}
    return row


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--maps", type=int, default=200)
    ap.add_argument("--map-seed", type=int, default=7000)
    ap.add_argument("--seeds", type=int, default=10)
    ap.add_argument("--seed-start", type=int, default=1000)
    ap.add_argument("--out", help="results file (relative to benchmarks/)")
    args = ap.parse_args()
    jobs = [(m, args.seed_start, args.seeds) for m in range(args.map_seed, args.map_seed + args.maps)]
    with Pool(2) as pool:
        rows = [r for r in tqdm(pool.imap(_map, jobs), total=len(jobs), desc="maps") if r is not None]
    runs = len(rows) * args.seeds
    per = {k: np.array([r[k]["per_step"] for r in rows]) for k in ("point", "step_dip")}
    diff = per["step_dip"] - per["point"]
    rng = np.random.default_rng(0)
    boot = [rng.choice(diff, len(diff)).mean() for _ in range(10_000)]
    lo, hi = np.quantile(boot, [0.025, 0.975])
    lines = ["# GPI's margin past boxes: step_dip against a box's corners as points", "", *provenance(), "",
             f"Family maps {args.map_seed}–{args.map_seed + args.maps - 1} with a box ({len(rows)} of {args.maps}), "
             f"noise seeds {args.seed_start}–{args.seed_start + args.seeds - 1}: GPI with its library defaults "
             "(step_dip) and with the margin that took every corner as a point (point), the same seeds, in the "
             "same process. Per-step error: aligned.error_trans / steps (m), the mean over a map's runs; "
             "pooled, the mean over maps.", "",
             "| margin | margin m (median over maps) | unsafe runs [95 % CP] | per-step error m |",
             "| --- | --- | --- | --- |"]
    for k in ("point", "step_dip"):
        unsafe = sum(r[k]["unsafe"] for r in rows)
        ci = rate_ci(unsafe, runs)
        lines.append(f"| {k} | {np.median([r['margin'][k] for r in rows]):.3f} | {unsafe}/{runs} "
                     f"[{100 * ci.low:.3g} %, {100 * ci.high:.3g} %] | {per[k].mean():.4f} |")
    lines += ["", f"Paired per map, step_dip − point: {diff.mean():+.4f} m [{lo:+.4f}, {hi:+.4f}] (bootstrap over "
              f"maps); {int((diff < 0).sum())} maps closer, {int((diff > 0).sum())} less close, "
              f"{int((diff == 0).sum())} the same."]
    worst = sorted(rows, key=lambda r: r["point"]["per_step"] - r["step_dip"]["per_step"])[:3]
    lines.append("Least close with step_dip: " + ", ".join(
        f"{r['map']} ({r['point']['per_step']:.3f} → {r['step_dip']['per_step']:.3f} m)" for r in worst) + ".")
    emit(lines, args.out)


if __name__ == "__main__":
    main()
