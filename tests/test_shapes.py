"""Obstacle shapes behind one interface: each shape's distances against a plain reference
(dense sampling, a polygon's edges), its bounds on the chance a noisy point or step meets
it against Monte Carlo, its TOML form, and a user's own shape, defined here, run through
every controller in ``compare``."""

import dataclasses
import math
from pathlib import Path

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from trajtrack import Scenario
from trajtrack import validation as check
from trajtrack.errors import ConfigError
from trajtrack.experiments import compare
from trajtrack.metrics import is_unsafe
from trajtrack.plants import mujoco_xml, MujocoParams
from trajtrack.problem import gap_widths, in_collision, segment_clearance, segment_is_clear, segment_risk
from trajtrack.shapes import SHAPES, Box, Disc, Shape, gap, point_segment_distance, register_shape, sides

coord = st.floats(-3.0, 3.0, allow_nan=False, allow_infinity=False)
boxes = st.builds(Box, st.tuples(coord, coord), st.tuples(st.floats(0.05, 2.0), st.floats(0.05, 2.0)),
                  st.floats(-math.pi, math.pi))


def polygon_distance(p: np.ndarray, vertices: np.ndarray) -> np.ndarray:
    """Signed distance of points p (n, 2) to a convex polygon (counter-clockwise vertices):
    the least distance to its edges, negative inside (every edge's cross product ≥ 0)."""
    a, b = vertices, np.roll(vertices, -1, axis=0)
    d = np.min(np.stack([point_segment_distance(a[i], b[i], p) for i in range(len(a))]), axis=0)
    cross = (b[:, 0] - a[:, 0]) * (p[:, None, 1] - a[:, 1]) - (b[:, 1] - a[:, 1]) * (p[:, None, 0] - a[:, 0])
    return np.where(np.all(cross >= 0, axis=1), -d, d)


@settings(max_examples=200, deadline=None)
@given(boxes, st.lists(st.tuples(coord, coord), min_size=1, max_size=20), st.floats(0.0, 0.3))
def test_box_distance_is_the_polygons(box, points, grow):
    p = np.array(points)
    np.testing.assert_allclose(box.distance(p, grow), polygon_distance(p, box.outline()) - grow, atol=1e-9)


@settings(max_examples=200, deadline=None)
@given(boxes, st.lists(st.tuples(coord, coord), min_size=1, max_size=20), st.floats(0.0, 0.3), st.floats(0.0, 0.3))
def test_box_clearance_is_smooth_and_never_above_the_distance_outside(box, points, grow, margin):
    p = np.array(points)
    exact = box.distance(p, grow) - margin
    smooth = box.clearance(p[:, 0], p[:, 1], grow, margin)
    outside = box.distance(p) > 2e-3
    assert np.all(smooth[outside] <= exact[outside] + 1e-12)
    assert np.all(smooth[outside] >= exact[outside] - 5e-3)        # within a few mm of it


@settings(max_examples=150, deadline=None)
@given(st.one_of(boxes, st.builds(Disc, st.tuples(coord, coord), st.floats(0.05, 1.0))),
       st.tuples(coord, coord), st.tuples(coord, coord), st.floats(0.0, 0.3))
def test_segment_distance_is_the_least_along_the_segment(shape, a, b, grow):
    tau = np.linspace(0.0, 1.0, 20001)[:, None]
    dense = float(np.min(shape.distance(np.asarray(a) + tau * (np.subtract(b, a)), grow)))
    got = float(shape.segment_distance(np.array(a), np.array(b), grow))
    assert got <= dense + 1e-9
    assert dense - got <= math.dist(a, b) / 20000 + 1e-9


def test_a_subnormal_segment_is_its_ends_distance_without_a_warning():
    # (level − start) / delta overflows for a delta of 1e-309: τ is clipped to an end, silently
    import warnings

    box = Box(center=(0.0, 0.0), size=(1.0, 1.0), angle=0.0)
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        d = box.segment_distance(np.array([0.0, 0.7]), np.array([1e-309, 0.7]), 0.1)
    assert float(d) == pytest.approx(0.1)


@settings(max_examples=300, deadline=None)
@given(st.one_of(boxes, st.builds(Disc, st.tuples(coord, coord), st.floats(0.05, 1.0))),
       st.tuples(coord, coord), st.tuples(coord, coord), st.floats(0.0, 0.3))
def test_segment_meets_in_plain_python_is_the_vectorised_distances_sign(shape, a, b, grow):
    d = float(shape.segment_distance(np.array(a), np.array(b), grow))
    if abs(d) > 1e-9:               # a touching segment may round either way
        assert shape.segment_meets(a, b, grow) == (d < 0)
        assert shape.segment_meets(a, a, grow) == (float(shape.distance(np.array(a), grow)) < 0) \
            or abs(float(shape.distance(np.array(a), grow))) < 1e-9


@settings(max_examples=50, deadline=None)
@given(st.tuples(coord, coord), st.tuples(coord, coord))
def test_the_generic_segment_distance_of_a_users_shape_is_the_least_along_it(a, b):
    hexagon = Hexagon((0.3, -0.2), 0.8)
    tau = np.linspace(0.0, 1.0, 20001)[:, None]
    dense = float(np.min(hexagon.distance(np.asarray(a) + tau * np.subtract(b, a))))
    got = float(hexagon.segment_distance(np.array(a), np.array(b)))
    assert dense - math.dist(a, b) / 20000 - 1e-9 <= got <= dense + 1e-9


@pytest.mark.parametrize("shape, p, q", [
    (Box((0.0, 0.0), (1.0, 0.2), 0.3), (0.0, -0.8), [(0.1, 0.3), (0.6, -0.3), (-0.3, -0.45), (0.0, -0.6)]),
    (Box((1.0, 1.0), (0.2, 2.5), 0.0), (0.5, 0.0), [(1.5, 0.1), (0.85, 0.0), (0.7, 0.3), (1.2, -0.5)]),
    (Disc((0.0, 0.0), 0.4), (0.9, 0.1), [(0.3, 0.0), (0.5, 0.5), (0.7, 0.1)]),
])
def test_step_risk_and_hit_probability_bound_monte_carlo(shape, p, q):
    rng = np.random.default_rng(0)
    sigma, grow, n = 0.1, 0.05, 40_000
    for mean in q:
        w = np.asarray(mean) + sigma * rng.standard_normal((n, 2))
        met = shape.segment_distance(np.broadcast_to(np.asarray(p, dtype=float), w.shape), w, grow) < 0
        inside = shape.distance(w, grow) < 0
        tol = 4 * math.sqrt(0.25 / n)
        assert met.mean() <= float(shape.step_risk(np.array(p), np.array(mean), sigma, grow)) + tol, mean
        assert inside.mean() <= float(shape.hit_probability(np.array(mean), sigma, grow)) + tol, mean


def test_a_box_risk_bound_is_tight_beside_a_wall():
    # a step along a long wall 0.5 m away: the bound is tiny, not the disc around the wall's
    wall = Box((0.0, 0.0), (4.0, 0.1), 0.0)
    assert float(wall.step_risk(np.array([-1.0, 0.55]), np.array([-0.5, 0.55]), 0.04, 0.0)) < 1e-20
    from scipy.special import ndtr

    # ending 5 cm above the wall's top face: the supporting line's bound, Φ(−0.05/σ)
    near = float(wall.step_risk(np.array([-1.0, 0.3]), np.array([-0.5, 0.1]), 0.04, 0.0))
    assert near == pytest.approx(float(ndtr(-0.05 / 0.04)), rel=1e-6)
    assert float(wall.step_risk(np.array([-1.0, 0.3]), np.array([-0.5, 0.0]), 0.04, 0.0)) >= 0.5


@settings(max_examples=100, deadline=None)
@given(boxes, boxes)
def test_gap_between_boxes_is_the_polygons(a, b):
    ta = np.linspace(0, 1, 400, endpoint=False)

    def edges(box):
        return np.concatenate([v + ta[:, None] * (w - v) for v, w in zip(box.outline(), np.roll(box.outline(), -1, 0))])

    dense = min(float(np.min(b.distance(edges(a)))), float(np.min(a.distance(edges(b)))))
    if dense > 1e-6:                       # apart: the outlines' points give the exact distance
        assert dense - 0.02 <= gap(a, b) <= dense + 1e-9


def test_gaps_to_the_sides_and_between_a_box_and_a_disc():
    sc = Scenario.default().replace(obstacles=(Box((2.0, 0.0), (0.4, 1.0), 0.0), Disc((0.0, 0.0), 0.5)),
                                    robot_radius=0.1, x0=(0.0, -1.5, 0.0))
    to_shapes, to_walls = gap_widths(sc)
    assert to_shapes[0, 1] == pytest.approx(2.0 - 0.2 - 0.5 - 0.2)        # both grown by 0.1
    assert to_walls[0] == pytest.approx([2.0 - 0.2 + 3.0 - 0.1, 3.0 - 2.2 - 0.1, 3.0 - 0.5 - 0.1, 3.0 - 0.5 - 0.1])


def test_geometry_of_a_scenario_with_boxes():
    sc = Scenario.from_toml(Path(__file__).resolve().parents[1] / "examples" / "scenarios" / "corridor.toml")
    assert [o.kind for o in sc.obstacles] == ["box"] * 5
    # a point in the doorway is clear, one in the wall is not (grown by the robot's radius 0.1)
    assert not in_collision(sc, np.array([0.0, 0.0])) and in_collision(sc, np.array([0.15, 0.6]))
    assert segment_clearance(sc, np.array([-0.5, -0.3]), np.array([0.5, 0.3])) > 0
    assert not segment_is_clear(sc, (-0.5, 1.0), (0.5, 1.0))                # through the upper wall
    assert segment_is_clear(sc, (-0.5, -0.3), (0.5, 0.3))
    assert float(segment_risk(sc, np.array([-0.5, 1.0]), np.array([0.5, 1.0]), 0.04)) == 1.0
    assert Scenario.from_dict(sc.to_dict()) == sc


@pytest.mark.parametrize("table, field", [
    ({"kind": "cone", "center": [0, 0]}, "obstacles[0].kind"),
    ({"kind": "box", "center": [0, 0]}, "obstacles[0]"),
    ({"kind": "box", "center": [0, 0], "size": [1, -1], "angle": 0}, "obstacles[0].size[1]"),
    ({"kind": "box", "center": [0, 0], "size": [1, 1], "angle": 100.0}, "obstacles[0].angle"),
    ({"kind": "box", "center": [0, 0], "size": [1, 1], "angle": 0, "radius": 1}, "obstacles[0].radius"),
    ({"center": [0, 0]}, "obstacles[0]"),
])
def test_a_bad_shape_table_names_its_field(table, field):
    with pytest.raises(ConfigError) as exc:
        Scenario.from_dict({"obstacles": [table]})
    assert exc.value.field == field


def test_a_box_angle_defaults_to_zero():
    sc = Scenario.from_dict({"obstacles": [{"kind": "box", "center": [0, 0], "size": [1, 0.5]}]})
    assert sc.obstacles == (Box((0.0, 0.0), (1.0, 0.5), 0.0),)


def test_a_start_inside_a_box_and_a_box_outside_the_workspace_are_refused():
    with pytest.raises(ConfigError, match="x0: start .* lies inside obstacles\\[0\\] \\(the box"):
        Scenario.default().replace(obstacles=(Box((1.5, 0.0), (0.4, 0.4), 0.0),))
    with pytest.raises(ConfigError, match="obstacles\\[0\\]: the box .* lies entirely outside"):
        Scenario.default().replace(obstacles=(Box((9.0, 0.0), (0.4, 0.4), 0.0),))


def test_mujoco_geoms_of_every_shape():
    mujoco = pytest.importorskip("mujoco")
    xml = mujoco_xml(MujocoParams(), [Disc((1.0, 2.0), 0.5), Box((0.0, -1.0), (1.0, 0.2), 0.3), Hexagon((-2.0, 1.0))])
    model = mujoco.MjModel.from_xml_string(xml)
    assert model.nmesh == 1 and 'type="box"' in xml and 'euler="0 0 0.3"' in xml


def _touching_step_clearances(shape: Shape, step: float, grow: float, n: int = 6000) -> np.ndarray:
    """The clearance of the nearer end of each random step (length up to ``step``, near the
    shape) that touches the shape grown by ``grow``."""
    rng = np.random.default_rng(0)
    x0, x1, y0, y1 = shape.bounds(grow + step)
    a = np.column_stack([rng.uniform(x0, x1, n), rng.uniform(y0, y1, n)])
    t = rng.uniform(0.0, 2 * math.pi, n)
    b = a + rng.uniform(0.0, step, n)[:, None] * np.column_stack([np.cos(t), np.sin(t)])
    touch = shape.segment_distance(a, b, grow) <= 0
    return np.minimum(shape.distance(a[touch], grow), shape.distance(b[touch], grow))


def _witness(shape: Shape, step: float, grow: float) -> tuple[np.ndarray, np.ndarray] | None:
    """The step that reaches step_dip, where it is exact: tangent to a disc, or to a box's
    corner arc and square to its diagonal (None where a box takes a point's bound)."""
    half = 0.5 * step
    if isinstance(shape, Disc):
        c, r = np.asarray(shape.center), shape.radius + grow
        return c + (r, -half), c + (r, half)
    if half <= grow or (half - grow) * math.sqrt(0.5) > min(shape.size):
        return None
    hx, hy = 0.5 * shape.size[0], 0.5 * shape.size[1]
    u, v = np.array([1.0, 1.0]) / math.sqrt(2), np.array([-1.0, 1.0]) / math.sqrt(2)
    rot = np.array([[math.cos(shape.angle), -math.sin(shape.angle)], [math.sin(shape.angle), math.cos(shape.angle)]])
    return tuple(rot @ (np.array([hx, hy]) + grow * u + side * half * v) + np.asarray(shape.center)
                 for side in (-1, 1))


@settings(max_examples=80, deadline=None)
@given(st.one_of(boxes, st.builds(Disc, st.tuples(coord, coord), st.floats(0.05, 1.0))),
       st.floats(0.05, 1.2), st.floats(0.0, 0.3))
def test_a_shapes_step_dip_bounds_how_far_both_ends_of_a_touching_step_lie(shape, step, grow):
    """No step up to ``step`` long that touches the grown shape has both ends farther than
    step_dip (random steps), never more than a point's bound; where it is exact, one step
    reaches it (it touches, and its nearer end lies step_dip away)."""
    dip = shape.step_dip(step, grow)
    assert 0.0 <= dip <= math.sqrt(grow ** 2 + step ** 2 / 4) - grow + 1e-12
    assert np.all(_touching_step_clearances(shape, step, grow) <= dip + 1e-9)
    witness = _witness(shape, step, grow)
    if witness is not None:
        a, b = witness
        assert float(shape.segment_distance(a, b, grow)) <= 1e-9
        assert min(float(shape.distance(a, grow)), float(shape.distance(b, grow))) == pytest.approx(dip, abs=1e-9)


def test_a_boxs_step_dip_is_less_than_its_corners_as_points_and_a_users_shape_keeps_the_discs():
    """A right-angled corner lets a step dip (step/2)·cos 45° past it, not a point's step/2;
    a box too small for that (sides under (step/2)·cos 45°) and a user's shape without its
    own take a disc's bound of their corner radius, which no random touching step exceeds."""
    assert Box((0.0, 0.0), (0.8, 0.6)).step_dip(0.5) == pytest.approx(0.25 * math.sqrt(0.5))
    assert Box((0.0, 0.0), (0.8, 0.6)).step_dip(0.5, 0.1) == pytest.approx(0.35 * math.sqrt(0.5) - 0.1)
    assert Box((0.0, 0.0), (1.0, 0.1)).step_dip(0.5) == pytest.approx(0.25)
    assert Box((0.0, 0.0), (0.8, 0.6)).step_dip(0.5, 0.3) == pytest.approx(math.sqrt(0.09 + 0.0625) - 0.3)
    hexagon = Hexagon((0.3, -0.2), 0.8)
    assert hexagon.step_dip(0.5, 0.1) == pytest.approx(math.sqrt(0.01 + 0.0625) - 0.1)
    assert np.all(_touching_step_clearances(hexagon, 0.5, 0.1) <= hexagon.step_dip(0.5, 0.1) + 1e-9)


# ---------------------------------------------------------------- a user's own shape
@register_shape
@dataclasses.dataclass(frozen=True)
class Hexagon(Shape):
    """A regular hexagon of circumradius ``radius`` m about ``center`` (a user's shape: its
    distance, clearance and outline; the rest is the interface's)."""

    kind = "hexagon"
    checks = {"center": lambda field, v: check.vector(field, v, 2, check.coordinate), "radius": check.length}
    center: tuple[float, float] = (0.0, 0.0)
    radius: float = 0.4

    def outline(self) -> np.ndarray:
        t = np.arange(6) * math.pi / 3
        return np.column_stack([self.center[0] + self.radius * np.cos(t), self.center[1] + self.radius * np.sin(t)])

    def distance(self, p, grow=0.0):
        return polygon_distance(np.asarray(p, dtype=float).reshape(-1, 2), self.outline()).reshape(
            np.shape(p)[:-1]) - grow

    def clearance(self, px, py, grow, margin, sqrt=np.sqrt, squared=False):
        # the circumscribed disc's clearance: never above the hexagon's distance
        return sqrt((px - self.center[0]) ** 2 + (py - self.center[1]) ** 2) - self.radius - grow - margin


def test_a_users_shape_is_read_from_toml_and_every_controller_keeps_clear_of_it(tmp_path):
    assert SHAPES["hexagon"] is Hexagon
    path = tmp_path / "hex.toml"
    path.write_text('steps = 30\n[[obstacles]]\nkind = "hexagon"\ncenter = [1.0, 2.0]\nradius = 0.5\n')
    sc = Scenario.from_toml(path)
    assert sc.obstacles == (Hexagon((1.0, 2.0), 0.5),) and Scenario.from_dict(sc.to_dict()) == sc
    small = {"grid": {"nx": 11, "ny": 11, "ntheta": 16, "nv": 3, "nomega": 5}, "cache": False, "progress": False}
    study = compare(sc, ["simple", "cec", "gpi", "hybrid"], seeds=2, progress=False,
                    options={"cec": {"horizon": 5}, "gpi": small, "hybrid": {"horizon": 3, **small}})
    for name in ("cec", "gpi", "hybrid"):
        assert not any(is_unsafe(r.metrics) for r in study.results[name]), name
    assert set(study.summary()) == {"simple", "cec", "gpi", "hybrid"}
    with pytest.raises(ConfigError, match="registered already"):
        register_shape(type("Hexagon", (Hexagon,), {"kind": "hexagon"}))


def test_the_default_discs_are_unchanged_by_the_interface():
    sc = Scenario.default()
    assert sc.to_dict()["obstacles"] == [{"center": [-2.0, -2.0], "radius": 0.5}, {"center": [1.0, 2.0], "radius": 0.5}]
    assert sc.sides == sides(sc.workspace) and sc.sides[1].distance(np.array([2.5, 0.0])) == 0.5
    assert [side.distance(np.array([2.5, -1.0])) for side in sc.sides] == [5.5, 0.5, 2.0, 4.0]
