"""The hybrid controller (issue #10): GPI's value as a cubic B-spline (value_tail) and the
CEC whose terminal cost it is (Hybrid, HybridSettings). Small grids and a 10-step
reference period keep this fast; the GPI cache is each test's own folder (conftest)."""

from __future__ import annotations

import dataclasses
import gc
import math
import pickle

import casadi as ca
import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st
from scipy.interpolate import NdBSpline, RegularGridInterpolator

from trajtrack import ConfigError, Scenario, Weights, simulate
from trajtrack.controllers import CEC, GPI, REGISTRY, Hybrid, check_options, make_controller
from trajtrack.controllers.cec_settings import CECSettings
from trajtrack.controllers.gpi import Grid, Solution
from trajtrack.fileio import cache_dir
from trajtrack.controllers.gpi.settings import SolverSettings
from trajtrack.controllers.gpi.solve import problem_key
from trajtrack.controllers.gpi.stats import MemoryUse, SolveStats, SolveTimes
from trajtrack.controllers.hybrid import HybridSettings
from trajtrack.controllers.value_kernel import ValueKernel
from trajtrack.controllers.value_tail import smooth_spline, value_spline, value_table, value_tail
from trajtrack.dynamics import to_error
from trajtrack.problem import stage_cost, state_cost
from trajtrack.references import Lissajous

GRID = Grid(nx=7, ny=7, ntheta=8, nv=3, nomega=5, lookahead_nv=3, lookahead_nomega=5)
W = Weights(Q=(3.0, 5.0), q=1.5, R=(0.2, 0.05), gamma=0.9)        # not the scenario's
FAST = {"grid": GRID, "cache": False, "progress": False}
PRICE = np.array([1.0, 1.0 / 5, 1.0])   # the slacks' prices: the nose's 1/n, n = 5 reaction steps
GPI0 = SolverSettings(margin=0.0)    # the hybrid's documented GPI default: GPI's, but margin 0
HYPOTHESIS = dict(deadline=None, suppress_health_check=[HealthCheck.too_slow, HealthCheck.function_scoped_fixture])


def fake_solution(grid: Grid, V: np.ndarray) -> Solution:
    """A Solution holding an arbitrary V (nt, ntheta, nx, ny); the policy is irrelevant here."""
    stats = SolveStats({}, (), True, SolveTimes(0.0, 0.0, 0.0, 0.0, 0.0, 0.0), MemoryUse(0, 0, 0), 0, "off")
    return Solution(grid, "interp", np.asarray(V, dtype=float), np.zeros(V.shape, dtype=np.int32),
                    np.zeros(1), np.zeros(1), stats)


def spline_at(f: ca.Function, pitch: float, tau: int, pts: np.ndarray) -> np.ndarray:
    """The spline at points (m, 3) = (θ̃, p̃x, p̃y) of slice tau."""
    pts = np.atleast_2d(np.asarray(pts, dtype=float))
    return np.asarray(f((pts + [0.0, 0.0, tau * pitch]).T)).ravel()


def random_points(rng, grid: Grid, m: int) -> np.ndarray:
    """m points (θ̃, p̃x, p̃y) of the spline's domain, the four p̃ corners and θ̃ = ±π among them."""
    ext = grid.extent
    pts = rng.uniform([-math.pi, -ext, -ext], [math.pi, ext, ext], size=(m, 3))
    pts[:4, 1:] = [[-ext, -ext], [ext, ext], [-ext, ext], [ext, -ext]]
    pts[4, 0], pts[5, 0] = -math.pi, math.pi
    return pts


def reference_spline(grid: Grid, Vt: np.ndarray, pts: np.ndarray, nu: tuple[int, int, int] = (0, 0, 0)) -> np.ndarray:
    """The documented spline of one slice (or its partial derivative ``nu``), built
    independently with SciPy: periodic θ̃ (uniform knots on the nodes, coefficients the
    values), clamped p̃ axes (knots at the ends and at the interior nodes 2 … n−3), each
    coefficient the multilinear interpolant at its Greville abscissa."""
    n = grid.ntheta
    h = 2 * math.pi / n
    kt = -math.pi + h * np.arange(-4, n + 4)

    def clamped(nodes):
        k = np.r_[[nodes[0]] * 4, nodes[2:-2], [nodes[-1]] * 4]
        return k, np.array([k[j + 1:j + 4].mean() for j in range(len(k) - 4)])

    (kx, gx), (ky, gy) = clamped(grid.x_nodes), clamped(grid.y_nodes)
    X, Y = np.meshgrid(gx, gy, indexing="ij")
    C = np.stack([RegularGridInterpolator((grid.x_nodes, grid.y_nodes), Vt[a])(np.stack([X, Y], -1))
                  for a in range(n)])
    return NdBSpline((kt, kx, ky), C[np.arange(-2, n + 2) % n], 3)(pts, nu=nu)


# ---------------------------------------------------------------- value_spline
@pytest.mark.parametrize("spacing", ["uniform", "quadratic"])
@pytest.mark.parametrize("shape", [(7, 7, 8), (3, 4, 3), (5, 9, 6)])
def test_spline_reproduces_affine_values(spacing, shape):
    """V_τ = a_τ + b_τ p̃x + c_τ p̃y on every slice (constant in θ̃): the spline is that affine
    function anywhere in the slice, corners and θ̃ = ±π included."""
    nx, ny, ntheta = shape
    grid = Grid(nx=nx, ny=ny, ntheta=ntheta, extent=2.0, spacing=spacing)
    nt = 4
    rng = np.random.default_rng(nx * 100 + ny * 10 + ntheta)
    coef = rng.normal(size=(nt, 3)) * [5.0, 2.0, 3.0]
    X, Y = np.meshgrid(grid.x_nodes, grid.y_nodes, indexing="ij")
    V = np.stack([np.broadcast_to(a + b * X + c * Y, (ntheta, nx, ny)) for a, b, c in coef])
    f, pitch = value_spline(fake_solution(grid, V))
    assert pitch > 2 * grid.extent                  # the slices do not overlap
    for tau, (a, b, c) in enumerate(coef):
        pts = random_points(rng, grid, 60)
        np.testing.assert_allclose(spline_at(f, pitch, tau, pts), a + b * pts[:, 1] + c * pts[:, 2],
                                   rtol=0, atol=1e-9)


@pytest.mark.parametrize("spacing", ["uniform", "quadratic"])
@pytest.mark.parametrize("shape", [(7, 6, 8), (3, 4, 3), (5, 9, 5)])
def test_spline_matches_an_independent_scipy_construction(spacing, shape):
    nx, ny, ntheta = shape
    grid = Grid(nx=nx, ny=ny, ntheta=ntheta, extent=1.7, spacing=spacing)
    rng = np.random.default_rng(7)
    V = rng.uniform(0.0, 10.0, (3, ntheta, nx, ny))
    f, pitch = value_spline(fake_solution(grid, V))
    for tau in range(3):
        pts = random_points(rng, grid, 40)
        np.testing.assert_allclose(spline_at(f, pitch, tau, pts), reference_spline(grid, V[tau], pts),
                                   rtol=0, atol=1e-10)


@pytest.mark.parametrize("spacing", ["uniform", "quadratic"])
@pytest.mark.parametrize("shape", [(7, 6, 8), (3, 4, 3), (5, 9, 5)])
def test_spline_gradient_and_hessian_are_the_splines_derivatives(spacing, shape):
    """CasADi's Jacobian and Hessian of the value Function (what the NLP's exact Hessian uses)
    are the true partial derivatives of the spline (SciPy's), in every slice, at the p̃x
    edges, the lower p̃y edge and θ̃ = ±π; the Hessian is symmetric."""
    nx, ny, ntheta = shape
    grid = Grid(nx=nx, ny=ny, ntheta=ntheta, extent=1.7, spacing=spacing)
    rng = np.random.default_rng(3)
    nt = 3
    V = rng.uniform(0.0, 10.0, (nt, ntheta, nx, ny))
    f, pitch = value_spline(fake_solution(grid, V))
    z = ca.MX.sym("z", 3)
    D = ca.Function("D", [z], [ca.jacobian(f(z), z), ca.hessian(f(z), z)[0]])
    unit = np.eye(3, dtype=int)
    for tau in range(nt):
        pts = random_points(rng, grid, 12)
        pts[:4, 2] = -grid.extent                # p̃y = +extent is the gap's knot: one-sided there
        out = [D(pt + [0.0, 0.0, tau * pitch]) for pt in pts]
        J = np.array([np.array(o[0]).ravel() for o in out])              # (m, 3)
        H = np.stack([np.array(o[1]) for o in out], axis=1)              # (3, m, 3)
        scale = 1e-8 * max(1.0, np.abs(V).max())
        for i in range(3):
            np.testing.assert_allclose(J[:, i], reference_spline(grid, V[tau], pts, tuple(unit[i])),
                                       rtol=1e-9, atol=scale)
            for j in range(3):
                np.testing.assert_allclose(H[i, :, j], reference_spline(grid, V[tau], pts, tuple(unit[i] + unit[j])),
                                           rtol=1e-8, atol=10 * scale)
        np.testing.assert_allclose(H, np.swapaxes(H, 0, 2), atol=10 * scale)


def test_spline_in_theta_is_the_uniform_periodic_cubic():
    """V depending on θ̃ only: at node θ_k the uniform cubic B-spline with coefficients V is
    (V_{k−1} + 4 V_k + V_{k+1}) / 6, indices modulo ntheta (so the wrap at ±π is checked)."""
    grid = Grid(nx=5, ny=5, ntheta=7, extent=1.0)
    rng = np.random.default_rng(4)
    vals = rng.normal(size=(2, 7))
    V = np.broadcast_to(vals[:, :, None, None], (2, 7, 5, 5))
    f, pitch = value_spline(fake_solution(grid, V))
    for tau in range(2):
        v = vals[tau]
        want = (np.roll(v, 1) + 4 * v + np.roll(v, -1)) / 6
        pts = np.column_stack([grid.theta_nodes, np.full(7, 0.3), np.full(7, -0.4)])
        np.testing.assert_allclose(spline_at(f, pitch, tau, pts), want, atol=1e-12)
        assert spline_at(f, pitch, tau, [math.pi, 0.3, -0.4])[0] == pytest.approx(want[0], abs=1e-12)


@settings(max_examples=30, **HYPOTHESIS)
@given(nx=st.integers(3, 7), ny=st.integers(3, 7), ntheta=st.integers(3, 8), nt=st.integers(2, 3),
       spacing=st.sampled_from(["uniform", "quadratic"]), extent=st.floats(0.5, 4.0),
       cliffs=st.booleans(), seed=st.integers(0, 2**31 - 1))
def test_spline_stays_within_each_slices_range_and_is_periodic(nx, ny, ntheta, nt, spacing, extent, cliffs, seed):
    """Variation diminishing: no overshoot past the slice's own min and max, even next to the
    collision penalty's cliffs (values of 10 beside 1.4·10⁴); θ̃ = −π and π agree, with the
    first and second derivatives (C² across the wrap)."""
    grid = Grid(nx=nx, ny=ny, ntheta=ntheta, extent=extent, spacing=spacing)
    rng = np.random.default_rng(seed)
    V = rng.uniform(0.0, 20.0, (nt, ntheta, nx, ny))
    if cliffs:
        V = np.where(rng.random(V.shape) < 0.2, 1.4e4, V)
    f, pitch = value_spline(fake_solution(grid, V))
    z = ca.MX.sym("z", 3)
    derivs = ca.Function("d", [z], [ca.jacobian(f(z), z), ca.hessian(f(z), z)[0]])
    for tau in range(nt):
        lo, hi = V[tau].min(), V[tau].max()
        pts = random_points(rng, grid, 80)
        got = spline_at(f, pitch, tau, pts)
        tol = 1e-9 * max(1.0, abs(hi))
        assert np.all(got >= lo - tol) and np.all(got <= hi + tol), (lo, hi, got.min(), got.max())
        p = pts[6:16]
        left = spline_at(f, pitch, tau, np.column_stack([np.full(10, -math.pi), p[:, 1:]]))
        right = spline_at(f, pitch, tau, np.column_stack([np.full(10, math.pi), p[:, 1:]]))
        np.testing.assert_allclose(left, right, rtol=1e-12, atol=tol)
        y = p[0, 2] + tau * pitch
        a, b = derivs(ca.DM([-math.pi, p[0, 1], y])), derivs(ca.DM([math.pi, p[0, 1], y]))
        for da, db in zip(a, b):
            np.testing.assert_allclose(np.array(da), np.array(db), rtol=1e-9, atol=1e-9 * max(1.0, hi))


@settings(max_examples=15, **HYPOTHESIS)
@given(nx=st.integers(3, 7), ny=st.integers(3, 6), ntheta=st.integers(3, 6),
       spacing=st.sampled_from(["uniform", "quadratic"]), seed=st.integers(0, 2**31 - 1))
def test_spline_is_monotone_where_the_values_are(nx, ny, ntheta, spacing, seed):
    """V increasing in p̃x at every (θ̃, p̃y) node: the spline is non-decreasing in p̃x."""
    grid = Grid(nx=nx, ny=ny, ntheta=ntheta, extent=2.0, spacing=spacing)
    rng = np.random.default_rng(seed)
    V = np.cumsum(rng.exponential(size=(2, ntheta, nx, ny)), axis=2)
    f, pitch = value_spline(fake_solution(grid, V))
    xs = np.linspace(-2.0, 2.0, 41)
    for tau in range(2):
        for th, y in rng.uniform([-math.pi, -2.0], [math.pi, 2.0], size=(5, 2)):
            vals = spline_at(f, pitch, tau, np.column_stack([np.full(41, th), xs, np.full(41, y)]))
            assert np.all(np.diff(vals) >= -1e-9)


@pytest.mark.parametrize("spacing", ["uniform", "quadratic"])
def test_integer_slice_reads_only_its_own_values(spacing):
    """Odd slices constant c_τ between random even ones: the spline is exactly c_τ anywhere
    in the odd slices, at the p̃ edges ±extent too (nothing bleeds from the neighbours)."""
    grid = Grid(nx=6, ny=5, ntheta=6, extent=1.5, spacing=spacing)
    nt = 5
    rng = np.random.default_rng(11)
    V = rng.uniform(0.0, 100.0, (nt, 6, 6, 5))
    consts = {1: 3.25, 3: -7.5}
    for tau, c in consts.items():
        V[tau] = c
    f, pitch = value_spline(fake_solution(grid, V))
    e = grid.extent
    edges = np.array([[th, x, y] for th in (-math.pi, 0.4, math.pi) for x in (-e, 0.0, e) for y in (-e, -0.2, e)])
    for tau, c in consts.items():
        pts = np.concatenate([edges, random_points(rng, grid, 40)])
        np.testing.assert_allclose(spline_at(f, pitch, tau, pts), c, rtol=0, atol=1e-12)
    # the even slices keep their own range right at their edges
    for tau in (0, 2, 4):
        got = spline_at(f, pitch, tau, edges)
        assert np.all(got >= V[tau].min() - 1e-9) and np.all(got <= V[tau].max() + 1e-9)


# ---------------------------------------------------------------- value_kernel (C) against the references
def kernel_derivatives(kernel: ValueKernel) -> ca.Function:
    """z (3,) -> the kernel's value, gradient (1, 3) and Hessian (3, 3), through CasADi's own
    derivatives of the external function (what the NLP's exact Hessian calls)."""
    z = ca.SX.sym("z", 3)
    v = kernel(z, kernel.id)
    return ca.Function("k", [z], [v, ca.jacobian(v, z), ca.hessian(v, z)[0]])


@pytest.mark.needs_cc
@pytest.mark.parametrize("spacing", ["uniform", "quadratic"])
@pytest.mark.parametrize("shape", [(7, 6, 8), (3, 4, 3), (5, 9, 5)])
def test_kernel_is_the_spline_with_its_derivatives(spacing, shape):
    """The C kernel against SciPy's spline (value and every first and second partial) and
    against CasADi's B-spline Functions (the virtual machine's tail, edges included)."""
    nx, ny, ntheta = shape
    grid = Grid(nx=nx, ny=ny, ntheta=ntheta, extent=1.7, spacing=spacing)
    rng = np.random.default_rng(nx + 10 * ny + 100 * ntheta)
    nt = 3
    V = rng.uniform(0.0, 10.0, (nt, ntheta, nx, ny))
    knots, coeffs, pitch = value_table(fake_solution(grid, V))
    kernel = ValueKernel(knots, coeffs)
    D, f = kernel_derivatives(kernel), smooth_spline("value", knots, coeffs)
    z = ca.MX.sym("z", 3)
    R = ca.Function("r", [z], [f(z), ca.jacobian(f(z), z), ca.hessian(f(z), z)[0]])
    unit = np.eye(3, dtype=int)
    e = grid.extent
    edges = np.array([[th, x, y] for th in (-math.pi, 0.4, math.pi) for x in (-e, 0.1, e) for y in (-e, 0.2, e)])
    for tau in range(nt):
        pts = random_points(rng, grid, 30)
        shift = [0.0, 0.0, tau * pitch]
        for pt in np.concatenate([pts, edges]):
            for got, want in zip(D(pt + shift), R(pt + shift)):
                np.testing.assert_allclose(np.array(got), np.array(want), rtol=1e-12, atol=1e-10)
        pts[:4, 2] = -e                          # p̃y = +extent is the gap's knot: one-sided there
        out = [D(pt + shift) for pt in pts]
        np.testing.assert_allclose([float(o[0]) for o in out], reference_spline(grid, V[tau], pts), atol=1e-10)
        for i in range(3):
            np.testing.assert_allclose([float(o[1][i]) for o in out],
                                       reference_spline(grid, V[tau], pts, tuple(unit[i])), rtol=1e-9, atol=1e-8)
            for j in range(3):
                np.testing.assert_allclose([float(o[2][i, j]) for o in out],
                                           reference_spline(grid, V[tau], pts, tuple(unit[i] + unit[j])),
                                           rtol=1e-8, atol=1e-7)


@pytest.mark.needs_cc
def test_kernel_tables_are_their_own_and_released():
    """Two tables side by side give their own values; a collected kernel frees its slot (the
    next table takes its id) and its id then evaluates to NaN, never to a value; a pickled
    kernel registers its table again; a table of the wrong shape is refused."""
    grid = Grid(nx=5, ny=5, ntheta=4, extent=1.0)
    tables = [value_table(fake_solution(grid, np.full((2, 4, 5, 5), c))) for c in (2.5, -4.0)]
    a, b = (ValueKernel(k, c) for k, c, _ in tables)
    assert a.id != b.id
    pt = [0.3, 0.2, -0.1]
    assert float(kernel_derivatives(a)(pt)[0]) == pytest.approx(2.5, abs=1e-12)
    assert float(kernel_derivatives(b)(pt)[0]) == pytest.approx(-4.0, abs=1e-12)
    gone, probe = b.id, kernel_derivatives(b)
    del b
    gc.collect()
    try:
        freed = float(probe(pt)[0])
    except RuntimeError:                         # compiled callers stop on the kernel's error flag
        freed = math.nan
    assert math.isnan(freed)
    c = ValueKernel(*tables[0][:2])
    assert c.id == gone
    clone = pickle.loads(pickle.dumps(c))
    assert clone.id not in (a.id, c.id)
    assert float(kernel_derivatives(clone)(pt)[0]) == pytest.approx(2.5, abs=1e-12)
    with pytest.raises(ValueError, match="do not fit"):
        ValueKernel(tables[0][0], tables[0][1][:, :, :-1])


# ---------------------------------------------------------------- value_tail
def test_value_tail_clips_wraps_and_adds_the_quadratic():
    grid = Grid(nx=5, ny=6, ntheta=6, extent=1.5)
    rng = np.random.default_rng(5)
    V = rng.uniform(0.0, 50.0, (3, 6, 5, 6))
    f, pitch = value_spline(fake_solution(grid, V))
    kappa = 17.0
    tau, e = ca.MX.sym("tau"), ca.MX.sym("e", 3)
    tail = ca.Function("tail", [tau, e], [value_tail(f, pitch, tau, e, grid.extent, kappa)])
    ext = grid.extent
    for slice_ in range(3):
        # inside: the spline itself, no extra cost
        for th, x, y in random_points(rng, grid, 10):
            assert float(tail(slice_, [x, y, th])) == pytest.approx(spline_at(f, pitch, slice_, [th, x, y])[0],
                                                                    abs=1e-10)
        # outside: the spline at the clipped point plus κ times the squared distance to it
        for x, y in [(2.7, 0.3), (-4.0, -1.6), (0.1, 5.0), (-2.0, 3.0), (1.5000001, -1.5)]:
            th = rng.uniform(-math.pi, math.pi)
            cx, cy = min(max(x, -ext), ext), min(max(y, -ext), ext)
            want = spline_at(f, pitch, slice_, [th, cx, cy])[0] + kappa * ((x - cx) ** 2 + (y - cy) ** 2)
            assert float(tail(slice_, [x, y, th])) == pytest.approx(want, rel=1e-12, abs=1e-10)
        # θ̃ is wrapped: any branch of the same heading gives the same value
        for th, x, y in random_points(rng, grid, 6)[6:]:
            base = float(tail(slice_, [x, y, th]))
            for k in (-2, 1, 3):
                assert float(tail(slice_, [x, y, th + 2 * math.pi * k])) == pytest.approx(base, rel=1e-9, abs=1e-9)
        # continuous across the border of the grid
        assert float(tail(slice_, [ext + 1e-7, 0.2, 0.5])) == pytest.approx(float(tail(slice_, [ext, 0.2, 0.5])),
                                                                            abs=1e-6)


# ---------------------------------------------------------------- Hybrid
@pytest.fixture(scope="module")
def sc() -> Scenario:
    """The default scenario with a 10-step reference period, 8 steps long."""
    return Scenario(reference=Lissajous(period=5.0), steps=8)


@pytest.fixture(scope="module")
def hyb(sc) -> Hybrid:
    return Hybrid(sc, weights=W, terminal_weight=2.0, value_weight=0.7, **FAST)


def test_registered_and_importable(sc):
    assert REGISTRY["hybrid"] is Hybrid
    c = make_controller("hybrid", sc, horizon=3, **FAST)
    assert isinstance(c, Hybrid) and isinstance(c.cec, CEC) and c.settings.cec.horizon == 3
    assert c.cec.terminal is c.terminal and not isinstance(c, CEC)           # composed, not inherited
    assert c.statuses == CEC.statuses and c.name == "hybrid"
    with pytest.raises(ConfigError) as exc:
        make_controller("hybrid", sc, lookup="nearest")
    assert exc.value.field == "option lookup"


def test_runs_deterministically_with_solver_statuses(sc):
    c = Hybrid(sc, **FAST)
    a, b = simulate(sc, c, seed=3), simulate(sc, c, seed=3)
    fresh = simulate(sc, Hybrid(sc, **FAST), seed=3)
    assert a.states.shape == (sc.steps + 1, 3)
    np.testing.assert_array_equal(a.states, b.states)
    np.testing.assert_array_equal(a.states, fresh.states)
    assert a.status == b.status == fresh.status
    assert set(a.status) <= set(Hybrid.statuses)
    assert not {"fallback_plan", "fallback_safe"} & set(a.status)     # every step solved the NLP
    assert list(a.metrics["solver"])[:len(Hybrid.statuses)] == list(Hybrid.statuses)
    assert a.metrics["controller"] == "hybrid" and a.metrics["controller_weights"] is None  # the scenario's
    assert not np.array_equal(simulate(sc, c, seed=4).states, a.states)
    assert np.all(np.isfinite(a.controls))
    assert np.all(a.controls >= sc.u_min - 1e-7) and np.all(a.controls <= sc.u_max + 1e-7)


def test_build_time_covers_the_gpi_solve(sc, hyb):
    assert hyb.build_time_s >= hyb.solution.stats["time_s"]["solve"] > 0
    assert hyb.n_builds == 1


def test_tail_slice_is_the_end_of_the_horizon(sc, hyb):
    nt, T = sc.period_steps, hyb.settings.cec.horizon
    for t in range(0, 3 * nt + 1):
        tp = hyb.terminal.parameters(t)
        assert tp[0] == (t + T) % nt
        assert tp[1] == hyb.terminal.kappa                                  # κ: a parameter, as the weights
        assert list(tp[2:]) == ([] if hyb.terminal.kernel is None else [hyb.terminal.kernel.id])   # the kernel's table
    assert hyb.objective.size_in(1) == (hyb.parameters(np.zeros(3), hyb.reference_window(0)).size + tp.size, 1)


@pytest.mark.parametrize("t,far", [(0, False), (3, True), (7, True), (9, False)])
def test_objective_is_stage_costs_plus_the_discounted_value_tail(sc, hyb, t, far):
    """objective(w, p) = Σ_{k<T} γ^k (ℓ(e_k, u_k) + ρ Σ_j c_j (s_kj + s_kj²))
    + γ^T (value_weight (Ṽ_τ(wrap θ̃_T, clip p̃_T) + κ‖p̃_T − clip p̃_T‖²) + w_T (state part of ℓ)(e_T)),
    κ = max(Q)/(1 − γ), τ = (t + T) mod nt, c = PRICE the slacks' prices (centre, nose,
    midpoint), everything with the hybrid's weights."""
    T, s = 5, hyb.settings
    assert s.cec.horizon == T and hyb.weights == W
    rng = np.random.default_rng(t)
    ref = hyb.reference_window(t)
    x = ref + rng.normal(scale=0.5, size=(T + 1, 3))
    if far:                                       # e_T off the grid and on another heading branch
        x[T] = ref[T] + [4.0 * (-1) ** t, -3.5, 2 * math.pi + 2.5]
    u, slack = rng.normal(size=(T, 2)), rng.uniform(0.0, 0.1, (T, hyb.cec.layout.n_slacks))
    variables = np.concatenate([np.concatenate([x[k], u[k], slack[k]]) for k in range(T)] + [x[T]])
    p = np.concatenate([hyb.parameters(x[0], ref), hyb.terminal.parameters(t)])
    got = float(hyb.objective(variables, p))

    e = to_error(x, ref)
    f, pitch = value_spline(hyb.solution)
    ext = hyb.solution.grid.extent
    clip = np.clip(e[T, :2], -ext, ext)
    assert far == bool(np.any(clip != e[T, :2]))
    tau = (t + T) % sc.period_steps
    kappa = max(W.Q) / (1.0 - W.gamma)
    tail = spline_at(f, pitch, tau, [e[T, 2], *clip])[0] + kappa * np.sum((e[T, :2] - clip) ** 2)
    want = (np.sum(W.gamma ** np.arange(T) * (stage_cost(e[:T], u, W) + s.cec.slack_weight * ((slack + slack ** 2) @ PRICE)))
            + W.gamma ** T * (0.7 * tail + 2.0 * state_cost(e[T], W)))
    assert got == pytest.approx(want, rel=1e-12)
    # the slice matters: another τ gives another objective (the solved slices differ)
    other = p.copy()
    at = len(p) - len(hyb.terminal.parameters(t))     # the tail's parameters: τ, κ (and a table id)
    assert other[at] == tau
    other[at] = (tau + 3) % sc.period_steps
    assert float(hyb.objective(variables, other)) != pytest.approx(got, rel=1e-9)


def test_without_the_value_it_is_cec(sc):
    """value_weight 0: the objective is a plain CEC's with the same weights and terminal weight
    on the CEC's parameters, and the two plan alike."""
    opts = dict(weights=W, terminal_weight=5.0, horizon=5, max_iter=100)
    h = Hybrid(sc, value_weight=0.0, **opts, **FAST)
    c = CEC(sc, route=False, **opts)               # the hybrid's CEC never routes
    T = 5
    rng = np.random.default_rng(2)
    for t in (0, 6):
        ref = h.reference_window(t)
        x = ref + rng.normal(scale=0.3, size=(T + 1, 3))
        u, slack = rng.normal(size=(T, 2)), rng.uniform(0.0, 0.1, (T, h.cec.layout.n_slacks))
        variables = np.concatenate([np.concatenate([x[k], u[k], slack[k]]) for k in range(T)] + [x[T]])
        p = h.parameters(x[0], ref)
        np.testing.assert_array_equal(p, c.parameters(x[0], ref))
        assert float(h.objective(variables, np.r_[p, h.terminal.parameters(t)])) == \
            pytest.approx(float(c.objective(variables, p)), rel=1e-12)
    state = sc.ref(4) + np.array([0.15, -0.1, 0.2])
    h(4, state)
    c(4, state)
    assert h.status == c.status == "ok"
    np.testing.assert_allclose(h.plan.controls, c.plan.controls, atol=1e-3)
    np.testing.assert_allclose(h.plan.states, c.plan.states, atol=1e-3)


def test_plan_follows_the_dynamics_and_respects_bounds(sc, hyb):
    x = sc.ref(2) + np.array([0.3, -0.2, 0.4])
    u = hyb(2, x)
    assert hyb.status in ("ok", "capped", "retried")
    states, controls = hyb.plan
    assert states.shape == (6, 3) and controls.shape == (5, 2)
    np.testing.assert_allclose(states[0], x, atol=1e-8)
    np.testing.assert_array_equal(u, controls[0])
    assert np.all(controls >= sc.u_min - 1e-7) and np.all(controls <= sc.u_max + 1e-7)


def test_pickle_round_trip_gives_the_same_run(sc):
    c = Hybrid(sc, horizon=4, **FAST)
    c(0, np.array(sc.x0))
    clone = pickle.loads(pickle.dumps(c))
    assert clone.settings == c.settings and clone.weights == c.weights
    np.testing.assert_array_equal(clone.solution.V, c.solution.V)
    a, b = simulate(sc, c, seed=1), simulate(sc, clone, seed=1)
    np.testing.assert_allclose(a.states, b.states, atol=1e-9)
    assert a.status == b.status


@pytest.mark.parametrize("compiled", [False, pytest.param(True, marks=pytest.mark.needs_cc)])
def test_a_pickled_hybrid_holds_its_tables_once(sc, compiled):
    """CasADi serialises each of the B-spline's ten Functions (and each NLP that holds them)
    with its own coefficients: the virtual machine's hybrid pickles without them and makes
    them again where it is loaded, to the same run."""
    c = Hybrid(sc, horizon=4, compiled=compiled, **FAST)
    assert (c.terminal.value is None) == compiled and c.compiled == compiled
    data = pickle.dumps(c)
    tables = c.solution.V.nbytes + c.solution.policy.nbytes + c.terminal._coeffs.nbytes
    assert len(data) < 4 * tables + 1_000_000, (len(data), tables)
    clone = pickle.loads(data)
    assert (clone.terminal.value is None) == compiled and clone.n_builds == c.n_builds
    a, b = simulate(sc, c, seed=2), simulate(sc, clone, seed=2)
    np.testing.assert_array_equal(a.states, b.states)


# ---------------------------------------------------------------- the GPI solve
def test_gpi_is_solved_with_the_hybrids_weights(sc, hyb):
    assert hyb.solution.key == problem_key(sc, GPI0.with_options(grid=GRID, weights=W))
    assert hyb.solution.key != problem_key(sc, GPI0.with_options(grid=GRID))       # the scenario's weights
    assert hyb.terminal.kappa == pytest.approx(max(W.Q) / (1.0 - W.gamma))
    assert hyb.solution.stats["cache"] == "off" and hyb.solution.grid == GRID
    # the value is solved in the hybrid's weights: a gpi table or object with its own is refused
    other = Weights(Q=(1.0, 1.0), q=0.5, R=(0.3, 0.3), gamma=0.8)
    for gpi in (SolverSettings(weights=other, evaluations=2), {"weights": other, "evaluations": 2}):
        with pytest.raises(ConfigError) as exc:
            Hybrid(sc, weights=W, gpi=gpi, **FAST)
        assert exc.value.field == "gpi.weights"
    h = Hybrid(sc, weights=W, gpi=SolverSettings(evaluations=2), transitions="gaussian", **FAST)
    assert h.solution.transitions == "gaussian"
    assert h.solution.key == problem_key(sc, SolverSettings(grid=GRID, transitions="gaussian", evaluations=2,
                                                            weights=W))
    # a table goes over the hybrid's default (margin 0)
    h = Hybrid(sc, weights=W, gpi={"evaluations": 2}, **FAST)
    assert h.solution.key == problem_key(sc, GPI0.with_options(grid=GRID, evaluations=2, weights=W))


def test_default_weights_are_the_scenarios_and_share_gpis_cache(sc):
    h = Hybrid(sc, grid=GRID, progress=False)            # cache on: this test's own folder
    assert h.weights == sc.weights and h.settings.cec.weights == sc.weights and h.own_weights is None
    assert h.terminal.kappa == pytest.approx(max(sc.weights.Q) / (1.0 - sc.weights.gamma))
    assert h.solution.stats["cache"] == "miss"
    assert h.solution.key == problem_key(sc, GPI0.with_options(grid=GRID))
    assert len(list(cache_dir().glob("gpi-*.npz"))) == 1
    again = Hybrid(sc, grid=GRID, progress=False)
    assert again.solution.stats["cache"] == "hit"
    np.testing.assert_array_equal(again.solution.V, h.solution.V)
    g = GPI(sc, grid=GRID, margin=0.0, progress=False)   # the same problem: the same entry
    assert g.solution.stats["cache"] == "hit" and g.solution.key == h.solution.key


def test_cache_off_writes_nothing(sc):
    h = Hybrid(sc, horizon=2, **FAST)
    assert h.solution.stats["cache"] == "off"
    assert not cache_dir().exists() or not list(cache_dir().glob("gpi-*"))


# ---------------------------------------------------------------- settings
def test_settings_defaults():
    s = HybridSettings()
    assert s.cec.horizon == 5 and s.cec.terminal_weight == 0.0 and s.value_weight == 1.0
    assert s.cache is True and s.progress is True and s.cec.weights is None and s.cec.route is False
    assert isinstance(s.cec, CECSettings) and s.gpi == GPI0 and s.gpi.margin == 0.0
    assert s.option("horizon") == 5 and s.option("grid") == GPI0.grid and s.option("cache") is True
    assert s.controller == "hybrid"
    names = HybridSettings.option_names()
    assert {"grid", "transitions", "gpi", "value_weight", "horizon", "margin", "cache", "progress"} <= set(names)


def test_flat_gpi_options_go_to_gpi():
    s = HybridSettings.make(grid=GRID, transitions="gaussian", horizon=3)
    assert s.gpi.grid == GRID and s.gpi.transitions == "gaussian" and s.cec.horizon == 3
    assert s.gpi == GPI0.with_options(grid=GRID, transitions="gaussian")
    kept = HybridSettings(gpi=SolverSettings(evaluations=2, tol=1e-2)).with_options(grid="fine")
    assert kept.gpi.evaluations == 2 and kept.gpi.tol == 1e-2 and kept.gpi.grid == Grid.preset("fine")
    assert HybridSettings.make(gpi={"evaluations": 1}, grid=GRID).gpi == GPI0.with_options(evaluations=1, grid=GRID)
    assert HybridSettings.make(grid={"nx": 5, "ny": 5, "ntheta": 4}).gpi.grid == Grid(nx=5, ny=5, ntheta=4)


def test_gpi_as_a_table():
    s = HybridSettings(gpi={"grid": GRID.to_dict(), "evaluations": 2, "transitions": "gaussian"})
    assert isinstance(s.gpi, SolverSettings)
    assert s.gpi == GPI0.with_options(grid=GRID, evaluations=2, transitions="gaussian")
    assert HybridSettings(gpi={"margin": "auto"}).gpi == SolverSettings()         # the table may set it back
    assert HybridSettings(gpi=SolverSettings(evaluations=2)).gpi == SolverSettings(evaluations=2)  # an object as is
    assert HybridSettings.make(**s.to_dict()) == s     # the plain (flat) form reads back
    with pytest.raises(ConfigError) as exc:
        HybridSettings(gpi={"bogus": 1})
    assert "bogus" in exc.value.field
    with pytest.raises(ConfigError) as exc:
        HybridSettings(gpi="default")
    assert exc.value.field == "gpi"
    with pytest.raises(ConfigError) as exc:
        HybridSettings(gpi={"grid": {"nx": 1}})
    assert exc.value.field == "gpi.grid.nx"


@pytest.mark.parametrize("option,value,field", [
    ("value_weight", -1.0, "value_weight"), ("value_weight", math.nan, "value_weight"),
    ("cache", "yes", "cache"), ("progress", 2, "progress"), ("horizon", 0, "horizon"),
    ("terminal_weight", -0.5, "terminal_weight"), ("transitions", "exact", "transitions"),
    ("grid", "coarse", "grid"), ("lookup", "nearest", "option lookup"), ("nonsense", 1, "option nonsense"),
])
def test_bad_options_name_the_option(option, value, field):
    with pytest.raises(ConfigError) as exc:
        HybridSettings.make(**{option: value})
    assert exc.value.field == field
    with pytest.raises(ConfigError) as exc:
        check_options("hybrid", {option: value})
    assert exc.value.field == field


def test_check_options_accepts_the_hybrids_options():
    check_options("hybrid", {"grid": GRID, "transitions": "gaussian", "value_weight": 2.0, "horizon": 4,
                             "gpi": {"evaluations": 1}, "cache": False, "weights": W})
    check_options("hybrid", {"settings": HybridSettings.make(horizon=3)})


def test_settings_object_and_options_are_one_thing(sc):
    s = HybridSettings.make(horizon=3, value_weight=0.5)
    c = Hybrid(sc, settings=s, **FAST)
    given = s.with_options(**FAST)
    assert c.settings == dataclasses.replace(given, cec=dataclasses.replace(given.cec, weights=sc.weights))
    assert c.settings.gpi.grid == GRID and c.settings.value_weight == 0.5 and c.settings.cec.horizon == 3


def test_driven_through_the_gymnasium_env_it_is_the_simulated_run(sc):
    from trajtrack.envs import make

    ctrl = Hybrid(sc, **FAST)
    env = make(sc)
    obs, info = env.reset(seed=5)
    states = [info["state"]]
    while True:
        obs, reward, terminated, truncated, info = env.step(ctrl(info["t"], info["state"]))
        states.append(info["state"])
        if terminated or truncated:
            break
    np.testing.assert_array_equal(np.array(states), simulate(sc, ctrl, seed=5).states)


def test_the_shipped_hybrid_sweep_reads_as_hybrids_and_a_cec():
    from pathlib import Path

    from trajtrack.config import load_sweep

    path = Path(__file__).resolve().parents[1] / "examples" / "sweeps" / "hybrid_tail.toml"
    _, variants, extra = load_sweep(path)
    assert [v.controller for v in variants] == ["hybrid"] * 4 + ["cec"]
    assert variants[1].options == {"horizon": 3}
    assert variants[3].options == {"value_weight": 0.0, "terminal_weight": 5.0}
    assert extra["seeds"] == 10
