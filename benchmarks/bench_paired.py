"""Two `trajtrack bench` folders of the same maps and noise seeds, paired run by run (the
same map, controller and seed): per controller the unsafe runs of each, the mean
difference of the per-step error (second − first) with its 95 % interval, the least
clearance of each, and the maps whose per-step error moved most.

    .venv/bin/python benchmarks/bench_paired.py runs/before runs/after [--worst 5] [--out results/X.md]
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path

import numpy as np

from provenance import emit, provenance
from trajtrack.leaderboard import per_step
from trajtrack.metrics import RunMetrics
from trajtrack.statistics import mean_ci


def cells(folder: Path) -> dict[tuple[str, str, int], RunMetrics]:
    """Every run of a bench folder's cells, by (map, controller, seed)."""
    out = {}
    for path in sorted((folder / "runs").glob("*.json")):
        data = json.loads(path.read_text())
        for run in data["runs"]:
            out[data["map"], data["controller"], int(run["seed"])] = RunMetrics.from_dict(run)
    return out


def compare(first: Path, second: Path, worst: int) -> list[str]:
    """The report's table and, per controller, its ``worst`` maps by the per-step error's move."""
    a, b = cells(first), cells(second)
    keys = sorted(set(a) & set(b))
    if not keys:
        raise SystemExit(f"{first} and {second} share no run (map, controller, seed)")
    lines = [f"first: `{first}`, second: `{second}`; {len(keys)} runs in both; per-step error = "
             "aligned.error_trans / steps (m); least clearance: of the robot's centre from the nearest "
             "obstacle grown by its radius, over the runs (m)", "",
             "| controller | runs | unsafe: first · second | per-step error: first · second | "
             "second − first [95 %] | least clearance: first · second |",
             "| --- | --- | --- | --- | --- | --- |"]
    moved = []
    for c in sorted({k[1] for k in keys}):
        ks = [k for k in keys if k[1] == c]
        ea, eb = np.array([per_step(a[k]) for k in ks]), np.array([per_step(b[k]) for k in ks])
        d = mean_ci(eb - ea)
        lines.append(f"| {c} | {len(ks)} | {sum(a[k].unsafe for k in ks)} · {sum(b[k].unsafe for k in ks)} | "
                     f"{ea.mean():.4f} · {eb.mean():.4f} | {d.estimate:+.4f} [{d.low:+.4f}, {d.high:+.4f}] | "
                     f"{min(a[k].min_clearance for k in ks):.3f} · {min(b[k].min_clearance for k in ks):.3f} |")
        by_map: dict[str, list[float]] = {}
        for k, x in zip(ks, eb - ea):
            by_map.setdefault(k[0], []).append(float(x))
        top = sorted(by_map.items(), key=lambda item: -abs(np.mean(item[1])))[:worst]
        moved += [f"| {c} | {m} | {np.mean(x):+.4f} | {sum(b[k].unsafe for k in ks if k[0] == m)} |" for m, x in top]
    return lines + ["", f"The {worst} maps whose mean per-step error moved most, per controller:", "",
                    "| controller | map | second − first m | unsafe (second) |", "| --- | --- | --- | --- |", *moved]


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("first", type=Path)
    ap.add_argument("second", type=Path)
    ap.add_argument("--worst", type=int, default=5)
    ap.add_argument("--out", type=Path)
    args = ap.parse_args()
    emit(["# Two bench folders, paired by map, controller and seed", "", *provenance(), "",
          *compare(args.first, args.second, args.worst)], args.out)


if __name__ == "__main__":
    main()
