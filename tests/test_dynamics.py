import math

import numpy as np
from hypothesis import given
from hypothesis import strategies as st

from trajtrack.dynamics import error_step, from_error, step, to_error, wrap
from trajtrack.problem import in_collision, outside_box
from trajtrack.scenario import Scenario
from trajtrack.shapes import Disc

angles = st.floats(-1e4, 1e4, allow_nan=False)
coords = st.floats(-5, 5, allow_nan=False)
states = st.tuples(coords, coords, st.floats(-math.pi, math.pi, exclude_max=True))
controls = st.tuples(st.floats(0, 1), st.floats(-1, 1))


@given(angles)
def test_wrap_lands_in_half_open_interval_and_differs_by_whole_turns(a):
    w = wrap(a)
    assert isinstance(w, float)
    assert -math.pi <= w < math.pi
    turns = (a - w) / (2 * math.pi)
    assert abs(turns - round(turns)) < 1e-9 * max(1.0, abs(a))


def test_wrap_edges_and_arrays():
    assert wrap(math.pi) == -math.pi
    assert wrap(-math.pi) == -math.pi
    assert wrap(3 * math.pi / 2) == -math.pi / 2
    assert wrap(np.nextafter(-math.pi, -4.0)) < math.pi  # a modulus that rounds up to 2π
    out = wrap(np.array([0.0, 2 * math.pi, -7.0]))
    assert isinstance(out, np.ndarray)
    np.testing.assert_allclose(out, [0.0, 0.0, -7.0 + 2 * math.pi], atol=1e-12)


def test_one_step_by_hand():
    x = np.array([1.0, 2.0, math.pi / 2])
    out = step(x, np.array([0.8, -0.4]), 0.5, w=np.array([0.01, -0.02, 0.03]))
    np.testing.assert_allclose(out, [1.0 + 0.01, 2.0 + 0.4 - 0.02, math.pi / 2 - 0.2 + 0.03], atol=1e-15)


def test_step_wraps_heading():
    out = step(np.array([0.0, 0.0, 3.0]), np.array([0.0, 1.0]), 0.5)
    assert out[2] == wrap(3.5)


@given(st.lists(st.tuples(states, controls), min_size=1, max_size=8))
def test_vectorised_step_equals_scalar(pairs):
    xs = np.array([p[0] for p in pairs])
    us = np.array([p[1] for p in pairs])
    batch = step(xs, us, 0.5)
    for i in range(len(pairs)):
        np.testing.assert_array_equal(batch[i], step(xs[i], us[i], 0.5))


@given(states, states)
def test_error_state_round_trip(x, r):
    x, r = np.array(x), np.array(r)
    e = to_error(x, r)
    assert -math.pi <= e[2] < math.pi
    back = from_error(e, r)
    np.testing.assert_allclose(back[:2], x[:2], atol=1e-12)
    assert abs(wrap(back[2] - x[2])) < 1e-12


@given(states, controls, states, states, st.tuples(*[st.floats(-0.1, 0.1)] * 3))
def test_error_step_equals_step_in_world_frame(e, u, r, r_next, w):
    e, u, r, r_next, w = map(np.array, (e, u, r, r_next, w))
    direct = error_step(e, u, r, r_next, 0.5, w)
    via_world = to_error(step(from_error(e, r), u, 0.5, w), r_next)
    np.testing.assert_allclose(direct[:2], via_world[:2], atol=1e-9)
    assert abs(wrap(direct[2] - via_world[2])) < 1e-9


def test_in_collision_and_outside_box():
    sc = Scenario.default().replace(obstacles=(Disc((0.0, 0.0), 0.5), Disc((2.0, 0.0), 0.25)), x0=(1.0, 1.0, 0.0))
    p = np.array([[0.4, 0.0], [0.6, 0.0], [2.2, 0.0], [1.0, 1.0]])
    np.testing.assert_array_equal(in_collision(sc, p), [True, False, True, False])
    np.testing.assert_array_equal(in_collision(sc, p, margin=0.15), [True, True, True, False])
    np.testing.assert_array_equal(in_collision(sc.replace(robot_radius=0.15), p), [True, True, True, False])
    assert not in_collision(sc.replace(obstacles=()), np.array([0.4, 0.0]))
    np.testing.assert_array_equal(outside_box(np.array([[0, 0], [3.1, 0], [0, -3.2]]), (-3, 3, -3, 3)),
                                  [False, True, True])
