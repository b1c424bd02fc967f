"""Plants by registration: a plant of one's own, defined here, declared with its planning
model and run through ``compare``; the built-in specs; bad specs refused by field."""

import numpy as np
import pytest

from trajtrack import Scenario, simulate
from trajtrack.cli import main
from trajtrack.dynamics import step
from trajtrack.errors import ConfigError
from trajtrack.experiments import compare
from trajtrack.plants import PLANTS, KinematicPlant, PlantSpec, make_plant, register_plant


class SlippingWheels:
    """A unicycle whose wheels slip: 90 % of the commanded speed and turn rate, stepped
    exactly (so controllers plan with the exact model)."""

    def __init__(self, scenario):
        self.dt = scenario.dt
        self.reset(scenario.x0)

    def reset(self, x0):
        self.x = np.asarray(x0, dtype=float).copy()
        return self.x.copy()

    def step(self, u, w=None):
        self.x = step(self.x, 0.9 * np.asarray(u, dtype=float), self.dt, w, "exact")
        return self.x.copy()


@pytest.fixture
def slipping():
    register_plant("slipping", PlantSpec("exact", SlippingWheels))
    yield Scenario.default().replace(plant="slipping", steps=12)
    del PLANTS["slipping"]


def test_a_registered_plant_is_stepped_and_planned_for_with_its_model(slipping):
    assert slipping.model == "exact" and isinstance(make_plant(slipping), SlippingWheels)
    u = np.array([0.5, 0.2])
    run = simulate(slipping, lambda t, x: u, seed=3)
    ref = simulate(slipping.replace(plant="exact"), lambda t, x: 0.9 * u, seed=3)   # the same noise
    np.testing.assert_allclose(run.states, ref.states, atol=1e-12)
    study = compare(slipping, ["simple", "cec"], seeds=2, progress=False, options={"cec": {"horizon": 4}})
    assert {r.metrics["controller"] for runs in study.results.values() for r in runs} == {"simple", "cec"}


def test_the_built_in_specs():
    models = {name: spec.model for name, spec in PLANTS.items()}
    assert models.items() >= {"euler": "euler", "exact": "exact", "mujoco": "exact"}.items()
    sc = Scenario.default()
    assert isinstance(make_plant(sc), KinematicPlant) and make_plant(sc).kind == "euler"
    assert make_plant(sc.replace(plant="exact")).kind == "exact"


@pytest.mark.parametrize("make, field", [
    (lambda: PlantSpec("rk4", SlippingWheels), "model"),
    (lambda: PlantSpec("exact", 42), "build"),
    (lambda: register_plant("euler", PlantSpec("euler", SlippingWheels)), "name"),
    (lambda: register_plant("bad name!", PlantSpec("euler", SlippingWheels)), "name"),
    (lambda: Scenario.default().replace(plant="nosuch"), "plant.kind"),
])
def test_bad_plant_specs_are_refused_by_field(make, field):
    with pytest.raises(ConfigError) as exc:
        make()
    assert exc.value.field == field


def test_a_plant_whose_module_is_missing_fails_before_any_work(capsys):
    register_plant("needs_nothing_here", PlantSpec("euler", SlippingWheels, ("no_such_module_xyz", "pip install xyz")))
    try:
        with pytest.raises(ConfigError, match="plant: pip install xyz"):
            make_plant(Scenario.default().replace(plant="needs_nothing_here"))
        assert main(["run", "--plant", "needs_nothing_here", "--out", "/nonexistent/never"]) == 2
    finally:
        del PLANTS["needs_nothing_here"]
    assert "pip install xyz" in capsys.readouterr().err
