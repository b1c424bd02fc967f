"""Transition windows of one axis: where a noisy mean lands on a grid's nodes.

A window is a run of consecutive nodes: ``lo`` (first node, int32), ``cnt`` (length,
int32) and ``w`` (weights, float64, zero-padded to the longest window K). Position
windows are clamped to the grid (mass leaving it lands on its border node); θ̃ windows
wrap modulo the node count.

Schemes: ``gaussian``: the 3 nodes around the nearest node to the mean, weighted by the
N(mean, σ²) likelihood and normalised (beyond the border, virtual nodes one border
spacing out whose mass is put on the border node); ``interp``: the expectation, over the
noise, of the piecewise-linear (hat function) interpolation weights of the mean — the
multilinear cell weights widened by the noise — over the window of nodes that brackets
mean ± 4σ (tail mass beyond the window lands on its end nodes).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numba as nb
import numpy as np

from ...errors import ConfigError
from .grid import nearest_index

SCHEMES = ("gaussian", "interp")
TAIL_SIGMAS = 4.0
EDGE_TOL = 1e-9        # a window's end this close to a node (m or rad) is "uncertain"
_SQRT_2PI = math.sqrt(2 * math.pi)


@dataclass(frozen=True)
class Factor:
    """The transition factor of one axis (p̃x, p̃y or θ̃): windows lo, cnt (shape S, int32)
    and weights w (S + (K,), float64)."""

    lo: np.ndarray
    cnt: np.ndarray
    w: np.ndarray

    @property
    def nbytes(self) -> int:
        return self.lo.nbytes + self.cnt.nbytes + self.w.nbytes


@nb.njit(cache=True)
def ndtr(x: float) -> float:
    """Φ(x), the standard normal CDF (Cephes' ndtr on libm's erf/erfc)."""
    y = x * 0.7071067811865476
    z = abs(y)
    if z < 0.7071067811865476:
        return 0.5 + 0.5 * math.erf(y)
    r = 0.5 * math.erfc(z)
    return 1.0 - r if y > 0 else r


@nb.njit(cache=True)
def _ramp_mean(mu: float, z: float, sigma: float) -> float:
    """E[(X − z)⁺] for X ~ N(mu, sigma²)."""
    d = mu - z
    if sigma == 0:
        return max(d, 0.0)
    s = d / sigma
    return d * ndtr(s) + sigma * math.exp(-0.5 * s * s) / _SQRT_2PI


@nb.njit(cache=True)
def _search(nodes, x, right):
    """(i, near): i = np.searchsorted(nodes, x, side="right" if right else "left"), near
    whether x lies within EDGE_TOL of nodes[i − 1] or nodes[i]."""
    lo, hi = 0, nodes.shape[0]
    while lo < hi:
        mid = (lo + hi) // 2
        if nodes[mid] < x or (right and nodes[mid] == x):
            lo = mid + 1
        else:
            hi = mid
    return lo, (lo > 0 and x - nodes[lo - 1] <= EDGE_TOL) or (lo < nodes.shape[0] and nodes[lo] - x <= EDGE_TOL)


@nb.njit(cache=True)
def interp_span(mu, nodes, sigma):
    """The "interp" window of mean mu over increasing nodes (n,): (lo, cnt, uncertain), from
    the node at or below mu − 4σ to the node at or above mu + 4σ, clamped to the grid;
    uncertain where an end lies within EDGE_TOL of a node."""
    ia, near_a = _search(nodes, mu - TAIL_SIGMAS * sigma, True)
    ib, near_b = _search(nodes, mu + TAIL_SIGMAS * sigma, False)
    lo, cnt = _clamped(ia, ib, nodes.shape[0])
    return lo, cnt, near_a or near_b


@nb.njit(cache=True, inline="always")
def _clamped(ia, ib, n):
    """(lo, cnt) of the window from node ia − 1 to node ib, clamped to n nodes."""
    lo = min(max(ia - 1, 0), n - 1)
    return lo, max(min(max(ib, 0), n - 1), lo) - lo + 1


@nb.njit(cache=True)
def interp_fill(mu, nodes, sigma, lo, cnt, w, row):
    """The "interp" weights of mean mu over its window (lo, cnt) into w[row, :cnt]:
    S_k = E[clip((X − x_{lo+k}) / h_k, 0, 1)] over the window's cells from the ramp means
    at its nodes, w_0 = 1 − S_0, w_k = S_{k−1} − S_k (S = 0 past the last cell), clipped at
    0 (rounding in the tails) and normalised."""
    ramp = _ramp_mean(mu, nodes[lo], sigma)
    prev, total = 1.0, 0.0                         # prev: S_{k−1} (w_0 = 1 − S_0)
    for k in range(cnt):
        s = 0.0
        if k < cnt - 1:                            # S_k over the cell [lo + k, lo + k + 1]
            after = _ramp_mean(mu, nodes[lo + k + 1], sigma)
            s = (ramp - after) / (nodes[lo + k + 1] - nodes[lo + k])
            ramp = after
        w[row, k] = max(prev - s, 0.0)
        total += w[row, k]
        prev = s
    for k in range(cnt):
        w[row, k] /= total


@nb.njit(cache=True)
def interp_window(mu, nodes, sigma, w, row):
    """:func:`interp_span` and :func:`interp_fill` of one mean (m or rad): its weights into
    w[row, :cnt]; returns (lo, cnt, uncertain)."""
    lo, cnt, uncertain = interp_span(mu, nodes, sigma)
    interp_fill(mu, nodes, sigma, lo, cnt, w, row)
    return lo, cnt, uncertain


SERIAL_BELOW = 2048    # means: fewer are windowed on the calling thread (a parallel launch costs more)


@nb.njit(cache=True)
def _interp_spans(mu, nodes, sigma, lo, cnt, a, b):
    """lo, cnt of the "interp" windows of the means mu[a:b]."""
    for q in range(a, b):
        lo[q], cnt[q], _ = interp_span(mu[q], nodes, sigma)


@nb.njit(cache=True)
def _interp_weights(mu, nodes, sigma, lo, cnt, w, a, b):
    """The "interp" weights of the means mu[a:b] over their windows into w[a:b]."""
    for q in range(a, b):
        interp_fill(mu[q], nodes, sigma, lo[q], cnt[q], w, q)


@nb.njit(parallel=True, cache=True)
def _interp_spans_parallel(mu, nodes, sigma, lo, cnt, a, b):
    """:func:`_interp_spans` in blocks of SERIAL_BELOW means, in parallel."""
    for c in nb.prange((b - a + SERIAL_BELOW - 1) // SERIAL_BELOW):
        _interp_spans(mu, nodes, sigma, lo, cnt, a + c * SERIAL_BELOW, min(b, a + (c + 1) * SERIAL_BELOW))


@nb.njit(parallel=True, cache=True)
def _interp_weights_parallel(mu, nodes, sigma, lo, cnt, w, a, b):
    """:func:`_interp_weights` in blocks of SERIAL_BELOW means, in parallel."""
    for c in nb.prange((b - a + SERIAL_BELOW - 1) // SERIAL_BELOW):
        _interp_weights(mu, nodes, sigma, lo, cnt, w, a + c * SERIAL_BELOW, min(b, a + (c + 1) * SERIAL_BELOW))


def _interp_window(mu: np.ndarray, nodes: np.ndarray, sigma: float) -> Factor:
    """The "interp" windows of means mu (any shape): in parallel blocks, or on this thread
    for at most SERIAL_BELOW means; the same windows either way."""
    flat, sigma = mu.reshape(-1), float(sigma)
    n = flat.shape[0]
    spans, weights = ((_interp_spans, _interp_weights) if n <= SERIAL_BELOW
                      else (_interp_spans_parallel, _interp_weights_parallel))
    lo, cnt = np.empty(flat.shape, dtype=np.int32), np.empty(flat.shape, dtype=np.int32)
    spans(flat, nodes, sigma, lo, cnt, 0, n)
    w = np.zeros(flat.shape + (int(cnt.max()),))
    weights(flat, nodes, sigma, lo, cnt, w, 0, n)
    return Factor(lo.reshape(mu.shape), cnt.reshape(mu.shape), w.reshape(mu.shape + w.shape[-1:]))


@nb.njit(parallel=True, cache=True)
def _shifted_spans(mu, nodes, sigma, lo, cnt):
    """lo, cnt (G, n) of the "interp" windows of the means mu (G, n), each row increasing
    (shift + nodes): :func:`interp_span`'s searches, as two indices that only advance."""
    n = nodes.shape[0]
    for g in nb.prange(mu.shape[0]):
        ia, ib = 0, 0
        for i in range(n):
            below, above = mu[g, i] - TAIL_SIGMAS * sigma, mu[g, i] + TAIL_SIGMAS * sigma
            while ia < n and nodes[ia] <= below:
                ia += 1
            while ib < n and nodes[ib] < above:
                ib += 1
            lo[g, i], cnt[g, i] = _clamped(ia, ib, n)


@nb.njit(parallel=True, cache=True)
def _shifted_weights(mu, nodes, sigma, lo, cnt, w, shared):
    """The "interp" weights of the means mu (G, n) over their windows into w (G, n, K).
    ``shared`` (uniform nodes): in each row the middle node's window is filled, and every
    node whose window is that run of nodes shifted by as many nodes as the node (a window
    the border does not clip) takes its weights; the others are filled."""
    n = nodes.shape[0]
    r = n // 2
    for g in nb.prange(mu.shape[0]):
        interp_fill(mu[g, r], nodes, sigma, lo[g, r], cnt[g, r], w[g], r)
        for i in range(n):
            if i == r:
                continue
            if shared and lo[g, i] - i == lo[g, r] - r and cnt[g, i] == cnt[g, r]:
                for k in range(cnt[g, r]):
                    w[g, i, k] = w[g, r, k]
            else:
                interp_fill(mu[g, i], nodes, sigma, lo[g, i], cnt[g, i], w[g], i)


def uniform(nodes: np.ndarray) -> bool:
    """Whether increasing ``nodes`` (n,) are evenly spaced, to 1e-12 of their spacing."""
    h = np.diff(nodes)
    return len(nodes) > 2 and bool(np.all(np.abs(h - h.mean()) <= 1e-12 * h.mean()))


def position_weights(shift: np.ndarray, nodes: np.ndarray, sigma: float, scheme: str) -> Factor:
    """The factor of the means shift[..., None] + nodes (shape shift.shape + (n,)), m, as
    :func:`axis_weights` gives it. Under "interp" on uniform nodes, a window that the border
    does not clip is the middle node's shifted, and takes its weights (the same to within
    1e-14, rounding); the spans are exact, and on other nodes so are the weights."""
    mu = np.ascontiguousarray(shift[..., None] + nodes, dtype=float)
    if scheme != "interp":
        return axis_weights(mu, nodes, sigma, scheme)
    flat, sigma = mu.reshape(-1, len(nodes)), float(sigma)
    lo, cnt = np.empty(flat.shape, dtype=np.int32), np.empty(flat.shape, dtype=np.int32)
    _shifted_spans(flat, nodes, sigma, lo, cnt)
    w = np.zeros(flat.shape + (int(cnt.max()),))
    _shifted_weights(flat, nodes, sigma, lo, cnt, w, uniform(nodes))
    return Factor(lo.reshape(mu.shape), cnt.reshape(mu.shape), w.reshape(mu.shape + w.shape[-1:]))


@nb.njit(parallel=True, cache=True)
def _gaussian_weights(mu, nearest, nodes, sigma, lo, cnt, w):
    """Fill lo, cnt (N,) and w (N, 3), zero on entry, with the "gaussian" windows of means
    mu (N,) whose nearest nodes are ``nearest`` (N,): the likelihoods of that node and its two
    neighbours (beyond the border the virtual nodes one border spacing out, whose mass lands
    on the border node), normalised."""
    n = nodes.shape[0]
    below, above = 2 * nodes[0] - nodes[1], 2 * nodes[n - 1] - nodes[n - 2]
    for q in nb.prange(mu.shape[0]):
        x, near = mu[q], nearest[q]
        r = np.zeros(3)
        if sigma == 0:
            r[1] = 1.0
        else:
            for k in range(3):
                c = near - 1 + k
                d = (below if c < 0 else above if c > n - 1 else nodes[c]) - x
                r[k] = -0.5 * (d / sigma) ** 2
            top = max(r[0], max(r[1], r[2]))
            for k in range(3):
                r[k] = math.exp(r[k] - top)
        total = r[0] + r[1] + r[2]
        first = min(max(near - 1, 0), n - 1)
        for k in range(3):
            w[q, min(max(near - 1 + k, 0), n - 1) - first] += r[k] / total
        lo[q] = first
        cnt[q] = min(max(near + 1, 0), n - 1) - first + 1


def _gaussian_window(mu: np.ndarray, nodes: np.ndarray, sigma: float) -> Factor:
    flat = mu.reshape(-1)
    lo, cnt = np.empty(flat.shape, dtype=np.int32), np.empty(flat.shape, dtype=np.int32)
    w = np.zeros(flat.shape + (3,))
    _gaussian_weights(flat, nearest_index(nodes, flat), nodes, float(sigma), lo, cnt, w)
    return Factor(lo.reshape(mu.shape), cnt.reshape(mu.shape), w.reshape(mu.shape + (3,)))


def axis_weights(mu: np.ndarray, nodes: np.ndarray, sigma: float, scheme: str, period: float | None = None) -> Factor:
    """Transition factor of one axis for means ``mu`` (any shape) over increasing ``nodes``.

    With ``period`` (θ̃: uniform nodes covering one period, mu in [nodes[0], nodes[0] + period))
    windows wrap and ``lo`` is taken modulo len(nodes).
    """
    mu = np.ascontiguousarray(mu, dtype=float)
    window = _gaussian_window if scheme == "gaussian" else _interp_window
    if period is None:
        return window(mu, nodes, sigma)
    n = len(nodes)
    ext = np.concatenate([nodes - period, nodes, nodes + period])
    ax = window(mu, ext, sigma)
    if ax.cnt.max() > n:
        raise ConfigError("sigma", f"θ noise {sigma} rad spans more than the whole θ̃ grid")
    return Factor(((ax.lo % n).astype(np.int32)), ax.cnt, ax.w)


def window_bound(nodes: np.ndarray, sigma: float, scheme: str, period: float | None = None) -> int:
    """An upper bound, for any means, on the window length K that :func:`axis_weights` gives
    over ``nodes`` (its arguments): 3 for "gaussian"; for "interp" the most nodes within
    2·TAIL_SIGMAS·σ above one node, plus the two that bracket the window, at most len(nodes)."""
    if scheme == "gaussian":
        return 3
    ext = np.concatenate([nodes - period, nodes, nodes + period]) if period is not None else nodes
    within = np.searchsorted(ext, ext + 2 * TAIL_SIGMAS * sigma, side="right") - np.arange(len(ext))
    return int(min(len(nodes), within.max() + 2))
