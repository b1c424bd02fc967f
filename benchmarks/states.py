"""States of every controller on the shipped maps, to check that a restructuring leaves
runs unchanged.

    python benchmarks/states.py capture OUT.npz [--seeds 1000 1005]   # states of this checkout
    python benchmarks/states.py compare BEFORE.npz AFTER.npz          # max |Δ state| per map and controller

(``capture --maps M … --controllers C …`` takes a part; ``compare`` compares the runs of AFTER.)

``capture`` runs simple, CEC, GPI and the hybrid with each scenario file's
``[controller.*]`` tables on the six shipped maps, over held-out noise seeds, and stores
every run's states (N+1, 3). ``compare`` prints the largest difference per map and
controller (m or rad) and the largest of all.
"""

from __future__ import annotations

import argparse
from pathlib import Path

import numpy as np

from trajtrack.experiments import load_config, run

ROOT = Path(__file__).resolve().parents[1]
MAPS = ("default", "circle", "cluttered", "course2026", "figure8_discs", "waypoints")
CONTROLLERS = ("simple", "cec", "gpi", "hybrid")


def capture(out: str, seeds: range, maps: list[str], controllers: list[str]) -> None:
    states = {}
    for name in maps:
        scenario, defaults = load_config(ROOT / "examples" / "scenarios" / f"{name}.toml")
        for controller in controllers:
            options = {**defaults.get(controller, {}), **({"progress": False} if controller in ("gpi", "hybrid") else {})}
            for seed in seeds:
                states[f"{name}/{controller}/{seed}"] = run(scenario, controller, seed=seed, options=options).states
            print(f"{name} {controller}", flush=True)
    np.savez(out, **states)


def compare(before: str, after: str) -> None:
    a, b = np.load(before), np.load(after)
    if not set(b) <= set(a):
        raise SystemExit(f"runs missing from {before}: {sorted(set(b) - set(a))[:4]} ...")
    worst: dict[str, float] = {}
    for key in b:
        cell = key.rsplit("/", 1)[0]
        worst[cell] = max(worst.get(cell, 0.0), float(np.abs(a[key] - b[key]).max()))
    for cell, d in sorted(worst.items()):
        print(f"{cell:28s} {d:.3e}")
    print(f"largest {max(worst.values()):.3e} ({len(b.files)} of the {len(a.files)} runs of {before})")


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    sub = ap.add_subparsers(dest="command", required=True)
    c = sub.add_parser("capture")
    c.add_argument("out")
    c.add_argument("--seeds", nargs=2, type=int, default=[1000, 1005], metavar=("FIRST", "END"))
    c.add_argument("--maps", nargs="+", choices=MAPS, default=list(MAPS))
    c.add_argument("--controllers", nargs="+", choices=CONTROLLERS, default=list(CONTROLLERS))
    d = sub.add_parser("compare")
    d.add_argument("before")
    d.add_argument("after")
    args = ap.parse_args()
    if args.command == "capture":
        capture(args.out, range(*args.seeds), args.maps, args.controllers)
    else:
        compare(args.before, args.after)


if __name__ == "__main__":
    main()
