"""Ray benchmark: start-up, GPI solves in-process vs on Ray actors, compare serial vs Ray.

    .venv/bin/python benchmarks/bench_ray.py [--repeats 3] [--seeds 20] [--fine-repeats 2]
        [--controllers simple,cec,gpi] [--out benchmarks/results/ray.md]

Prints a Markdown report (medians of ``--repeats`` runs, ``--fine-repeats`` on the fine
grid; the compare runs once) and writes it to ``--out``. Solves run with the cache off; the compare loads the GPI
policy from a pre-filled temporary cache, so both of its runs time the simulations only.
"""

from __future__ import annotations

import argparse
import os
import platform
import statistics
import sys
import tempfile
import time

import numpy as np


def ray_startup(repeats: int) -> float:
    """Median seconds to start a local Ray instance (2 CPUs); leaves one running."""
    from trajtrack.cluster import import_ray
    from trajtrack.distributed import connect

    ray = import_ray()          # sets RAY_AUTH_MODE before ray is imported

    times = []
    for i in range(repeats):
        t0 = time.perf_counter()
        connect(num_cpus=2)
        times.append(time.perf_counter() - t0)
        if i < repeats - 1:
            ray.shutdown()
    return statistics.median(times)


def solve_rows(sc, grid: str, repeats: int, workers: tuple[int, ...]) -> list[dict]:
    """Serial (numba, in-process) and Ray solves of ``grid``, interleaved so that load from
    other jobs hits all alike: medians of wall time and its parts."""
    from trajtrack.controllers.gpi import solve_policy

    configs = [("numba", None)] + [("ray", w) for w in workers]
    runs: dict[int, list[dict]] = {i: [] for i in range(len(configs))}
    sols = {}
    for _ in range(repeats):
        for i, (backend, w) in enumerate(configs):
            kw = dict(grid=grid, cache=False, progress=False, backend=backend, **({"workers": w} if w else {}))
            t0 = time.perf_counter()
            sols[i] = sol = solve_policy(sc, **kw)
            t = sol.stats["time_s"]
            runs[i].append({"wall": time.perf_counter() - t0, "precompute": t["precompute"], "setup": t["setup"],
                            "sweeps": t["improve"] + t["evaluate"]})
    rows = []
    for i, (backend, w) in enumerate(configs):
        sol = sols[i]
        assert np.array_equal(sol.policy, sols[0].policy) and np.max(np.abs(sol.V - sols[0].V)) <= 1e-9
        slices = sum(sol.stats["sweeps"].values()) * sol.V.shape[0]
        row = {k: statistics.median(r[k] for r in runs[i]) for k in runs[i][0]}
        row.update(grid=grid, backend=backend if w is None else f"ray, {w} worker{'s' * (w > 1)}",
                   slices=slices, per_slice_ms=1e3 * row["sweeps"] / slices, repeats=repeats)
        row["overhead_ms"] = row["per_slice_ms"] - rows[0]["per_slice_ms"] if rows else 0.0
        rows.append(row)
        print(f"solve {row}", file=sys.stderr)
    return rows


def compare_rows(sc, seeds: int, controllers: list[str]) -> list[dict]:
    """Wall time of a ``seeds``-seed compare, serial and on Ray (2 CPUs), results checked equal."""
    from trajtrack.controllers.gpi import solve_policy
    from trajtrack.experiments import compare

    os.environ["TRAJTRACK_CACHE_DIR"] = tempfile.mkdtemp()
    if "gpi" in controllers:
        solve_policy(sc, progress=False)                    # fill the cache both runs load
    rows, ref = [], None
    for use_ray in (False, True):
        t0 = time.perf_counter()
        study = compare(sc, controllers, seeds=seeds, use_ray=use_ray, progress=False)
        wall = time.perf_counter() - t0
        errs = {c: [r.metrics["aligned"]["error_trans"] for r in study.results[c]] for c in controllers}
        if ref is None:
            ref = errs
        assert errs == ref, "Ray compare differs from the serial one"
        rows.append({"mode": "ray (2 CPUs)" if use_ray else "serial", "wall": wall})
        print(f"compare {rows[-1]}", file=sys.stderr)
    return rows


def conclusion(startup: float, solves: list[dict], cmp: list[dict]) -> list[str]:
    """Where Ray loses and from what size it would win, from the measured per-slice costs."""
    out = []
    for grid in dict.fromkeys(r["grid"] for r in solves):
        serial = next(r for r in solves if r["grid"] == grid and r["backend"] == "numba")
        for r in (r for r in solves if r["grid"] == grid and r["backend"] != "numba"):
            o = r["overhead_ms"] + 1e3 * r["setup"] / r["slices"]       # Ray's cost per slice, set-up spread
            w = serial["per_slice_ms"]                                  # kernel work per slice on 2 cores
            need = "for no N: the work per slice is below Ray's cost per slice" if w <= o else \
                f"from N ≈ {2 / (1 - o / w):.1f} cores on, if that cost stayed as measured"
            out.append(f"- {grid} grid, {r['backend']}: {r['wall'] / serial['wall']:.2f}× the serial wall time "
                       f"({r['wall']:.2f} s vs {serial['wall']:.2f} s). Serial work {w:.2f} ms per slice; Ray "
                       f"adds {r['overhead_ms']:.2f} ms per slice plus {r['setup']:.2f} s of set-up "
                       f"({o:.2f} ms per slice in all). Extrapolated, spreading the work w over N cores "
                       f"(2w/N + cost per slice) beats serial {need}.")
    speedup = cmp[0]["wall"] / cmp[1]["wall"]
    out += [f"- Ray start-up costs {startup:.1f} s once per process, on top of the above.",
            f"- compare: Ray {cmp[1]['wall']:.1f} s vs serial {cmp[0]['wall']:.1f} s (speed-up {speedup:.2f}× "
            "with 2 CPUs). " + ("Independent runs need no per-slice synchronisation, so many seeds are "
                                "where Ray pays off on one machine." if speedup > 1 else
                                "Ray loses here too: the runs are short (about 0.1 s each), so the fixed "
                                "costs (starting worker processes and importing the package there, "
                                "unpickling each task's controller) are comparable to the whole compute, "
                                "and the in-process GPI and CEC steps already use both cores in part."),
            "- On these 2 cores one GPI solve on Ray cannot beat the in-process Numba kernel, which "
            "already uses both cores: the actors share the same cores and every one of the "
            "(sweeps × 100) Gauss–Seidel slices pays a put, one call per actor and a gather. Ray "
            "helps a single solve only on a cluster, where each actor brings its own cores and the "
            "work per slice (fine grid or larger) is well above the per-slice cost."]
    return out


def report(args, startup: float, solves: list[dict], cmp: list[dict], controllers: list[str],
           total: float) -> str:
    lines = ["# Ray benchmark", "",
             f"machine: {platform.machine()}, {os.cpu_count()} cores (shared), Python {platform.python_version()}, "
             f"{time.strftime('%Y-%m-%d %H:%M')}  ",
             f"command: `{' '.join(['.venv/bin/python', 'benchmarks/bench_ray.py', *sys.argv[1:]])}`  ",
             f"total wall time {total:.0f} s; load average (1 min) {args.load[0]:.1f} at the start, "
             f"{os.getloadavg()[0]:.1f} at the end (other jobs share the cores)", "",
             f"**Ray start-up** (local instance, 2 CPUs, median of {args.repeats}): **{startup:.2f} s**", "",
             "## GPI solve (default scenario, interp transitions, cache off)", "",
             "Runs interleaved (serial, Ray 1, Ray 2, serial, ...); medians over runs of each column. Wall ≈ precompute + setup + sweeps; setup = creating the actors (worker processes, tables "
             "from the object store, Numba cache load); Ray already running. Per slice: sweep time / "
             "(sweeps × 100 slices); overhead: its excess over serial. Ray results checked identical "
             "to serial (policy equal, |ΔV| ≤ 1e-9).", "",
             "| grid | backend | runs | **wall s** | precompute s | setup s | sweeps s | slices | per slice ms | overhead ms/slice |",
             "| --- | --- | --- | --- | --- | --- | --- | --- | --- | --- |"]
    for r in solves:
        lines.append(f"| {r['grid']} | {r['backend']} | {r['repeats']} | **{r['wall']:.2f}** | {r['precompute']:.2f} | "
                     f"{r['setup']:.2f} | {r['sweeps']:.2f} | {r['slices']} | {r['per_slice_ms']:.2f} | "
                     f"{r['overhead_ms']:+.2f} |")
    lines += ["", f"## compare, {args.seeds} seeds ({', '.join(controllers)}; GPI policy from the cache)", "",
              "| mode | **wall s** |", "| --- | --- |"]
    lines += [f"| {r['mode']} | **{r['wall']:.1f}** |" for r in cmp]
    lines += ["", "Ray compare results checked equal to serial (aligned error of every run).", "",
              "## Conclusion", ""] + conclusion(startup, solves, cmp)
    return "\n".join(lines) + "\n"


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--repeats", type=int, default=3)
    p.add_argument("--seeds", type=int, default=20)
    p.add_argument("--controllers", default="simple,cec,gpi", help="compared controllers (comma-separated)")
    p.add_argument("--fine-repeats", type=int, default=2, help="fine-grid runs per backend (0: skip)")
    p.add_argument("--out", default="benchmarks/results/ray.md")
    args = p.parse_args()
    args.load = os.getloadavg()

    from trajtrack import Scenario
    from trajtrack.controllers import check_name
    from trajtrack.controllers.gpi import Grid, solve_policy
    from trajtrack.controllers.gpi.solve import warm_up

    t_all = time.perf_counter()
    sc = Scenario.default()
    warm_up("numba")
    startup = ray_startup(args.repeats)
    controllers = [check_name(c, "--controllers") for c in args.controllers.split(",")]
    cmp = compare_rows(sc, args.seeds, controllers)
    solve_policy(sc, grid=Grid(nx=3, ny=3, ntheta=3, nv=1, nomega=2), backend="ray", workers=1,
                 cache=False, progress=False)                 # the actors' Numba specialisation, cached
    solves = solve_rows(sc, "default", args.repeats, (1, 2))
    if args.fine_repeats:
        solves += solve_rows(sc, "fine", args.fine_repeats, (2,))
    text = report(args, startup, solves, cmp, controllers, time.perf_counter() - t_all)
    print(text)
    os.makedirs(os.path.dirname(args.out) or ".", exist_ok=True)
    with open(args.out, "w") as f:
        f.write(text)


if __name__ == "__main__":
    main()
