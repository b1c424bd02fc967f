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

    The one statement of the motion law; ``cos``/``sin`` may be symbolic (casadi) so a
    solver's model is the simulator's."""
    return dt * v * cos(theta), dt * v * sin(theta), dt * omega


def euler(x: np.ndarray, u: np.ndarray, dt: float) -> np.ndarray:
    """x + motion(θ, v, ω), θ not wrapped. Shapes (..., 3)."""
    x = np.asarray(x, dtype=float)
    u = np.asarray(u, dtype=float)
    dx, dy, dth = motion(x[..., 2], u[..., 0], u[..., 1], dt)
    return np.stack([x[..., 0] + dx, x[..., 1] + dy, x[..., 2] + dth], axis=-1)


def step(x: np.ndarray, u: np.ndarray, dt: float, w: np.ndarray | None = None) -> np.ndarray:
    """One Euler step x' = x + Δ·(v cos θ, v sin θ, ω) + w, θ' wrapped. Shapes (..., 3)."""
    out = euler(x, u, dt)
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
    dx, dy, dth = motion(e[..., 2] + r[..., 2], u[..., 0], u[..., 1], dt)
    out = np.stack([e[..., 0] + dx + r[..., 0] - r_next[..., 0],
                    e[..., 1] + dy + r[..., 1] - r_next[..., 1],
                    e[..., 2] + dth + r[..., 2] - r_next[..., 2]], axis=-1)
    if w is not None:
        out = out + w
    out[..., 2] = wrap(out[..., 2])
    return out
