"""Backup kernels over one time slice: a NumPy reference and a fused Numba fast path.

Both operate on a *shard* of one time slice t: the θ̃ nodes ``thetas`` (int64 array),
given the next slice's values ``V_next`` (ntheta, nx, ny). They return arrays of shape
(len(thetas), nx, ny), so a distributed backend can give each worker a θ̃ shard and
broadcast V_{t+1} per slice.

- ``improve``: V(t, a, i, j) = min over (k, l) of c + γ E[V_next(successor)], with the
  policy (flat control index k·nomega + l, int32). Ties keep the previous policy: the old
  control stays unless another is better by more than ``eps``·max(1, |V|).
- ``evaluate``: the same backup under a fixed policy.

The improvement exploits the separable factors (see model.py): for each ω the θ̃
contraction W_l = Σ Θ·V_next is shared by all v; then X (rows) and Y (columns) are
applied per (v, ω), costing nx·ny·(Kx + Ky) per control instead of nx·ny·Kx·Ky·Kθ. The
Numba kernel contracts each position factor c once (X_c V Y_cᵀ for every reachable θ̃
node) and shares it among the controls with pos[k, l] = c (all ω under the Euler model).
"""

from __future__ import annotations

import numba as nb
import numpy as np

from .model import Model

EPS = 1e-12


def _tables(m: Model) -> tuple:
    return (m.x.lo, m.x.cnt, m.x.w, m.y.lo, m.y.cnt, m.y.w, m.th.lo, m.th.cnt, m.th.w,
            m.state_cost, m.penalty, m.control_cost, m.pos)


# ---------------------------------------------------------------- NumPy reference
class NumpyKernel:
    """Vectorised NumPy backups over a θ̃ shard (the reference implementation)."""

    def __init__(self, model: Model) -> None:
        self.m = model

    def _position(self, f, t, s, k, W, axis: int):
        """Apply the position factor ``f`` (m.x: axis 1, m.y: axis 2) number k (pos[k, l]
        of a control) to W (S, nx, ny) -> (S, nx, ny)."""
        n = W.shape[axis]
        si = np.arange(len(s))[:, None, None]
        out = np.zeros_like(W)
        for kk in range(f.w.shape[-1]):
            i2 = np.minimum(f.lo[t, s, k] + kk, n - 1)                     # (S, n)
            w = f.w[t, s, k, :, kk]
            if axis == 1:
                out += w[..., None] * W[si, i2[..., None], np.arange(W.shape[2])]
            else:
                out += w[:, None, :] * W[si, np.arange(W.shape[1])[:, None], i2[:, None, :]]
        return out

    def _theta(self, t, s, l, V_next):
        m = self.m
        na = V_next.shape[0]
        out = np.zeros((len(s),) + V_next.shape[1:])
        for ka in range(m.th.w.shape[-1]):
            a2 = (m.th.lo[t, s, l] + ka) % na
            out += m.th.w[t, s, l, ka][:, None, None] * V_next[a2]
        return out

    def improve(self, t: int, V_next: np.ndarray, thetas: np.ndarray, pol_old: np.ndarray,
                eps: float = EPS) -> tuple[np.ndarray, np.ndarray]:
        """Bellman backup with minimisation; pol_old (ntheta, nx, ny) int32 (−1: none)."""
        m = self.m
        nv, nw = m.control_cost.shape
        base = m.state_cost[thetas] + m.penalty[t]
        best = np.full(base.shape, np.inf)
        arg = np.zeros(base.shape, dtype=np.int32)
        old = pol_old[thetas]
        q_old = np.full(base.shape, np.inf)
        for l in range(nw):
            W = self._theta(t, thetas, l, V_next)
            for k in range(nv):
                c = m.pos[k, l]
                XW = self._position(m.x, t, thetas, c, W, 1)
                q = base + m.control_cost[k, l] + m.gamma * self._position(m.y, t, thetas, c, XW, 2)
                u = k * nw + l
                better = q < best
                best = np.where(better, q, best)
                arg = np.where(better, u, arg)
                q_old = np.where(old == u, q, q_old)
        keep = q_old <= best + eps * np.maximum(1.0, np.abs(best))
        return np.where(keep, q_old, best), np.where(keep, old, arg).astype(np.int32)

    def evaluate(self, t: int, V_next: np.ndarray, thetas: np.ndarray, pol: np.ndarray) -> np.ndarray:
        """Backup under the fixed policy pol (ntheta, nx, ny) int32."""
        m = self.m
        na, nx, ny = V_next.shape
        nw = m.control_cost.shape[1]
        u = pol[thetas]
        k, l = u // nw, u % nw
        c = m.pos[k, l]
        s = thetas[:, None, None]
        i = np.arange(nx)[None, :, None]
        j = np.arange(ny)[None, None, :]
        acc = np.zeros(u.shape)
        for ka in range(m.th.w.shape[-1]):
            wa = m.th.w[t, s, l, ka]
            a2 = (m.th.lo[t, s, l] + ka) % na
            for kx in range(m.x.w.shape[-1]):
                wax = wa * m.x.w[t, s, c, i, kx]
                i2 = np.minimum(m.x.lo[t, s, c, i] + kx, nx - 1)
                for ky in range(m.y.w.shape[-1]):
                    j2 = np.minimum(m.y.lo[t, s, c, j] + ky, ny - 1)
                    acc += wax * m.y.w[t, s, c, j, ky] * V_next[a2, i2, j2]
        return m.state_cost[thetas] + m.penalty[t] + m.control_cost[k, l] + m.gamma * acc


# ---------------------------------------------------------------- Numba fast path
@nb.njit(parallel=True, cache=True)
def _improve_nb(t, V_next, thetas, xlo, xcnt, xw, ylo, ycnt, yw, tlo, tcnt, tw,
                scost, pen, ccost, pos, gamma, pol_old, eps, V_out, P_out):
    na, nx, ny = V_next.shape
    nv, nw = ccost.shape
    npos = xlo.shape[2]
    for s in nb.prange(thetas.shape[0]):
        a = thetas[s]
        # the θ̃ nodes any ω reaches from a, and their slots in M
        slot = np.full(na, -1, dtype=np.int64)
        reach = np.empty(na, dtype=np.int64)
        nr = 0
        for l in range(nw):
            for ka in range(tcnt[t, a, l]):
                a2 = (tlo[t, a, l] + ka) % na
                if slot[a2] < 0:
                    slot[a2] = nr
                    reach[nr] = a2
                    nr += 1
        M = np.empty((nr, ny, nx))            # M[r] = (X_c V_next[reach[r]] Y_cᵀ)ᵀ
        T = np.empty((nx, ny))
        Tt = np.empty((ny, nx))
        Q = np.empty((ny, nx))
        base = np.empty((ny, nx))
        best = np.full((ny, nx), np.inf)
        arg = np.zeros((ny, nx), dtype=np.int32)
        q_old = np.full((ny, nx), np.inf)
        old = np.empty((ny, nx), dtype=np.int32)
        for i in range(nx):
            for j in range(ny):
                base[j, i] = scost[a, i, j] + pen[t, i, j]
                old[j, i] = pol_old[a, i, j]
        for c in range(npos):
            for r in range(nr):
                a2 = reach[r]
                for i in range(nx):
                    lo = xlo[t, a, c, i]
                    for j in range(ny):
                        T[i, j] = 0.0
                    for kx in range(xcnt[t, a, c, i]):
                        w = xw[t, a, c, i, kx]
                        for j in range(ny):
                            T[i, j] += w * V_next[a2, lo + kx, j]
                for i in range(nx):
                    for j in range(ny):
                        Tt[j, i] = T[i, j]
                for j in range(ny):
                    lo = ylo[t, a, c, j]
                    for i in range(nx):
                        M[r, j, i] = 0.0
                    for ky in range(ycnt[t, a, c, j]):
                        w = yw[t, a, c, j, ky]
                        for i in range(nx):
                            M[r, j, i] += w * Tt[lo + ky, i]
            for u in range(nv * nw):
                k = u // nw
                l = u % nw
                if pos[k, l] != c:
                    continue
                cu = ccost[k, l]
                for j in range(ny):
                    for i in range(nx):
                        Q[j, i] = 0.0
                for ka in range(tcnt[t, a, l]):
                    w = gamma * tw[t, a, l, ka]
                    r = slot[(tlo[t, a, l] + ka) % na]
                    for j in range(ny):
                        for i in range(nx):
                            Q[j, i] += w * M[r, j, i]
                for j in range(ny):
                    for i in range(nx):
                        q = base[j, i] + cu + Q[j, i]
                        if q < best[j, i]:
                            best[j, i] = q
                            arg[j, i] = u
                        if u == old[j, i]:
                            q_old[j, i] = q
        for i in range(nx):
            for j in range(ny):
                if q_old[j, i] <= best[j, i] + eps * max(1.0, abs(best[j, i])):
                    V_out[s, i, j] = q_old[j, i]
                    P_out[s, i, j] = old[j, i]
                else:
                    V_out[s, i, j] = best[j, i]
                    P_out[s, i, j] = arg[j, i]


@nb.njit(parallel=True, cache=True)
def _evaluate_nb(t, V_next, thetas, xlo, xcnt, xw, ylo, ycnt, yw, tlo, tcnt, tw,
                 scost, pen, ccost, pos, gamma, pol, V_out):
    na, nx, ny = V_next.shape
    nw = ccost.shape[1]
    for s in nb.prange(thetas.shape[0]):
        a = thetas[s]
        for i in range(nx):
            for j in range(ny):
                u = pol[a, i, j]
                k = u // nw
                l = u % nw
                c = pos[k, l]
                acc = 0.0
                for ka in range(tcnt[t, a, l]):
                    a2 = (tlo[t, a, l] + ka) % na
                    wa = tw[t, a, l, ka]
                    for kx in range(xcnt[t, a, c, i]):
                        i2 = xlo[t, a, c, i] + kx
                        wax = wa * xw[t, a, c, i, kx]
                        lo = ylo[t, a, c, j]
                        for ky in range(ycnt[t, a, c, j]):
                            acc += wax * yw[t, a, c, j, ky] * V_next[a2, i2, lo + ky]
                V_out[s, i, j] = scost[a, i, j] + pen[t, i, j] + ccost[k, l] + gamma * acc


class NumbaKernel:
    """The fused, parallel (prange over the θ̃ shard) Numba kernels."""

    def __init__(self, model: Model) -> None:
        self.m = model
        self.tables = _tables(model)

    def improve(self, t: int, V_next: np.ndarray, thetas: np.ndarray, pol_old: np.ndarray,
                eps: float = EPS) -> tuple[np.ndarray, np.ndarray]:
        shape = (len(thetas),) + V_next.shape[1:]
        V_out, P_out = np.empty(shape), np.empty(shape, dtype=np.int32)
        _improve_nb(t, V_next, np.asarray(thetas, dtype=np.int64), *self.tables, self.m.gamma,
                    pol_old, eps, V_out, P_out)
        return V_out, P_out

    def evaluate(self, t: int, V_next: np.ndarray, thetas: np.ndarray, pol: np.ndarray) -> np.ndarray:
        V_out = np.empty((len(thetas),) + V_next.shape[1:])
        _evaluate_nb(t, V_next, np.asarray(thetas, dtype=np.int64), *self.tables, self.m.gamma, pol, V_out)
        return V_out


BACKENDS = {"numpy": NumpyKernel, "numba": NumbaKernel}


def make_kernel(backend: str, model: Model):
    """The kernel object of ``backend`` ("numba" or "numpy") for ``model``."""
    return BACKENDS[backend](model)
