"""Benchmark CEC on the default scenario with noise: per solver and horizon T, the step
times, build time, tracking errors, cost, safety and fallback counts over held-out seeds;
and, on a few seeds, the same controller rebuilt every step (the original report's CEC) as
baseline. Then, on every shipped scenario, CEC with its defaults on compiled code against
the same controller on CasADi's virtual machine, seed by seed in the same process, and
the ipopt retry's iteration cap, 300 against today's 50.

    python benchmarks/bench_cec.py [--seeds 20] [--rebuild-seeds 2] [--horizons 5 10 20]
                                   [--solvers fatrop ipopt] [--scenario-seeds 20]
                                   [--retry-seeds 10] [--out benchmarks/results/cec.md]
"""

from __future__ import annotations

import argparse
import os
import platform
import sys
import tempfile
import time
from typing import Iterable

import casadi as ca
import numpy as np

from safety_runs import CHOICES, CPUTimed, file_options, load_scenario
from trajtrack import Scenario, simulate
from trajtrack.controllers import CEC, make_controller
from trajtrack.fileio import atomic_write, cache_dir
from trajtrack.metrics import is_unsafe
from trajtrack.study import summarize_metrics


def _runs(sc: Scenario, ctrl: CEC, seeds: range) -> list[dict]:
    return [simulate(sc, ctrl, seed=s).metrics for s in seeds]


def row(solver: str, horizon: int, runs: list[dict], rebuilt: list[dict]) -> str:
    """One markdown table row; step times are medians over runs of the per-run statistic."""
    s = summarize_metrics(runs)
    m = s["metrics"]
    st = {k: float(np.median([r["step_time_ms"][k] for r in runs])) for k in ("median", "p99")}
    base = float(np.median([r["step_time_ms"]["median"] for r in rebuilt])) if rebuilt else float("nan")
    n = s["runs"]
    return (f"| {solver} | {horizon} | {st['median']:.3f} | {st['p99']:.2f} | {m['step_time_ms.max']['max']:.1f} "
            f"| {np.median([r['build_time_s'] for r in runs]):.3f} "
            + "".join(f"| {m[k]['mean']:.2f} [{m[k]['low']:.2f}, {m[k]['high']:.2f}] "
                      for k in ("official.error_trans", "aligned.error_trans"))
            + f"| {m['mean_stage_cost']['mean']:.4f} "
            f"| {s['unsafe_runs']}/{n} | {m['collisions']['mean'] * n:.0f} | {m['path_collisions']['mean'] * n:.0f} "
            f"| {s['solver']['retried']} / {s['solver']['fallback_plan']} / {s['solver']['fallback_safe']} "
            f"| {base:.1f} | {base / st['median']:.0f}× |")


def compiled_rows(name: str, seeds: range, controller: str = "cec") -> str:
    """``controller``'s defaults (over the scenario file's table) on scenario ``name``,
    compiled against the virtual machine (VM), the two alternating seed by seed so a change
    in the machine's load falls on both. The first compiled build runs with an empty cache
    for compiled code (solved GPI policies linked in from the real cache)."""
    sc = load_scenario(name)
    opts = file_options(name, controller, **({"progress": False} if controller == "hybrid" else {}))
    vm = make_controller(controller, sc, **opts, compiled=False)
    saved = os.environ.get("TRAJTRACK_CACHE_DIR")
    with tempfile.TemporaryDirectory() as folder:
        for policy in cache_dir().glob("gpi-*.npz"):
            os.symlink(policy, os.path.join(folder, policy.name))
        os.environ["TRAJTRACK_CACHE_DIR"] = folder
        try:
            t0 = time.perf_counter()
            fast = make_controller(controller, sc, **opts, compiled=True)
            first = time.perf_counter() - t0
            t0 = time.perf_counter()
            fast = make_controller(controller, sc, **opts, compiled=True)
            cached = time.perf_counter() - t0
        finally:
            os.environ.pop("TRAJTRACK_CACHE_DIR")
            if saved is not None:
                os.environ["TRAJTRACK_CACHE_DIR"] = saved
    stats = {"vm": [], "compiled": []}
    diff, unsafe = 0.0, {"vm": 0, "compiled": 0}
    for seed in seeds:
        results = {}
        for key, ctrl in (("vm", vm), ("compiled", fast)):
            timed = CPUTimed(ctrl)
            r = results[key] = simulate(sc, timed, seed=seed)
            stats[key].append([1e3 * np.median(r.step_time_s), 1e3 * np.percentile(r.step_time_s, 99),
                               np.median(timed.cpu_ms), np.percentile(timed.cpu_ms, 99)])
            unsafe[key] += is_unsafe(r.metrics)
        diff = max(diff, float(np.abs(results["vm"].states - results["compiled"].states).max()))
    med = {k: np.median(np.array(v), axis=0) for k, v in stats.items()}
    cells = " | ".join(f"{m[0]:.2f} / {m[1]:.2f} | {m[2]:.2f} / {m[3]:.2f}" for m in (med["vm"], med["compiled"]))
    return (f"| {name} | {len(seeds)} | {cells} | {med['vm'][0] / med['compiled'][0]:.2f}× "
            f"| {med['vm'][3] / med['compiled'][3]:.2f}× | {diff:.1e} | {unsafe['vm']} / {unsafe['compiled']} "
            f"| {vm.build_time_s:.2f} / {first:.1f} / {cached:.2f} |")


def retry_rows(name: str, seeds: range, caps: tuple[int, ...] = (300, 50)) -> list[str]:
    """CEC's defaults on scenario ``name`` with each ipopt retry cap (``retry_max_iter``),
    alternating seed by seed in one process: step times, tracking, safety and the statuses
    (the first cap is the reference of max |Δ state|)."""
    sc = load_scenario(name)
    ctrls = {cap: CEC(sc, **file_options(name, "cec", retry_max_iter=cap)) for cap in caps}
    per = {cap: {"runs": [], "cpu": [], "pooled": []} for cap in caps}
    diff = {cap: 0.0 for cap in caps}
    for seed in seeds:
        states = {}
        for cap, ctrl in ctrls.items():
            timed = CPUTimed(ctrl)
            r = simulate(sc, timed, seed=seed)
            states[cap] = r.states
            per[cap]["runs"].append(r.metrics)
            per[cap]["cpu"].append([np.median(timed.cpu_ms), np.percentile(timed.cpu_ms, 99)])
            per[cap]["pooled"] += timed.cpu_ms
            diff[cap] = max(diff[cap], float(np.abs(r.states - states[caps[0]]).max()))
    out = []
    for cap in caps:
        runs, s = per[cap]["runs"], summarize_metrics(per[cap]["runs"])
        m, n = s["metrics"], s["runs"]
        med = np.median(np.array(per[cap]["cpu"]), axis=0)
        err = m["aligned.error_trans"]
        steps, pooled = runs[0]["steps"], np.percentile(per[cap]["pooled"], 99)
        out.append(f"| {name} | {cap} | {n} | {med[0]:.2f} / {med[1]:.2f} | {pooled:.2f} "
                   f"| {err['mean'] / steps:.3f} [{err['low'] / steps:.3f}, {err['high'] / steps:.3f}] "
                   f"| {m['mean_stage_cost']['mean']:.3f} | {s['unsafe_runs']}/{n} "
                   f"| {s['solver']['ok']} / {s['solver']['capped']} / {s['solver']['retried']} / "
                   f"{s['solver']['fallback_plan']} / {s['solver']['fallback_safe']} | {diff[cap]:.1e} |")
    return out


def call_row(name: str, seeds: range) -> str:
    """The primary solver's calls of CEC's defaults on scenario ``name`` replayed two ways, one
    after the other for each call in one process: through trajtrack's :class:`Solver`
    (CasADi's zero-copy buffer, what CEC uses) and through ``Function.call`` with DMs, from
    the same guess and parameters (the iterates compared)."""
    sc = load_scenario(name)
    ctrl = CEC(sc, **file_options(name, "cec"))
    solver = ctrl._solvers[0]
    calls = []

    def recorded(x0: np.ndarray, p: np.ndarray) -> tuple:
        calls.append((x0.copy(), p.copy()))
        return solver(x0, p)

    ctrl._solvers[0] = recorded
    for seed in seeds:
        simulate(sc, ctrl, seed=seed)
    bounds = [ca.DM(b) for b in ctrl._bounds] + [ca.DM(), ca.DM()]
    fast, call, same = [], [], True
    for x0, p in calls:
        t0 = time.process_time()
        w = solver(x0, p)[0]
        t1 = time.process_time()
        try:
            out = solver.function.call([ca.DM(x0), ca.DM(p), *bounds])[0].full().ravel()
        except RuntimeError:                   # unconverged: the buffer's iterate is not compared
            out = w
        t2 = time.process_time()
        fast.append(t1 - t0), call.append(t2 - t1)
        same = same and np.array_equal(w, out)
    f, c = 1e3 * np.median(fast), 1e3 * np.median(call)
    return f"| {name} | {len(seeds)} | {len(calls)} | {f:.3f} | {c:.3f} | {c - f:.3f} | {c / f:.2f}× | {same} |"


CALL_HEADER = [
    "| scenario | seeds | calls | Solver (buffer) CPU ms median | Function.call CPU ms median | saved ms | ratio "
    "| same iterates |",
    "| --- | --- | --- | --- | --- | --- | --- | --- |"]


RETRY_HEADER = [
    "| scenario | retry_max_iter | seeds | CPU ms median / p99 | pooled CPU p99 ms | aligned err m a step [95 %] "
    "| mean stage cost | unsafe runs | ok / capped / retried / fb_plan / fb_safe | max abs Δ state m |",
    "| --- | --- | --- | --- | --- | --- | --- | --- | --- | --- |"]


COMPILED_HEADER = [
    "| scenario | seeds | vm wall ms median / p99 | vm CPU ms median / p99 | compiled wall ms median / p99 "
    "| compiled CPU ms median / p99 | median ratio | CPU p99 ratio | max abs Δ state m | unsafe vm / compiled "
    "| build s vm / first / cached |",
    "| --- | --- | --- | --- | --- | --- | --- | --- | --- | --- | --- |"]


def _section(lines: list[str], title: str, text: str, header: list[str], rows: Iterable[str]) -> None:
    """Append a report section (its title, text and a table) and print it, each row as it comes."""
    block = ["", title, "", text, "", *header]
    lines += block
    print("\n".join(block), flush=True)
    for row in rows:
        lines.append(row)
        print(row, flush=True)


def main(argv: list[str] | None = None) -> str:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--seeds", type=int, default=20, help="seeds K..K+N-1 per configuration")
    ap.add_argument("--seed-start", type=int, default=1000, help="first seed K (default 1000: held out from tuning)")
    ap.add_argument("--rebuild-seeds", type=int, default=2, help="seeds for the rebuilt-every-step baseline (0: none)")
    ap.add_argument("--horizons", type=int, nargs="+", default=[5, 10, 20])
    ap.add_argument("--solvers", nargs="+", default=["fatrop", "ipopt"])
    ap.add_argument("--scenarios", nargs="+", default=list(CHOICES), choices=list(CHOICES),
                    help="scenarios of the compiled-against-VM table")
    ap.add_argument("--scenario-seeds", type=int, default=20, help="seeds per scenario in that table (0: none)")
    ap.add_argument("--course-seeds", type=int, default=5, help="seeds for course2026 there (about 10 s a run)")
    ap.add_argument("--call-seeds", type=int, default=3, help="seeds per scenario of the solver-call table (0: none)")
    ap.add_argument("--retry-seeds", type=int, default=10, help="seeds per scenario of the retry-cap table (0: none)")
    ap.add_argument("--out", help="also write the report (markdown) to this file")
    args = ap.parse_args(argv)
    sc = Scenario.default()
    lines = [
        "# CEC benchmark", "",
        f"Machine: {platform.processor() or platform.machine()}, {os.cpu_count()} cores, "
        f"{platform.system()} {platform.release()}, Python {platform.python_version()}.  ",
        f"Command: `python benchmarks/bench_cec.py {' '.join(argv if argv is not None else sys.argv[1:])}`  ",
        f"Default scenario with noise, held-out seeds {args.seed_start}..{args.seed_start + args.seeds - 1}; "
        f"controller defaults "
        f"(weights {CEC(sc, horizon=1, compiled=False).weights}; compiled code where a C compiler is found, "
        "see the last table) apart from solver and T. "
        "Step times in ms: medians over seeds of each run's median and p99; max over all runs. "
        "Errors: mean over seeds [95 % bootstrap interval]. Unsafe runs (metrics.is_unsafe), sample and path "
        "collisions and fallbacks: totals over seeds. "
        f"Rebuilt: median step time of the same controller rebuilding its NLP every step "
        f"(retry off, so one solver is built per step), seeds {args.seed_start}..{args.seed_start + args.rebuild_seeds - 1}; "
        "ratio = rebuilt / built once.",
        "",
        "| solver | T | median ms | p99 ms | max ms | build s | official error_trans | aligned error_trans "
        "| mean stage cost | unsafe runs | collisions | path collisions | retried / fb_plan / fb_safe | rebuilt median ms | ratio |",
        "|---|---|---|---|---|---|---|---|---|---|---|---|---|---|---|",
    ]
    print("\n".join(lines), flush=True)
    t0 = time.perf_counter()
    for solver in args.solvers:
        for horizon in args.horizons:
            seeds = range(args.seed_start, args.seed_start + args.seeds)
            runs = _runs(sc, CEC(sc, horizon=horizon, solver=solver), seeds)
            rebuilt = _runs(sc, CEC(sc, horizon=horizon, solver=solver, retry=False, rebuild_every_step=True),
                            seeds[:args.rebuild_seeds])
            lines.append(row(solver, horizon, runs, rebuilt))
            print(lines[-1], flush=True)

    def seeds(name: str, course: int, other: int) -> range:
        """The first ``course`` held-out seeds on course2026 (about 10 s a CEC run), else ``other``."""
        return range(args.seed_start, args.seed_start + (course if name == "course2026" else other))

    if args.scenario_seeds:
        _section(
            lines, "## Compiled code against CasADi's virtual machine, every shipped scenario",
            "CEC with its defaults (T = 10, fatrop, ipopt as retry). `compiled`: solvers loaded from the C CasADi "
            "generates, built once with the system compiler and cached (trajtrack.controllers.compiled); `vm`: "
            f"the same NLP on CasADi's virtual machine. Seeds {args.seed_start}.. ({args.course_seeds} on course2026), "
            "the two run alternately seed by seed. Step ms: medians over seeds of each run's median / p99 "
            "(wall clock, then this process's CPU time). Max |Δ state|: the largest difference between the two "
            "runs of a seed over all seeds and steps (0: the same run). Build s: VM / first compiled build "
            "(compiling, with an empty cache) / compiled build from the cache.", COMPILED_HEADER,
            (compiled_rows(name, seeds(name, args.course_seeds, args.scenario_seeds)) for name in args.scenarios))
    if args.call_seeds:
        _section(
            lines, "## The solver call: CasADi's buffer against Function.call",
            "Every call of the primary solver (fatrop) in CEC's runs with its defaults, seeds "
            f"{args.seed_start}.. , replayed twice in this process, one way after the other for each call: through "
            "trajtrack's Solver (controllers/cec_nlp.py: the NLP's inputs and outputs bound once as NumPy arrays "
            "to CasADi's zero-copy buffer; what CEC uses) and through Function.call with DM arguments (what CEC "
            "did before). CPU ms per call, medians; same iterates: every converged call gave the same solution "
            "bit for bit.", CALL_HEADER,
            (call_row(name, seeds(name, min(args.call_seeds, 1), args.call_seeds)) for name in args.scenarios))
    if args.retry_seeds:
        _section(
            lines, "## The ipopt retry's iteration cap",
            "CEC with its defaults but `retry_max_iter` (the cap of the ipopt retry after a failed fatrop solve) "
            f"300, the cap before, against 50, today's default; seeds {args.seed_start}.. , the two alternating "
            "seed by seed. CPU ms: medians over seeds of each run's median / p99, and the p99 of all steps pooled. "
            "Aligned error: mean per step over seeds. Statuses: steps over all seeds. Max |Δ state|: against the "
            "run with cap 300 (0: the same run).", RETRY_HEADER,
            (row for name in args.scenarios
             for row in retry_rows(name, seeds(name, args.retry_seeds, args.retry_seeds))))
    lines += ["", f"Total wall time {time.perf_counter() - t0:.0f} s."]
    print(lines[-1])
    report = "\n".join(lines) + "\n"
    if args.out:
        atomic_write(args.out, report)
    return report


if __name__ == "__main__":
    main()
