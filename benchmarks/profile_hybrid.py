"""Where the hybrid's step and build go (issue #10), against CEC in the same process.

    python benchmarks/profile_hybrid.py [--scenarios waypoints circle] [--seeds 5]
        [--seed-start 1000] [--out benchmarks/results/hybrid_profile.md]

Solves: per scenario, CEC at T = 10 and the hybrid at T = 5 and 3 (defaults otherwise) run
the same held-out seeds, in turn on each seed. Each primary (fatrop) solve is timed on its
buffered call (wall ms), then solved once more through ``Function.call`` from the same
guess, parameters and bounds (the same iterates) for the solver's statistics: iterations
and the process time of each kind of function evaluation. Per seed the mean per solve;
the table gives the median over the seeds and the solve time's ratio to CEC's.

Evaluations: one call of each of the solver's functions (and of the hybrid's value spline:
its value, gradient and Hessian, in the C kernel the compiled NLP calls and as CasADi's
B-spline Functions, the virtual machine's) on its buffer, at the last solve's guess and
parameters (multipliers 1), µs, the best of 5 × 2000 calls: what one iteration costs
before the solver's own linear algebra.

Build: the hybrid's build with its GPI policy cached, split into loading the policy,
fitting the value spline's table (value_table), and the whole build (the kernel's table and
the compiled NLP loaded from the cache); beside it, what creating the ten B-spline
Functions (value, gradient, Hessian) costs the build on the virtual machine.
"""

from __future__ import annotations

import argparse
import dataclasses
import math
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


def call_us(f: ca.Function, args: list[np.ndarray], calls: int = 2000) -> float:
    """One buffered call of ``f`` at ``args`` (µs, the best of 5 × ``calls``)."""
    buffer, evaluate = f.buffer()
    outs = [np.zeros(f.nnz_out(i)) for i in range(f.n_out())]
    for i, a in enumerate(args):
        buffer.set_arg(i, memoryview(a))
    for i, a in enumerate(outs):
        buffer.set_res(i, memoryview(a))
    best = math.inf
    for _ in range(5):
        t0 = time.perf_counter()
        for _ in range(calls):
            evaluate()
        best = min(best, (time.perf_counter() - t0) / calls)
    return 1e6 * best


def evaluation_us(solver: ca.Function, x: np.ndarray, p: np.ndarray) -> list[float]:
    """One call of each of ``solver``'s EVALUATIONS at (x, p), multipliers 1 (µs)."""
    out, given = [], {"x": x, "p": p}
    for name in EVALUATIONS:
        f = solver.get_function(name)
        out.append(call_us(f, [given.get(f.name_in(i), np.ones(f.nnz_in(i))) for i in range(f.n_in())]))
    return out


def spline_us(hybrid: Hybrid) -> list[float]:
    """One call of the value spline's value, gradient and Hessian at the grid's centre (µs):
    the C kernel's (SX around it, as in the compiled NLP; NaN without one), then the B-spline
    Functions' (MX)."""
    kernel, sx, mx = hybrid.terminal.kernel, ca.SX.sym("z", 3), ca.MX.sym("z", 3)
    out = [math.nan] * 3 if kernel is None else []
    tails = [(mx, value_tail.value_spline(hybrid.solution)[0](mx))]
    if kernel is not None:
        tails.insert(0, (sx, kernel(sx, kernel.id)))
    for z, v in tails:
        out += [call_us(ca.Function(name, [z], [expr]), [np.zeros(3)]) for name, expr in
                (("value", v), ("gradient", ca.gradient(v, z)), ("hessian", ca.hessian(v, z)[0]))]
    return out


def solve_profile(scenario: str, seeds: range) -> tuple[dict[str, np.ndarray], dict[str, list[float]]]:
    """Per controller: (seeds, 2 + len(EVALUATIONS)) means per solve, the controllers taken
    in turn on each seed (a slower or faster spell of the machine falls on all of them), and
    one evaluation of each function (µs: EVALUATIONS, then for the hybrid at T = 5 the
    spline's three)."""
    sc = load_scenario(scenario)
    controllers = {"CEC, T = 10": CEC(sc), "hybrid, T = 5": Hybrid(sc, progress=False),
                   "hybrid, T = 3": Hybrid(sc, progress=False, horizon=3)}
    profiled = {}
    for label, ctrl in controllers.items():
        profiled[label] = ctrl._solvers[0] = Profiled(ctrl._solvers[0])
    per_seed: dict[str, list[np.ndarray]] = {label: [] for label in controllers}
    for seed in seeds:
        for label, ctrl in controllers.items():
            profiled[label].records = []
            simulate(sc, ctrl, seed=seed)
            per_seed[label].append(np.mean(profiled[label].records, axis=0))
    calls = {}
    for label, ctrl in controllers.items():
        solver = profiled[label].solver
        calls[label] = evaluation_us(solver.function, solver._inputs[0], solver._inputs[1])
        if label == "hybrid, T = 5":
            calls[label] += spline_us(ctrl)
    return {label: np.array(rows) for label, rows in per_seed.items()}, calls


def build_profile(scenario: str) -> tuple[float, float, float, float]:
    """The hybrid's cached build (s): policy load, the spline's table, all; and the B-spline
    Functions the virtual machine's build creates."""
    sc = load_scenario(scenario)
    Hybrid(sc, progress=False)                     # the policy and the compiled NLP cached
    s = dataclasses.replace(Hybrid.settings_type(progress=False), weights=sc.weights)
    t0 = time.perf_counter()
    solution = solve_policy(sc, dataclasses.replace(s.gpi, weights=s.weights), progress=False)
    t1 = time.perf_counter()
    knots, coeffs, _ = value_tail.value_table(solution)
    t2 = time.perf_counter()
    value_tail.smooth_spline("value", knots, coeffs)
    functions = time.perf_counter() - t2
    whole = Hybrid(sc, progress=False).build_time_s
    return t1 - t0, t2 - t1, whole, functions


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--scenarios", nargs="+", default=["waypoints", "circle"])
    ap.add_argument("--seeds", type=int, default=5)
    ap.add_argument("--seed-start", type=int, default=1000)
    ap.add_argument("--out", default=str(ROOT / "benchmarks" / "results" / "hybrid_profile.md"))
    a = ap.parse_args()
    seeds = range(a.seed_start, a.seed_start + a.seeds)
    solves, builds, evaluations = [], [], []
    for scenario in a.scenarios:
        profile, calls = solve_profile(scenario, seeds)
        for label, us in calls.items():
            spline = " | ".join(f"{v:.2f}" for v in us[len(EVALUATIONS):]) or " | ".join(["–"] * 6)
            evaluations.append(f"| {scenario} | {label} | " + " | ".join(f"{v:.2f}" for v in us[:len(EVALUATIONS)])
                               + f" | {sum(us[:len(EVALUATIONS)]):.2f} | {spline} |")
            print(evaluations[-1], flush=True)
        base = np.median(profile["CEC, T = 10"][:, 0])
        for label, per_seed in profile.items():
            m = np.median(per_seed, axis=0)
            solves.append(f"| {scenario} | {label} | {m[0]:.3f} | {m[0] / base:.2f}× | {m[1]:.2f} | "
                          f"{m[2:].sum():.3f} | " + " | ".join(f"{v:.3f}" for v in m[2:]) + " |")
            print(solves[-1], flush=True)
        load, fit, whole, functions = build_profile(scenario)
        builds.append(f"| {scenario} | {load:.2f} | {fit:.2f} | {whole:.2f} | {functions:.2f} |")
        print(builds[-1], flush=True)
    text = "\n".join([
        "# Where the hybrid's step and build go (issue #10)", "",
        *provenance(),
        f"held-out seeds {seeds.start}–{seeds.stop - 1}; per seed the mean per primary solve, then the median over "
        "the seeds; solve ms: the buffered call's wall time; evaluations: the solver's process ms per solve.", "",
        "| scenario | controller | solve ms | ratio to CEC | iterations | evaluations ms | "
        + " | ".join(EVALUATIONS) + " |",
        "| --- | --- | --- | --- | --- | --- | " + " | ".join("---" for _ in EVALUATIONS) + " |", *solves, "",
        "## One evaluation of each function (µs, best of 5 × 2000 buffered calls)", "",
        "At the last solve's guess and parameters, multipliers 1; the spline's value, gradient and Hessian "
        "at the grid's centre, for the hybrid at T = 5: in the C kernel (what the compiled NLP calls) and as "
        "CasADi's B-spline Functions (the virtual machine's tail).", "",
        "| scenario | controller | " + " | ".join(EVALUATIONS) + " | sum | kernel value | kernel gradient | "
        "kernel Hessian | Functions' value | Functions' gradient | Functions' Hessian |",
        "| --- | --- | " + " | ".join("---" for _ in EVALUATIONS) + " | --- | --- | --- | --- | --- | --- | --- |",
        *evaluations, "",
        "## The hybrid's build with its GPI policy cached (s, one build each)", "",
        "| scenario | load the policy | the value spline's table | whole build | the B-spline Functions "
        "(virtual machine only) |",
        "| --- | --- | --- | --- | --- |", *builds, ""])
    atomic_write(a.out, text.encode())
    print(f"wrote {a.out}")


if __name__ == "__main__":
    main()
