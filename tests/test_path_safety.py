"""Path-collision geometry against a brute-force dense sampling of each segment."""

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from trajtrack import Obstacle, Scenario
from trajtrack.metrics import is_unsafe, path_safety, unsafe_runs
from trajtrack.problem import segment_clearance, segment_is_clear, segment_risk
from trajtrack.shapes import point_segment_distance as segment_distance, sides

coord = st.floats(-3.0, 3.0, allow_nan=False, allow_infinity=False)
point = st.tuples(coord, coord)
BOX = (-2.5, 2.5, -2.5, 2.5)


def _dense_min(a, b, c, n=20001):
    tau = np.linspace(0.0, 1.0, n)[:, None]
    q = np.asarray(a) + tau * (np.asarray(b) - np.asarray(a))
    return float(np.min(np.linalg.norm(q - np.asarray(c), axis=1)))


@settings(max_examples=300, deadline=None)
@given(point, point, st.lists(point, min_size=1, max_size=4))
def test_segment_distance_matches_dense_sampling(a, b, centers):
    d = segment_distance(np.array(a), np.array(b), np.array(centers))
    assert d.shape == (len(centers),)
    seg = math.dist(a, b)
    for c, got in zip(centers, d):
        dense = _dense_min(a, b, c)
        # the dense minimum is at most half a sample spacing above the true one
        assert got <= dense + 1e-9
        assert dense - got <= seg / 20000 + 1e-9


class _Geometry:
    """What path_safety reads of a scenario (a Scenario refuses a start inside a disc)."""

    def __init__(self, discs, box=BOX):
        self.obstacles = tuple(Obstacle(c, r) for c, r in discs)
        self.workspace = box
        self.sides = sides(box)
        self.robot_radius = 0.0


@settings(max_examples=200, deadline=None)
@given(st.lists(point, min_size=2, max_size=6),
       st.lists(st.tuples(point, st.floats(0.05, 1.0)), min_size=1, max_size=3))
def test_path_safety_matches_dense_sampling(pts, discs):
    states = np.array([[x, y, 0.0] for x, y in pts])
    out = path_safety(_Geometry(discs), states)
    inside, not_outside, clear = 0, 0, math.inf
    tau = np.linspace(0.0, 1.0, 2001)[:, None]
    for a, b in zip(states[:-1, :2], states[1:, :2]):
        q = a + tau * (b - a)
        wall = np.min(np.minimum.reduce([q[:, 0] - BOX[0], BOX[1] - q[:, 0], q[:, 1] - BOX[2], BOX[3] - q[:, 1]]))
        disc = min(np.min(np.linalg.norm(q - np.asarray(c), axis=1)) - r for c, r in discs)
        c_seg = min(wall, disc)
        clear = min(clear, c_seg)
        inside += bool(c_seg < -1e-3)        # clearly a collision
        not_outside += bool(c_seg <= 1e-3)   # a collision or too close to tell by sampling
    spacing = np.linalg.norm(np.diff(states[:, :2], axis=0), axis=1).max() / 2000
    assert out["min_clearance"] <= clear + 1e-9
    assert clear - out["min_clearance"] <= spacing + 1e-9
    assert inside <= out["path_collisions"] <= not_outside


@settings(max_examples=300, deadline=None)
@given(point, point, st.lists(st.tuples(point, st.floats(0.05, 1.0)), max_size=4), st.floats(0.0, 0.3),
       st.sampled_from([0.0, 0.05, 0.3]))
def test_segment_is_clear_matches_the_vectorised_clearance(a, b, discs, robot, margin):
    geometry = _Geometry(discs)
    geometry.robot_radius = robot
    for end in (b, a):              # the segment, and the point a alone
        clear = float(segment_clearance(geometry, np.array(a), np.array(end)))
        if abs(clear - margin) > 1e-12:      # the two may round a touching segment either way
            assert segment_is_clear(geometry, a, end, margin) == (clear >= margin)


def test_path_collision_between_safe_samples():
    # both samples outside the disc, the segment through it; then a sample outside the box
    sc = Scenario(x0=(-1.0, 0.0, 0.0), obstacles=(Obstacle((0.0, 0.0), 0.3),))
    states = np.array([[-1.0, 0.0, 0.0], [1.0, 0.0, 0.0], [1.0, 2.0, 0.0], [1.0, 3.5, 0.0]])
    out = path_safety(sc, states)
    assert out["path_collisions"] == 2      # through the disc, then out of the workspace
    assert out["min_clearance"] == -0.5     # 0.5 m beyond y = 3
    safe = path_safety(sc, np.array([[-1.0, 0.0, 0.0], [-1.0, 1.0, 0.0]]))
    assert safe["path_collisions"] == 0
    assert safe["min_clearance"] == 0.7     # the segment's closest point to the disc, (−1, 0)


def test_unsafe_run_is_defined_once():
    clean = {"collisions": 0, "out_of_bounds": 0, "path_collisions": 0}
    assert not is_unsafe(clean)
    for key in clean:                       # a sample in a disc, outside, or a path crossing
        assert is_unsafe({**clean, key: 1})
    assert unsafe_runs([clean, {**clean, "path_collisions": 2}, {**clean, "collisions": 1}]) == 2


# ---------------------------------------------------------------- segment risk
def _monte_carlo(geometry, p, q_mean, sigma, n=40000, seed=0):
    """Fraction of n noisy ends q = q_mean + w whose segment p → q is unsafe, by segment_clearance."""
    q = np.asarray(q_mean) + sigma * np.random.default_rng(seed).standard_normal((n, 2))
    return float(np.mean(segment_clearance(geometry, np.broadcast_to(p, q.shape), q) < 0))


@settings(max_examples=60, deadline=None)
@given(st.floats(0.1, 0.8), st.floats(0.005, 0.5), st.floats(0.0, 2 * math.pi), st.floats(0.0, 0.6),
       st.floats(0.0, 2 * math.pi), st.sampled_from([0.02, 0.04, 0.08]))
def test_segment_risk_bounds_the_sampled_rate(radius, gap, at, length, heading, sigma):
    """The bound holds against brute force (up to the sampling error) and, where σ is small
    beside the disc (σ ≤ R/4, as in every shipped scenario), is not loose by more than a
    factor 2.5 where the risk is worth telling from zero."""
    geometry = _Geometry([((0.0, 0.0), radius)])
    p = (radius + gap) * np.array([math.cos(at), math.sin(at)])
    q = p + length * np.array([math.cos(heading), math.sin(heading)])
    bound = float(segment_risk(geometry, p, q, sigma))
    rate = _monte_carlo(geometry, p, q, sigma)
    error = 4 * math.sqrt(max(rate * (1 - rate), 1e-4) / 40000)
    assert 0.0 <= bound <= 1.0
    assert bound >= rate - error
    if sigma <= radius / 4:
        assert bound <= 2.5 * rate + error + 1e-3


def test_segment_risk_known_cases():
    from scipy.stats import norm

    box = (-1.0, 1.0, -1.0, 1.0)
    sc, walls = _Geometry([((0.0, 0.45), 0.25)], box), _Geometry([], box)
    # no discs: the four walls' Φ(−clearance/σ), exact for each, summed
    assert segment_risk(walls, np.zeros(2), np.array([0.9, 0.0]), 0.04) == pytest.approx(
        norm.sf(1.9 / 0.04) + norm.sf(0.1 / 0.04) + 2 * norm.sf(1.0 / 0.04), rel=1e-12)
    # the figure-eight start: heading 45° between two discs, a full step clips the upper one
    # in about 0.75 % of runs, standing still almost never
    step = np.array([0.354, 0.354])
    rate = _monte_carlo(sc, np.zeros(2), step, 0.04, n=200000)
    assert 0.006 < rate < 0.009 and rate <= segment_risk(sc, np.zeros(2), step, 0.04) < 1.3 * rate
    assert segment_risk(sc, np.zeros(2), np.zeros(2), 0.04) < 1e-5
    # from inside a disc, its centre too: certain; shapes follow q_mean's
    assert segment_risk(sc, np.array([0.0, 0.4]), np.zeros((3, 2)), 0.04).tolist() == [1.0, 1.0, 1.0]
    with np.errstate(all="raise"):
        assert segment_risk(sc, np.array([0.0, 0.45]), np.zeros(2), 0.04) == 1.0
    assert segment_risk(sc, np.zeros(2), np.zeros((4, 5, 2)), 0.04).shape == (4, 5)
