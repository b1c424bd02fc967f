"""GPI: transition tables, kernels against the explicit matrix, the solver, the cache,
the controller. Small grids and short reference periods keep this fast."""

from __future__ import annotations

import dataclasses
import math
import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from trajtrack import ConfigError, Obstacle, Scenario, Weights, simulate
from trajtrack.controllers import GPI, REGISTRY
from trajtrack.controllers.gpi import Grid, PRESETS, Solution, build_model, cost_vector, solve_policy, transition_matrix
from trajtrack.controllers.gpi import windows
from trajtrack.controllers.gpi.kernels import NumbaKernel, NumpyKernel
from trajtrack.controllers.gpi.model import auto_margin, auto_penalty
from trajtrack.controllers.gpi.windows import axis_weights
from trajtrack.controllers.gpi.settings import SolverSettings
from trajtrack.dynamics import advance, error_step, to_error, wrap
from trajtrack.problem import escape_direction, segment_clearance
from trajtrack.shapes import Box
from trajtrack.references import Circle, Lissajous

ROOT = Path(__file__).resolve().parents[1]
SMALL = Grid(nx=5, ny=6, ntheta=6, nv=2, nomega=3, lookahead_nv=3, lookahead_nomega=5)


def matrix_backup(model):
    """Q (n_controls, N) = c_u + γ P_u V for every control, by the explicit scipy matrices."""
    nv, nw = model.control_cost.shape
    return lambda V: np.stack([cost_vector(model, k, l) + model.gamma * (transition_matrix(model, k, l) @ V.reshape(-1))
                               for k in range(nv) for l in range(nw)])


# ---------------------------------------------------------------- transitions
@settings(max_examples=25, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(nx=st.integers(3, 6), ny=st.integers(3, 6), ntheta=st.integers(3, 8), nv=st.integers(1, 3),
       nomega=st.integers(1, 3), spacing=st.sampled_from(["uniform", "quadratic"]),
       extent=st.floats(0.5, 4.0), scheme=st.sampled_from(["gaussian", "interp"]),
       sigma=st.sampled_from([(0.0, 0.0, 0.0), (0.04, 0.04, 0.004), (0.3, 0.1, 0.2)]),
       control=st.integers(0, 8))
def test_transition_rows_are_distributions(nx, ny, ntheta, nv, nomega, spacing, extent, scheme, sigma, control):
    sc = Scenario(reference=Lissajous(period=2.0), sigma=sigma)
    model = build_model(sc, Grid(nx=nx, ny=ny, ntheta=ntheta, nv=nv, nomega=nomega, extent=extent, spacing=spacing), scheme)
    for ax in (model.x, model.y, model.th):
        assert ax.w.min() >= 0
        np.testing.assert_allclose(ax.w.sum(axis=-1), 1.0, atol=1e-12)
        assert np.all(ax.w[..., ax.cnt.max():] == 0)
    k, l = divmod(control % (nv * nomega), nomega)
    P = transition_matrix(model, k, l)
    assert P.data.min() >= 0
    np.testing.assert_allclose(np.asarray(P.sum(axis=1)).ravel(), 1.0, atol=1e-12)


@pytest.mark.parametrize("scheme", ["gaussian", "interp"])
def test_theta_wraps_across_pi(scheme):
    nodes = Grid(ntheta=8).theta_nodes                  # −π, −3π/4, ..., 3π/4
    ax = axis_weights(np.array([math.pi - 0.01]), nodes, 0.004, scheme, period=2 * math.pi)
    lo, cnt, w = int(ax.lo[0]), int(ax.cnt[0]), ax.w[0]
    mass = {(lo + k) % 8: w[k] for k in range(cnt)}
    assert lo == 7                                      # the window starts at 3π/4 and wraps to −π
    assert mass[0] > 0.95 if scheme == "gaussian" else mass[0] == pytest.approx(1 - 0.01 / (math.pi / 4), abs=1e-3)
    assert sum(mass.values()) == pytest.approx(1.0)


def test_position_mass_is_clamped_to_the_border():
    nodes = Grid(nx=5, spacing="uniform").x_nodes
    for scheme in ("gaussian", "interp"):
        ax = axis_weights(np.array([3.4, -9.0]), nodes, 0.04, scheme)
        assert ax.lo[0] + ax.cnt[0] - 1 == 4 and ax.w[0, ax.cnt[0] - 1] > 0.999
        assert ax.lo[1] == 0 and ax.w[1, 0] == pytest.approx(1.0)


def test_interp_is_linear_interpolation_without_noise():
    nodes = np.array([-1.0, 0.0, 0.5, 2.0])
    ax = axis_weights(np.array([0.125]), nodes, 0.0, "interp")
    assert ax.lo[0] == 1 and ax.cnt[0] == 2
    np.testing.assert_allclose(ax.w[0, :2], [0.75, 0.25])


@pytest.mark.parametrize("sigma", [0.01, 0.04, 0.3])
def test_interp_weights_are_the_expected_hat_weights_of_the_clamped_noisy_mean(sigma):
    """w_k = E[hat_k(clip(X, x_lo, x_hi))], X ~ N(mu, σ²), over each mean's window: against
    quadrature of the piecewise-linear weights on a fine grid of X."""
    rng = np.random.default_rng(7)
    nodes = np.cumsum(rng.uniform(0.02, 0.4, 12)) - 2.0
    mu = rng.uniform(nodes[0] - 0.2, nodes[-1] + 0.2, 40)
    ax = axis_weights(mu, nodes, sigma, "interp")
    for m, lo, cnt, w in zip(mu, ax.lo, ax.cnt, ax.w):
        window = nodes[lo:lo + cnt]
        x = m + sigma * np.linspace(-9.0, 9.0, 40001)
        p = np.exp(-0.5 * ((x - m) / sigma) ** 2)
        p /= p.sum()
        xc = np.clip(x, window[0], window[-1])
        cell = np.clip(np.searchsorted(window, xc, side="right") - 1, 0, max(cnt - 2, 0))
        expected = np.zeros(cnt)
        if cnt == 1:
            expected[0] = 1.0
        else:
            frac = (xc - window[cell]) / (window[cell + 1] - window[cell])
            np.add.at(expected, cell, p * (1 - frac))
            np.add.at(expected, cell + 1, p * frac)
        np.testing.assert_allclose(w[:cnt], expected, atol=1e-6)
        assert np.all(w[cnt:] == 0)


def test_many_means_are_windowed_in_parallel_blocks_as_one_at_a_time():
    """Over SERIAL_BELOW means the windows come from parallel blocks (the last one partial):
    each mean's window is the one it gets alone, on this thread."""
    rng = np.random.default_rng(11)
    nodes = np.cumsum(rng.uniform(0.02, 0.4, 15)) - 2.0
    mu = rng.uniform(nodes[0] - 0.3, nodes[-1] + 0.3, (3, windows.SERIAL_BELOW - 5))   # 3 blocks, the last partial
    many = axis_weights(mu, nodes, 0.1, "interp")
    K = many.w.shape[-1]
    for idx in [(0, 0), (0, windows.SERIAL_BELOW - 6), (1, 0), (2, windows.SERIAL_BELOW - 6)] + \
            [tuple(i) for i in rng.integers(0, mu.shape, (60, 2))]:
        one = axis_weights(mu[idx][None], nodes, 0.1, "interp")
        assert (many.lo[idx], many.cnt[idx]) == (one.lo[0], one.cnt[0])
        np.testing.assert_array_equal(many.w[idx][:one.w.shape[1]], one.w[0])
        assert not many.w[idx][one.w.shape[1]:K].any()


@settings(max_examples=40, deadline=None)
@given(n=st.integers(3, 30), extent=st.floats(0.5, 4.0), spacing=st.sampled_from(("uniform", "quadratic")),
       sigma=st.floats(0.0, 0.5), seed=st.integers(0, 2**16))
def test_position_windows_of_shifted_nodes_are_each_means_own(n, extent, spacing, sigma, seed):
    """The windows of the means shift + nodes: each mean's own (axis_weights), exactly on
    quadratic nodes; on uniform ones the same spans, and the weights shared between the
    windows that the border does not clip within 1e-13; shifts from none to past the grid."""
    nodes = Grid(nx=n, ny=n, extent=extent, spacing=spacing).x_nodes
    shift = np.random.default_rng(seed).uniform(-1.5 * extent, 1.5 * extent, (3, 4))
    shift[0, 0] = 0.0
    fast = windows.position_weights(shift, nodes, sigma, "interp")
    own = axis_weights(shift[..., None] + nodes, nodes, sigma, "interp")
    np.testing.assert_array_equal(fast.lo, own.lo)
    np.testing.assert_array_equal(fast.cnt, own.cnt)
    assert fast.w.shape == own.w.shape
    if spacing == "uniform":
        np.testing.assert_allclose(fast.w, own.w, rtol=0, atol=1e-13)
    else:
        np.testing.assert_array_equal(fast.w, own.w)


def test_gaussian_weights_are_the_three_nearest_likelihoods_with_the_border_mass_merged():
    rng = np.random.default_rng(8)
    nodes = np.cumsum(rng.uniform(0.05, 0.4, 9)) - 1.0
    mu = np.concatenate([rng.uniform(nodes[0] - 0.5, nodes[-1] + 0.5, 60), nodes[[0, 4, 8]]])
    ax = axis_weights(mu, nodes, 0.1, "gaussian")
    ext = np.concatenate([[2 * nodes[0] - nodes[1]], nodes, [2 * nodes[-1] - nodes[-2]]])
    for m, lo, cnt, w in zip(mu, ax.lo, ax.cnt, ax.w):
        near = int(np.argmin(np.abs(nodes - m)))                   # ties: the lower node
        like = {c: math.exp(-0.5 * ((ext[c + 1] - m) / 0.1) ** 2) for c in (near - 1, near, near + 1)}
        mass = {}
        for c, p in like.items():
            mass[min(max(c, 0), 8)] = mass.get(min(max(c, 0), 8), 0.0) + p / sum(like.values())
        assert (lo, cnt) == (min(mass), len(mass))
        np.testing.assert_allclose(w[:cnt], [mass[lo + k] for k in range(cnt)], rtol=1e-12)
        assert np.all(w[cnt:] == 0)


def test_collision_penalty_marks_discs_and_outside():
    sc = Scenario.default()
    model = build_model(sc, PRESETS["default"], "gaussian", collision_penalty=7.0, margin=0.0)
    xn, yn = PRESETS["default"].x_nodes, PRESETS["default"].y_nodes
    r = sc.reference_table
    t = int(np.argmin(np.hypot(r[:, 0] + 2, r[:, 1] + 2)))      # reference closest to the disc (−2, −2)
    i, j = np.argmin(np.abs(r[t, 0] + xn + 2)), np.argmin(np.abs(r[t, 1] + yn + 2))
    assert model.penalty[t, i, j] == 7.0
    assert model.penalty[t, 0, 0] == 7.0                            # (−3, −3) off it: outside the workspace
    assert model.penalty[t, len(xn) // 2, len(yn) // 2] == 7.0        # the reference itself is in the disc
    assert model.penalty[0, len(xn) // 2, len(yn) // 2] == 0.0        # but free at t = 0


def test_auto_penalty_is_the_worst_discounted_tracking_cost():
    """collision_penalty="auto" = (max state cost + max control cost) / (1 − γ) on the grid:
    for the default scenario (Q = 4·I, q = 2, h = 1 − cos, R = 0.1·I, γ = 0.95, extent 3 m)
    that is (4·(3² + 3²) + 2·2 + 0.1·(1² + 1²)) / 0.05 = 1524."""
    sc = Scenario.default()
    model = build_model(sc, PRESETS["default"], "gaussian", collision_penalty="auto")
    assert auto_penalty(model.state_cost, model.control_cost, 0.95) == pytest.approx(1524.0)
    assert model.penalty.max() == pytest.approx(1524.0)
    fixed = build_model(sc, PRESETS["default"], "gaussian", collision_penalty=1524.0)
    np.testing.assert_array_equal(model.penalty > 0, fixed.penalty > 0)


def test_auto_penalty_option():
    assert SolverSettings(collision_penalty="auto").collision_penalty == "auto"
    with pytest.raises(ConfigError) as err:
        SolverSettings(collision_penalty="big")
    assert err.value.field == "collision_penalty"


def test_auto_margin_is_the_chord_dip_plus_one_and_a_half_sigma():
    """margin="auto" = the most step_dip of the obstacles + 1.5·max(σ_x, σ_y): discs 0.3 and
    0.7 m, robot 0.2 m, so the smaller's √(R² + (v_max·Δ)²/4) − R with R = 0.5; a 0.6 m step
    (1.2 m/s × 0.5 s); σ = (0.04, 0.06): √(0.25 + 0.09) − 0.5 + 0.09 = 0.173095...; a box
    beside them dips more (its corners are rounded by the robot's radius only)."""
    sc = Scenario(obstacles=(Obstacle((0.0, 0.0), 0.3), Obstacle((2.0, 2.0), 0.7)), robot_radius=0.2,
                  v_max=1.2, dt=0.5, sigma=(0.04, 0.06, 0.004))
    assert auto_margin(sc) == pytest.approx(math.sqrt(0.25 + 0.09) - 0.5 + 0.09)
    assert auto_margin(Scenario(obstacles=())) == pytest.approx(0.06)     # no discs: 1.5 σ
    box = Box((-1.5, 1.5), (0.8, 0.6), 0.4)                            # past its corners: less than a point's
    boxed = dataclasses.replace(sc, obstacles=(*sc.obstacles, box))
    assert auto_margin(boxed) == pytest.approx(box.step_dip(0.6, 0.2) + 0.09)
    assert auto_margin(boxed) > auto_margin(sc) and box.step_dip(0.6, 0.2) < math.sqrt(0.04 + 0.09) - 0.2
    auto = build_model(sc, PRESETS["default"], "gaussian", collision_penalty=7.0, margin="auto")
    fixed = build_model(sc, PRESETS["default"], "gaussian", collision_penalty=7.0, margin=auto_margin(sc))
    np.testing.assert_array_equal(auto.penalty, fixed.penalty)
    assert SolverSettings(margin="auto").margin == "auto"
    with pytest.raises(ConfigError) as err:
        SolverSettings(margin="wide")
    assert err.value.field == "margin"


# ---------------------------------------------------------------- kernels
@pytest.mark.parametrize("scheme, plant, sigma_theta, grid", [
    ("gaussian", "euler", None, SMALL), ("interp", "euler", None, SMALL), ("interp", "exact", None, SMALL),
    ("interp", "euler", 0.3, SMALL),      # fewer controls than θ̃ nodes per factor: θ̃ sums first, as under exact
    ("interp", "euler", 0.3, Grid(nx=5, ny=6, ntheta=6, nv=2, nomega=9)),   # more: node contractions, long windows
    ("interp", "exact", None, Grid(nx=7, ny=4, ntheta=6, nv=2, nomega=3))])  # nx > ny
def test_kernels_match_the_sparse_matrix(short, scheme, plant, sigma_theta, grid):
    sc = short.replace(plant=plant)
    if sigma_theta is not None:                         # θ̃ windows longer than 3 nodes
        sc = sc.replace(sigma=(*sc.sigma[:2], sigma_theta))
    model = build_model(sc, grid, scheme)
    assert (model.th.cnt.max() > 3) == (sigma_theta is not None)
    rng = np.random.default_rng(1)
    V = 50 * rng.random(model.shape)
    nt, na = model.shape[:2]
    Q = matrix_backup(model)(V).reshape((-1,) + model.shape)
    policy = rng.integers(0, model.n_controls, model.shape).astype(np.int32)
    Q_pol = np.take_along_axis(Q, policy[None], axis=0)[0]
    none = np.full(model.shape[1:], -1, dtype=np.int32)
    for kernel in (NumpyKernel(model), NumbaKernel(model)):
        for t in range(nt):
            Vt, Pt = kernel.improve(t, V[(t + 1) % nt], np.arange(na), none)
            np.testing.assert_allclose(Vt, Q[:, t].min(axis=0), rtol=0, atol=1e-9)
            np.testing.assert_allclose(np.take_along_axis(Q[:, t], Pt[None], 0)[0], Vt, rtol=0, atol=1e-9)
            Ve = kernel.evaluate(t, V[(t + 1) % nt], np.arange(na), policy[t])
            np.testing.assert_allclose(Ve, Q_pol[t], rtol=0, atol=1e-9)
        shard = np.array([4, 1])                        # a θ̃ shard gives the same rows
        Vs, Ps = kernel.improve(3, V[4], shard, none)
        np.testing.assert_allclose(Vs, Q[:, 3, shard].min(axis=0), rtol=0, atol=1e-9)


def test_improvement_keeps_the_old_control_on_ties(short):
    model = build_model(short, SMALL, "interp", weights=Weights(R=(0.0, 0.0)))
    V_next = np.zeros(model.shape[1:])                  # free controls, V = 0: every control ties
    for kernel in (NumpyKernel(model), NumbaKernel(model)):
        for old, expected in ((4, 4), (-1, 0)):         # keep the old one; without one, the first
            _, P = kernel.improve(0, V_next, np.arange(6), np.full(model.shape[1:], old, dtype=np.int32))
            assert np.all(P == expected)


# ---------------------------------------------------------------- solver
@pytest.mark.parametrize("backend", ["numba", "numpy"])
def test_solution_satisfies_bellman(short, backend):
    tol = 1e-6
    sol = solve_policy(short, grid=SMALL, transitions="interp", backend=backend, tol=tol, cache=False, progress=False)
    assert sol.stats["converged"]
    model = build_model(short, SMALL, "interp")
    Q = matrix_backup(model)(sol.V)
    assert np.max(np.abs(Q.min(axis=0) - sol.V.reshape(-1))) <= tol
    Q_pol = np.take_along_axis(Q, sol.policy.reshape(1, -1), axis=0)[0]
    assert np.max(Q_pol - Q.min(axis=0)) <= 1e-6    # the policy is greedy for its value
    s = sol.stats
    assert s["sweeps"]["improve"] >= 2 and s["residuals"][-1]["changed"] == 0
    assert s["time_s"]["solve"] > 0 and s["memory_bytes"]["explicit_tensor"] > s["memory_bytes"]["tables"]


PARALLEL_SOLVE = """
import sys
import numpy as np
from trajtrack import Scenario
from trajtrack.controllers.gpi import solve_policy
from trajtrack.references import Lissajous
sol = solve_policy(Scenario(reference=Lissajous(period=5.0)), cache=False, progress=False)
np.savez(sys.argv[1], V=sol.V, policy=sol.policy)
"""


def test_numba_threads_change_no_bit_of_the_solution(short, tmp_path):
    """The default grid's windows (in parallel blocks) and backups (prange over θ̃ nodes)
    on another number of Numba threads, in a process of its own: the same V and policy."""
    import numba

    threads = 1 if numba.config.NUMBA_NUM_THREADS > 1 else 2
    env = {**os.environ, "NUMBA_NUM_THREADS": str(threads)}
    subprocess.run([sys.executable, "-c", PARALLEL_SOLVE, str(tmp_path / "other.npz")], env=env, check=True,
                   timeout=300)
    here = solve_policy(short, cache=False, progress=False)
    with np.load(tmp_path / "other.npz") as other:
        np.testing.assert_array_equal(other["policy"], here.policy)
        np.testing.assert_array_equal(other["V"], here.V)


ONE_SPECIALISATION = """
import pickle
import numpy as np
from trajtrack import Scenario
from trajtrack.controllers import GPI
from trajtrack.controllers.gpi import Grid, build_model, kernels, lookahead, solve_policy
from trajtrack.controllers.gpi.distributed import ShardActor
from trajtrack.references import Circle

sc = Scenario(reference=Circle(period=4.0), x0=(1.5, 0.0, 0.0))
grid = Grid(nx=5, ny=5, ntheta=4, nv=2, nomega=3, lookahead_nv=3, lookahead_nomega=3)
solve_policy(sc, grid=grid, cache=False, progress=False)                      # local, writable arrays
model = build_model(sc, grid, "interp")
V = np.zeros(model.shape[1:]); V.setflags(write=False)                        # as the object store gives it
pol = np.zeros((2,) + model.shape[2:], dtype=np.int32); pol.setflags(write=False)
actor = ShardActor(model, 1)
actor.improve(0, V, np.arange(2), pol); actor.evaluate(0, V, np.arange(2), pol)
ctrl = GPI(sc, grid=grid, cache=False, progress=False)
ctrl(0, np.array(sc.x0))
state = ctrl._look.__getstate__()
for value in state.values():
    if isinstance(value, np.ndarray):
        value.setflags(write=False)
copy = pickle.loads(pickle.dumps(ctrl))
copy._look.__setstate__(state)                                                # read-only tables, as from Ray
copy(1, np.array(sc.x0))
print(len(kernels._improve_nb.signatures), len(kernels._evaluate_nb.signatures), len(lookahead._choose.signatures))
"""


def test_a_local_solve_and_ray_inputs_share_one_compiled_kernel():
    """A local solve, the Ray actor's read-only inputs and a lookahead loaded with read-only
    tables call one specialisation of each Numba kernel (a second would be compiled, and
    cached, again), in a process of its own."""
    out = subprocess.run([sys.executable, "-c", ONE_SPECIALISATION], capture_output=True, text=True, check=True,
                         timeout=300)
    assert out.stdout.split() == ["1", "1", "1"], out.stdout + out.stderr


def test_value_iteration_and_gpi_agree(short):
    a = solve_policy(short, grid=SMALL, evaluations=0, tol=1e-8, cache=False, progress=False)
    b = solve_policy(short, grid=SMALL, evaluations=5, tol=1e-8, cache=False, progress=False)
    assert a.stats["sweeps"]["evaluate"] == 0 and b.stats["sweeps"]["evaluate"] > 0
    np.testing.assert_allclose(a.V, b.V, atol=1e-7)


def test_policy_avoids_a_disc_on_the_reference():
    disc = Obstacle((0.0, 1.5), 0.3)                    # on the circle the reference follows
    sc = Scenario(reference=Circle(radius=1.5, period=25.0), obstacles=(disc,), steps=80, x0=(1.5, 0.0, math.pi / 2))
    r = sc.ref(np.arange(sc.steps))
    assert np.min(np.hypot(r[:, 0] - 0.0, r[:, 1] - 1.5)) < disc.radius / 2   # a perfect tracker collides
    grid = Grid(nx=11, ny=11, ntheta=16, nv=3, nomega=5, lookahead_nv=5, lookahead_nomega=9)
    collisions = {}
    for penalty, risk in ((0.0, None), (1e3, None), (0.0, "auto")):
        ctrl = GPI(sc, grid=grid, cache=False, progress=False, collision_penalty=penalty, margin=0.1, risk=risk)
        collisions[penalty, risk] = sum(simulate(sc, ctrl, seed=s).metrics["collisions"] for s in range(2))
    # the value's penalty alone keeps it out, and so does the lookahead's risk filter alone
    assert collisions[0.0, None] > 0 and collisions[1e3, None] == 0 and collisions[0.0, "auto"] == 0


# ---------------------------------------------------------------- cache
def test_cache_hit_miss_and_corruption(short, tmp_path):
    kw = dict(grid=SMALL, transitions="gaussian", progress=False)
    first = solve_policy(short, **kw)
    files = list((tmp_path / "cache").glob("gpi-*.npz"))
    assert first.stats["cache"] == "miss" and len(files) == 1
    hit = solve_policy(short, **kw)
    assert hit.stats["cache"] == "hit" and hit.stats.time_s.load > 0 and first.stats.time_s.load is None
    np.testing.assert_array_equal(hit.V, first.V)
    np.testing.assert_array_equal(hit.policy, first.policy)
    assert solve_policy(short, **kw, tol=1e-4).stats["cache"] == "miss"          # other options, other key
    path = files[0]
    for damage in (lambda b: b[: len(b) // 2], lambda b: b"garbage" * 10):
        path.write_bytes(damage(path.read_bytes()))
        again = solve_policy(short, **kw)
        assert again.stats["cache"] == "miss"
        np.testing.assert_array_equal(again.V, first.V)
        assert Solution.load(path, first.key).stats["cache"] == "miss"         # rewritten whole
    with pytest.raises(ValueError):
        Solution.load(path, "another key")
    assert solve_policy(short, **kw, cache=False).stats["cache"] == "off"


def test_save_load_round_trip(short, tmp_path):
    sol = solve_policy(short, grid=SMALL, cache=False, progress=False)
    sol.save(tmp_path / "s.npz")
    back = Solution.load(tmp_path / "s.npz")
    assert back.grid == SMALL and back.transitions == sol.transitions
    np.testing.assert_array_equal(back.controls(), sol.controls())
    assert not list(tmp_path.glob("*.tmp"))


# ---------------------------------------------------------------- controller
def test_controller_protocol_and_lookups(short):
    ctrl = GPI(short, grid=SMALL, lookup="nearest", progress=False)
    assert REGISTRY["gpi"] is GPI and ctrl.name == "gpi" and ctrl.statuses == ("ok", "over_risk")
    assert ctrl.build_time_s > 0 and ctrl.weights == short.weights
    sol = ctrl.solution
    t, a, i, j = 3, 2, 1, 4
    e = np.array([SMALL.x_nodes[i] + 0.01, SMALL.y_nodes[j] - 0.01, SMALL.theta_nodes[a] + 0.02])
    state = short.ref(t) + e
    np.testing.assert_array_equal(ctrl(t, state), sol.controls()[t, a, i, j])
    look = GPI(short, grid=SMALL, progress=False)                              # cache hit
    assert look.solution.stats["cache"] == "hit"
    u = look(t, state)
    q, risk = look.q_values(t, e), look.step_risks(t, e)
    assert u.shape == (2,) and short.v_min <= u[0] <= short.v_max and short.omega_min <= u[1] <= short.omega_max
    assert q.shape == risk.shape == (SMALL.lookahead_nv, SMALL.lookahead_nomega)
    assert look.status == "ok" and (risk <= look.risk).any()
    k, l = np.unravel_index(np.argmin(np.where(risk <= look.risk, q, np.inf)), q.shape)
    assert u[0] == SMALL.lookahead_controls(short)[0][k] and u[1] == SMALL.lookahead_controls(short)[1][l]


def test_lookahead_expectation_is_the_interpolated_value(short):
    """With no noise and V linear in p̃x, the lookahead's E V equals V at the mean."""
    sc = short.replace(sigma=(0.0, 0.0, 0.0))
    ctrl = GPI(sc, grid=Grid(**{**SMALL.to_dict(), "spacing": "uniform"}), progress=False, cache=False)
    ctrl.solution.V[:] = ctrl.solution.grid.x_nodes[None, None, :, None] * 2.0
    e = np.array([0.3, -0.2, 0.4])
    q = ctrl.q_values(0, e)
    v = SMALL.lookahead_controls(sc)[0]
    r0, r1 = sc.ref(0), sc.ref(1)
    x_next = e[0] + sc.dt * v * np.cos(e[2] + r0[2]) + r0[0] - r1[0]
    expected = ctrl.control_costs + sc.weights.gamma * 2.0 * np.clip(x_next, -3, 3)[:, None]
    np.testing.assert_allclose(q, expected, atol=1e-12)


def test_risk_filter_waits_rather_than_clip_a_disc():
    """figure8_discs starts between two discs heading 45°: every step forward clips the upper
    disc's edge with probability above ε, so the filtered lookahead stands and turns; each
    control of a run keeps its step's risk bound within ε; where no control can, it takes
    the least risky and says so."""
    sc = Scenario.from_toml(ROOT / "examples/scenarios/figure8_discs.toml").replace(steps=40)
    ctrl = GPI(sc, grid=SMALL, cache=False, progress=False)
    v, om = SMALL.lookahead_controls(sc)
    e0 = to_error(np.array(sc.x0), sc.ref(0))
    risk = ctrl.step_risks(0, e0)
    assert ctrl.risk == pytest.approx(1 / (1000 * sc.steps))
    assert np.all(risk[v > 0] > 10 * ctrl.risk) and np.all(risk[v == 0] <= ctrl.risk)
    assert ctrl(0, np.array(sc.x0))[0] == 0.0 and ctrl.status == "ok"
    run = simulate(sc, ctrl, seed=0)
    for t in range(sc.steps):
        k, l = int(np.flatnonzero(v == run.controls[t, 0])[0]), int(np.flatnonzero(om == run.controls[t, 1])[0])
        bound = ctrl.step_risks(t, to_error(run.states[t], sc.ref(t)))
        assert bound[k, l] <= ctrl.risk if run.status[t] == "ok" else bound[k, l] == bound.min()
    stuck = np.array([0.0, 0.19, math.pi / 2])          # 1 cm from the disc, facing it
    u = ctrl(0, stuck)
    bound = ctrl.step_risks(0, to_error(stuck, sc.ref(0)))
    assert ctrl.status == "over_risk" and bound.min() > ctrl.risk and u[0] == 0.0
    assert bound[0, int(np.flatnonzero(om == u[1])[0])] == bound.min()


def test_inside_a_disc_the_lookahead_steps_out_where_every_risk_is_one():
    """With the robot inside a disc every control's risk bound is 1; the lookahead takes a
    control whose mean successor is clearest (a plain search over the controls), not the
    first (a stop, which left it there)."""
    sc = Scenario.from_toml(ROOT / "examples/scenarios/figure8_discs.toml").replace(steps=40)
    ctrl = GPI(sc, grid=SMALL, cache=False, progress=False)
    v, om = SMALL.lookahead_controls(sc)
    inside = np.array([0.0, 0.25, -math.pi / 2])         # inside the upper disc, facing out
    e = to_error(inside, sc.ref(0))
    assert np.all(ctrl.step_risks(0, e) == 1.0)
    u = ctrl(0, inside)
    best, best_clear = None, -np.inf
    for vk in v:
        for wl in om:
            q = advance(inside, np.array([vk, wl]), sc.dt, sc.model)
            clear = float(segment_clearance(sc, q[None, :2], q[None, :2])[0])
            if clear > best_clear + 1e-12:
                best, best_clear = (vk, wl), clear
    q = advance(inside, u, sc.dt, sc.model)
    assert ctrl.status == "over_risk" and u[0] == best[0] > 0
    assert segment_clearance(sc, q[None, :2], q[None, :2])[0] == pytest.approx(best_clear, abs=1e-12)
    assert segment_clearance(sc, q[None, :2], q[None, :2])[0] > segment_clearance(sc, inside[None, :2],
                                                                                    inside[None, :2])[0]


def test_at_the_border_with_no_control_within_its_risk_the_lookahead_turns_away():
    """0.1 m from the bottom side, heading along it: every control's step risk exceeds ε and
    the least risky ones end equally clear (a stop, or a step along the side); of those the
    lookahead takes the one that turns toward the inside (ω_max), where the first (ω_min)
    would turn it to face the side."""
    sc = Scenario.default().replace(steps=40, obstacles=())
    ctrl = GPI(sc, grid=SMALL, cache=False, progress=False)
    x = np.array([0.0, sc.workspace[2] + 0.1, 0.0])
    assert np.all(ctrl.step_risks(0, to_error(x, sc.ref(0))) > ctrl.risk)
    assert tuple(ctrl(0, x)) == (0.0, sc.omega_max) and ctrl.status == "over_risk"
    for side, heading, turn in ((1, math.pi, sc.omega_max), (0, math.pi / 2, sc.omega_min)):   # the top; the left
        x = np.array([sc.workspace[0] + 0.1, 0.0, heading]) if side == 0 else np.array([0.0, sc.workspace[3] - 0.1, heading])
        assert ctrl(0, x)[1] == turn


def test_escape_direction_points_away_from_the_nearest_obstacle_or_side():
    sc = Scenario.default().replace(obstacles=(Obstacle((1.0, 0.0), 0.5),), robot_radius=0.1, x0=(0.0, -2.0, 0.0))
    for p in ((1.8, 0.3), (1.2, 0.1), (0.2, -0.4)):          # outside, inside, outside the grown disc
        d = np.subtract(p, (1.0, 0.0))
        np.testing.assert_allclose(escape_direction(sc, np.array(p)), d / np.linalg.norm(d), atol=1e-6)
    np.testing.assert_allclose(escape_direction(sc, np.array([-2.95, 2.0])), [1.0, 0.0], atol=1e-6)
    np.testing.assert_allclose(escape_direction(sc, np.array([-2.0, 2.97])), [0.0, -1.0], atol=1e-6)


@pytest.mark.parametrize("option, value", [
    ("lookup", "greedy"), ("transitions", "exact"), ("backend", "cuda"), ("grid", "huge"),
    ("evaluations", -1), ("tol", 0.0), ("max_iterations", 0), ("cache", "yes"), ("progress", 1),
    ("weights", "heavy"), ("margin", -0.1), ("collision_penalty", float("nan")), ("risk", 0.7), ("risk", "low"),
])
def test_bad_options_name_the_option(short, option, value):
    with pytest.raises(ConfigError) as err:
        GPI(short, **{option: value})
    assert err.value.field == option


def test_grid_files(tmp_path):
    assert Grid.from_toml(ROOT / "examples/grids/default.toml") == PRESETS["default"]
    assert Grid.from_toml(ROOT / "examples/grids/fine.toml") == PRESETS["fine"]
    bad = tmp_path / "g.toml"
    bad.write_text("[grid]\nnx = 2\n")
    with pytest.raises(ConfigError) as err:
        Grid.from_toml(bad)
    assert err.value.field == "grid.nx"
    bad.write_text("nz = 4\n")
    with pytest.raises(ConfigError, match="grid.nz"):
        Grid.from_toml(bad)
    nodes = Grid(nx=5, extent=2.0).x_nodes
    np.testing.assert_allclose(nodes, [-2.0, -0.5, 0.0, 0.5, 2.0])                # 2·s|s|
    assert len(Grid(ntheta=40).theta_nodes) == 40 and Grid(ntheta=40).theta_nodes.max() < math.pi


@pytest.mark.parametrize("plant", ["euler", "exact", "mujoco"])
def test_transition_means_follow_error_step(short, plant):
    """Without noise the "interp" factors are hat weights, so each factor's mean node is the
    mean successor: it must equal error_step of the scenario's model (exact for the exact
    and MuJoCo plants) from the node under the control (a sign slip in the shift, or the
    Euler shift under the exact model, would move it)."""
    sc = short.replace(sigma=(0.0, 0.0, 0.0), plant=plant)
    grid = Grid(nx=9, ny=9, ntheta=12, nv=3, nomega=3, spacing="uniform")
    m = build_model(sc, grid, "interp")
    xn, yn, thn = grid.x_nodes, grid.y_nodes, grid.theta_nodes
    v, om = grid.controls(sc)
    rng = np.random.default_rng(0)
    checked = 0
    for _ in range(300):
        t, a, i, j, k, l = (int(rng.integers(n)) for n in (sc.period_steps, grid.ntheta, grid.nx, grid.ny, len(v),
                                                           len(om)))
        want = error_step(np.array([xn[i], yn[j], thn[a]]), np.array([v[k], om[l]]), sc.ref(t), sc.ref(t + 1), sc.dt,
                          model=sc.model)
        c = m.pos[k, l]
        if np.max(np.abs(want[:2])) > grid.extent:
            continue                                   # beyond the grid: clamped to its border
        mx = sum(m.x.w[t, a, c, i, q] * xn[m.x.lo[t, a, c, i] + q] for q in range(m.x.cnt[t, a, c, i]))
        my = sum(m.y.w[t, a, c, j, q] * yn[m.y.lo[t, a, c, j] + q] for q in range(m.y.cnt[t, a, c, j]))
        steps = sum(m.th.w[t, a, l, q] * q for q in range(m.th.cnt[t, a, l]))
        mth = thn[m.th.lo[t, a, l]] + steps * 2 * math.pi / grid.ntheta
        assert (mx, my) == pytest.approx((want[0], want[1]), abs=1e-9)
        assert wrap(mth - want[2]) == pytest.approx(0.0, abs=1e-9)
        checked += 1
    assert checked > 100


def test_cache_key_depends_on_what_the_policy_depends_on(short):
    from trajtrack.controllers.gpi import SolverSettings, problem_key

    s = SolverSettings(grid=SMALL)
    key = problem_key(short, s)
    assert problem_key(short.replace(steps=17, x0=(1.0, 0.5, 0.0)), s) == key       # not steps, x0
    assert problem_key(short, s.with_options(backend="numpy", workers=3)) == key     # not how it is computed
    assert problem_key(short, s.with_options(weights=short.weights)) == key          # weights resolved
    assert problem_key(short.replace(sigma=(0.05, 0.04, 0.004)), s) != key
    assert problem_key(short, s.with_options(tol=1e-4)) != key
    exact = problem_key(short.replace(plant="exact"), s)
    assert exact != key                                                              # the model
    assert problem_key(short.replace(plant="mujoco"), s) == exact                    # its model is exact
    assert problem_key(short.replace(robot_radius=0.1), s) != key


def test_flat_options_go_to_the_dataclass_that_owns_them(short):
    from trajtrack.controllers.gpi import GPISettings

    s = GPISettings.make(grid=SMALL, lookup="nearest", tol=1e-4, progress=False)
    assert s.lookup == "nearest" and s.solver.tol == 1e-4 and s.solver.grid == SMALL and not s.progress
    ctrl = GPI(short, settings=s)
    assert ctrl.settings is s and ctrl.solution.grid == SMALL
    with pytest.raises(ConfigError, match="option speed"):
        GPISettings.make(speed=1)


def test_solution_statistics_are_typed_and_survive_the_file(short, tmp_path):
    """A solution's stats: typed fields, the same by key, written and read back whole; the
    solution is frozen (loading from the cache makes a new one)."""
    import dataclasses

    from trajtrack.controllers.gpi import SolveStats

    sol = solve_policy(short, grid=SMALL, progress=False, cache=False)
    s = sol.stats
    assert isinstance(s, SolveStats) and s.cache == "off" and s.time_s.load is None
    assert s.time_s.solve == pytest.approx(s.time_s.precompute + s.time_s.setup + s.time_s.improve + s.time_s.evaluate)
    assert s.sweeps["improve"] == sum(r.kind == "improve" for r in s.residuals) == len(
        [r for r in s["residuals"] if r["kind"] == "improve"])
    sol.save(tmp_path / "s.npz")
    back = Solution.load(tmp_path / "s.npz", sol.key)
    assert back.stats == s and isinstance(back.stats.residuals[0], type(s.residuals[0]))
    with pytest.raises(dataclasses.FrozenInstanceError):
        sol.stats = s
