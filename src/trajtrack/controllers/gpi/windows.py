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
def _ramp_mean(d: float, sigma: float) -> float:
    """E[(X − z)⁺] for X ~ N(mu, sigma²), d = mu − z."""
    if sigma == 0:
        return max(d, 0.0)
    s = d / sigma
    return d * 0.5 * math.erfc(-s / math.sqrt(2.0)) + sigma * math.exp(-0.5 * s * s) / _SQRT_2PI


@nb.njit(parallel=True, cache=True)
def _interp_weights(mu, nodes, sigma, lo, cnt, w):
    """Fill w (N, K), zero on entry, with the "interp" weights of means mu (N,) over their
    windows (lo, cnt): S_k = E[clip((X − x_{lo+k}) / h_k, 0, 1)] over the window's cells
    from the ramp means at its nodes, w_0 = 1 − S_0, w_k = S_{k−1} − S_k (S = 0 past the
    last cell), clipped at 0 (rounding in the tails) and normalised."""
    for q in nb.prange(mu.shape[0]):
        m, first, n = mu[q], lo[q], cnt[q]
        ramp = _ramp_mean(m - nodes[first], sigma)
        before, total = 0.0, 0.0
        for k in range(n):
            S = 0.0
            if k < n - 1:
                after = _ramp_mean(m - nodes[first + k + 1], sigma)
                S = (ramp - after) / (nodes[first + k + 1] - nodes[first + k])
                ramp = after
            wk = max((1.0 if k == 0 else before) - S, 0.0)
            w[q, k] = wk
            total += wk
            before = S
        for k in range(n):
            w[q, k] /= total


def _interp_window(mu: np.ndarray, nodes: np.ndarray, sigma: float) -> Factor:
    n = len(nodes)
    lo = np.clip(np.searchsorted(nodes, mu - TAIL_SIGMAS * sigma, side="right") - 1, 0, n - 1)
    hi = np.clip(np.searchsorted(nodes, mu + TAIL_SIGMAS * sigma, side="left"), 0, n - 1)
    lo, cnt = lo.astype(np.int32), (np.maximum(hi, lo) - lo + 1).astype(np.int32)
    w = np.zeros(mu.shape + (int(cnt.max()),))
    _interp_weights(mu.reshape(-1), nodes, float(sigma), lo.reshape(-1), cnt.reshape(-1), w.reshape(-1, w.shape[-1]))
    return Factor(lo, cnt, w)


def _gaussian_window(mu: np.ndarray, nodes: np.ndarray, sigma: float) -> Factor:
    n = len(nodes)
    ext = np.concatenate([[2 * nodes[0] - nodes[1]], nodes, [2 * nodes[-1] - nodes[-2]]])
    cand = nearest_index(nodes, mu)[..., None] + np.arange(-1, 2)   # node indices j−1, j, j+1
    d = ext[cand + 1] - mu[..., None]
    if sigma == 0:
        raw = (np.arange(-1, 2) == 0) * np.ones_like(d)
    else:
        logw = -0.5 * (d / sigma) ** 2
        raw = np.exp(logw - logw.max(axis=-1, keepdims=True))
    raw /= raw.sum(axis=-1, keepdims=True)
    idx = np.clip(cand, 0, n - 1)
    lo = idx[..., 0]
    off = idx - lo[..., None]
    w = np.zeros(mu.shape + (3,))
    for k in range(3):
        for o in range(3):
            w[..., o] += np.where(off[..., k] == o, raw[..., k], 0.0)
    cnt = off[..., 2] + 1
    return Factor(lo.astype(np.int32), cnt.astype(np.int32), w)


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
