"""Where the hybrid's step and build go (issue #10), against CEC in the same process.

    python benchmarks/profile_hybrid.py [--scenarios waypoints circle] [--seeds 5]
        [--seed-start 1000] [--out benchmarks/results/hybrid_profile.md]

Solves: per scenario, CEC at T = 10 and the hybrid at T = 5 and 3 (defaults otherwise) run
the same held-out seeds. Each primary (fatrop) solve is timed on its buffered call (wall
ms), then solved once more through ``Function.call`` from the same guess, parameters and
bounds (the same iterates) for the solver's statistics: iterations and the process time
of each kind of function evaluation. Per seed the mean per solve; the table gives the
median over the seeds and the solve time's ratio to CEC's.

Build: the hybrid's build with its GPI policy cached, split into loading the policy,
fitting the value spline (of which creating its ten B-spline Functions: the value, its
gradient and its Hessian) and the rest (the NLP and its compiled stages).
"""

from __future__ import annotations

import argparse
import dataclasses
import time

import casadi as ca
import numpy as np

from provenance import provenance
from safety_runs import ROOT, load_scenario
from trajtrack import simulate
from trajtrack.controllers import CEC, Hybrid
from trajtrack.controllers import value_tail
from trajtrack.controllers.gpi.solve import solve_policy
from trajtrack.fileio import atomic_write

EVALUATIONS = ("nlp_f", "nlp_grad_f", "nlp_g", "nlp_jac_g", "nlp_hess_l")
INPUTS = ("x0", "p", "lbx", "ubx", "lbg", "ubg", "lam_x0", "lam_g0")


class Profiled:
    """A CEC solver (cec_nlp.Solver) that records each call's wall time and, from a second
    solve through Function.call, the solver's statistics."""

    def __init__(self, solver) -> None:
        self.solver, self.records = solver, []

    def __call__(self, x0: np.ndarray, p: np.ndarray):
        t0 = time.perf_counter()
        out = self.solver(x0, p)
        ms = 1e3 * (time.perf_counter() - t0)
        f = self.solver.function
        try:
            f.call(dict(zip(INPUTS, (ca.DM(a) for a in self.solver._inputs))))
        except RuntimeError:        # not converged: its statistics are still there
            pass
        stats = f.stats()
        self.records.append([ms, stats.get("iter_count", 0)] + [1e3 * stats.get(f"t_proc_{k}", 0.0) for k in EVALUATIONS])
        return out


def solve_profile(scenario: str, seeds: range) -> dict[str, np.ndarray]:
    """Per controller: (seeds, 2 + len(EVALUATIONS)) means per solve."""
    sc = load_scenario(scenario)
    out = {}
    for label, ctrl in (("CEC, T = 10", CEC(sc)), ("hybrid, T = 5", Hybrid(sc, progress=False)),
                        ("hybrid, T = 3", Hybrid(sc, progress=False, horizon=3))):
        profiled = ctrl._solvers[0] = Profiled(ctrl._solvers[0])
        per_seed = []
        for seed in seeds:
            profiled.records = []
            simulate(sc, ctrl, seed=seed)
            per_seed.append(np.mean(profiled.records, axis=0))
        out[label] = np.array(per_seed)
    return out


def build_profile(scenario: str) -> tuple[float, float, float, float]:
    """The hybrid's cached build (s): policy load, spline fit, its B-spline Functions, all."""
    sc = load_scenario(scenario)
    Hybrid(sc, progress=False)                     # the policy and the compiled stages cached
    s = dataclasses.replace(Hybrid.settings_type(progress=False), weights=sc.weights)
    t0 = time.perf_counter()
    solution = solve_policy(sc, dataclasses.replace(s.gpi, weights=s.weights), progress=False)
    t1 = time.perf_counter()
    bspline, spent = value_tail._bspline, [0.0]

    def timed(*args):
        t = time.perf_counter()
        f = bspline(*args)
        spent[0] += time.perf_counter() - t
        return f

    value_tail._bspline = timed
    try:
        value_tail.value_spline(solution)
    finally:
        value_tail._bspline = bspline
    t2 = time.perf_counter()
    whole = Hybrid(sc, progress=False).build_time_s
    return t1 - t0, t2 - t1, spent[0], whole


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--scenarios", nargs="+", default=["waypoints", "circle"])
    ap.add_argument("--seeds", type=int, default=5)
    ap.add_argument("--seed-start", type=int, default=1000)
    ap.add_argument("--out", default=str(ROOT / "benchmarks" / "results" / "hybrid_profile.md"))
    a = ap.parse_args()
    seeds = range(a.seed_start, a.seed_start + a.seeds)
    solves, builds = [], []
    for scenario in a.scenarios:
        profile = solve_profile(scenario, seeds)
        base = np.median(profile["CEC, T = 10"][:, 0])
        for label, per_seed in profile.items():
            m = np.median(per_seed, axis=0)
            solves.append(f"| {scenario} | {label} | {m[0]:.3f} | {m[0] / base:.2f}× | {m[1]:.2f} | "
                          f"{m[2:].sum():.3f} | " + " | ".join(f"{v:.3f}" for v in m[2:]) + " |")
            print(solves[-1], flush=True)
        load, fit, functions, whole = build_profile(scenario)
        builds.append(f"| {scenario} | {load:.2f} | {fit:.2f} | {functions:.2f} | {whole:.2f} |")
        print(builds[-1], flush=True)
    text = "\n".join([
        "# Where the hybrid's step and build go (issue #10)", "",
        *provenance(),
        f"held-out seeds {seeds.start}–{seeds.stop - 1}; per seed the mean per primary solve, then the median over "
        "the seeds; solve ms: the buffered call's wall time; evaluations: the solver's process ms per solve.", "",
        "| scenario | controller | solve ms | ratio to CEC | iterations | evaluations ms | "
        + " | ".join(EVALUATIONS) + " |",
        "| --- | --- | --- | --- | --- | --- | " + " | ".join("---" for _ in EVALUATIONS) + " |", *solves, "",
        "## The hybrid's build with its GPI policy cached (s, one build each)", "",
        "| scenario | load the policy | fit the value spline | of which its B-spline Functions | whole build |",
        "| --- | --- | --- | --- | --- |", *builds, ""])
    atomic_write(a.out, text.encode())
    print(f"wrote {a.out}")


if __name__ == "__main__":
    main()
