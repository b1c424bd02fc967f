"""GPI's online one-step lookahead as one fused Numba kernel (see :class:`Lookahead`).

For error state e at t it forms the mean successors under the lookahead controls
(:func:`~.model.separable_means`), their "interp" factors X (P', ≤ nx), Y (P', ≤ ny),
Θ (nω', ≤ 3·nθ) (:func:`~.windows.axis_weights`), Q(u) = uᵀRu + γ (Σ Θ·(X V_{t+1} Yᵀ) + B) over
the (position factor, θ̃ node) pairs some control reaches, with B (P',) V's extension
off the grid at the means (:func:`~.model.off_grid_cost`), and walks the controls by
increasing Q, bounding each position factor's step risk when first reached
(:func:`~trajtrack.problem.segment_risk`: discs and sides here, other shapes passed in).

The walk returns the first control whose risk is within ε, unless the choice is not
certain: a risk within a relative ``RISK_TOL`` of ε, a runner-up allowed control within
``Q_TOL``·max(1, |Q|, max V_{t+1}) of the winner's Q, a window end or a disc's edge within
``EDGE_TOL`` m of a node or of p, or no allowed control. Then it returns −1 and the
caller decides by the NumPy path; these margins exceed the rounding by many orders of
magnitude, so whenever the kernel decides, the NumPy path decides the same.
"""

from __future__ import annotations

import math

import numba as nb
import numpy as np

from ... import dynamics
from ...shapes import Disc
from .kernels import frozen
from .model import off_grid_weight
from .windows import EDGE_TOL, interp_window, ndtr

RISK_TOL = 1e-6
Q_TOL = 1e-10


_sinc_series = nb.njit(cache=True)(dynamics._sinc_series)


@nb.njit(cache=True)
def _sinc(a):
    """:func:`~trajtrack.dynamics.sinc` of a float."""
    return _sinc_series(a * a) if abs(a) < dynamics.SINC_SERIES_BELOW else math.sin(a) / a


@nb.njit(cache=True)
def _wrap(x):
    """:func:`~trajtrack.dynamics.wrap` of a float."""
    out = (x + math.pi) % (2 * math.pi) - math.pi
    return out - 2 * math.pi if out >= math.pi else out


@nb.njit(cache=True)
def _off_grid(m, nodes):
    """(m − clip(m))², m beyond the nodes' range on one axis."""
    c = min(max(m, nodes[0]), nodes[-1])
    return (m - c) * (m - c)


@nb.njit(cache=True)
def _risk(px, py, qx, qy, sig, sides, discs, dfac):
    """segment_risk of the step p → q (m): the sides (4, 3: axis, sign, offset) and the
    discs (nd, 3: cx, cy, grown radius) with their per-call factors dfac (nd, 5: d0, ux,
    uy, sin, cos); at most 1."""
    total = 0.0
    for s in range(sides.shape[0]):
        x = qx if sides[s, 0] == 0 else qy
        total += ndtr(-(sides[s, 1] * (x - sides[s, 2])) / sig)
    for d in range(discs.shape[0]):
        d0, ux, uy, sa, ca = dfac[d, 0], dfac[d, 1], dfac[d, 2], dfac[d, 3], dfac[d, 4]
        mx, my = qx - px, qy - py
        mu, mn = mx * ux + my * uy, my * ux - mx * uy
        shadow = min(mu * sa - mn * ca, mu * sa + mn * ca, mu - d0 * ca * ca)
        inside = discs[d, 2] - math.hypot(qx - discs[d, 0], qy - discs[d, 1])
        total += ndtr(shadow / sig) + ndtr(inside / sig)
    return min(total, 1.0)


@nb.njit(cache=True)
def _disc_factors(px, py, discs, dfac):
    """Per-call factors of each disc seen from p (m) into dfac; returns −1 where p lies
    within EDGE_TOL of a disc's edge, 1 where p is inside one (every risk 1), else 0."""
    state = 0
    for d in range(discs.shape[0]):
        cx, cy, rad = discs[d, 0] - px, discs[d, 1] - py, discs[d, 2]
        d0 = max(math.sqrt(cx * cx + cy * cy), 1e-12)
        if abs(d0 - rad) <= EDGE_TOL:
            return -1
        if d0 <= rad:
            state = 1
        dfac[d, 0], dfac[d, 1], dfac[d, 2] = d0, cx / d0, cy / d0
        dfac[d, 3], dfac[d, 4] = rad / d0, math.sqrt(max(d0 * d0 - rad * rad, 0.0)) / d0
    return state


@nb.njit(cache=True)
def _weights(e, r, rn, xn, yn, th_ext, v, om, dt, exact, sigma, kappa, na, xlo, xcnt, xw, ylo, ycnt, yw,
             tlo, tcnt, tw, mxy, out):
    """The means (:func:`~trajtrack.dynamics.error_step`), windows and off-grid costs
    (``out``, weight ``kappa``) of every position factor and heading into the buffers;
    returns whether some window end is uncertain."""
    nw, th = om.shape[0], e[2] + r[2]
    uncertain = False
    for c in range(xlo.shape[0]):
        k, l = (c // nw, c % nw) if exact else (c, 0)
        if exact:                                  # the chord of the arc
            half = 0.5 * dt * om[l]
            chord = dt * v[k] * _sinc(half)
            dx, dy = chord * math.cos(th + half), chord * math.sin(th + half)
        else:
            dx, dy = dt * v[k] * math.cos(th), dt * v[k] * math.sin(th)
        mx, my = e[0] + dx + r[0] - rn[0], e[1] + dy + r[1] - rn[1]
        mxy[c, 0], mxy[c, 1] = mx, my
        out[c] = kappa * (_off_grid(mx, xn) + _off_grid(my, yn))
        xlo[c], xcnt[c], u1 = interp_window(mx, xn, sigma[0], xw, c)
        ylo[c], ycnt[c], u2 = interp_window(my, yn, sigma[1], yw, c)
        uncertain = uncertain or u1 or u2
    for l in range(nw):
        mth = _wrap(e[2] + dt * om[l] + r[2] - rn[2])
        lo, tcnt[l], u3 = interp_window(mth, th_ext, sigma[2], tw, l)
        tlo[l] = lo % na
        uncertain = uncertain or u3 or tcnt[l] > na
    return uncertain


@nb.njit(cache=True)
def _q_all(V, pos, ccost, gamma, xlo, xcnt, xw, ylo, ycnt, yw, tlo, tcnt, tw, out, A, stamp, Q):
    """Q (nv·nω,) of every lookahead control, flat k·nω + l (``out``: each position
    factor's off-grid cost); A[c, a] = X_c V[a] Y_cᵀ is
    formed once per reached (c, a) pair (stamp[c, a] == stamp[-1, -1] marks this call's)."""
    na = V.shape[0]
    nv, nw = pos.shape
    stamp[-1, -1] += 1
    call = stamp[-1, -1]
    for k in range(nv):
        for l in range(nw):
            c = pos[k, l]
            ev = 0.0
            for kt in range(tcnt[l]):
                a = tlo[l] + kt
                a = a - na if a >= na else a
                if stamp[c, a] != call:
                    acc = 0.0
                    x0, y0, ny = xlo[c], ylo[c], ycnt[c]
                    for i in range(xcnt[c]):
                        row = 0.0
                        for j in range(ny):
                            row += yw[c, j] * V[a, x0 + i, y0 + j]
                        acc += xw[c, i] * row
                    A[c, a] = acc
                    stamp[c, a] = call
                ev += tw[l, kt] * A[c, a]
            Q[k * nw + l] = ccost[k, l] + gamma * (ev + out[c])


@nb.njit(cache=True)
def _choose(x, r, rn, V, vmax, eps, given, xn, yn, th_ext, v, om, dt, exact, sigma, kappa, pos, ccost, gamma,
            sides, discs, xlo, xcnt, xw, ylo, ycnt, yw, tlo, tcnt, tw, mxy, out, A, stamp, Q,
            dfac, rstate):
    """The flat index of the lookahead's control at state x (3,): the least Q among the
    controls whose risk is within eps (eps < 0: no filter), or −1 where that is not certain
    (see the module's docstring). ``given`` (P',): the position factors' risks, or empty:
    bounded here (discs and sides)."""
    na = V.shape[0]
    e = np.array([x[0] - r[0], x[1] - r[1], _wrap(x[2] - r[2])])    # to_error
    if _weights(e, r, rn, xn, yn, th_ext, v, om, dt, exact, sigma, kappa, na, xlo, xcnt, xw, ylo, ycnt, yw,
                tlo, tcnt, tw, mxy, out):
        return -1
    _q_all(V, pos, ccost, gamma, xlo, xcnt, xw, ylo, ycnt, yw, tlo, tcnt, tw, out, A, stamp, Q)
    px, py = e[0] + r[0], e[1] + r[1]
    sig = max(sigma[0], sigma[1])
    if eps >= 0 and given.shape[0] == 0 and _disc_factors(px, py, discs, dfac) != 0:
        return -1
    rstate[:] = 0                                  # per position factor: 1 allowed, 2 not, 3 uncertain
    nw = pos.shape[1]
    order = np.argsort(Q)
    best, tol = -1, 0.0
    for u in order:
        if best >= 0 and Q[u] > Q[best] + tol:
            break
        c = pos[u // nw, u % nw]
        if rstate[c] == 0:
            if eps < 0:
                rstate[c] = 1
            elif given.shape[0] > 0:
                rstate[c] = 1 if given[c] <= eps else 2
            else:
                risk = _risk(px, py, mxy[c, 0] + rn[0], mxy[c, 1] + rn[1], sig, sides, discs, dfac)
                rstate[c] = 3 if abs(risk - eps) <= RISK_TOL * eps else (1 if risk <= eps else 2)
        if rstate[c] == 2:
            continue
        if best >= 0 or rstate[c] == 3:
            return -1
        best, tol = u, Q_TOL * max(1.0, abs(Q[u]), vmax)
    return best


class Lookahead:
    """The fused lookahead of a GPI controller on ``scenario``: value tables V (nt, nθ, nx,
    ny), grid nodes (m, rad), lookahead controls v (nv',), ω (nω',), position factors pos
    (nv', nω'), control costs (nv', nω'), the cost ``weights`` (γ, and κ of the off-grid
    cost), per-step risk ε (None: no filter).
    Holds its buffers, reused every call (not thread-safe); a pickled copy makes its own
    where it is loaded. Its tables are read-only (:func:`~.kernels.frozen`) here and
    wherever it is loaded, so :func:`_choose` has one specialisation."""

    def __init__(self, scenario, V, nodes, v, om, pos, control_costs, weights, risk) -> None:
        xn, yn, thn = (np.ascontiguousarray(n, dtype=float) for n in nodes)
        nt, na, nx, ny = V.shape
        npos, nw = int(pos.max()) + 1, len(om)
        self.scenario, self.V, self.vmax = scenario, np.ascontiguousarray(V), V.reshape(nt, -1).max(axis=1)
        self.eps = -1.0 if risk is None else float(risk)
        discs = [o for o in scenario.obstacles if isinstance(o, Disc)]
        self.fast_risk = len(discs) == len(scenario.obstacles) and max(scenario.sigma[:2]) > 0
        sides = [(s.axis, s.sign, s.offset) for s in scenario.sides]
        rr = scenario.robot_radius
        self.static = (xn, yn, np.concatenate([thn - 2 * math.pi, thn, thn + 2 * math.pi]),
                       np.asarray(v, dtype=float), np.asarray(om, dtype=float), float(scenario.dt),
                       scenario.model == "exact", np.asarray(scenario.sigma, dtype=float),
                       off_grid_weight(weights), np.ascontiguousarray(pos, dtype=np.int64),
                       np.ascontiguousarray(control_costs, dtype=float),
                       float(weights.gamma), np.array(sides, dtype=float).reshape(-1, 3),
                       np.array([(*o.center, o.radius + rr) for o in discs], dtype=float).reshape(-1, 3))
        self.sizes = (npos, nw, na, nx, ny, len(v), len(discs))
        self._allocate()

    def _allocate(self) -> None:
        """The read-only tables and the call's buffers."""
        self.V, self.table = frozen(self.V), frozen(self.scenario.reference_table)
        self.static = tuple(frozen(a) if isinstance(a, np.ndarray) else a for a in self.static)
        self.no_risks = frozen(np.zeros(0))
        npos, nw, na, nx, ny, nv, nd = self.sizes
        self.windows = (np.zeros(npos, np.int64), np.zeros(npos, np.int64), np.zeros((npos, nx)),
                        np.zeros(npos, np.int64), np.zeros(npos, np.int64), np.zeros((npos, ny)),
                        np.zeros(nw, np.int64), np.zeros(nw, np.int64), np.zeros((nw, 3 * na)),
                        np.zeros((npos, 2)), np.zeros(npos))
        self.tables = (np.zeros((npos, na)), np.zeros((npos + 1, na), np.int64), np.zeros(nv * nw),
                       np.zeros((nd, 5)), np.zeros(npos, np.int8))

    def __getstate__(self) -> dict:
        state = self.__dict__.copy()
        del state["windows"], state["tables"], state["table"], state["no_risks"]
        return state

    def __setstate__(self, state: dict) -> None:
        self.__dict__.update(state)
        self._allocate()

    def _ref(self, t: int) -> tuple[np.ndarray, np.ndarray, int]:
        n = self.scenario.period_steps
        return self.table[t % n], self.table[(t + 1) % n], (t + 1) % n

    def q_values(self, t: int, e: np.ndarray) -> np.ndarray:
        """Q(u) of every lookahead control at error state e (3,) and step t, (nv', nω')."""
        r, rn, t1 = self._ref(t)
        _weights(e, r, rn, *self.static[:9], self.V.shape[1], *self.windows)
        _q_all(self.V[t1], *self.static[9:12], *self.windows[:9], self.windows[10], *self.tables[:3])
        return self.tables[2].reshape(self.static[10].shape).copy()

    def choose(self, t: int, x: np.ndarray, risks: np.ndarray | None = None) -> int:
        """The flat index k·nω' + l of the lookahead's control at state x (3,) and step t, or
        −1 where the kernel cannot be certain (:func:`_choose`); ``risks`` (P',) the position
        factors' risks where :attr:`fast_risk` is False."""
        r, rn, t1 = self._ref(t)
        given = self.no_risks if risks is None else frozen(risks)
        return int(_choose(x, r, rn, self.V[t1], self.vmax[t1], self.eps, given, *self.static,
                           *self.windows, *self.tables))

    def warm_up(self) -> None:
        """Compile :func:`_choose` (or load it from Numba's cache)."""
        x0 = np.array(self.scenario.x0, dtype=float)
        self.choose(0, x0, None if self.fast_risk else np.zeros(self.tables[4].shape[0]))
