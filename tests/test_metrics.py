import math

import numpy as np
import pytest

from trajtrack import Obstacle, Scenario, Weights
from trajtrack.metrics import compute_metrics
from trajtrack.problem import stage_cost
from trajtrack.references import Circle

STATES = np.array([[0, 0, 0], [1, 0, 0], [1, 1, math.pi / 2], [0, 1, math.pi]], dtype=float)
REFS = np.array([[0, 0, 0], [1, 1, 0], [2, 1, 0], [0, 2, math.pi / 2]], dtype=float)
CONTROLS = np.array([[1, 0], [0.5, 1], [0, -1]], dtype=float)


def test_three_step_run_by_hand():
    sc = Scenario(x0=(0, 0, 0), workspace=(-1, 0.8, -1, 2), obstacles=(Obstacle((1, 1), 0.3),),
                  reference=Circle(radius=0.2, center=(0.0, 0.5)))
    m = compute_metrics(sc, STATES, REFS, CONTROLS, np.array([1e-3, 2e-3, 3e-3]), np.array([2e-3, 3e-3, 4e-3]))
    # official: p_{t+1} against r_t
    assert m["official"]["error_trans"] == pytest.approx(1 + 0 + 2)
    assert m["official"]["error_rot"] == pytest.approx(0 + math.pi / 2 + math.pi)
    assert m["official"]["avg_iter_ms"] == pytest.approx(3.0)
    # aligned: p_t against r_t, t = 1..3
    assert m["aligned"]["error_trans"] == pytest.approx(3.0)
    assert m["aligned"]["error_rot"] == pytest.approx(math.pi)
    # stage costs 0.1, 4.125, 6.1 (Q = 4, q = 2, R = 0.1, h = 1 − cos)
    assert m["cost"] == pytest.approx(0.1 + 0.95 * 4.125 + 0.95 ** 2 * 6.1)
    assert m["mean_stage_cost"] == pytest.approx((0.1 + 4.125 + 6.1) / 3)
    assert m["collisions"] == 1 and m["out_of_bounds"] == 2
    assert m["step_time_ms"] == pytest.approx({"median": 2.0, "p99": 2.98, "max": 3.0})
    assert m["steps"] == 3


def test_heading_cost_forms():
    e = np.array([[0.0, 0.0, math.pi / 2], [0.0, 0.0, math.pi]])
    u = np.zeros((2, 2))
    np.testing.assert_allclose(stage_cost(e, u, Weights(q=2.0)), [2.0, 4.0])
    np.testing.assert_allclose(stage_cost(e, u, Weights(q=2.0, heading_cost="(1-cos)^2")), [2.0, 8.0])
    # different weights on each axis and control
    w = Weights(Q=(1.0, 3.0), q=0.0, R=(2.0, 5.0))
    assert stage_cost(np.array([1.0, 2.0, 0.3]), np.array([0.5, -1.0]), w) == pytest.approx(1 + 12 + 0.5 + 5)


def test_run_metrics_are_typed_and_read_as_their_json():
    """A run's metrics: attributes, the same values by key, to_dict's JSON keys (docs/problem.md
    §5) and back; a dotted name reads either form."""
    import dataclasses
    import json

    from trajtrack import RunMetrics, simulate
    from trajtrack.records import lookup

    sc = Scenario(steps=6)
    m = simulate(sc, lambda t, x: (0.5, 0.1), seed=3).metrics
    assert isinstance(m, RunMetrics) and m.controller == "function" and m.seed == 3
    assert m.official.error_trans == m["official"]["error_trans"] == lookup(m, "official.error_trans")
    assert m.step_time_ms.p99 == m["step_time_ms"]["p99"] and m.unsafe == (m.unsafe_steps > 0)
    doc = json.loads(json.dumps(m.to_dict()))
    assert {"controller", "seed", "steps", "official", "aligned", "cost", "mean_stage_cost", "collisions",
            "out_of_bounds", "step_time_ms", "build_time_s"} <= set(doc)
    assert set(doc["official"]) == {"error_trans", "error_rot", "avg_iter_ms"}
    assert set(doc["aligned"]) == {"error_trans", "error_rot"} and set(doc) == set(m)
    back = RunMetrics.from_dict(doc)
    assert back == m and isinstance(back.official, type(m.official)) and lookup(doc, "aligned.error_rot") == \
        m.aligned.error_rot
    with pytest.raises(dataclasses.FrozenInstanceError):
        m.collisions = 0
    with pytest.raises(KeyError):
        m["no such metric"]
