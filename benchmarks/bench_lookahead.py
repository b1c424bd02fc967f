"""Benchmark GPI's online lookahead (one controller call, state to control): the fused
Numba kernel of trajtrack.controllers.gpi.lookahead against the NumPy implementation it
replaced (copied below as the baseline), both in this process on the states of one run.

    python benchmarks/bench_lookahead.py [--maps default cluttered course2026] [--seed 1000]
                                         [--repeats 7] [--out benchmarks/results/lookahead.md]

Each map: GPI with the scenario file's options, the states of ``simulate`` on ``--seed``;
then ``--repeats`` passes, each calling old over all those states and then new (the
order alternating pass by pass), wall clock and this process's CPU time per call. Per
pass and implementation the median and p99 over the steps; the table gives the median
over the passes, and checks that both return the same control at every state.
"""

from __future__ import annotations

import argparse
import time
from pathlib import Path

import numpy as np

from provenance import provenance
from trajtrack import simulate
from trajtrack.controllers import make_controller
from trajtrack.dynamics import to_error
from trajtrack.experiments import load_config
from trajtrack.fileio import atomic_write

ROOT = Path(__file__).resolve().parents[1]


def numpy_lookahead(ctrl, t: int, state: np.ndarray) -> np.ndarray:
    """The lookahead by the NumPy path the fused kernel replaced (GPI keeps it as its
    fallback, ``_exact_choice``): the baseline."""
    sc = ctrl.scenario
    k, l = divmod(ctrl._exact_choice(t, to_error(np.asarray(state, dtype=float), sc.ref(t))), len(ctrl._om))
    return np.array([ctrl._v[k], ctrl._om[l]])


def timed(f, *args) -> tuple[float, float, np.ndarray]:
    """(wall s, CPU s, result) of one call."""
    w0, c0 = time.perf_counter(), time.process_time()
    out = f(*args)
    c1, w1 = time.process_time(), time.perf_counter()
    return w1 - w0, c1 - c0, out


def bench_map(name: str, seed: int, repeats: int) -> dict:
    """Per-pass median and p99 (ms) of old and new, wall and CPU, on map ``name``."""
    sc, defaults = load_config(ROOT / "examples" / "scenarios" / f"{name}.toml")
    ctrl = make_controller("gpi", sc, **{**defaults.get("gpi", {}), "progress": False})
    states = simulate(sc, ctrl, seed=seed).states[:-1]
    ctrl.exact_steps = 0
    stats = {(who, clock): [] for who in ("old", "new") for clock in ("wall", "cpu")}
    picked = {}
    for rep in range(repeats):
        blocks = [("old", lambda t, x: numpy_lookahead(ctrl, t, x)), ("new", ctrl)]
        for who, f in (blocks if rep % 2 == 0 else blocks[::-1]):
            wall, cpu, picked[who] = zip(*(timed(f, t, x) for t, x in enumerate(states)))
            stats[who, "wall"].append((np.median(wall) * 1e3, np.percentile(wall, 99) * 1e3))
            stats[who, "cpu"].append((np.median(cpu) * 1e3, np.percentile(cpu, 99) * 1e3))
    same = all(np.array_equal(a, b) for a, b in zip(picked["old"], picked["new"]))
    summary = {key: tuple(np.median(np.array(v), axis=0)) for key, v in stats.items()}
    return {"map": name, "model": sc.model, "controls": ctrl.control_costs.size, "steps": len(states),
            "same": same, "exact_steps": ctrl.exact_steps, "calls": repeats * len(states), **summary}


def table(rows: list[dict]) -> list[str]:
    lines = ["| map | model | controls | steps × passes | old wall ms median / p99 | new wall ms median / p99 "
             "| old CPU ms median / p99 | new CPU ms median / p99 | median ratio wall / CPU | same controls "
             "| NumPy-path calls |", "|" + " --- |" * 11]
    for r in rows:
        def ratio(clock: str) -> str:
            return f"{r['old', clock][0] / r['new', clock][0]:.1f}×"

        f = {k: f"{r[k][0]:.3f} / {r[k][1]:.3f}" for k in r if isinstance(k, tuple)}
        lines.append(f"| {r['map']} | {r['model']} | {r['controls']} | {r['steps']} × {r['calls'] // r['steps']} "
                     f"| {f['old', 'wall']} | {f['new', 'wall']} | {f['old', 'cpu']} | {f['new', 'cpu']} "
                     f"| {ratio('wall')} / {ratio('cpu')} "
                     f"| {'yes' if r['same'] else 'NO'} | {r['exact_steps']} of {r['calls']} |")
    return lines


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--maps", nargs="+", default=["default", "cluttered", "course2026"])
    ap.add_argument("--seed", type=int, default=1000)
    ap.add_argument("--repeats", type=int, default=7)
    ap.add_argument("--out", type=Path)
    args = ap.parse_args()
    rows = [bench_map(name, args.seed, args.repeats) for name in args.maps]
    note = (f"GPI with each scenario file's options (default grid; course2026: its 61 × 61 uniform grid, "
            f"the exact model), the states of one run on seed {args.seed}. One call = state to control (error "
            "state, successor means, interpolation weights, Q over the lookahead controls, step risk filter, "
            "argmin). old: the NumPy implementation this replaced (numpy_lookahead in the script); new: "
            "GPI.__call__ (the fused Numba kernel). Each pass times old over all the states, then new (the order "
            "alternating pass by pass), in the same process; per pass the median and p99 over the steps, here "
            "the median over the passes. Same controls: old and new return the same control at every call. "
            "NumPy-path calls: those the kernel left undecided (no control within ε, or a choice within its "
            "margins), decided by the NumPy path.")
    text = "\n".join(["# GPI online lookahead", "", *provenance(), "", note, "", *table(rows), ""])
    print(text)
    if args.out:
        atomic_write(args.out, text)


if __name__ == "__main__":
    main()
