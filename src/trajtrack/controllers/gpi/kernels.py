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
Numba kernel contracts each position factor c once (X_c V Y_cᵀ for every θ̃ node its
controls reach) and shares it among the controls with pos[k, l] = c (all ω under the Euler
model); it lays the reached nodes side by side, so each contraction's inner loop runs
over all of them at once. A factor with fewer controls than nodes (one control under the
exact model, whose window spans 2–3 nodes) instead sums each control's θ̃ window of
V_next first and contracts that one (nx, ny) sum.
"""

from __future__ import annotations

import numba as nb
import numpy as np

from .model import Model

EPS = 1e-12


def frozen(a: np.ndarray) -> np.ndarray:
    """A read-only view of ``a``. The Numba kernels take every input read-only, as Ray's
    object store hands arrays over, so a process compiles (or loads from Numba's cache) one
    specialisation of each, whether it solves locally or as a Ray actor."""
    view = np.asarray(a).view()
    view.setflags(write=False)
    return view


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
@nb.njit(cache=True, inline="always")
def _combine(dst, src, first, count, w, L):
    """dst[:L] = Σ_k w[k]·src[first + k, :L] over k < count, summed in k's order from 0."""
    for q in range(L):
        dst[q] = 0.0
    for k in range(count):
        wk, row = w[k], src[first + k]
        for q in range(L):
            dst[q] += wk * row[q]


@nb.njit(cache=True, inline="always")
def _position_contract(G, nr, xlo, xcnt, xw, ylo, ycnt, yw, T, Tt, MY, M):
    """M[r, j·nx + i] = (X G_r Yᵀ)[i, j] for the nr blocks G_r = G[:, r·ny:(r+1)·ny] side by
    side in G (nx, ≥ nr·ny); xlo, xcnt, xw (and y…): one position factor's windows."""
    nx, ny = xlo.shape[0], ylo.shape[0]
    for i in range(nx):
        _combine(T[i], G, xlo[i], xcnt[i], xw[i], nr * ny)
    for i in range(nx):
        for r in range(nr):
            for j in range(ny):
                Tt[j, r * nx + i] = T[i, r * ny + j]
    for j in range(ny):
        _combine(MY[j], Tt, ylo[j], ycnt[j], yw[j], nr * nx)
    for j in range(ny):
        for r in range(nr):
            M[r, j * nx:(j + 1) * nx] = MY[j, r * nx:(r + 1) * nx]


@nb.njit(cache=True, inline="always")
def _compare(u32, cu, base, M0, M1, M2, w0, w1, w2, best, arg, q_old, old):
    """Q = base + cu + ((w0·M0 + w1·M1) + w2·M2) of control u32 against the best so far; a
    missing term has weight 0, and 0·M or 1·Q changes nothing in a finite sum."""
    for p in range(base.shape[0]):
        q = base[p] + cu + ((w0 * M0[p] + w1 * M1[p]) + w2 * M2[p])
        b = best[p]
        arg[p] = u32 if q < b else arg[p]
        best[p] = min(q, b)
        q_old[p] = q if old[p] == u32 else q_old[p]


@nb.njit(parallel=True, cache=True)
def _improve_nb(t, V_next, thetas, xlo, xcnt, xw, ylo, ycnt, yw, tlo, tcnt, tw,
                scost, pen, ccost, pos, gamma, pol_old, eps, V_out, P_out):
    na, nx, ny = V_next.shape
    nv, nw = ccost.shape
    npos = xlo.shape[2]
    n = nx * ny
    for s in nb.prange(thetas.shape[0]):
        a = thetas[s]
        most = 0                              # the most θ̃ nodes one position factor reads
        for l in range(nw):
            most += tcnt[t, a, l]
        most = min(most, na)
        nodes = np.empty(most, dtype=np.int64)   # the θ̃ nodes of the factor in G, in order
        held = np.empty(most, dtype=np.int64)    # those G holds now
        nheld = 0
        slot = np.empty(na, dtype=np.int64)      # θ̃ node -> its row block in G and M
        G = np.empty((nx, most * ny))            # G[i, r·ny + j] = V_next[nodes[r], i, j]
        W = np.empty((nx, ny))                   # one control's θ̃ sum Σ Θ·V_next
        T = np.empty((nx, most * ny))            # X_c G
        Tt = np.empty((ny, most * nx))           # Tt[j, r·nx + i] = T[i, r·ny + j]
        MY = np.empty((ny, most * nx))           # Y_c Tt
        M = np.empty((most, n))                  # M[r, j·nx + i] = (X_c V_next[nodes[r]] Y_cᵀ)[i, j]
        Q = np.empty(n)
        base = np.empty(n)
        best = np.full(n, np.inf)
        arg = np.zeros(n, dtype=np.int32)
        q_old = np.full(n, np.inf)
        old = np.empty(n, dtype=np.int32)
        for i in range(nx):
            for j in range(ny):
                base[j * nx + i] = scost[a, i, j] + pen[t, i, j]
                old[j * nx + i] = pol_old[a, i, j]
        for c in range(npos):
            # the θ̃ nodes that the controls of factor c reach (every ω under Euler)
            slot[:] = -1
            nr = 0
            nu = 0
            for u in range(nv * nw):
                l = u % nw
                if pos[u // nw, l] != c:
                    continue
                nu += 1
                for ka in range(tcnt[t, a, l]):
                    a2 = (tlo[t, a, l] + ka) % na
                    if slot[a2] < 0:
                        slot[a2] = nr
                        nodes[nr] = a2
                        nr += 1
            if nr == 0:
                continue
            xl, xc, xwc = xlo[t, a, c], xcnt[t, a, c], xw[t, a, c]
            yl, yc, ywc = ylo[t, a, c], ycnt[t, a, c], yw[t, a, c]
            if nu < nr:
                # fewer controls than nodes (one ω per factor under the exact model): each
                # control's θ̃ sum Σ Θ·V_next first, then the one position contraction of it
                for u in range(nv * nw):
                    k = u // nw
                    l = u % nw
                    if pos[k, l] != c:
                        continue
                    W[:, :] = 0.0
                    for ka in range(tcnt[t, a, l]):
                        w = tw[t, a, l, ka]
                        a2 = (tlo[t, a, l] + ka) % na
                        for i in range(nx):
                            for j in range(ny):
                                W[i, j] += w * V_next[a2, i, j]
                    _position_contract(W, 1, xl, xc, xwc, yl, yc, ywc, T, Tt, MY, M)
                    _compare(np.int32(u), ccost[k, l], base, M[0], M[0], M[0], gamma, 0.0, 0.0,
                             best, arg, q_old, old)
                continue
            same = nr == nheld
            for r in range(nr):
                same = same and nodes[r] == held[r]
            if not same:
                for i in range(nx):
                    for r in range(nr):
                        for j in range(ny):
                            G[i, r * ny + j] = V_next[nodes[r], i, j]
                held[:nr] = nodes[:nr]
                nheld = nr
            _position_contract(G, nr, xl, xc, xwc, yl, yc, ywc, T, Tt, MY, M)
            for u in range(nv * nw):
                k = u // nw
                l = u % nw
                if pos[k, l] != c:
                    continue
                nk = tcnt[t, a, l]
                if nk <= 3:          # Q = γ Σ Θ M in the comparison
                    M0 = M[slot[tlo[t, a, l] % na]]
                    M1 = M[slot[(tlo[t, a, l] + min(1, nk - 1)) % na]]
                    M2 = M[slot[(tlo[t, a, l] + nk - 1) % na]]
                    w0 = gamma * tw[t, a, l, 0]
                    w1 = gamma * tw[t, a, l, 1] if nk > 1 else 0.0
                    w2 = gamma * tw[t, a, l, 2] if nk > 2 else 0.0
                else:                # Q = γ Σ Θ M first (every window has a node: ka = 0 sets Q)
                    for ka in range(nk):
                        w = gamma * tw[t, a, l, ka]
                        Mr = M[slot[(tlo[t, a, l] + ka) % na]]
                        if ka == 0:
                            for p in range(n):
                                Q[p] = w * Mr[p]
                        else:
                            for p in range(n):
                                Q[p] += w * Mr[p]
                    M0, M1, M2 = Q, Q, Q
                    w0, w1, w2 = 1.0, 0.0, 0.0
                _compare(np.int32(u), ccost[k, l], base, M0, M1, M2, w0, w1, w2, best, arg, q_old, old)
        for i in range(nx):
            for j in range(ny):
                p = j * nx + i
                if q_old[p] <= best[p] + eps * max(1.0, abs(best[p])):
                    V_out[s, i, j] = q_old[p]
                    P_out[s, i, j] = old[p]
                else:
                    V_out[s, i, j] = best[p]
                    P_out[s, i, j] = arg[p]


@nb.njit(parallel=True, cache=True)
def _evaluate_nb(t, V_next, thetas, xlo, xcnt, xw, ylo, ycnt, yw, tlo, tcnt, tw,
                 scost, pen, ccost, pos, gamma, pol, V_out):
    na, nx, ny = V_next.shape
    nw = ccost.shape[1]
    Kx, Ky = xw.shape[-1], yw.shape[-1]
    Vf = V_next.reshape(-1)
    for s in nb.prange(thetas.shape[0]):
        a = thetas[s]
        xlo_, xcnt_, xwf = xlo[t, a], xcnt[t, a], xw[t, a].reshape(-1)
        ylo_, ycnt_, ywf = ylo[t, a], ycnt[t, a], yw[t, a].reshape(-1)
        tlo_, tcnt_, tw_ = tlo[t, a], tcnt[t, a], tw[t, a]
        for i in range(nx):
            for j in range(ny):
                u = pol[a, i, j]
                k = u // nw
                l = u % nw
                c = pos[k, l]
                # flat unsigned offsets: no negative-index handling in the inner loops
                xw0 = np.uint64((c * nx + i) * Kx)
                yw0 = np.uint64((c * ny + j) * Ky)
                row0 = np.uint64(xlo_[c, i])
                col0 = np.uint64(ylo_[c, j])
                xc, yc = np.uint64(xcnt_[c, i]), np.uint64(ycnt_[c, j])
                acc = 0.0
                for ka in range(tcnt_[l]):
                    a2 = (tlo_[l] + ka) % na
                    wa = tw_[l, ka]
                    for kx in range(xc):
                        wax = wa * xwf[xw0 + kx]
                        v0 = np.uint64(a2 * nx * ny) + (row0 + kx) * np.uint64(ny) + col0
                        for ky in range(yc):
                            acc += wax * ywf[yw0 + ky] * Vf[v0 + ky]
                V_out[s, i, j] = scost[a, i, j] + pen[t, i, j] + ccost[k, l] + gamma * acc


class NumbaKernel:
    """The fused, parallel (prange over the θ̃ shard) Numba kernels; inputs passed read-only
    (:func:`frozen`)."""

    def __init__(self, model: Model) -> None:
        self.m = model
        self.tables = tuple(frozen(a) for a in _tables(model))

    def improve(self, t: int, V_next: np.ndarray, thetas: np.ndarray, pol_old: np.ndarray,
                eps: float = EPS) -> tuple[np.ndarray, np.ndarray]:
        shape = (len(thetas),) + V_next.shape[1:]
        V_out, P_out = np.empty(shape), np.empty(shape, dtype=np.int32)
        _improve_nb(t, frozen(V_next), frozen(np.asarray(thetas, dtype=np.int64)), *self.tables, self.m.gamma,
                    frozen(pol_old), eps, V_out, P_out)
        return V_out, P_out

    def evaluate(self, t: int, V_next: np.ndarray, thetas: np.ndarray, pol: np.ndarray) -> np.ndarray:
        V_out = np.empty((len(thetas),) + V_next.shape[1:])
        _evaluate_nb(t, frozen(V_next), frozen(np.asarray(thetas, dtype=np.int64)), *self.tables, self.m.gamma,
                     frozen(pol), V_out)
        return V_out


BACKENDS = {"numpy": NumpyKernel, "numba": NumbaKernel}


def make_kernel(backend: str, model: Model):
    """The kernel object of ``backend`` ("numba" or "numpy") for ``model``."""
    return BACKENDS[backend](model)
