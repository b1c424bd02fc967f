"""Benchmark the MuJoCo plant against the kinematic ones (issue 11): the wall time of a
240-step run with Δ = 0.5 s through ``simulate``, the model mismatch between MuJoCo and
the exact unicycle under the same commands, and the tracking error of CEC and GPI (which
plan with the exact model) on the MuJoCo plant beside the exact plant.

    python benchmarks/bench_mujoco.py [--repeats 5] [--seeds 5] [--out benchmarks/results/mujoco.md]

Timing: ``simulate`` of the proportional tracker (whose own time is the same for every
plant) on each plant, plant construction included, median over repeats, in this process. Mismatch:
one command sequence (the reference's feedforward, or the tracker's) replayed open loop on
the exact unicycle and on MuJoCo; and the tracker's mean per-step position error to the
reference when closed around each plant (noise-free, and with the scenario's noise).
"""

from __future__ import annotations

import argparse
import math
import os
import platform
import sys
import time

import numpy as np

from trajtrack import Scenario, simulate
from trajtrack.controllers import CEC, GPI, SimpleController
from trajtrack.dynamics import exact_step, sinc, wrap
from trajtrack.plants import KinematicPlant, MujocoParams, MujocoPlant
from trajtrack.metrics import is_unsafe
from trajtrack.simulate import noise_sequence

ROOT = os.path.join(os.path.dirname(os.path.abspath(__file__)), "..")


def course2026() -> Scenario:
    """The 2026 edition: examples/scenarios/course2026.toml (exact plant, robot radius 0.3)."""
    return Scenario.from_toml(os.path.join(ROOT, "examples", "scenarios", "course2026.toml"))


def make_plant(kind: str, sc: Scenario, discs: bool = True):
    """A plant of ``kind`` for ``sc`` (MuJoCo with or without the discs as cylinders)."""
    if kind == "mujoco":
        return MujocoPlant(MujocoParams(), sc.dt, sc.obstacles if discs else (), sc.x0)
    return KinematicPlant(kind, sc.dt, sc.x0)


def closed_loop(plant, sc: Scenario, w: np.ndarray | None = None) -> tuple[np.ndarray, np.ndarray]:
    """States (N+1, 3) and commands (N, 2) of the tracker closed around ``plant``."""
    ctrl = SimpleController(sc)
    xs, us = [plant.reset(sc.x0)], []
    for t in range(sc.steps):
        us.append(ctrl(t, xs[-1]))
        xs.append(plant.step(us[-1], None if w is None else w[t]))
    return np.array(xs), np.array(us)


def tracking_error(sc: Scenario, xs: np.ndarray) -> float:
    refs = sc.ref(np.arange(len(xs)))
    return float(np.mean(np.linalg.norm(xs[:, :2] - refs[:, :2], axis=1)))


def clearance(sc: Scenario, xs: np.ndarray) -> float:
    """Least distance of the path's centre to a disc's edge (m)."""
    return min((float(np.min(np.linalg.norm(xs[:, :2] - o.center, axis=1))) - o.radius for o in sc.obstacles),
               default=math.inf)


def timing(sc: Scenario, repeats: int) -> list[str]:
    """Wall time of ``simulate`` (240 steps, the tracker) per plant, and plant builds alone."""
    rows, base = [], None
    ctrl = SimpleController(sc)
    for kind in ("euler", "exact", "mujoco"):
        psc = sc.replace(plant=kind)
        builds, runs = [], []
        for seed in range(repeats):
            t0 = time.perf_counter()
            make_plant(kind, psc)
            t1 = time.perf_counter()
            simulate(psc, ctrl, seed=seed)
            t2 = time.perf_counter()
            builds.append(t1 - t0)
            runs.append(t2 - t1)
        b, r = float(np.median(builds)), float(np.median(runs))
        base = r if base is None else base
        rows.append(f"| {kind} | {b:.4f} | {r:.4f} | {r / base:.0f}× | {r - base:+.3f} |")
    return rows


def controllers(name: str, sc: Scenario, seeds: int) -> list[str]:
    """CEC and GPI (defaults, planning with the exact model) on the exact and MuJoCo plants:
    mean per-step position error (aligned error_trans / steps), unsafe runs, steps in an
    inflated disc, and the wall time of a run."""
    rows = []
    for cname, make in (("cec", lambda s: CEC(s)), ("gpi", lambda s: GPI(s, progress=False))):
        for kind in ("exact", "mujoco"):
            psc = sc.replace(plant=kind)
            ctrl = make(psc)
            errs, unsafe, coll, wall = [], 0, 0, []
            for seed in range(seeds):
                t0 = time.perf_counter()
                m = simulate(psc, ctrl, seed=seed).metrics
                wall.append(time.perf_counter() - t0)
                errs.append(m["aligned"]["error_trans"] / m["steps"])
                unsafe += is_unsafe(m)
                coll += m["collisions"]
            rows.append(f"| {name} | {cname} | {kind} | {np.mean(errs):.3f} ± {np.std(errs):.3f} | "
                        f"{unsafe}/{seeds} | {coll} | {np.median(wall):.2f} |")
    return rows


def feedforward(sc: Scenario) -> np.ndarray:
    """Commands (N, 2) that carry the exact unicycle from r_k to r_{k+1}'s heading along the
    chord to r_{k+1}: ω = wrap(α_{k+1} − α_k)/Δ, v = ‖r_{k+1} − r_k‖ / (Δ·sinc(ωΔ/2)), clipped."""
    r = sc.ref(np.arange(sc.steps + 1))
    om = wrap(np.diff(r[:, 2])) / sc.dt
    v = np.linalg.norm(np.diff(r[:, :2], axis=0), axis=1) / (sc.dt * sinc(0.5 * sc.dt * om))
    return np.clip(np.column_stack([v, om]), sc.u_min, sc.u_max)


def replay(name: str, source: str, sc: Scenario) -> str:
    """Open-loop replay of one command sequence on the exact unicycle and on MuJoCo (no discs)."""
    if source == "feedforward":
        us, x0 = feedforward(sc), sc.ref(0)
    else:
        us, x0 = closed_loop(make_plant("exact", sc), sc)[1], np.array(sc.x0)
    xk = [x0]
    for u in us:
        xk.append(exact_step(xk[-1], u, sc.dt))
    xk = np.array(xk)
    plant = MujocoPlant(MujocoParams(), sc.dt, (), x0)
    xm = np.array([plant.pose] + [plant.step(u) for u in us])
    dev = np.linalg.norm(xm[:, :2] - xk[:, :2], axis=1)
    pred = exact_step(xm[:-1], us, sc.dt)
    one = np.linalg.norm(pred[:, :2] - xm[1:, :2], axis=1)
    one_th = np.abs(wrap(pred[:, 2] - xm[1:, 2]))
    return (f"| {name} | {source} | {dev.mean():.3f} / {dev.max():.3f} | {1000 * one.mean():.1f} / "
            f"{1000 * np.median(one):.1f} / {1000 * one.max():.1f} | {1000 * one_th.mean():.1f} |")


def tracking(name: str, sc: Scenario, seeds: int) -> list[str]:
    """The tracker closed around the exact unicycle and around MuJoCo (discs off and on)."""
    exact = make_plant("exact", sc)
    xk = closed_loop(exact, sc)[0]
    ws = [noise_sequence(sc, s, sc.steps) for s in range(seeds)]
    noisy_k = np.mean([tracking_error(sc, closed_loop(exact, sc, w)[0]) for w in ws])
    rows = [f"| {name} | exact | – | {tracking_error(sc, xk):.3f} | {noisy_k:.3f} | {clearance(sc, xk):.2f} |"]
    for discs in (False, True):
        plant = make_plant("mujoco", sc, discs)
        xm = closed_loop(plant, sc)[0]
        noisy = np.mean([tracking_error(sc, closed_loop(plant, sc, w)[0]) for w in ws])
        rows.append(f"| {name} | mujoco | {'yes' if discs else 'no'} | {tracking_error(sc, xm):.3f} "
                    f"| {noisy:.3f} | {clearance(sc, xm):.2f} |")
    return rows


def main(argv: list[str] | None = None) -> str:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeats", type=int, default=5, help="timed runs per plant (median)")
    ap.add_argument("--seeds", type=int, default=5, help="noisy closed-loop seeds 0..N-1")
    ap.add_argument("--out", help="also write the report (markdown) to this file")
    args = ap.parse_args(argv)
    import mujoco

    start = time.perf_counter()
    sc, c26 = Scenario.default(), course2026()
    p = MujocoParams()
    lines = [
        "# MuJoCo plant benchmark", "",
        f"Machine: {platform.processor() or platform.machine()}, {os.cpu_count()} cores (shared), "
        f"{platform.system()} {platform.release()}, Python {platform.python_version()}, mujoco {mujoco.__version__}.  ",
        f"Command: `python benchmarks/bench_mujoco.py {' '.join(argv if argv is not None else sys.argv[1:])}`  ",
        f"MuJoCo plant: default MujocoParams (physics step {p.timestep * 1000:g} ms, "
        f"{int(round(sc.dt / p.timestep))} steps per Δ = {sc.dt} s; footprint radius {p.footprint_radius:.2f} m).", "",
        "## Wall time of a 240-step run (default scenario, Δ = 0.5 s, `simulate` of the tracker)", "",
        f"Median of {args.repeats} runs (seeds 0..{args.repeats - 1}), seconds. Build: constructing the "
        "plant alone (MuJoCo: compile the generated MJCF and let the robot settle once). simulate: the "
        "whole run, plant construction, noise and metrics included. Ratio and added: vs the Euler plant.", "",
        "| plant | build s | simulate s | ratio vs euler | added s |",
        "|---|---|---|---|---|",
        *timing(sc, args.repeats), "",
        "## Model mismatch: MuJoCo vs the exact unicycle under the same commands", "",
        "Open-loop replay of one command sequence on both plants from the same start, MuJoCo without "
        "the discs (so that only the model differs). Commands: *feedforward*, the reference's own "
        "(v, ω) (smooth: what a good tracker applies), starting at r_0; *tracker*, those of the "
        "proportional tracker closed around the noise-free exact unicycle (saturating, jumping), "
        "starting at x0. Path deviation: ‖p_mujoco − p_exact‖ over the 241 states, mean / max (m). "
        "One-step error: ‖exact_step(x_k, u_k) − x_{k+1}‖ along the MuJoCo path, mean / median / max "
        "(mm), and its heading part (mrad, mean): what a controller's kinematic model mispredicts "
        "in one step (mostly the wheels' acceleration limit after a change of command).", "",
        "| scenario | commands | path deviation m | one-step mm | one-step heading mrad |",
        "|---|---|---|---|---|",
        replay("default", "feedforward", sc), replay("default", "tracker", sc),
        replay("course2026", "feedforward", c26), replay("course2026", "tracker", c26), "",
        "## Tracking error of the proportional tracker closed around each plant", "",
        "Mean per-step position error to the reference (m), noise-free and with the scenario's noise "
        f"(mean over seeds 0..{args.seeds - 1}, the same noise on each plant). Clearance: least "
        "centre-to-disc-edge distance of the noise-free path (m); the tracker ignores discs, and "
        f"where the clearance is below the footprint radius ({p.footprint_radius:.2f} m) MuJoCo's "
        "body runs into the cylinder (with discs): it is stopped, pushes or slides round it, and the "
        "tracker (which ignores discs) then loses the reference.", "",
        "| scenario | plant | discs in MuJoCo | error | noisy error | clearance m |",
        "|---|---|---|---|---|---|",
        *tracking("default", sc, args.seeds), *tracking("course2026", c26, args.seeds), "",
        "## CEC and GPI under model mismatch: MuJoCo vs the exact plant", "",
        "Defaults, planning with the exact unicycle on both plants; the scenario's noise, seeds "
        f"0..{args.seeds - 1} (the same noise on each plant). Error: mean per-step position error "
        "(aligned error_trans / steps, m), mean ± std over seeds. Unsafe: runs with a step in an "
        "inflated disc or outside the workspace. Disc steps: steps in an inflated disc, all seeds. "
        "Wall: median s per run (GPI's solve, once per plant and scenario, excluded).", "",
        "| scenario | controller | plant | error m | unsafe runs | disc steps | wall s |",
        "|---|---|---|---|---|---|---|",
        *controllers("default", sc, args.seeds), *controllers("course2026", c26, args.seeds), "",
        f"Total wall time {time.perf_counter() - start:.0f} s.",
    ]
    report = "\n".join(lines) + "\n"
    print(report)
    if args.out:
        os.makedirs(os.path.dirname(args.out) or ".", exist_ok=True)
        with open(args.out, "w", encoding="utf-8") as fh:
            fh.write(report)
    return report


if __name__ == "__main__":
    main()
