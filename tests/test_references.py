import math

import numpy as np
import pytest

from trajtrack import ConfigError, Scenario
from trajtrack.dynamics import wrap
from trajtrack.references import REFERENCES, Circle, FigureEight, Line, Lissajous, Waypoints

ALL = [Lissajous(), Circle(radius=1.2, period=40.0), FigureEight(period=60.0),
       Line(period=30.0), Waypoints(period=80.0)]


def test_every_kind_is_registered():
    assert set(REFERENCES) == {"lissajous", "circle", "figure_eight", "line", "waypoints"}


@pytest.mark.parametrize("ref", ALL, ids=lambda r: r.kind)
def test_period(ref):
    t = np.linspace(0, ref.period, 37, endpoint=False)
    a, b = ref.states(t), ref.states(t + ref.period)
    np.testing.assert_allclose(a[:, :2], b[:, :2], atol=1e-9)
    np.testing.assert_allclose(wrap(a[:, 2] - b[:, 2]), 0, atol=1e-6)


@pytest.mark.parametrize("ref", ALL, ids=lambda r: r.kind)
def test_heading_is_direction_of_motion(ref):
    t = np.linspace(0.1, ref.period - 0.1, 53)
    h = 1e-6
    d = (ref.position(t + h) - ref.position(t - h)) / (2 * h)
    moving = np.linalg.norm(d, axis=1) > 1e-3
    alpha = ref.states(t)[:, 2]
    np.testing.assert_allclose(wrap(alpha - np.arctan2(d[:, 1], d[:, 0]))[moving], 0, atol=1e-5)
    assert np.all((alpha >= -math.pi) & (alpha < math.pi))


def test_lissajous_matches_spec_formula():
    sc = Scenario.default()
    assert sc.period_steps == 100
    a, b, dt = 2 * math.pi / 50, 3 * 2 * math.pi / 50, 0.5
    for k in (0, 1, 17, 99, 100, 163, 239):
        kk = k % 100
        x = 2 * math.sin(a * kk * dt + math.pi / 2)
        y = 2 * math.sin(b * kk * dt)
        alpha = math.atan2(2 * b * math.cos(b * kk * dt), 2 * a * math.cos(a * kk * dt + math.pi / 2))
        np.testing.assert_allclose(sc.ref(k), [x, y, alpha], atol=1e-12)


def test_waypoints_pass_through_points():
    ref = Waypoints(points=((2, 0), (0, 2), (-2, 0), (0, -1)), period=40.0)
    pts = np.array(ref.points)
    closed = np.vstack([pts, pts[:1]])
    chord = np.linalg.norm(np.diff(closed, axis=0), axis=1)
    s = np.concatenate([[0], np.cumsum(chord)])[:-1] / chord.sum()
    np.testing.assert_allclose(ref.position(s * ref.period), pts, atol=1e-12)


def test_line_reverses_at_the_ends():
    ref = Line(start=(-1.0, 0.0), end=(1.0, 0.0), period=20.0)
    h = ref.states(np.array([2.0, 8.0]))[:, 2]  # going +x, then coming back
    np.testing.assert_allclose(h, [0.0, -math.pi], atol=1e-12)


def test_waypoints_refuse_a_segment_lost_to_rounding():
    # found by the config fuzz: a segment of 1e-16 m is lost to rounding beside the whole
    # chord length, and the spline's parameter would not increase
    pts = ((2.0, 0.0), (0.0, 2.0), (1e-16, 2.0), (-2.0, -0.5), (-0.5, -2.0), (1.5, -1.5))
    with pytest.raises(ConfigError) as exc:
        Waypoints(period=80.0, points=pts)
    assert exc.value.field == "reference.points"
