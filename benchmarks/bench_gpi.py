"""GPI benchmark: solve time and memory per grid and transition scheme, the naive
explicit-tensor baseline, and closed-loop tracking over seeds. Prints a Markdown table.

    .venv/bin/python benchmarks/bench_gpi.py [--seeds 20] [--out benchmarks/results/gpi.md]

Each configuration runs in its own child process so that its peak RSS is its own.
"""

from __future__ import annotations

import argparse
import json
import math
import os
import platform
import resource
import subprocess
import sys
import tempfile
import time

import numpy as np

CONFIGS = [("default", "gaussian"), ("default", "interp"), ("fine", "gaussian"), ("fine", "interp")]
NAIVE_GRID = dict(nx=9, ny=9, ntheta=8, nv=3, nomega=5, lookahead_nv=5, lookahead_nomega=9)


def child(grid: str, transitions: str, seeds: range) -> dict:
    """Solve one configuration (cache off), then run it closed loop with both lookups."""
    from trajtrack import Scenario, simulate
    from trajtrack.controllers import GPI
    from trajtrack import artefacts
    from trajtrack.controllers.gpi.cache import file_name
    from trajtrack.controllers.gpi.solve import _store, solve_policy, warm_up

    sc = Scenario.default()
    jit = warm_up("numba")
    sol = solve_policy(sc, grid=grid, transitions=transitions, cache=False, progress=False)
    peak = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss * 1024
    os.environ["TRAJTRACK_CACHE_DIR"] = tempfile.mkdtemp()
    _store(sol, artefacts.store(private=False), file_name(sol.key))     # the closed loops load it
    loops = {}
    for lookup in ("lookahead", "nearest"):
        ctrl = GPI(sc, grid=grid, transitions=transitions, lookup=lookup, progress=False)
        assert ctrl.solution.stats["cache"] == "hit"
        loops[lookup] = [simulate(sc, ctrl, seed=s).metrics.to_dict() for s in seeds]
    return {"stats": sol.stats.to_dict(), "jit_s": jit, "peak_rss": peak, "states": int(sol.V.size),
            "controls": len(sol.v) * len(sol.omega), "loops": loops}


def naive(tol: float = 1e-3, sweeps: int = 2) -> dict:
    """The original report's method on a small grid: the explicit (N, U, K) tensor and per-state loops
    of synchronous value iteration; ``sweeps`` are timed and the total projected."""
    from trajtrack import Scenario
    from trajtrack.controllers.gpi import Grid, build_model, solve_policy
    from trajtrack.controllers.gpi.solve import warm_up

    sc = Scenario.default()
    grid = Grid(**NAIVE_GRID)
    t0 = time.perf_counter()
    m = build_model(sc, grid, "gaussian")
    nt, na, nx, ny = m.shape
    N, U = nt * na * nx * ny, m.n_controls
    t, a, i, j, k, l = np.meshgrid(*map(np.arange, (nt, na, nx, ny, len(m.v), len(m.omega))), indexing="ij")
    idx, prob = [], []
    for ka in range(3):
        for kx in range(3):
            for ky in range(3):
                prob.append(m.th.w[t, a, l, ka] * m.x.w[t, a, k, i, kx] * m.y.w[t, a, k, j, ky])
                idx.append(((((t + 1) % nt * na + (m.th.lo[t, a, l] + ka) % na) * nx
                             + np.minimum(m.x.lo[t, a, k, i] + kx, nx - 1)) * ny
                            + np.minimum(m.y.lo[t, a, k, j] + ky, ny - 1)))
    P = np.stack(prob, -1).reshape(N, U, 27)
    I = np.stack(idx, -1).reshape(N, U, 27)
    c = (m.state_cost[None] + m.penalty[:, None])[..., None, None] + m.control_cost
    c = c.reshape(N, U)
    precompute = time.perf_counter() - t0
    V = np.zeros(N)
    t0 = time.perf_counter()
    for _ in range(sweeps):
        V_new = np.empty(N)
        for s in range(N):                                   # per-state loop, as the original report did
            V_new[s] = np.min(c[s] + m.gamma * np.sum(P[s] * V[I[s]], axis=-1))
        V = V_new
    per_sweep = (time.perf_counter() - t0) / sweeps
    warm_up("numba")
    fast = solve_policy(sc, grid=grid, transitions="gaussian", tol=tol, cache=False, progress=False)
    v_max = float(np.max(np.abs(fast.V)))
    needed = math.ceil(math.log(tol / v_max) / math.log(m.gamma))   # ‖V_k − V*‖ ≤ γ^k ‖V*‖ < tol
    return {"grid": grid, "states": N, "controls": U, "precompute_s": precompute, "per_sweep_s": per_sweep,
            "sweeps_needed": needed, "projected_s": precompute + needed * per_sweep,
            "tensor_bytes": P.nbytes + I.nbytes, "fast_s": fast.stats["time_s"]["solve"],
            "fast_sweeps": fast.stats["sweeps"]}


def cec_loop(seeds: range) -> list[dict]:
    from trajtrack import Scenario, simulate
    from trajtrack.controllers import CEC

    sc = Scenario.default()
    ctrl = CEC(sc)
    return [simulate(sc, ctrl, seed=s).metrics for s in seeds]


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--seeds", type=int, default=20, help="closed-loop seeds K..K+N-1")
    ap.add_argument("--seed-start", type=int, default=1000, help="first seed K (default 1000: held out from tuning)")
    ap.add_argument("--out", default=None, help="also write the report to this Markdown file")
    ap.add_argument("--child", nargs=2, metavar=("GRID", "TRANSITIONS"), help=argparse.SUPPRESS)
    args = ap.parse_args()
    from trajtrack.study import summarize_metrics

    if args.child:
        print(json.dumps(child(*args.child, range(args.seed_start, args.seed_start + args.seeds)), default=float))
        return
    lines = ["# GPI benchmark\n",
             f"machine: {platform.machine()}, {os.cpu_count()} cores, {platform.python_version()}, "
             f"{time.strftime('%Y-%m-%d %H:%M')}  ",
             f"command: `.venv/bin/python benchmarks/bench_gpi.py --seeds {args.seeds} --seed-start {args.seed_start}`\n",
             "## Solve (cache off; numba backend; JIT excluded)\n",
             "| grid | transitions | states × controls | precompute s | sweeps improve/eval | improve s | evaluate s | **solve s** | JIT s | tables MB | peak RSS MB | explicit tensor GB |",
             "| --- | --- | --- | --- | --- | --- | --- | --- | --- | --- | --- | --- |"]
    results = {}
    for grid, tr in CONFIGS:
        out = subprocess.run([sys.executable, __file__, "--child", grid, tr, "--seeds", str(args.seeds),
                              "--seed-start", str(args.seed_start)],
                             check=True, capture_output=True, text=True).stdout
        r = results[grid, tr] = json.loads(out.strip().splitlines()[-1])
        s = r["stats"]
        ts = s["time_s"]
        lines.append(f"| {grid} | {tr} | {r['states']:,} × {r['controls']} | {ts['precompute']:.2f} | "
                     f"{s['sweeps']['improve']}/{s['sweeps']['evaluate']} | {ts['improve']:.2f} | {ts['evaluate']:.2f} | "
                     f"**{ts['solve']:.2f}** | {r['jit_s']:.2f} | {s['memory_bytes']['tables'] / 1e6:.0f} | "
                     f"{r['peak_rss'] / 1e6:.0f} | {s['memory_bytes']['explicit_tensor'] / 1e9:.1f} |")
        print("\n".join(lines[-1:]), file=sys.stderr)
    nv = naive()
    fast_n = nv["fast_sweeps"]["improve"] + nv["fast_sweeps"]["evaluate"]
    lines += ["", "## Naive baseline (explicit tensor, per-state loops, synchronous sweeps)\n",
              f"grid {nv['grid'].nx}×{nv['grid'].ny}×{nv['grid'].ntheta}, t = 100, controls {nv['controls']}, "
              f"{nv['states']:,} states, gaussian: explicit tensor {nv['tensor_bytes'] / 1e6:.0f} MB built in "
              f"{nv['precompute_s']:.2f} s; {nv['per_sweep_s']:.2f} s per sweep (2 timed); synchronous value "
              f"iteration needs {nv['sweeps_needed']} sweeps to tol 1e-3 → projected **{nv['projected_s']:.0f} s**. "
              f"This implementation on the same grid: **{nv['fast_s']:.3f} s** "
              f"({nv['fast_sweeps']['improve']} improvement + {nv['fast_sweeps']['evaluate']} evaluation sweeps) "
              f"— {nv['projected_s'] / nv['fast_s']:,.0f}× in all, of which the algorithm (Gauss–Seidel sweeps "
              f"over periodic t instead of synchronous ones) gives {nv['sweeps_needed'] / fast_n:.0f}× fewer sweeps "
              f"and the implementation (separable tables, fused kernel) {nv['per_sweep_s'] / (nv['fast_s'] / fast_n):.0f}× "
              "faster sweeps; the naive total is projected from 2 timed sweeps, not run."]
    seeds = range(args.seed_start, args.seed_start + args.seeds)
    cec = cec_loop(seeds)
    lines += ["", f"## Closed loop, held-out seeds {seeds[0]}–{seeds[-1]} (docs/problem.md §5 metrics; mean over seeds)\n",
              "| controller | grid | transitions | lookup | aligned error_trans mean [95 %] | unsafe runs | collisions | path collisions | mean stage cost | step ms median (p99) |",
              "| --- | --- | --- | --- | --- | --- | --- | --- | --- | --- |"]

    def row(name, grid, tr, lookup, ms):
        summary = summarize_metrics(ms)
        s, n = summary["metrics"], len(ms)
        e = s["aligned.error_trans"]
        lines.append(f"| {name} | {grid} | {tr} | {lookup} | {e['mean']:.2f} [{e['low']:.2f}, {e['high']:.2f}] | "
                     f"{summary['unsafe_runs']}/{n} | {s['collisions']['mean'] * n:.0f} | "
                     f"{s['path_collisions']['mean'] * n:.0f} | "
                     f"{s['mean_stage_cost']['mean']:.4f} | "
                     f"{np.median([m['step_time_ms']['median'] for m in ms]):.3f} "
                     f"({np.max([m['step_time_ms']['p99'] for m in ms]):.3f}) |")

    for (grid, tr), r in results.items():
        for lookup, ms in r["loops"].items():
            row("gpi", grid, tr, lookup, ms)
    row("cec", "–", "–", "–", cec)
    text = "\n".join(lines) + "\n"
    print(text)
    if args.out:
        with open(args.out, "w", encoding="utf-8") as f:
            f.write(text)


if __name__ == "__main__":
    main()
