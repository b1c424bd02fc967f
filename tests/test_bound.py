"""The noise-free bound: the grid programme against brute force, against real runs, and its checks."""

import itertools
import math
from pathlib import Path

import numpy as np
import pytest

from trajtrack import ConfigError, Scenario, simulate
from trajtrack.bound import Bound, grid_path, lower_bound
from trajtrack.controllers import SimpleController
from trajtrack.problem import box_clearance, segment_clearance
from trajtrack.references import Circle
from trajtrack.shapes import Box, Disc

EXAMPLES = Path(__file__).resolve().parents[1] / "examples" / "scenarios"


def _tiny() -> Scenario:
    """Four steps on a 1 m square: a 5 × 5 grid of 0.25 m cells, a disc on the reference."""
    return Scenario(dt=1.0, steps=4, x0=(0.0, 0.0, 0.0), v_max=0.3, workspace=(-0.5, 0.5, -0.5, 0.5),
                    obstacles=(Disc((0.25, 0.0), 0.1), Box((-0.25, -0.3), (0.2, 0.1), 0.3)),
                    reference=Circle(period=4.0, radius=0.3), robot_radius=0.02)


def _brute_force(sc: Scenario, margin: float, cell: float, relaxed: bool) -> float:
    """The grid problem's optimum by enumerating every sequence of cells (written out afresh)."""
    snap = cell / math.sqrt(2) if relaxed else 0.0
    xs = np.arange(sc.workspace[0], sc.workspace[1] + 1e-12, cell)
    ys = np.arange(sc.workspace[2], sc.workspace[3] + 1e-12, cell)
    cells = np.array([(x, y) for x in xs for y in ys])
    clear = np.min([o.distance(cells, sc.robot_radius) for o in sc.obstacles] + [box_clearance(cells, sc.workspace)],
                   axis=0)
    free = clear >= margin - snap
    speed = sc.v_max * sc.dt
    refs = sc.ref(np.arange(sc.steps + 1))[:, :2]
    seqs = np.array(list(itertools.product(np.flatnonzero(free), repeat=sc.steps)))   # (paths, N)
    pts = cells[seqs]                                                                 # (paths, N, 2)
    ok = np.linalg.norm(pts[:, 0] - sc.x0[:2], axis=1) <= speed + snap + 1e-12
    ok &= np.all(np.linalg.norm(np.diff(pts, axis=1), axis=2) <= speed + 2 * snap + 1e-12, axis=1)
    costs = np.sum(np.maximum(np.linalg.norm(pts - refs[1:], axis=2) - snap, 0.0), axis=1)
    best = float(np.min(np.where(ok, costs, np.inf)))
    return best / sc.steps


@pytest.mark.parametrize("relaxed", [True, False])
@pytest.mark.parametrize("margin", [0.0, 0.1])
def test_dynamic_programme_matches_brute_force(relaxed, margin):
    sc = _tiny()
    solve = lower_bound if relaxed else grid_path
    b = solve(sc, margin, 0.25)
    want = _brute_force(sc, margin, 0.25, relaxed)
    assert math.isfinite(want)
    assert b.per_step == pytest.approx(want, rel=1e-12, abs=1e-15)
    assert b.relaxed is relaxed and b.steps == 4 and b.path.shape == (5, 2)
    np.testing.assert_array_equal(b.path[0], sc.x0[:2])


def test_grid_path_is_a_feasible_path_and_bounds_the_bound():
    sc = Scenario.from_toml(EXAMPLES / "figure8_discs.toml")
    low, path = lower_bound(sc, 0.05, 0.05), grid_path(sc, 0.05, 0.05)
    assert path.feasible and low.per_step <= path.per_step
    steps = np.linalg.norm(np.diff(path.path, axis=0), axis=1)
    assert np.all(steps <= sc.v_max * sc.dt + 1e-9)
    clear = np.min([o.distance(path.path[1:], sc.robot_radius) for o in sc.obstacles], axis=0)
    assert np.all(clear >= 0.05 - 1e-9)
    err = np.linalg.norm(path.path[1:] - sc.ref(np.arange(1, sc.steps + 1))[:, :2], axis=1)
    assert path.per_step == pytest.approx(float(np.mean(err)))
    assert path.clearance == pytest.approx(float(segment_clearance(sc, path.path[:-1], path.path[1:]).min()))


def test_bound_is_below_a_safe_noise_free_run():
    sc = Scenario(obstacles=(Disc((0.0, 0.0), 0.2), Box((2.4, 2.4), (0.6, 0.3), 0.5)))
    res = simulate(sc, SimpleController(sc), noise=False)
    p = res.states[1:, :2]
    clear = min(float(np.min([o.distance(p, sc.robot_radius) for o in sc.obstacles])),
                float(np.min(box_clearance(p, sc.workspace))))
    assert res.metrics.collisions == 0 and clear > 0
    run = res.metrics.aligned.error_trans / res.metrics.steps
    for margin in (0.0, math.floor(clear * 1000) / 1000):
        assert lower_bound(sc, margin, 0.05).per_step <= run


def test_bound_is_below_a_hand_made_detour():
    """A circle blocked by a disc; the circle 0.5 m inside it keeps 0.2 m off the disc."""
    sc = Scenario(x0=(1.0, 0.0, math.pi / 2), reference=Circle(period=50.0, radius=1.5),
                  obstacles=(Disc((0.0, 1.5), 0.3),))
    detour = sc.ref(np.arange(sc.steps + 1))[:, :2] / 1.5
    assert np.all(np.linalg.norm(np.diff(detour, axis=0), axis=1) <= sc.v_max * sc.dt)
    assert np.min(sc.obstacles[0].distance(detour)) >= 0.15
    b = lower_bound(sc, 0.15)
    assert 0.0 < b.per_step <= 0.5


def test_bound_is_zero_where_the_reference_itself_is_free():
    sc = Scenario(obstacles=(Disc((0.0, 0.0), 0.3),), x0=tuple(Scenario().reference_table[0]))
    assert lower_bound(sc, 0.1, 0.05).per_step == 0.0


def test_bound_grows_with_the_margin():
    sc = Scenario.from_toml(EXAMPLES / "course2026.toml")
    values = [lower_bound(sc, m, 0.05).per_step for m in (0.0, 0.05, 0.1, 0.2)]
    assert all(a <= b for a, b in zip(values, values[1:])) and values[-1] > values[0]


def test_no_path_gives_an_infinite_bound():
    sc = _tiny()                          # 0.45 m off the border leaves only the middle, 0.13 m off the disc
    b = lower_bound(sc, 0.45, 0.1)
    assert not b.feasible and b.path is None and b.clearance == -math.inf
    assert lower_bound(sc.replace(obstacles=()), 0.45, 0.1).feasible


def test_record_form():
    b = lower_bound(_tiny(), 0.0, 0.25)
    d = b.to_dict()
    assert "path" not in d and d["per_step"] == b.per_step and d["relaxed"] is True
    assert Bound.from_dict(d) == b
    with pytest.raises(ValueError):
        b.path[0, 0] = 1.0


@pytest.mark.parametrize("kwargs, field", [
    ({"margin": -0.1}, "margin"), ({"margin": float("nan")}, "margin"), ({"margin": "0.1"}, "margin"),
    ({"cell": 0.0}, "cell"), ({"cell": -1.0}, "cell"), ({"cell": True}, "cell"), ({"cell": 1e-4}, "cell"),
])
def test_bad_arguments_name_their_field(kwargs, field):
    with pytest.raises(ConfigError) as exc:
        lower_bound(Scenario.default(), **kwargs)
    assert exc.value.field == field


def test_bad_scenario():
    with pytest.raises(ConfigError) as exc:
        lower_bound("default")
    assert exc.value.field == "scenario"
