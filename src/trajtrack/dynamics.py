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
