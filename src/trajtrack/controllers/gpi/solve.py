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

import importlib.util
import json
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from ...errors import ConfigError
from ...fileio import atomic_write
from ...scenario import Scenario, Weights
from . import cache as _cache
from .grid import Grid, resolve_grid
from .kernels import BACKENDS, make_kernel
from .model import SCHEMES, Model, build_model

DEFAULTS: dict[str, Any] = {
    "grid": "default", "transitions": "interp", "backend": "numba", "evaluations": 4,
    "tol": 1e-3, "max_iterations": 50, "collision_penalty": 100.0, "margin": 0.0, "workers": 2,
}
SOLVER_BACKENDS = (*BACKENDS, "ray")  # "ray": the numba kernel on θ̃-sharded Ray actors


@dataclass
class Solution:
    """A solved GPI problem.

    V (nt, ntheta, nx, ny) float64: the value at every grid state; policy (same shape)
    int32: flat control index k·nomega + l into (v[k], omega[l]); stats: see
    :func:`solve_policy`; key: the cache key of the problem that produced it.
    """

    grid: Grid
    transitions: str
    V: np.ndarray
    policy: np.ndarray
    v: np.ndarray
    omega: np.ndarray
    stats: dict[str, Any] = field(default_factory=dict)
    key: str = ""

    def controls(self) -> np.ndarray:
        """The policy as controls (nt, ntheta, nx, ny, 2): (v, ω) in m/s and rad/s."""
        nw = len(self.omega)
        return np.stack([self.v[self.policy // nw], self.omega[self.policy % nw]], axis=-1)

    def save(self, path: str | Path) -> None:
        """Write to an .npz file atomically (temporary file, then os.replace)."""
        meta = {"grid": self.grid.to_dict(), "transitions": self.transitions, "stats": self.stats,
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
                   meta["stats"], meta["key"])


def validate_options(grid: Any, transitions: str, backend: str, evaluations: int, tol: float,
                     max_iterations: int, collision_penalty: float, margin: float,
                     workers: int = DEFAULTS["workers"]) -> Grid:
    """Check the solver options (ConfigError naming the option); return the resolved grid."""
    g = resolve_grid(grid)
    if transitions not in SCHEMES:
        raise ConfigError("transitions", f"must be one of {', '.join(SCHEMES)}, got {transitions!r}")
    if backend not in SOLVER_BACKENDS:
        raise ConfigError("backend", f"must be one of {', '.join(SOLVER_BACKENDS)}, got {backend!r}")
    if backend == "ray" and importlib.util.find_spec("ray") is None:
        raise ConfigError("backend", "ray needs Ray: pip install 'trajtrack[ray]'")
    for name, value, least in (("evaluations", evaluations, 0), ("max_iterations", max_iterations, 1),
                               ("workers", workers, 1)):
        if isinstance(value, bool) or not isinstance(value, int) or value < least:
            raise ConfigError(name, f"must be an integer >= {least}, got {value!r}")
    for name, value in (("tol", tol), ("collision_penalty", collision_penalty), ("margin", margin)):
        if isinstance(value, bool) or not isinstance(value, (int, float)) or not np.isfinite(value):
            raise ConfigError(name, f"must be a finite number, got {value!r}")
    if tol <= 0:
        raise ConfigError("tol", f"must be positive, got {tol}")
    if collision_penalty < 0 or margin < 0:
        raise ConfigError("collision_penalty" if collision_penalty < 0 else "margin", "must be non-negative")
    return g


def sweep(kernel, V: np.ndarray, policy: np.ndarray, improve: bool) -> tuple[float, int]:
    """One backward Gauss–Seidel sweep over t, in place. Returns (max |ΔV|, policy changes)."""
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
        delta = max(delta, float(np.max(np.abs(Vt - V[t]))))
        V[t] = Vt
    return delta, changed


def gpi(model: Model, backend: str = "numba", evaluations: int = 4, tol: float = 1e-3,
        max_iterations: int = 50, progress: bool = True,
        workers: int = DEFAULTS["workers"]) -> tuple[np.ndarray, np.ndarray, dict[str, Any]]:
    """Run GPI on ``model`` from V = 0 (``workers``: Ray actors, with backend "ray" only).
    Returns (V, policy, stats) with stats keys sweeps {improve, evaluate}, residuals
    [{sweep, kind, residual, changed}], converged, time_s {setup (kernel; for Ray: start-up
    and actors), improve, evaluate}."""
    t0 = time.perf_counter()
    if backend == "ray":
        from .distributed import RayKernel

        kernel = RayKernel(model, workers)
    else:
        kernel = make_kernel(backend, model)
    setup = time.perf_counter() - t0
    V = np.zeros(model.shape)
    policy = np.full(model.shape, -1, dtype=np.int32)
    history: list[dict[str, Any]] = []
    times = {"setup": setup, "improve": 0.0, "evaluate": 0.0}
    counts = {"improve": 0, "evaluate": 0}
    converged = False
    bar = _bar(max_iterations) if progress else None
    for _ in range(max_iterations):
        t0 = time.perf_counter()
        delta, changed = sweep(kernel, V, policy, improve=True)
        times["improve"] += time.perf_counter() - t0
        counts["improve"] += 1
        history.append({"sweep": len(history), "kind": "improve", "residual": delta, "changed": changed})
        if bar is not None:
            bar.set_postfix(residual=f"{delta:.3g}", changed=changed)
            bar.update(1)
        if changed == 0 and delta < tol:
            converged = True
            break
        t0 = time.perf_counter()
        for _ in range(evaluations):
            delta, _ = sweep(kernel, V, policy, improve=False)
            history.append({"sweep": len(history), "kind": "evaluate", "residual": delta, "changed": 0})
            counts["evaluate"] += 1
            if delta < tol:
                break
        times["evaluate"] += time.perf_counter() - t0
    if bar is not None:
        bar.close()
    return V, policy, {"sweeps": counts, "residuals": history, "converged": converged, "time_s": times}


def _bar(total: int):
    from tqdm.auto import tqdm

    return tqdm(total=total, desc="gpi", unit="improvement", leave=False)


def problem_key(scenario: Scenario, grid: Grid, transitions: str, weights: Weights, evaluations: int,
                tol: float, max_iterations: int, collision_penalty: float, margin: float) -> str:
    """The cache key: everything that determines the solution (not the backend)."""
    return _cache.cache_key({
        "scenario": scenario.to_dict(), "grid": grid.to_dict(), "transitions": transitions,
        "weights": weights.to_dict(), "evaluations": evaluations, "tol": tol,
        "max_iterations": max_iterations, "collision_penalty": collision_penalty, "margin": margin})


def solve_policy(scenario: Scenario, grid: Grid | str | Path = DEFAULTS["grid"],
                 transitions: str = DEFAULTS["transitions"], backend: str = DEFAULTS["backend"],
                 evaluations: int = DEFAULTS["evaluations"], tol: float = DEFAULTS["tol"],
                 max_iterations: int = DEFAULTS["max_iterations"], weights: Weights | None = None,
                 collision_penalty: float = DEFAULTS["collision_penalty"], margin: float = DEFAULTS["margin"],
                 cache: bool = True, progress: bool = True, workers: int = DEFAULTS["workers"]) -> Solution:
    """Solve the GPI problem of ``scenario`` (or load it from the cache).

    ``grid``: "default", "fine", a Grid or a .toml path; ``transitions``: "gaussian" or
    "interp"; ``backend``: "numba", "numpy" or "ray" (the numba kernel on ``workers`` Ray
    actors, each backing up a θ̃ shard of every slice; ``workers`` is ignored otherwise;
    the result equals "numba"'s and shares its cache entry); ``evaluations``: m,
    evaluation sweeps per improvement; ``tol``: stop when an improvement sweep changes no control and V by less
    than tol; ``weights``: cost weights (default: the scenario's); ``collision_penalty``
    added to the stage cost where p̃ + r_t lies within ``margin`` m of a disc or of the
    workspace border. Bad options raise ConfigError naming the option.

    ``Solution.stats``: sweeps, residuals, converged, time_s {precompute, setup, improve,
    evaluate, jit, solve (precompute + setup + improve + evaluate), load}, memory_bytes
    {tables, value, explicit_tensor}, explicit_entries, cache ("hit", "miss", "off").
    """
    g = validate_options(grid, transitions, backend, evaluations, tol, max_iterations, collision_penalty, margin,
                         workers)
    w = weights or scenario.weights
    key = problem_key(scenario, g, transitions, w, evaluations, tol, max_iterations, collision_penalty, margin)
    path = _cache.cache_path(key)
    if cache and path.is_file():
        t0 = time.perf_counter()
        try:
            sol = Solution.load(path, key)
        except ValueError:
            pass  # corrupt or mismatched: recompute and overwrite
        else:
            sol.stats = {**sol.stats, "cache": "hit"}
            sol.stats["time_s"] = {**sol.stats["time_s"], "load": time.perf_counter() - t0}
            return sol
    jit = warm_up(backend)
    t0 = time.perf_counter()
    model = build_model(scenario, g, transitions, w, collision_penalty, margin)
    precompute = time.perf_counter() - t0
    V, policy, stats = gpi(model, backend, evaluations, tol, max_iterations, progress, workers)
    t = stats["time_s"]
    stats["time_s"] = {"precompute": precompute, **t, "jit": jit,
                       "solve": precompute + t["setup"] + t["improve"] + t["evaluate"]}
    stats["memory_bytes"] = {"tables": model.nbytes, "value": V.nbytes + policy.nbytes,
                             "explicit_tensor": model.explicit_bytes}
    stats["explicit_entries"] = model.explicit_entries
    stats["cache"] = "miss" if cache else "off"
    sol = Solution(g, transitions, V, policy, model.v, model.omega, stats, key)
    if cache:
        sol.save(path)
    return sol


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
    gpi(model, backend, evaluations=1, max_iterations=1, progress=False)
    _WARM.add(backend)
    return time.perf_counter() - t0
