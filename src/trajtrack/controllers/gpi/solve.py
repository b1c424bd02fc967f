"""Generalized policy iteration on the discretised model, and the solved policy.

One *improvement sweep* backs up every state with a minimisation over the controls; one
*evaluation sweep* backs up under the fixed policy. Both run backward over the periodic
time index (V_t from V_{t+1}, Gauss–Seidel in t: t = nt−1 reads the old V_0, every other
slice the freshly updated V_{t+1}), so one sweep contracts errors by about γ^nt. GPI
repeats an improvement sweep then m evaluation sweeps until an improvement sweep leaves
the policy unchanged and changes V by less than ``tol`` (m = 0 is value iteration).
After the last improvement sweep every slice but nt−1 satisfies the Bellman equation
exactly, and that one to within γ·tol.
"""

from __future__ import annotations

import json
import math
import time
from dataclasses import dataclass, replace
from pathlib import Path
from typing import Any, Iterable

import numpy as np

from ... import artefacts
from ... import validation as check
from ...errors import ConfigError
from ...fileio import atomic_write
from ...progress import bar as progress_bar
from ...scenario import Scenario
from . import cache as _cache
from .grid import Grid
from .kernels import make_kernel
from .memory import memory_estimate
from .model import Model, build_model
from .settings import SolverSettings
from .stats import MemoryUse, Residual, SolveStats, SolveTimes, Sweeps

# the scenario fields a policy depends on (not steps, x0 or the scenario's weights, which
# enter through the resolved weights; nor the plant, which enters as the kinematic model)
POLICY_FIELDS = ("dt", "sigma", "controls", "workspace", "obstacles", "robot_radius", "reference")


@dataclass(frozen=True)
class Solution:
    """A solved GPI problem.

    V (nt, ntheta, nx, ny) float64: the value at every grid state; policy (same shape)
    int32: flat control index k·nomega + l into (v[k], omega[l]); stats: how it was solved
    (or loaded); key: the cache key of the problem that produced it.
    """

    grid: Grid
    transitions: str
    V: np.ndarray
    policy: np.ndarray
    v: np.ndarray
    omega: np.ndarray
    stats: SolveStats
    key: str = ""

    def controls(self) -> np.ndarray:
        """The policy as controls (nt, ntheta, nx, ny, 2): (v, ω) in m/s and rad/s."""
        nw = len(self.omega)
        return np.stack([self.v[self.policy // nw], self.omega[self.policy % nw]], axis=-1)

    def save(self, path: str | Path) -> None:
        """Write to an .npz file atomically (temporary file, then os.replace)."""
        meta = {"grid": self.grid.to_dict(), "transitions": self.transitions, "stats": self.stats.to_dict(),
                "key": self.key, "format": _cache.FORMAT_VERSION}
        atomic_write(path, lambda f: np.savez(f, V=self.V, policy=self.policy, v=self.v, omega=self.omega,
                                              meta=np.array(json.dumps(meta, default=float))))

    @classmethod
    def load(cls, path: str | Path, key: str | None = None) -> "Solution":
        """Read a saved solution; ValueError if the file is corrupt, of another format
        version, inconsistent, or (with ``key``) was solved for another problem."""
        try:
            with np.load(Path(path), allow_pickle=False) as d:
                meta = json.loads(str(d["meta"]))
                arrays = {name: d[name] for name in ("V", "policy", "v", "omega")}
            grid = Grid.from_dict(meta["grid"])
        except Exception as exc:  # any failure to parse means a corrupt file
            raise ValueError(f"{path}: unreadable GPI solution ({type(exc).__name__}: {exc})") from None
        if meta.get("format") != _cache.FORMAT_VERSION:
            raise ValueError(f"{path}: format {meta.get('format')} != {_cache.FORMAT_VERSION}")
        if key is not None and meta.get("key") != key:
            raise ValueError(f"{path}: solved for another problem")
        V, policy = arrays["V"], arrays["policy"]
        n_u = len(arrays["v"]) * len(arrays["omega"])
        if (V.ndim != 4 or V.shape[1:] != (grid.ntheta, grid.nx, grid.ny) or policy.shape != V.shape
                or not np.all(np.isfinite(V)) or policy.min() < 0 or policy.max() >= n_u):
            raise ValueError(f"{path}: inconsistent arrays")
        return cls(grid, meta["transitions"], V, policy.astype(np.int32), arrays["v"], arrays["omega"],
                   SolveStats.from_dict(meta["stats"]), meta["key"])


def sweep(kernel, V: np.ndarray, policy: np.ndarray, improve: bool) -> tuple[float, int]:
    """One backward Gauss–Seidel sweep over t, in place. Returns (max |ΔV|, policy changes);
    max |ΔV| is inf or NaN where V is not finite."""
    nt, na = V.shape[:2]
    thetas = np.arange(na)
    delta, changed = 0.0, 0
    for t in range(nt - 1, -1, -1):
        V_next = V[(t + 1) % nt]
        if improve:
            Vt, Pt = kernel.improve(t, V_next, thetas, policy[t])
            changed += int(np.count_nonzero(Pt != policy[t]))
            policy[t] = Pt
        else:
            Vt = kernel.evaluate(t, V_next, thetas, policy[t])
        delta = float(np.maximum(delta, np.max(np.abs(Vt - V[t]))))   # NaN stays NaN
        V[t] = Vt
    return delta, changed


def gpi(model: Model, settings: SolverSettings | None = None,
        progress: bool = True) -> tuple[np.ndarray, np.ndarray, Sweeps]:
    """Run GPI on ``model`` from V = 0 with ``settings``' backend, evaluations, tol,
    max_iterations and workers; a sweep whose residual is not finite (V overflowed) ends it,
    unconverged. Returns (V, policy, how it went)."""
    s = settings or SolverSettings()
    t0 = time.perf_counter()
    if s.backend == "ray":
        from .distributed import RayKernel

        kernel = RayKernel(model, s.workers)
    else:
        kernel = make_kernel(s.backend, model)
    V = np.zeros(model.shape)
    policy = np.full(model.shape, -1, dtype=np.int32)
    history: list[Residual] = []
    times = {"setup": time.perf_counter() - t0, "improve": 0.0, "evaluate": 0.0}
    converged = False
    with progress_bar(s.max_iterations, "gpi", "improvement", progress, leave=False) as bar:
        for _ in range(s.max_iterations):
            t0 = time.perf_counter()
            delta, changed = sweep(kernel, V, policy, improve=True)
            times["improve"] += time.perf_counter() - t0
            history.append(Residual(len(history), "improve", delta, changed))
            bar.set_postfix(residual=f"{delta:.3g}", changed=changed)
            bar.update(1)
            if not math.isfinite(delta) or (changed == 0 and delta < s.tol):
                converged = math.isfinite(delta)
                break
            t0 = time.perf_counter()
            for _ in range(s.evaluations):
                delta, _ = sweep(kernel, V, policy, improve=False)
                history.append(Residual(len(history), "evaluate", delta, 0))
                if not delta >= s.tol:             # converged, or not finite
                    break
            times["evaluate"] += time.perf_counter() - t0
            if not math.isfinite(delta):
                break
    counts = {kind: sum(h.kind == kind for h in history) for kind in ("improve", "evaluate")}
    return V, policy, Sweeps(counts, tuple(history), converged, **times)


def problem_key(scenario: Scenario, settings: SolverSettings) -> str:
    """The cache key: the scenario fields the policy depends on and its kinematic model
    ("euler" or "exact"), the solver settings that determine it (not the backend) with the
    weights resolved, and the format version."""
    sc = scenario.to_dict()
    weights = settings.weights or scenario.weights
    return _cache.cache_key({"scenario": {k: sc[k] for k in POLICY_FIELDS}, "model": scenario.model,
                             "solver": settings.problem_dict(weights)})


def solve_policy(scenario: Scenario, settings: SolverSettings | None = None, *, cache: bool = True,
                 progress: bool = True, controller: str | None = None, **options: Any) -> Solution:
    """Solve the GPI problem of ``scenario`` (or load it from the cache).

    ``settings`` (:class:`SolverSettings`, default its defaults) with keyword ``options``
    on top; bad options raise ConfigError naming the option. ``cache``: read and write
    the cache (:mod:`~trajtrack.artefacts`; one that cannot be written is read, with a
    warning); ``progress``: a bar during the sweeps; ``controller``: who uses the solution
    ("gpi", "hybrid" or None), for the memory estimate (:func:`memory_estimate`), checked
    before anything is allocated. A problem whose costs or value are not finite (a grid too
    large for its weights) raises ConfigError naming ``grid``, and nothing is cached.

    ``Solution.stats``: a :class:`~trajtrack.controllers.gpi.stats.SolveStats`.
    """
    s = SolverSettings.make(settings, scenario, **options)
    check.fits_memory("grid", memory_estimate(scenario, s, controller), "this GPI grid")
    key = problem_key(scenario, s)
    name = _cache.file_name(key)
    found = artefacts.find(name, key) if cache else None
    sol = _load_cached(found, key) if found is not None else None
    if sol is not None:
        return sol
    folder = artefacts.store(private=False) if cache else None
    jit = warm_up(s.backend)
    with np.errstate(over="ignore", invalid="ignore"):      # overflow is checked for below, and refused
        t0 = time.perf_counter()
        model = build_model(scenario, s.grid, s.transitions, s.weights, s.collision_penalty, s.margin)
        precompute = time.perf_counter() - t0
        for what, costs in (("state cost", model.state_cost), ("collision penalty", model.penalty),
                            ("control cost", model.control_cost)):
            _finite(s.grid, what, costs)
        V, policy, run = gpi(model, s, progress)
    _finite(s.grid, "value", V, [h.residual for h in run.residuals])
    times = SolveTimes(precompute, run.setup, run.improve, run.evaluate, jit,
                       solve=precompute + run.setup + run.improve + run.evaluate)
    stats = SolveStats(run.sweeps, run.residuals, run.converged, times,
                       MemoryUse(model.nbytes, V.nbytes + policy.nbytes, model.explicit_bytes),
                       model.explicit_entries, "miss" if cache else "off")
    sol = Solution(s.grid, s.transitions, V, policy, model.v, model.omega, stats, key)
    if folder is not None:
        _store(sol, folder, name)
    return sol


def _finite(grid: Grid, what: str, values: np.ndarray, residuals: Iterable[float] = ()) -> None:
    """ConfigError naming ``grid`` unless ``values`` and ``residuals`` are all finite."""
    if not (np.isfinite(values).all() and all(map(math.isfinite, residuals))):
        raise ConfigError("grid", f"the GPI {what} is not finite on this grid (extent {grid.extent:g} m): the "
                                  "problem overflows; take a smaller grid.extent or smaller weights")


def _store(sol: Solution, folder: Path, name: str) -> None:
    """Publish ``sol`` as ``name`` in the cache ``folder``; a write that fails warns
    (:func:`~trajtrack.artefacts.unwritable`), the run goes on."""
    try:
        with artefacts.workspace(folder) as work:
            sol.save(work / name)
            artefacts.publish(work / name, folder / name, sol.key)
    except OSError as exc:
        artefacts.unwritable(folder, exc)


def _load_cached(path: Path, key: str) -> Solution | None:
    """The cached solution at ``path``, or None if it is corrupt or for another problem."""
    t0 = time.perf_counter()
    try:
        sol = Solution.load(path, key)
    except ValueError:
        return None  # recompute and overwrite
    times = replace(sol.stats.time_s, load=time.perf_counter() - t0)
    return replace(sol, stats=replace(sol.stats, cache="hit", time_s=times))


_WARM: set[str] = set()


def warm_up(backend: str) -> float:
    """Compile (or load from Numba's cache) the kernels of ``backend`` on a tiny model;
    returns the seconds spent (0 once warm)."""
    if backend != "numba" or backend in _WARM:
        return 0.0
    from ...references import Circle

    t0 = time.perf_counter()
    tiny = Scenario(reference=Circle(period=1.0), x0=(1.5, 0.0, 0.0))
    model = build_model(tiny, Grid(nx=3, ny=3, ntheta=3, nv=1, nomega=2), "interp")
    gpi(model, SolverSettings(evaluations=1, max_iterations=1), progress=False)
    _WARM.add(backend)
    return time.perf_counter() - t0
