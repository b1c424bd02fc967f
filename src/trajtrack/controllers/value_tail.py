"""GPI's value as a smooth CasADi function of the error state: the terminal cost of the
hybrid controller.

The solved V (nt, ntheta, nx, ny) becomes one constant cubic (C²) B-spline over
(θ̃, p̃x, p̃y), periodic in θ̃ over [−π, π], on the grid's [−extent, extent] in p̃, with
the nt time slices side by side along p̃y (:func:`value_table`), so the slice τ = (t + T)
mod nt is an NLP parameter, not a rebuild. It is evaluated by CasADi's B-spline Functions
(:func:`value_spline`, on the virtual machine) or by the C kernel of
:mod:`~trajtrack.controllers.value_kernel` (on compiled code).

The cubic part is Schoenberg's variation-diminishing spline of the multilinear interpolant
of V: each coefficient is that interpolant at the coefficient's Greville abscissa. It
reproduces linear functions and never leaves the range of the nearby values, which the
interpolating cubic spline did not: near the collision penalty's cliffs (V from about 10
to 1.4·10⁴ in one cell) it rang down to −150 on the default grid, false minima that drew
the plan in. (CasADi's own B-spline fit, which also interpolates, did not finish in 10
minutes on the default grid's 1.8·10⁶ values; this fit takes about a second.)
"""

from __future__ import annotations

import math
from typing import Any, Callable

import casadi as ca
import numpy as np

from .gpi.solve import Solution

DEGREE = 3


def _axis(values: np.ndarray, nodes: np.ndarray, axis: int, periodic: bool) -> tuple[np.ndarray, np.ndarray]:
    """(knots, coefficients) of the variation-diminishing cubic spline along ``axis`` of
    ``values`` given at increasing ``nodes``. Periodic (θ̃: uniform nodes, period 2π):
    uniform knots with the Greville abscissae on the nodes, so the coefficients are the
    values, wrapped by two on each side. Else clamped knots at the ends and at the interior
    nodes 2 … n−3, coefficients the linear interpolant at the Greville abscissae."""
    n = len(nodes)
    if periodic:
        h = 2 * math.pi / n
        knots = nodes[0] + h * (np.arange(n + 8) - 4)
        return knots, np.take(values, np.arange(-2, n + 2) % n, axis=axis)
    knots = np.concatenate([np.full(DEGREE + 1, nodes[0]), nodes[2:n - 2], np.full(DEGREE + 1, nodes[-1])])
    greville = np.convolve(knots[1:-1], np.ones(DEGREE) / DEGREE, mode="valid")   # (n,)
    weights = np.stack([np.interp(greville, nodes, e) for e in np.eye(n)], axis=1)  # (n, n) rows sum to 1
    return knots, np.moveaxis(np.tensordot(weights, values, axes=([1], [axis])), 0, axis)


def _derivative(knots: np.ndarray, coeffs: np.ndarray, axis: int, degree: int) -> tuple[np.ndarray, np.ndarray]:
    """Knots and coefficients of the derivative along ``axis`` of a B-spline of ``degree``
    there: c'_i = p·(c_{i+1} − c_i)/(t_{i+p+1} − t_{i+1}), degree p − 1, the end knots dropped."""
    c = np.moveaxis(coeffs, axis, 0)
    n = c.shape[0]
    width = knots[degree + 1:degree + n] - knots[1:n]
    scale = np.divide(degree, width, out=np.zeros_like(width), where=width > 0)
    return knots[1:-1], np.moveaxis(scale.reshape((-1,) + (1,) * (c.ndim - 1)) * np.diff(c, axis=0), 0, axis)


def _bspline(name: str, knots: list[np.ndarray], coeffs: np.ndarray, degrees: list[int]) -> ca.Function:
    """A constant 3-D B-spline Function of z (3,), ``coeffs`` indexed (axis 0, 1, 2)."""
    return ca.Function.bspline(name, [list(k) for k in knots], np.transpose(coeffs, (2, 1, 0)).ravel(), degrees, 1, {})


def smooth_spline(name: str, knots: list[np.ndarray], coeffs: np.ndarray) -> ca.Function:
    """The cubic B-spline (``knots`` per axis, ``coeffs`` (n0, n1, n2)) as a Function z (3,)
    -> value whose Jacobian and Hessian are B-splines of its derivative coefficients,
    computed here and given to CasADi as custom Jacobians. (CasADi's own derivatives of a
    spline of 1.9·10⁶ coefficients took 7.5 s to build, 1 µs a coefficient and order.)"""
    degrees = [DEGREE] * 3
    first, second = [], {}
    for d in range(3):
        kd = list(knots)
        kd[d], cd = _derivative(knots[d], coeffs, d, DEGREE)
        deg_d = [DEGREE - (i == d) for i in range(3)]
        first.append(_bspline(f"{name}_d{d}", kd, cd, deg_d))
        for e in range(d, 3):
            ke = list(kd)
            ke[e], ce = _derivative(kd[e], cd, e, deg_d[e])
            second[d, e] = second[e, d] = _bspline(f"{name}_d{d}{e}", ke, ce, [deg_d[i] - (i == e) for i in range(3)])
    z, out, jac = ca.MX.sym("z", 3), ca.MX.sym("out", 1), ca.MX.sym("jac", 1, 3)
    hessian = ca.vertcat(*[ca.horzcat(*[second[d, e](z) for e in range(3)]) for d in range(3)])
    hess = ca.Function(f"jac_jac_{name}", [z, out, jac], [hessian, ca.MX(3, 1)], ["i0", "out_o0", "out_jac_o0_i0"],
                       ["jac_jac_o0_i0_i0", "jac_jac_o0_i0_out_o0"])
    grad = ca.Function(f"jac_{name}", [z, out], [ca.horzcat(*[f(z) for f in first])], ["i0", "out_o0"],
                       ["jac_o0_i0"], {"custom_jacobian": hess, "jac_penalty": 0})
    value = _bspline(name, knots, coeffs, degrees)
    return ca.Function(name, [z], [value(z)], ["i0"], ["o0"],
                       {"custom_jacobian": grad, "jac_penalty": 0, "never_inline": True})


def value_table(solution: Solution) -> tuple[list[np.ndarray], np.ndarray, float]:
    """V of ``solution`` as one cubic B-spline of z (3,) = (θ̃ rad, p̃x m, Y m): its knots per
    axis, its coefficients (n_θ + 4, n_x, n_t·(n_y + 4) − 4) and the slice pitch L (m). The nt
    slices V_τ lie side by side along Y = p̃y + τ·L, each on its own clamped knots
    [−extent, extent] + τ·L and a free gap of 1 m to the next, so an integer slice index τ
    (an NLP parameter) picks one slice exactly and every axis is cubic. (A 4-D spline linear
    in τ crashed CasADi's Hessian, "double free", the second derivative of a degree-1 axis.)
    Defined for θ̃ ∈ [−π, π] and p̃ on the grid (see :func:`value_tail` for elsewhere)."""
    g, V = solution.grid, solution.V
    nt = V.shape[0]
    kt, C = _axis(V, g.theta_nodes, 1, periodic=True)
    kx, C = _axis(C, g.x_nodes, 2, periodic=False)
    ky, C = _axis(C, g.y_nodes, 3, periodic=False)          # C (nt, ntheta + 4, nx, ny)
    pitch = 2 * g.extent + 1.0
    gap = np.repeat(C[..., -1:], DEGREE + 1, axis=-1)         # the gap's own 4 coefficients
    stacked = np.concatenate([np.concatenate([C[i], gap[i]], axis=-1) for i in range(nt)], axis=-1)[..., :-4]
    knots_y = np.concatenate([ky + i * pitch for i in range(nt)])
    return [kt, kx, knots_y], stacked, pitch


def value_spline(solution: Solution) -> tuple[ca.Function, float]:
    """The B-spline of :func:`value_table` as a CasADi Function z (3,) -> V
    (:func:`smooth_spline`), and the slice pitch L (m)."""
    knots, coeffs, pitch = value_table(solution)
    return smooth_spline("value", knots, coeffs), pitch


def value_tail(spline: Callable[[Any], Any], pitch: float, tau: Any, e: Any, extent: float, kappa: float) -> Any:
    """The tail cost at error e (3,) = (p̃x, p̃y, θ̃) in slice τ (an integer), SX or MX:
    V_τ(wrap(θ̃), clip(p̃)) + κ·‖p̃ − clip(p̃)‖², clip to [−extent, extent] (a convex quadratic
    extension off the grid); ``spline`` z (3,) -> V, the Function of :func:`value_spline` or the
    C kernel (:mod:`~trajtrack.controllers.value_kernel`)."""
    theta = ca.atan2(ca.sin(e[2]), ca.cos(e[2]))
    p = e[:2]
    inside = ca.fmin(ca.fmax(p, -extent), extent)
    return spline(ca.vertcat(theta, inside[0], inside[1] + tau * pitch)) + kappa * ca.sumsqr(p - inside)
