"""The model written out explicitly, for small grids: its transition matrix and stage-cost
vector under one fixed control (the reference the kernels are tested against, and the
naive baseline of the benchmarks)."""

from __future__ import annotations

import numpy as np
import scipy.sparse as sp

from .model import Model


def _flat(model: Model, t, a, i, j) -> np.ndarray:
    nt, na, nx, ny = model.shape
    return ((t * na + a) * nx + i) * ny + j


def transition_matrix(model: Model, k: int, l: int) -> sp.csr_matrix:
    """Explicit transition matrix (N, N), N = nt·na·nx·ny in (t, θ̃, x, y) order, under the
    fixed control (v_k, ω_l). For small grids only (tests, the naive baseline)."""
    nt, na, nx, ny = model.shape
    rows, cols, vals = [], [], []
    t, a, i, j = np.meshgrid(np.arange(nt), np.arange(na), np.arange(nx), np.arange(ny), indexing="ij")
    for ka in range(model.th.w.shape[-1]):
        wa = model.th.w[t, a, l, ka]
        a2 = (model.th.lo[t, a, l] + ka) % na
        c = model.pos[k, l]
        for kx in range(model.x.w.shape[-1]):
            wx = model.x.w[t, a, c, i, kx]
            i2 = np.minimum(model.x.lo[t, a, c, i] + kx, nx - 1)
            for ky in range(model.y.w.shape[-1]):
                wy = model.y.w[t, a, c, j, ky]
                j2 = np.minimum(model.y.lo[t, a, c, j] + ky, ny - 1)
                p = wa * wx * wy
                keep = p != 0
                rows.append(_flat(model, t, a, i, j)[keep])
                cols.append(_flat(model, (t + 1) % nt, a2, i2, j2)[keep])
                vals.append(p[keep])
    N = nt * na * nx * ny
    return sp.csr_matrix((np.concatenate(vals), (np.concatenate(rows), np.concatenate(cols))), shape=(N, N))


def cost_vector(model: Model, k: int, l: int) -> np.ndarray:
    """Stage costs (N,) in (t, θ̃, x, y) order under control (v_k, ω_l)."""
    c = model.state_cost[None] + model.penalty[:, None] + model.control_cost[k, l]
    return c.reshape(-1)
