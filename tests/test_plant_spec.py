"""Plants by registration: plants of one's own, defined here (one with a parameter
dataclass of its own), declared with their planning model and run through ``compare``;
the built-in specs; bad specs refused by field."""

from dataclasses import dataclass

import numpy as np
import pytest

from trajtrack import Scenario, simulate
from trajtrack import validation as check
from trajtrack.cli import main
from trajtrack.dynamics import step
from trajtrack.errors import ConfigError
from trajtrack.experiments import compare
from trajtrack.plants import PLANTS, KinematicPlant, MujocoParams, PlantSpec, make_plant, register_plant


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


@dataclass(frozen=True)
class Gain:
    """The parameters of GainedUnicycle, the ``[plant.gained]`` table: ``gain`` in (0, 10]
    scales the commanded speed and turn rate."""

    gain: float = 1.0

    def __post_init__(self):
        check.set_fields(self, gain=check.number("plant.gained.gain", self.gain, 0.0, 10.0, low_open=True))

    @classmethod
    def from_dict(cls, table):
        return check.from_table(cls, table, "plant.gained")

    def to_dict(self):
        return {"gain": self.gain}


class GainedUnicycle(SlippingWheels):
    """The exact unicycle driven at ``gain`` times the command (its scenario's plant_params)."""

    def __init__(self, scenario):
        self.gain = scenario.plant_params.gain
        super().__init__(scenario)

    def step(self, u, w=None):
        self.x = step(self.x, self.gain * np.asarray(u, dtype=float), self.dt, w, "exact")
        return self.x.copy()


@pytest.fixture
def gained():
    saved = dict(PLANTS)
    register_plant("gained", PlantSpec("exact", GainedUnicycle, params=Gain))
    yield
    PLANTS.clear()
    PLANTS.update(saved)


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


def test_a_registered_plant_with_parameters_of_its_own(gained, tmp_path):
    path = tmp_path / "s.toml"
    path.write_text("steps = 12\n[plant]\nkind = 'gained'\n[plant.gained]\ngain = 0.5\n")
    sc = Scenario.from_toml(path)
    assert sc.plant == "gained" and sc.plant_params == Gain(0.5) and sc.model == "exact"
    assert sc.to_dict()["plant"] == {"kind": "gained", "gained": {"gain": 0.5}}
    assert Scenario.from_dict(sc.to_dict()) == sc
    path.write_text(sc.to_toml())
    assert Scenario.from_toml(path) == sc
    assert Scenario.default().replace(plant="gained").plant_params == Gain()      # the defaults
    assert sc.replace(plant="exact").plant_params is None                         # none for the exact plant
    # the gain reaches the plant: one noise-free step at (1 m/s, 0) goes half as far
    quiet, u = sc.replace(sigma=(0.0, 0.0, 0.0), x0=(1.5, 0.0, 0.0)), np.array([1.0, 0.0])
    half = simulate(quiet, lambda t, x: u, seed=0).states[:2]
    full = simulate(quiet.replace(plant_params=Gain()), lambda t, x: u, seed=0).states[:2]
    np.testing.assert_allclose(full[1] - full[0], [quiet.dt, 0.0, 0.0], atol=1e-12)
    np.testing.assert_allclose(half[1] - half[0], [quiet.dt / 2, 0.0, 0.0], atol=1e-12)
    study = compare(sc, ["simple", "cec"], seeds=2, progress=False, options={"cec": {"horizon": 4}})
    assert {r.metrics["controller"] for runs in study.results.values() for r in runs} == {"simple", "cec"}


@pytest.mark.parametrize("data, field", [
    ({"gained": {"gain": -0.5}}, "plant.gained.gain"),
    ({"gained": {"gain": 0}}, "plant.gained.gain"),
    ({"gained": {"gain": "half"}}, "plant.gained.gain"),
    ({"gained": {"gain": True}}, "plant.gained.gain"),
    ({"gained": {"speed": 2.0}}, "plant.gained.speed"),
    ({"gained": 0.5}, "plant.gained"),
    ({"mujoco": {"kv": 3.0}}, "plant.mujoco"),              # another plant's table
    ({"euler": {}}, "plant.euler"),
])
def test_bad_parameters_of_a_registered_plant_name_their_field(gained, data, field):
    with pytest.raises(ConfigError) as exc:
        Scenario.from_dict({"plant": {"kind": "gained", **data}})
    assert exc.value.field == field


def test_parameters_of_the_wrong_plant_are_refused(gained):
    with pytest.raises(ConfigError, match="must be a Gain") as exc:
        Scenario(plant="gained", plant_params=MujocoParams())
    assert exc.value.field == "plant.gained"
    with pytest.raises(ConfigError, match="takes no parameters") as exc:
        Scenario(plant="exact", plant_params=Gain())
    assert exc.value.field == "plant.exact"


def test_the_built_in_specs():
    models = {name: spec.model for name, spec in PLANTS.items()}
    assert models.items() >= {"euler": "euler", "exact": "exact", "mujoco": "exact"}.items()
    sc = Scenario.default()
    assert isinstance(make_plant(sc), KinematicPlant) and make_plant(sc).kind == "euler"
    assert make_plant(sc.replace(plant="exact")).kind == "exact"
    assert PLANTS["mujoco"].params is MujocoParams and PLANTS["euler"].params is PLANTS["exact"].params is None


@pytest.mark.parametrize("make, field", [
    (lambda: PlantSpec("rk4", SlippingWheels), "model"),
    (lambda: PlantSpec("exact", 42), "build"),
    (lambda: PlantSpec("exact", SlippingWheels, params=Gain()), "params"),     # an instance, not the class
    (lambda: PlantSpec("exact", SlippingWheels, params=dict), "params"),       # no from_dict, to_dict
    (lambda: register_plant("euler", PlantSpec("euler", SlippingWheels)), "name"),
    (lambda: register_plant("bad name!", PlantSpec("euler", SlippingWheels)), "name"),
    (lambda: register_plant("kind", PlantSpec("euler", SlippingWheels)), "name"),      # [plant] kind's own key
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
