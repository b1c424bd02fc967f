"""The noise-free limit of a scenario: dynamic programming over a grid of positions.

:func:`lower_bound` relaxes the problem to a point that moves at most ``v`` ·Δ a step
(``v`` the larger of |v_min| and |v_max|; no heading, turn rate or noise) and keeps
``margin`` m off every obstacle grown by the robot's radius and off the workspace border
at its samples. Snapping such a path to the nearest cell centres moves each sample by at
most h/√2 (h the cell), so the grid problem with cost max(0, ‖c − r_t‖ − h/√2), a reach
of vΔ + √2·h a step and cells free at clearance margin − h/√2 is a relaxation of it: its
optimum is a true lower bound on the mean over t = 1..N of ‖p_t − r_t‖, p_0 = x_0
(``metrics.aligned.error_trans / steps`` of a noise-free run), not one up to the grid.

:func:`grid_path` solves the grid problem the other way round (cost ‖c − r_t‖, reach vΔ,
cells free at ``margin``): its path is one such point path, a witness that the map can
be followed, and its mean error an upper bound on the relaxation's optimum.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from . import validation as check
from .errors import ConfigError
from .problem import segment_clearance, unsafe_positions
from .records import Record
from .scenario import Scenario

MOST_BYTES = 2**30   # bytes: the stored values V_1..V_N of one solve (N × cells × 8)
SLACK = 1e-9         # m: rounding allowance, on the side that keeps each solve's claim


@dataclass(frozen=True)
class Bound(Record):
    """The solution of one grid problem.

    ``per_step`` (m): the least mean over t = 1..N of ‖p_t − r_t‖ (inf where no path
    exists); ``relaxed``: True for :func:`lower_bound` (a lower bound), False for
    :func:`grid_path` (the mean error of ``path`` itself); ``margin`` and ``cell`` (m): the
    clearance kept and the grid's cell; ``steps``: N; ``clearance`` (m): the least
    :func:`~trajtrack.problem.segment_clearance` along ``path`` (-inf without a path);
    ``path``: the optimal positions (N + 1, 2), p_0 = x_0 then cell centres, or None where
    no path exists (not in :meth:`to_dict`).
    """

    per_step: float
    relaxed: bool
    margin: float
    cell: float
    steps: int
    clearance: float = -math.inf
    path: np.ndarray | None = field(default=None, repr=False, compare=False)

    def __post_init__(self) -> None:
        if self.path is not None:
            path = np.array(self.path, dtype=float)
            if path.shape != (self.steps + 1, 2):
                raise ConfigError("path", f"must have shape ({self.steps + 1}, 2), got {path.shape}")
            path.setflags(write=False)
            check.set_fields(self, path=path)

    @property
    def feasible(self) -> bool:
        """Whether a path exists (``per_step`` is finite)."""
        return math.isfinite(self.per_step)

    def to_dict(self) -> dict:
        """The plain form, without the path."""
        out = super().to_dict()
        out.pop("path")
        return out


def lower_bound(scenario: Scenario, margin: float = 0.0, cell: float = 0.025) -> Bound:
    """The noise-free lower bound (m a step) on the mean error of any path that keeps
    ``margin`` m clear at its samples and moves at most vΔ a step, on a grid of ``cell`` m
    (module docstring). ConfigError naming ``margin`` or ``cell`` for a bad value, or
    ``cell`` for a grid whose values would need more than MOST_BYTES."""
    return _solve(scenario, margin, cell, relaxed=True)


def grid_path(scenario: Scenario, margin: float = 0.0, cell: float = 0.05) -> Bound:
    """The best path over cell centres of ``cell`` m that keeps ``margin`` m clear at its
    samples and moves at most vΔ a step (its segments are not checked: see ``clearance``)."""
    return _solve(scenario, margin, cell, relaxed=False)


def _solve(scenario: Scenario, margin: float, cell: float, relaxed: bool) -> Bound:
    """Backward dynamic programming V_t = cost_t + min over the footprint of V_{t+1}, then
    the path forward through the stored values."""
    check.instance("scenario", scenario, Scenario, "a trajtrack Scenario")
    margin = check.number("margin", margin, 0.0, check.MOST_LENGTH, what="a clearance in m, at least 0")
    cell = check.length("cell", cell)
    xs, ys, steps = _grid(scenario, cell)
    X, Y = np.meshgrid(xs, ys, indexing="ij")
    grid = np.stack([X, Y], axis=-1)
    snap = cell / math.sqrt(2) if relaxed else 0.0
    tol = SLACK if relaxed else -SLACK        # the relaxation errs wide, the witness narrow
    free = ~unsafe_positions(scenario, grid, margin - snap - tol)
    speed = max(abs(scenario.v_min), abs(scenario.v_max)) * scenario.dt
    reach = (speed + 2 * snap + tol) / cell
    offsets = _footprint(reach)
    refs = scenario.ref(np.arange(steps + 1))[:, :2]

    def cost(t: int) -> np.ndarray:
        gap = np.sqrt((xs - refs[t, 0])[:, None] ** 2 + (ys - refs[t, 1])[None, :] ** 2)
        return np.where(free, np.maximum(gap - snap, 0.0), np.inf)

    values = np.empty((steps,) + X.shape)
    values[-1] = cost(steps)
    for t in range(steps - 1, 0, -1):
        values[t - 1] = cost(t) + _erode(values[t], offsets)
    start = np.asarray(scenario.x0[:2])
    first = np.where(np.hypot(X - start[0], Y - start[1]) <= speed + snap + tol, values[0], np.inf)
    best = float(first.min())
    if not math.isfinite(best):
        return Bound(math.inf, relaxed, margin, cell, steps)
    cells = [np.unravel_index(int(np.argmin(first)), X.shape)]
    for t in range(1, steps):
        cells.append(_best_neighbour(values[t], cells[-1], offsets))
    path = np.vstack([start, [grid[c] for c in cells]])
    per_step = best / steps if relaxed else float(np.mean(np.hypot(*(path[1:] - refs[1:]).T)))
    clear = float(segment_clearance(scenario, path[:-1], path[1:]).min())
    return Bound(per_step, relaxed, margin, cell, steps, clear, path)


def _grid(scenario: Scenario, cell: float) -> tuple[np.ndarray, np.ndarray, int]:
    """Cell centres x_min + i·h covering the workspace along each axis, and N; ConfigError
    naming ``cell`` before a grid too large for MOST_BYTES is allocated."""
    x0, x1, y0, y1 = scenario.workspace
    nx, ny = (math.ceil((hi - lo) / cell - 1e-9) + 1 for lo, hi in ((x0, x1), (y0, y1)))
    steps = scenario.steps
    need = 8.0 * steps * nx * ny
    if need > MOST_BYTES:
        raise ConfigError("cell", f"a grid of {nx:,} × {ny:,} cells over {steps:,} steps needs "
                                  f"{need / 2**30:,.2f} GiB, more than the {MOST_BYTES / 2**30:g} GiB allowed; "
                                  f"choose a larger cell (now {cell:g} m)")
    return x0 + cell * np.arange(nx), y0 + cell * np.arange(ny), steps


def _footprint(reach: float) -> tuple[tuple[int, int], ...]:
    """Per row offset d = 0..k, (d, w): the cells (d, −w..w) within ``reach`` cells."""
    k = int(math.floor(max(reach, 0.0)))
    return tuple((d, int(math.floor(math.sqrt(max(reach * reach - d * d, 0.0))))) for d in range(k + 1))


def _erode(values: np.ndarray, offsets: tuple[tuple[int, int], ...]) -> np.ndarray:
    """The least of ``values`` (nx, ny) over the footprint about each cell (inf off the
    grid): running minima along y, widened a cell at a time, shifted along x per row offset."""
    n, m = values.shape
    widest = offsets[0][1]
    run = np.full((n, m + 2 * widest), np.inf)
    run[:, widest:widest + m] = values
    needed, rows = {w for _, w in offsets}, {}
    for w in range(widest + 1):          # run[:, c] is the least over padded columns c..c + 2w
        if w == 1:
            run = np.minimum(np.minimum(run[:, :-2], run[:, 1:-1]), run[:, 2:])
        elif w > 1:
            run = np.minimum(run[:, :-2], run[:, 2:])
        if w in needed:
            rows[w] = np.ascontiguousarray(run[:, widest - w:widest - w + m])
    out = np.full_like(values, np.inf)
    for d, w in offsets[:n]:
        np.minimum(out[:n - d], rows[w][d:], out=out[:n - d])
        if d:
            np.minimum(out[d:], rows[w][:n - d], out=out[d:])
    return out


def _best_neighbour(values: np.ndarray, at: tuple[int, int], offsets: tuple[tuple[int, int], ...]) -> tuple:
    """The cell of least value in the footprint about ``at``."""
    i, j = at
    lo_i, hi_i = max(i - len(offsets) + 1, 0), min(i + len(offsets), values.shape[0])
    w = offsets[0][1]
    lo_j, hi_j = max(j - w, 0), min(j + w + 1, values.shape[1])
    window = values[lo_i:hi_i, lo_j:hi_j].copy()
    di = np.arange(lo_i, hi_i)[:, None] - i
    dj = np.arange(lo_j, hi_j)[None, :] - j
    widths = np.array([ow for _, ow in offsets])
    window[np.abs(dj) > widths[np.abs(di)]] = np.inf
    a, b = np.unravel_index(int(np.argmin(window)), window.shape)
    return lo_i + int(a), lo_j + int(b)
