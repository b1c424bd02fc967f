"""GPI's fused online lookahead against the NumPy implementation it replaced (kept here as
the reference): the same Q values, the same choice at random states, the same runs."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest

from trajtrack import Scenario, simulate
from trajtrack.controllers import GPI
from trajtrack.controllers.gpi import Grid
from trajtrack.controllers.gpi.model import position_factors, separable_means
from trajtrack.controllers.gpi.windows import axis_weights
from trajtrack.dynamics import advance, to_error
from trajtrack.problem import segment_clearance, segment_risk
from trajtrack.shapes import Box, Disc

ROOT = Path(__file__).resolve().parents[1]
SMALL = Grid(nx=5, ny=6, ntheta=6, nv=2, nomega=3, lookahead_nv=3, lookahead_nomega=5)


# ---------------------------------------------------------------- the NumPy reference
def reference_q_risk(ctrl: GPI, t: int, e: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Q (nv', nω') and the step risks (nv', nω') of ``ctrl``'s lookahead at error state e."""
    sc, g = ctrl.scenario, ctrl.solution.grid
    v, om = g.lookahead_controls(sc)
    pos = position_factors(len(v), len(om), sc.model)
    mx, mth = separable_means(e, v, om, sc.ref(t), sc.ref(t + 1), sc.dt, sc.model)
    V = ctrl.solution.V[(t + 1) % sc.period_steps]
    na, nx, ny = V.shape
    sx, sy, st = sc.sigma
    X = axis_weights(mx[:, 0], g.x_nodes, sx, "interp")
    Y = axis_weights(mx[:, 1], g.y_nodes, sy, "interp")
    TH = axis_weights(mth, g.theta_nodes, st, "interp", period=2 * math.pi)
    ix = np.minimum(X.lo[:, None] + np.arange(X.w.shape[1]), nx - 1)
    iy = np.minimum(Y.lo[:, None] + np.arange(Y.w.shape[1]), ny - 1)
    A = np.einsum("avij,vi,vj->va", V[:, ix[:, :, None], iy[:, None, :]], X.w, Y.w)
    ia = (TH.lo[:, None] + np.arange(TH.w.shape[1])) % na
    EV = np.einsum("vlk,lk->vl", A[pos[:, :, None], ia[None, :, :]], TH.w)
    # off the grid: V at its edge plus κ times the excess squared, at the mean, κ = max(Q)/(1 − γ)
    edge = np.column_stack([np.clip(mx[:, 0], g.x_nodes[0], g.x_nodes[-1]),
                            np.clip(mx[:, 1], g.y_nodes[0], g.y_nodes[-1])])
    out = max(ctrl.weights.Q) / (1 - ctrl.weights.gamma) * np.sum((mx - edge) ** 2, axis=1)
    risk = segment_risk(sc, e[:2] + sc.ref(t)[:2], mx + sc.ref(t + 1)[:2], max(sx, sy))[pos]
    return ctrl.control_costs + ctrl.weights.gamma * (EV + out[pos]), risk


def reference_control(ctrl: GPI, t: int, state: np.ndarray) -> tuple[np.ndarray, str]:
    """The control and status of the lookahead as it was computed before the fused kernel;
    where no control is within ε, the least risky, among those the ones whose noise-free step
    (the plant's) ends clearest, and among those the one then heading most nearly up the
    clearance's gradient."""
    sc = ctrl.scenario
    x = np.asarray(state, dtype=float)
    q, risk = reference_q_risk(ctrl, t, to_error(x, sc.ref(t)))
    v, om = ctrl.solution.grid.lookahead_controls(sc)
    status = "ok"
    if ctrl.risk is not None:
        safe = risk <= ctrl.risk
        status = "ok" if safe.any() else "over_risk"
        if not safe.any():
            ends = np.array([[advance(x, np.array([vk, wl]), sc.dt, sc.model) for wl in om] for vk in v])
            clear = np.where(risk <= risk.min(), segment_clearance(sc, ends[..., :2], ends[..., :2]), -np.inf)
            tied = clear >= clear.max()
            facing = np.full(q.shape, -np.inf)
            for k, l in zip(*np.nonzero(tied)):
                facing[k, l] = np.array([np.cos(ends[k, l, 2]), np.sin(ends[k, l, 2])]) @ clearance_gradient(sc, ends[k, l, :2])
            q = -facing
        else:
            q = np.where(safe, q, np.inf)
    k, l = np.unravel_index(int(np.argmin(q)), q.shape)
    return np.array([v[k], om[l]]), status


def clearance_gradient(sc: Scenario, p: np.ndarray, h: float = 1e-6) -> np.ndarray:
    """The unit gradient (2,) of the clearance to the nearest obstacle or side at p, by central differences."""
    g = np.array([(segment_clearance(sc, p + d, p + d) - segment_clearance(sc, p - d, p - d)) / (2 * h)
                  for d in np.eye(2) * h])
    return g / np.linalg.norm(g)


def random_states(sc: Scenario, rng: np.random.Generator, n: int, spread: float = 0.6) -> list[tuple]:
    """n (t, state (3,)) pairs: a reference state plus a Gaussian error (m, m, rad)."""
    out = []
    for _ in range(n):
        t = int(rng.integers(0, 3 * sc.period_steps))
        out.append((t, sc.ref(t) + rng.normal(0.0, [spread, spread, 1.0])))
    return out


# ---------------------------------------------------------------- controllers
@pytest.fixture(scope="module")
def maps() -> dict[str, GPI]:
    """GPI on the default grid on the default map and on cluttered (solved once, no cache)."""
    scenarios = {"default": Scenario.default(),
                 "cluttered": Scenario.from_toml(ROOT / "examples/scenarios/cluttered.toml")}
    return {name: GPI(sc, cache=False, progress=False) for name, sc in scenarios.items()}


def small(sc: Scenario, **options) -> GPI:
    return GPI(sc, grid=SMALL, cache=False, progress=False, **options)


def assert_same_lookahead(ctrl: GPI, states: list[tuple[int, np.ndarray]]) -> None:
    """Q to 1e-9 relative, the same argmin of Q, the same control and status at each state."""
    sc = ctrl.scenario
    for t, x in states:
        e = to_error(x, sc.ref(t))
        q_ref, _ = reference_q_risk(ctrl, t, e)
        q = ctrl.q_values(t, e)
        np.testing.assert_allclose(q, q_ref, rtol=1e-9, atol=0)
        assert np.argmin(q) == np.argmin(q_ref)
        u_ref, status = reference_control(ctrl, t, x)
        np.testing.assert_array_equal(ctrl(t, x), u_ref)
        assert ctrl.status == status


@pytest.mark.parametrize("name", ["default", "cluttered"])
def test_default_grid_matches_reference(maps, name):
    ctrl = maps[name]
    assert ctrl._look.fast_risk
    before = ctrl.exact_steps
    assert_same_lookahead(ctrl, random_states(ctrl.scenario, np.random.default_rng(31), 300))
    assert ctrl.exact_steps - before < 300 // 4          # the kernel decides most steps itself
    assert_same_lookahead(ctrl, random_states(ctrl.scenario, np.random.default_rng(32), 40, spread=3.0))


def test_beyond_the_grid_the_lookahead_heads_back():
    """An error beyond the grid's ±extent (its value flat there, the mass on the edge nodes):
    facing the reference, GPI drives toward it at full speed and the error shrinks."""
    sc = Scenario.default().replace(obstacles=(), workspace=(-8.0, 8.0, -8.0, 8.0))
    ctrl = small(sc, risk=None)
    extent = ctrl.solution.grid.extent
    for t, side in [(0, (1.0, 0.0)), (3, (0.0, -1.0)), (7, (-0.6, 0.8))]:
        r = sc.ref(t)
        p = r[:2] + (extent + 1.5) * np.array(side)
        x = np.array([*p, math.atan2(-side[1], -side[0])])
        u = ctrl(t, x)
        assert u[0] == sc.v_max
        nxt = advance(x, u, sc.dt, sc.model)
        assert np.hypot(*(nxt[:2] - sc.ref(t + 1)[:2])) < np.hypot(*(x[:2] - sc.ref(t + 1)[:2])) - 0.5 * sc.v_max * sc.dt


@pytest.mark.filterwarnings("ignore:divide by zero:RuntimeWarning")     # the risk bound at σ = 0
@pytest.mark.parametrize("scenario", [
    Scenario.default(),
    Scenario.default().replace(obstacles=(Disc((0.0, 0.0), 0.4), Box((1.0, -1.0), (1.0, 0.3), 0.3))),  # NumPy risks
    Scenario.from_toml(ROOT / "examples/scenarios/course2026.toml"),                               # the exact model
    Scenario.default().replace(sigma=(0.0, 0.0, 0.0)),
], ids=["default", "box", "exact", "no-noise"])
def test_small_grid_matches_reference(scenario, short):
    sc = scenario.replace(reference=short.reference) if scenario.model == "euler" else scenario
    ctrl = small(sc)
    assert_same_lookahead(ctrl, random_states(sc, np.random.default_rng(7), 300, spread=1.0))


def test_without_a_risk_filter_matches_reference(short):
    ctrl = small(short, risk=None)
    assert ctrl.risk is None
    assert_same_lookahead(ctrl, random_states(short, np.random.default_rng(3), 200))


def test_over_risk_falls_back_to_the_least_risky():
    """1 cm from a disc and facing it no control is within ε: the NumPy path decides."""
    sc = Scenario.from_toml(ROOT / "examples/scenarios/figure8_discs.toml")
    ctrl = small(sc)
    stuck = np.array([0.0, 0.19, math.pi / 2])
    before = ctrl.exact_steps
    u_ref, status = reference_control(ctrl, 0, stuck)
    np.testing.assert_array_equal(ctrl(0, stuck), u_ref)
    assert status == ctrl.status == "over_risk" and ctrl.exact_steps == before + 1


@pytest.mark.parametrize("name", ["default", "cluttered"])
def test_runs_are_the_same(maps, name):
    """simulate with the fused lookahead gives the states of the reference, to the bit."""
    ctrl = maps[name]
    sc = ctrl.scenario
    for seed in range(1000, 1003):
        new = simulate(sc, ctrl, seed=seed)
        old = simulate(sc, lambda t, x: reference_control(ctrl, t, x)[0], seed=seed)
        assert np.abs(new.states - old.states).max() == 0.0
