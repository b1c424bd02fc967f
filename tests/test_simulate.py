import math

import numpy as np
import pytest

from trajtrack import Scenario, simulate
from trajtrack.controllers import Controller, SimpleController
from trajtrack.dynamics import step


def test_same_seed_same_run_different_seed_different_run():
    sc = Scenario.default()
    a = simulate(sc, SimpleController(sc), seed=3)
    b = simulate(sc, SimpleController(sc), seed=3)
    c = simulate(sc, SimpleController(sc), seed=4)
    np.testing.assert_array_equal(a.states, b.states)
    np.testing.assert_array_equal(a.controls, b.controls)
    assert not np.allclose(a.states, c.states)


def test_noise_off_ignores_seed_and_follows_the_model():
    sc = Scenario.default()
    a = simulate(sc, SimpleController(sc), seed=1, noise=False)
    b = simulate(sc, SimpleController(sc), seed=2, noise=False)
    np.testing.assert_array_equal(a.states, b.states)
    for t in range(sc.steps):
        np.testing.assert_allclose(a.states[t + 1], step(a.states[t], a.controls[t], sc.dt), atol=1e-15)


def test_noise_has_the_scenario_sigma():
    sc = Scenario.default().replace(sigma=(0.1, 0.2, 0.05), steps=2000)
    r = simulate(sc, lambda t, x: np.zeros(2), seed=0)  # standing still: the state is a random walk
    w = np.diff(r.states, axis=0)
    np.testing.assert_allclose(w.std(axis=0), [0.1, 0.2, 0.05], rtol=0.08)


class Greedy(Controller):
    """Always asks for more than U allows; counts its resets."""

    name = "greedy"
    statuses = ("ok", "fallback")

    def __init__(self, scenario):
        super().__init__(scenario)
        self.resets = 0

    def reset(self):
        super().reset()
        self.resets += 1

    def __call__(self, t, state):
        self.status = "fallback" if t % 4 == 0 else "ok"
        return (2.0, -3.0) if t % 2 == 0 else (0.5, 0.5)


def test_controls_are_clipped_and_counted_and_status_recorded():
    sc = Scenario.default().replace(steps=20)
    ctrl = Greedy(sc)
    r = simulate(sc, ctrl, seed=0)
    assert ctrl.resets == 1
    assert r.metrics["clipped_controls"] == 10
    np.testing.assert_array_equal(r.controls[0], [1.0, -1.0])
    np.testing.assert_array_equal(r.controls[1], [0.5, 0.5])
    assert r.metrics["solver"] == {"ok": 15, "fallback": 5}
    assert r.status[:4] == ("fallback", "ok", "ok", "ok")
    assert r.metrics["controller"] == "greedy"


def test_non_finite_control_becomes_a_stop_and_is_counted():
    sc = Scenario.default().replace(steps=5)
    with pytest.warns(RuntimeWarning, match="non-finite control at 5 of 5 steps"):
        r = simulate(sc, lambda t, x: (float("nan"), 0.0), seed=0, noise=False)
    assert r.metrics["clipped_controls"] == 5 and r.metrics["non_finite_controls"] == 5
    np.testing.assert_array_equal(r.states[-1], r.states[0])


def _independent_baseline_error(noise_free_steps=240):
    """The course starter loop, written out again without the package."""
    dt, a = 0.5, 2 * math.pi / 50
    b = 3 * a

    def ref(k):
        k %= 100
        x, y = 2 * math.sin(a * k * dt + math.pi / 2), 2 * math.sin(b * k * dt)
        return x, y, math.atan2(2 * b * math.cos(b * k * dt), 2 * a * math.cos(a * k * dt + math.pi / 2))

    x, y, th = 1.5, 0.0, math.pi / 2
    total = 0.0
    for k in range(noise_free_steps):
        rx, ry, ra = ref(k)
        v = min(max(0.55 * math.sqrt((x - rx) ** 2 + (y - ry) ** 2), 0.0), 1.0)
        d = (ra - th + math.pi) % (2 * math.pi) - math.pi
        w = min(max(1.0 * d, -1.0), 1.0)
        x, y, th = x + dt * v * math.cos(th), y + dt * v * math.sin(th), th + dt * w
        th = (th + math.pi) % (2 * math.pi) - math.pi
        total += math.hypot(x - rx, y - ry)
    return total


def test_baseline_official_error_matches_independent_loop():
    sc = Scenario.default()
    r = simulate(sc, SimpleController(sc), noise=False)
    assert r.metrics["official"]["error_trans"] == pytest.approx(_independent_baseline_error(), abs=1e-9)


def test_official_metric_is_offset_by_one_step():
    sc = Scenario.default()
    r = simulate(sc, SimpleController(sc), seed=5)
    s, ref = r.states, r.refs
    official = np.linalg.norm(s[1:, :2] - ref[:-1, :2], axis=1).sum()
    aligned = np.linalg.norm(s[1:, :2] - ref[1:, :2], axis=1).sum()
    assert r.metrics["official"]["error_trans"] == pytest.approx(official, rel=1e-12)
    assert r.metrics["aligned"]["error_trans"] == pytest.approx(aligned, rel=1e-12)
    assert abs(official - aligned) > 1.0
