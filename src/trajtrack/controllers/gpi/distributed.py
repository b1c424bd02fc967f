"""The Ray backend of the GPI sweeps: each time slice's θ̃ nodes split over actors.

:class:`RayKernel` has the interface of the kernels in kernels.py, so :func:`solve.sweep`
drives it unchanged. The model goes to the object store once (actors map its tables
zero-copy); each backup puts V_{t+1} once, sends every actor the ref, its contiguous
piece of ``thetas`` and that piece's rows of the slice's policy (by value), and
concatenates the pieces in order. Each actor runs the Numba kernel with Numba's threads
capped at max(1, CPUs // actors).

Faults: an actor whose worker dies is restarted (its constructor rebuilds everything
from the model ref) and its pending call retried, up to ``TASK_RETRIES`` times each;
the results equal the in-process kernel's, since a backup depends only on its inputs.
The driver holds the model's ref for the kernel's lifetime, so a restart finds it (Ray
still logs once per process that constructor arguments live in the object store, ray#53727).
"""

from __future__ import annotations

import functools
import os

import numpy as np

from ...cluster import TASK_RETRIES, connect
from .kernels import EPS, NumbaKernel
from .model import Model


class ShardActor:
    """A Ray actor: the Numba kernel of ``model`` (from the object store), with ``threads``
    Numba threads.

    Stateless besides what the constructor gets, so a restarted actor is whole again.
    The kernels are compiled (or loaded from Numba's cache) here, not in the first sweep.
    """

    def __init__(self, model: Model, threads: int) -> None:
        import numba

        numba.set_num_threads(max(1, min(threads, numba.config.NUMBA_NUM_THREADS)))
        self.kernel = NumbaKernel(model)
        none = np.empty(0, dtype=np.int64)
        V0, P0 = np.zeros(model.shape[1:]), np.zeros((0,) + model.shape[2:], dtype=np.int32)
        self.improve(0, V0, none, P0)
        self.evaluate(0, V0, none, P0)

    def pid(self) -> int:
        """The worker's process id."""
        return os.getpid()

    @staticmethod
    def _args(V_next: np.ndarray, thetas: np.ndarray, rows: np.ndarray) -> tuple:
        """The kernel arguments; the policy ``rows`` (len(thetas), nx, ny) of the shard
        placed in a (ntheta, nx, ny) slice, as the kernels index it by θ̃ node."""
        thetas = np.asarray(thetas, dtype=np.int64)
        pol = np.zeros(V_next.shape, dtype=np.int32)
        pol[thetas] = rows
        return V_next, thetas, pol

    def improve(self, t: int, V_next: np.ndarray, thetas: np.ndarray, pol_rows: np.ndarray,
                eps: float = EPS) -> tuple[np.ndarray, np.ndarray]:
        """``NumbaKernel.improve`` on the shard ``thetas``: (V, policy), (len(thetas), nx, ny)."""
        return self.kernel.improve(t, *self._args(V_next, thetas, pol_rows), eps)

    def evaluate(self, t: int, V_next: np.ndarray, thetas: np.ndarray, pol_rows: np.ndarray) -> np.ndarray:
        """``NumbaKernel.evaluate`` on the shard ``thetas``: V, (len(thetas), nx, ny)."""
        return self.kernel.evaluate(t, *self._args(V_next, thetas, pol_rows))


@functools.cache
def _actor_class(ray):
    """ShardActor as a restartable Ray actor class (made once per process)."""
    return ray.remote(max_restarts=TASK_RETRIES, max_task_retries=TASK_RETRIES)(ShardActor)


class RayKernel:
    """Backups of a time slice by ``min(workers, ntheta)`` Ray actors (starts a local Ray
    instance with all CPUs if none is running). Construction waits for the actors."""

    def __init__(self, model: Model, workers: int = 2) -> None:
        self.ray = ray = connect()
        n = min(workers, model.grid.ntheta)
        threads = max(1, int(ray.cluster_resources().get("CPU", 1)) // n)
        self._model_ref = ray.put(model)  # kept: restarted actors read it again
        self.actors = [_actor_class(ray).remote(self._model_ref, threads) for _ in range(n)]
        self.pids()

    def pids(self) -> list[int]:
        """The actors' worker process ids."""
        return self.ray.get([a.pid.remote() for a in self.actors])

    def _map(self, method: str, t: int, V_next: np.ndarray, thetas: np.ndarray, pol: np.ndarray, *rest):
        V_ref = self.ray.put(V_next)
        shards = np.array_split(np.asarray(thetas, dtype=np.int64), len(self.actors))
        return self.ray.get([getattr(a, method).remote(t, V_ref, s, pol[s], *rest)
                             for a, s in zip(self.actors, shards)])

    def improve(self, t: int, V_next: np.ndarray, thetas: np.ndarray, pol_old: np.ndarray,
                eps: float = EPS) -> tuple[np.ndarray, np.ndarray]:
        """As ``NumbaKernel.improve``: V_next (ntheta, nx, ny), pol_old (ntheta, nx, ny) int32
        -> V, policy (len(thetas), nx, ny)."""
        parts = self._map("improve", t, V_next, thetas, pol_old, eps)
        return np.concatenate([v for v, _ in parts]), np.concatenate([p for _, p in parts])

    def evaluate(self, t: int, V_next: np.ndarray, thetas: np.ndarray, pol: np.ndarray) -> np.ndarray:
        """As ``NumbaKernel.evaluate``: V (len(thetas), nx, ny)."""
        return np.concatenate(self._map("evaluate", t, V_next, thetas, pol))
