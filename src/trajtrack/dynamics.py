"""Unicycle dynamics and the error state (SPEC §1), vectorised over leading axes.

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


def step(x: np.ndarray, u: np.ndarray, dt: float, w: np.ndarray | None = None) -> np.ndarray:
    """One Euler step x' = x + Δ·(v cos θ, v sin θ, ω) + w, θ' wrapped. Shapes (..., 3)."""
    x = np.asarray(x, dtype=float)
    u = np.asarray(u, dtype=float)
    th = x[..., 2]
    v, om = u[..., 0], u[..., 1]
    out = np.stack([x[..., 0] + dt * v * np.cos(th), x[..., 1] + dt * v * np.sin(th), th + dt * om], axis=-1)
    if w is not None:
        out = out + w
    out[..., 2] = wrap(out[..., 2])
    return out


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
               w: np.ndarray | None = None) -> np.ndarray:
    """Error-state motion e' = e + Δ·(v cos(θ̃+α), v sin(θ̃+α), ω) + (r − r', α − α') + w.

    Equal to ``to_error(step(from_error(e, r), u, dt, w), r_next)``. Shapes (..., 3).
    """
    e = np.asarray(e, dtype=float)
    u = np.asarray(u, dtype=float)
    r = np.asarray(r, dtype=float)
    r_next = np.asarray(r_next, dtype=float)
    heading = e[..., 2] + r[..., 2]
    v, om = u[..., 0], u[..., 1]
    out = np.stack([e[..., 0] + dt * v * np.cos(heading) + r[..., 0] - r_next[..., 0],
                    e[..., 1] + dt * v * np.sin(heading) + r[..., 1] - r_next[..., 1],
                    e[..., 2] + dt * om + r[..., 2] - r_next[..., 2]], axis=-1)
    if w is not None:
        out = out + w
    out[..., 2] = wrap(out[..., 2])
    return out


def inside_discs(p: np.ndarray, centers: np.ndarray, radii: np.ndarray, margin: float = 0.0) -> np.ndarray:
    """Whether positions p (..., 2) lie strictly inside any disc (centres (n, 2), radii (n,))
    grown by ``margin`` m. Returns a bool array of shape (...)."""
    p = np.asarray(p, dtype=float)
    if len(radii) == 0:
        return np.zeros(p.shape[:-1], dtype=bool)
    d = np.linalg.norm(p[..., None, :] - np.asarray(centers, dtype=float), axis=-1)
    return np.any(d < np.asarray(radii) + margin, axis=-1)


def outside_box(p: np.ndarray, workspace: tuple[float, float, float, float], margin: float = 0.0) -> np.ndarray:
    """Whether positions p (..., 2) lie outside the box (x_min, x_max, y_min, y_max) shrunk by margin."""
    p = np.asarray(p, dtype=float)
    x0, x1, y0, y1 = workspace
    return ((p[..., 0] < x0 + margin) | (p[..., 0] > x1 - margin)
            | (p[..., 1] < y0 + margin) | (p[..., 1] > y1 - margin))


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


def exact_step(x: np.ndarray, u: np.ndarray, dt: float, w: np.ndarray | None = None) -> np.ndarray:
    """The exact discretisation of the unicycle under constant (v, ω) over Δ, plus w.

    With a = ωΔ/2: x' = x + vΔ·sinc(a)·cos(θ + a), y' = y + vΔ·sinc(a)·sin(θ + a),
    θ' = θ + ωΔ (sinc(a) = sin(a)/a; the ω → 0 limit is the straight line vΔ, reached
    through a series, see :func:`sinc`), then + w and θ' wrapped. Shapes as :func:`step`.
    """
    x = np.asarray(x, dtype=float)
    u = np.asarray(u, dtype=float)
    th = x[..., 2]
    v, om = u[..., 0], u[..., 1]
    half = 0.5 * dt * om
    chord = dt * v * sinc(half)
    mid = th + half
    out = np.stack([x[..., 0] + chord * np.cos(mid), x[..., 1] + chord * np.sin(mid), th + dt * om], axis=-1)
    if w is not None:
        out = out + w
    out[..., 2] = wrap(out[..., 2])
    return out


def exact_error_step(e: np.ndarray, u: np.ndarray, r: np.ndarray, r_next: np.ndarray, dt: float,
                     w: np.ndarray | None = None) -> np.ndarray:
    """Error-state motion under :func:`exact_step`: with a = ωΔ/2 and heading θ̃ + α,
    e' = e + (vΔ·sinc(a)·cos(θ̃+α+a), vΔ·sinc(a)·sin(θ̃+α+a), ωΔ) + (r − r', α − α') + w.

    Equal to ``to_error(exact_step(from_error(e, r), u, dt, w), r_next)``. Shapes (..., 3).
    """
    e = np.asarray(e, dtype=float)
    u = np.asarray(u, dtype=float)
    r = np.asarray(r, dtype=float)
    r_next = np.asarray(r_next, dtype=float)
    v, om = u[..., 0], u[..., 1]
    half = 0.5 * dt * om
    chord = dt * v * sinc(half)
    mid = e[..., 2] + r[..., 2] + half
    out = np.stack([e[..., 0] + chord * np.cos(mid) + r[..., 0] - r_next[..., 0],
                    e[..., 1] + chord * np.sin(mid) + r[..., 1] - r_next[..., 1],
                    e[..., 2] + dt * om + r[..., 2] - r_next[..., 2]], axis=-1)
    if w is not None:
        out = out + w
    out[..., 2] = wrap(out[..., 2])
    return out


def exact_step_casadi(x, u, dt: float):
    """:func:`exact_step` without noise for CasADi expressions (SX or MX; x a 3-vector,
    u a 2-vector), for an NLP's dynamics constraint x_{k+1} = f(x_k, u_k). θ' is not
    wrapped (as in CEC's Euler constraint). Smooth and exact to rounding for every ω:
    below |a| < :data:`SINC_SERIES_BELOW` the Taylor series of :func:`sinc` is taken by
    ``casadi.if_else``; the other branch divides by a guarded a, so neither branch nor
    any derivative produces NaN at ω = 0.
    """
    import casadi as ca

    half = 0.5 * dt * u[1]
    small = ca.fabs(half) < SINC_SERIES_BELOW
    safe = ca.if_else(small, 1.0, half)
    s = ca.if_else(small, _sinc_series(half * half), ca.sin(safe) / safe)
    chord = dt * u[0] * s
    mid = x[2] + half
    return x + ca.vertcat(chord * ca.cos(mid), chord * ca.sin(mid), dt * u[1])
