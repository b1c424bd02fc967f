"""Unicycle dynamics and the error state (docs/problem.md §2), vectorised over leading axes.

States are (..., 3) arrays (x, y, θ) in m and rad; controls (..., 2) arrays (v, ω) in
m/s and rad/s; reference states (..., 3) arrays (r_x, r_y, α). All angles that leave
this module are wrapped by :func:`wrap` to [−π, π).
"""

from __future__ import annotations

import numpy as np

TWO_PI = 2.0 * np.pi


def wrap(angle: np.ndarray | float) -> np.ndarray | float:
    """Wrap angles (rad) to [−π, π); floats stay floats, arrays stay arrays."""
    out = np.mod(np.asarray(angle, dtype=float) + np.pi, TWO_PI) - np.pi
    out = np.where(out >= np.pi, out - TWO_PI, out)  # a rounding of the modulus up to 2π
    return out if isinstance(angle, np.ndarray) else float(out)


def branch_offset(angle: np.ndarray | float, near: float) -> np.ndarray | float:
    """The multiple of 2π to subtract from ``angle`` to bring it within π of ``near``."""
    return 2 * np.pi * np.round((angle - near) / TWO_PI)


def motion(theta, v, omega, dt: float, cos=np.cos, sin=np.sin) -> tuple:
    """The Euler displacement over one step: Δ·(v cos θ, v sin θ, ω), as three components.

    The one statement of the Euler motion law; ``cos``/``sin`` may be symbolic (casadi) so
    a solver's model is the simulator's."""
    return dt * v * cos(theta), dt * v * sin(theta), dt * omega


# ------------------------------------------------------------------ exact discretisation
#: Below this |a| (a = ωΔ/2, rad) sin(a)/a is evaluated by its Taylor series. The series
#: kept (to a⁸) errs by < a¹⁰/11! < 3e-28 here, so both branches agree to rounding; the
#: series also keeps the derivative exact where (a cos a − sin a)/a² would cancel.
SINC_SERIES_BELOW = 1e-2


def _sinc_series(a2):
    """sin(a)/a from a² by Horner's rule: 1 − a²/3! + a⁴/5! − a⁶/7! + a⁸/9!."""
    return 1.0 - a2 / 6.0 * (1.0 - a2 / 20.0 * (1.0 - a2 / 42.0 * (1.0 - a2 / 72.0)))


def sinc(a: np.ndarray | float) -> np.ndarray:
    """The unnormalised sinc sin(a)/a (1 at a = 0), elementwise, without a division by a
    tiny a: a Taylor series below |a| < :data:`SINC_SERIES_BELOW`."""
    a = np.asarray(a, dtype=float)
    small = np.abs(a) < SINC_SERIES_BELOW
    safe = np.where(small, 1.0, a)
    return np.where(small, _sinc_series(a * a), np.sin(safe) / safe)


def _sinc_casadi(a):
    """:func:`sinc` for a CasADi expression: the series branch by ``casadi.if_else``, the
    other dividing by a guarded a, so neither branch nor any derivative is NaN at a = 0."""
    import casadi as ca

    small = ca.fabs(a) < SINC_SERIES_BELOW
    safe = ca.if_else(small, 1.0, a)
    return ca.if_else(small, _sinc_series(a * a), ca.sin(safe) / safe)


def exact_motion(theta, v, omega, dt: float, cos=np.cos, sin=np.sin, sinc=sinc) -> tuple:
    """The exact displacement over one step under constant (v, ω): with a = ωΔ/2,
    (vΔ·sinc(a)·cos(θ + a), vΔ·sinc(a)·sin(θ + a), ωΔ) (the chord of the arc; the ω → 0
    limit is the straight line vΔ, reached through a series, see :func:`sinc`).

    The one statement of the exact motion law; ``cos``/``sin``/``sinc`` may be symbolic."""
    half = 0.5 * dt * omega
    chord = dt * v * sinc(half)
    mid = theta + half
    return chord * cos(mid), chord * sin(mid), dt * omega


#: The kinematic models by name: their displacement laws.
MODELS = {"euler": motion, "exact": exact_motion}


def advance(x: np.ndarray, u: np.ndarray, dt: float, model: str = "euler") -> np.ndarray:
    """x + the ``model``'s displacement, θ not wrapped, no noise. Shapes (..., 3)."""
    x = np.asarray(x, dtype=float)
    u = np.asarray(u, dtype=float)
    dx, dy, dth = MODELS[model](x[..., 2], u[..., 0], u[..., 1], dt)
    return np.stack([x[..., 0] + dx, x[..., 1] + dy, x[..., 2] + dth], axis=-1)


def euler(x: np.ndarray, u: np.ndarray, dt: float) -> np.ndarray:
    """x + motion(θ, v, ω), θ not wrapped. Shapes (..., 3)."""
    return advance(x, u, dt, "euler")


def step(x: np.ndarray, u: np.ndarray, dt: float, w: np.ndarray | None = None, model: str = "euler") -> np.ndarray:
    """One step of ``model`` ("euler": x' = x + Δ·(v cos θ, v sin θ, ω); "exact": see
    :func:`exact_motion`) plus w, θ' wrapped. Shapes (..., 3)."""
    out = advance(x, u, dt, model)
    if w is not None:
        out = out + w
    out[..., 2] = wrap(out[..., 2])
    return out


def exact_step(x: np.ndarray, u: np.ndarray, dt: float, w: np.ndarray | None = None) -> np.ndarray:
    """The exact discretisation of the unicycle under constant (v, ω) over Δ, plus w, θ'
    wrapped (:func:`exact_motion`). Shapes as :func:`step`."""
    return step(x, u, dt, w, "exact")


def casadi_step(x, u, dt: float, model: str = "euler"):
    """:func:`advance` for CasADi expressions (SX or MX; x a 3-vector, u a 2-vector), for
    an NLP's dynamics constraint x_{k+1} = f(x_k, u_k); θ' not wrapped."""
    import casadi as ca

    extra = {"sinc": _sinc_casadi} if model == "exact" else {}
    return x + ca.vertcat(*MODELS[model](x[2], u[0], u[1], dt, ca.cos, ca.sin, **extra))


def exact_step_casadi(x, u, dt: float):
    """:func:`exact_step` without noise for CasADi expressions (see :func:`casadi_step`):
    smooth and exact to rounding for every ω, no NaN at ω = 0 in any derivative."""
    return casadi_step(x, u, dt, "exact")


def to_error(x: np.ndarray, r: np.ndarray) -> np.ndarray:
    """Error state e = (p − r_p, wrap(θ − α)). Shapes (..., 3)."""
    x = np.asarray(x, dtype=float)
    r = np.asarray(r, dtype=float)
    e = x - r
    e[..., 2] = wrap(e[..., 2])
    return e


def from_error(e: np.ndarray, r: np.ndarray) -> np.ndarray:
    """Inverse of :func:`to_error`: x = (r_p + p̃, wrap(α + θ̃)). Shapes (..., 3)."""
    x = np.asarray(e, dtype=float) + np.asarray(r, dtype=float)
    x[..., 2] = wrap(x[..., 2])
    return x


def error_step(e: np.ndarray, u: np.ndarray, r: np.ndarray, r_next: np.ndarray, dt: float,
               w: np.ndarray | None = None, model: str = "euler") -> np.ndarray:
    """Error-state motion e' = e + D(θ̃+α, v, ω) + (r − r', α − α') + w, D the ``model``'s
    displacement (Euler: Δ·(v cos, v sin, ω)); angles wrapped.

    Equal to ``to_error(step(from_error(e, r), u, dt, w, model), r_next)``. Shapes (..., 3).
    """
    e = np.asarray(e, dtype=float)
    u = np.asarray(u, dtype=float)
    r = np.asarray(r, dtype=float)
    r_next = np.asarray(r_next, dtype=float)
    dx, dy, dth = MODELS[model](e[..., 2] + r[..., 2], u[..., 0], u[..., 1], dt)
    out = np.stack([e[..., 0] + dx + r[..., 0] - r_next[..., 0],
                    e[..., 1] + dy + r[..., 1] - r_next[..., 1],
                    e[..., 2] + dth + r[..., 2] - r_next[..., 2]], axis=-1)
    if w is not None:
        out = out + w
    out[..., 2] = wrap(out[..., 2])
    return out


def exact_error_step(e: np.ndarray, u: np.ndarray, r: np.ndarray, r_next: np.ndarray, dt: float,
                     w: np.ndarray | None = None) -> np.ndarray:
    """:func:`error_step` under the exact model. Shapes (..., 3)."""
    return error_step(e, u, r, r_next, dt, w, "exact")
