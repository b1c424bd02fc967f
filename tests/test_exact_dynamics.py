"""The exact discretisation of the unicycle (issue 11): NumPy, error-state and CasADi forms."""

import math

import casadi as ca
import numpy as np
from hypothesis import example, given, settings
from hypothesis import strategies as st
from scipy.integrate import solve_ivp

from trajtrack.dynamics import (SINC_SERIES_BELOW, error_step, exact_error_step, exact_step,
                                exact_step_casadi, from_error, sinc, step, to_error, wrap)

coords = st.floats(-5, 5, allow_nan=False)
headings = st.floats(-math.pi, math.pi, exclude_max=True)
states = st.tuples(coords, coords, headings)
# ω: zero, tiny, either side of the series threshold (for Δ = 0.5), and the general range
omegas = st.one_of(
    st.sampled_from([0.0, -0.0, 1e-12, -1e-12, 1e-8, -1e-8, 1e-5, 4 * SINC_SERIES_BELOW * (1 - 1e-12),
                     4 * SINC_SERIES_BELOW * (1 + 1e-12), -4 * SINC_SERIES_BELOW]),
    st.floats(-3, 3, allow_nan=False))
controls = st.tuples(st.floats(-1, 1.5, allow_nan=False), omegas)
dts = st.one_of(st.just(0.5), st.floats(0.01, 1.0))


def integrate(x0, u, dt):
    """The noise-free unicycle ẋ = (v cos θ, v sin θ, ω) integrated finely: θ(t) = θ_0 + ωt,
    and the unit-speed path ∫ (cos θ, sin θ) dt by DOP853 (rtol 1e-13), scaled by v (so a
    tiny v or ω cannot underflow the integrator's error estimate)."""
    v, om = u

    def f(t, _s):
        return [math.cos(x0[2] + om * t), math.sin(x0[2] + om * t)]

    sol = solve_ivp(f, (0.0, dt), [0.0, 0.0], method="DOP853", rtol=1e-13, atol=1e-13)
    assert sol.success
    path = sol.y[:, -1]
    return np.array([x0[0] + v * path[0], x0[1] + v * path[1], x0[2] + om * dt])


@settings(max_examples=300, deadline=None)
@given(states, controls, dts)
@example(x=(0.0, 0.0, 0.0), u=(0.0, 7.422045867291805e-160), dt=0.5)   # once broke the reference's error estimate
def test_exact_step_agrees_with_fine_integration(x, u, dt):
    ref = integrate(x, u, dt)
    out = exact_step(np.array(x), np.array(u), dt)
    np.testing.assert_allclose(out[:2], ref[:2], rtol=0, atol=1e-9)
    assert abs(wrap(out[2] - ref[2])) < 1e-9
    assert -math.pi <= out[2] < math.pi


@given(states, st.sampled_from([0.0, 1e-300, 1e-12, -1e-12, 1e-8]), st.floats(-1, 1), dts)
def test_tiny_omega_is_the_straight_line_to_rounding(x, om, v, dt):
    out = exact_step(np.array(x), np.array([v, om]), dt)
    th = x[2] + 0.5 * dt * om
    np.testing.assert_allclose(out[:2], [x[0] + v * dt * math.cos(th), x[1] + v * dt * math.sin(th)],
                               rtol=0, atol=1e-15)


@given(st.floats(-1, 1), st.floats(0.05, 3), st.sampled_from([1, -1]), states, dts)
def test_exact_step_equals_the_arc_formula(v, om_abs, sign, x, dt):
    om = sign * om_abs
    out = exact_step(np.array(x), np.array([v, om]), dt)
    th = x[2]
    arc = [x[0] + v / om * (math.sin(th + om * dt) - math.sin(th)),
           x[1] - v / om * (math.cos(th + om * dt) - math.cos(th))]
    np.testing.assert_allclose(out[:2], arc, rtol=0, atol=1e-12)


def test_sinc_is_continuous_at_the_series_threshold_and_one_at_zero():
    assert sinc(0.0) == 1.0
    for a in (SINC_SERIES_BELOW, -SINC_SERIES_BELOW):
        lo, hi = np.nextafter(a, 0.0), a
        assert abs(sinc(lo) - math.sin(lo) / lo) < 2e-16
        assert abs(sinc(hi) - math.sin(hi) / hi) < 2e-16
    a = np.linspace(-0.05, 0.05, 2001)
    a = a[a != 0]
    np.testing.assert_allclose(sinc(a), np.sin(a) / a, rtol=2e-16, atol=0)


def test_noise_is_added_and_heading_wrapped():
    x = np.array([1.0, 2.0, 3.0])
    u = np.array([0.8, 1.0])
    w = np.array([0.01, -0.02, 0.3])
    out = exact_step(x, u, 0.5, w)
    clean = exact_step(x, u, 0.5)
    np.testing.assert_allclose(out[:2], clean[:2] + w[:2], atol=1e-15)
    assert out[2] == wrap(3.0 + 0.5 + 0.3)


def test_exact_and_euler_agree_at_first_order_in_dt():
    x, u = np.array([0.3, -0.2, 1.0]), np.array([0.9, 0.7])
    for dt in (1e-2, 1e-3):
        assert np.max(np.abs(exact_step(x, u, dt) - step(x, u, dt))) < dt ** 2


@given(st.lists(st.tuples(states, controls), min_size=1, max_size=8), dts)
def test_vectorised_exact_step_equals_scalar(pairs, dt):
    xs = np.array([p[0] for p in pairs])
    us = np.array([p[1] for p in pairs])
    batch = exact_step(xs, us, dt)
    for i in range(len(pairs)):
        np.testing.assert_array_equal(batch[i], exact_step(xs[i], us[i], dt))
    grid = exact_step(xs[:, None, :], us[None, :, :], dt)  # broadcasting over two axes
    assert grid.shape == (len(pairs), len(pairs), 3)


@settings(max_examples=200)
@given(states, states, states, controls, dts, st.tuples(*[st.floats(-0.1, 0.1)] * 3))
def test_exact_error_step_equals_step_through_the_state(e, r, r_next, u, dt, w):
    e, r, r_next, u, w = map(np.array, (e, r, r_next, u, w))
    direct = exact_error_step(e, u, r, r_next, dt, w)
    via = to_error(exact_step(from_error(e, r), u, dt, w), r_next)
    np.testing.assert_allclose(direct[:2], via[:2], rtol=0, atol=1e-12)
    assert abs(wrap(direct[2] - via[2])) < 1e-12
    assert -math.pi <= direct[2] < math.pi


def test_exact_error_step_vectorises_like_error_step():
    rng = np.random.default_rng(0)
    e, r, rn = rng.normal(size=(3, 4, 3))
    u = rng.normal(size=(4, 2))
    assert exact_error_step(e, u, r, rn, 0.5).shape == error_step(e, u, r, rn, 0.5).shape == (4, 3)


_xs, _us = ca.SX.sym("x", 3), ca.SX.sym("u", 2)
_dt = ca.SX.sym("dt")
_F = ca.Function("F", [_xs, _us, _dt], [exact_step_casadi(_xs, _us, _dt)])
_J = ca.Function("J", [_xs, _us, _dt], [ca.jacobian(exact_step_casadi(_xs, _us, _dt), ca.vertcat(_xs, _us))])


@settings(max_examples=300)
@given(states, controls, dts)
def test_casadi_form_equals_numpy_form(x, u, dt):
    sym = np.array(_F(x, u, dt)).ravel()
    out = exact_step(np.array(x), np.array(u), dt)
    np.testing.assert_allclose(sym[:2], out[:2], rtol=0, atol=1e-12)
    assert abs(wrap(sym[2] - out[2])) < 1e-12
    assert np.all(np.isfinite(np.array(_J(x, u, dt))))


@given(states, st.floats(-1, 1), st.sampled_from([0.0, 1e-12, -1e-12, 1e-8, -1e-8, 1e-4]), dts)
def test_casadi_jacobian_is_exact_near_omega_zero(x, v, om, dt):
    """The series keeps ∂x'/∂u exact and NaN-free as ω → 0 (analytic: sinc'(a) = −a/3 + a³/30 − …)."""
    a = 0.5 * dt * om
    s, ds = sinc(a), -a / 3 + a ** 3 / 30
    mid = x[2] + a
    jac = np.array(_J(x, [v, om], dt))
    dv = dt * s * np.array([math.cos(mid), math.sin(mid)])
    dom = 0.5 * v * dt * dt * (ds * np.array([math.cos(mid), math.sin(mid)])
                               + s * np.array([-math.sin(mid), math.cos(mid)]))
    np.testing.assert_allclose(jac[:2, 3], dv, rtol=0, atol=1e-14)
    np.testing.assert_allclose(jac[:2, 4], dom, rtol=0, atol=1e-14)
    np.testing.assert_allclose(jac[:2, 2], [-v * dt * s * math.sin(mid), v * dt * s * math.cos(mid)], atol=1e-14)


def test_casadi_form_accepts_mx_and_numeric_dt():
    x, u = ca.MX.sym("x", 3), ca.MX.sym("u", 2)
    f = ca.Function("f", [x, u], [exact_step_casadi(x, u, 0.5)])
    np.testing.assert_allclose(np.array(f([0, 0, 0], [1.0, 0.0])).ravel(), [0.5, 0.0, 0.0], atol=1e-15)
