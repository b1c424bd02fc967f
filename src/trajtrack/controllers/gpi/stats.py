"""What a GPI solve reports of itself: its sweeps, residuals, times and memory."""

from __future__ import annotations

from dataclasses import dataclass

from ...records import Record


@dataclass(frozen=True)
class Residual(Record):
    """One sweep: its index, ``kind`` ("improve" or "evaluate"), ``residual`` max |ΔV| and the
    policy entries it ``changed`` (0 for an evaluation)."""

    sweep: int
    kind: str
    residual: float
    changed: int


@dataclass(frozen=True)
class Iteration(Record):
    """How GPI's iteration went: ``sweeps`` {improve, evaluate} counts, ``residuals`` per
    sweep, ``converged``."""

    sweeps: dict[str, int]
    residuals: tuple[Residual, ...]
    converged: bool


@dataclass(frozen=True)
class Sweeps(Iteration):
    """GPI's iteration (:func:`~trajtrack.controllers.gpi.solve.gpi`) and the seconds of
    ``setup`` (the kernel; for Ray: start-up and actors), ``improve`` and ``evaluate``."""

    setup: float
    improve: float
    evaluate: float


@dataclass(frozen=True)
class SolveTimes(Record):
    """Seconds: ``precompute`` (the model's tables), ``setup``, ``improve``, ``evaluate``,
    ``jit`` (compiling the kernels), ``solve`` (precompute + setup + improve + evaluate) and
    ``load`` (reading it from the cache; None when it was solved)."""

    precompute: float
    setup: float
    improve: float
    evaluate: float
    jit: float
    solve: float
    load: float | None = None


@dataclass(frozen=True)
class MemoryUse(Record):
    """Bytes: the model's ``tables``, the ``value`` and policy, and what an
    ``explicit_tensor`` of transitions would take."""

    tables: int
    value: int
    explicit_tensor: int


@dataclass(frozen=True)
class SolveStats(Iteration):
    """A solution's statistics: its iteration, ``time_s``, ``memory_bytes``,
    ``explicit_entries`` (the nonzero transitions an explicit tensor would hold) and
    ``cache`` ("hit", "miss" or "off")."""

    time_s: SolveTimes
    memory_bytes: MemoryUse
    explicit_entries: int
    cache: str
