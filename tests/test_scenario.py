import math
import tomllib

import numpy as np
import pytest

from trajtrack import ConfigError, Obstacle, Scenario, Weights
from trajtrack.references import Circle, Line, Waypoints


def test_default_is_spec():
    sc = Scenario.default()
    assert sc.dt == 0.5 and sc.steps == 240
    assert sc.x0 == (1.5, 0.0, math.pi / 2)
    assert (sc.v_min, sc.v_max, sc.omega_min, sc.omega_max) == (0, 1, -1, 1)
    assert sc.sigma == (0.04, 0.04, 0.004)
    assert sc.workspace == (-3, 3, -3, 3)
    assert sc.obstacles == (Obstacle((-2, -2), 0.5), Obstacle((1, 2), 0.5))
    assert sc.weights == Weights((4, 4), 2, (0.1, 0.1), 0.95, "1-cos")


def test_frozen():
    with pytest.raises(AttributeError):
        Scenario.default().dt = 1.0


def test_toml_overrides_only_what_it_names(tmp_path):
    f = tmp_path / "s.toml"
    f.write_text('dt = 0.25\n[weights]\nq = 5.0\n[reference]\nkind = "circle"\nradius = 1.0\nperiod = 20.0\n')
    sc = Scenario.from_toml(f)
    assert sc.dt == 0.25 and sc.weights.q == 5.0 and sc.weights.Q == (4.0, 4.0)
    assert sc.reference == Circle(radius=1.0, period=20.0)
    assert sc.period_steps == 80
    assert sc.obstacles == Scenario.default().obstacles


def test_controller_tables_are_not_the_scenario(tmp_path):
    # a file with [controller.NAME] tables (what `trajtrack tune` writes, what course2026.toml
    # carries) reads as its scenario alone; load_config returns the tables, checked
    from trajtrack.experiments import load_config

    body = 'dt = 0.25\n[reference]\nkind = "circle"\nradius = 1.0\nperiod = 20.0\n'
    plain, tuned = tmp_path / "plain.toml", tmp_path / "tuned.toml"
    plain.write_text(body)
    tuned.write_text(body + "[controller.cec]\nhorizon = 7\n")
    assert Scenario.from_toml(tuned) == Scenario.from_toml(plain)
    sc, options = load_config(tuned)
    assert sc == Scenario.from_toml(plain) and options == {"cec": {"horizon": 7}}
    tuned.write_text(body + "[controller.cec]\nhorizn = 7\n")
    with pytest.raises(ConfigError, match="controller.cec.horizn"):
        load_config(tuned)


def test_toml_round_trip():
    sc = Scenario.default().replace(reference=Circle(radius=1.0, period=20.0), obstacles=())
    assert Scenario.from_dict(tomllib.loads(sc.to_toml())) == sc


@pytest.mark.parametrize("text, field", [
    ("sigma = [0.04, -0.1, 0.0]", "sigma[1]"),
    ("dt = 0.0", "dt"),
    ("[controls]\nv_min = 1.0\nv_max = 0.5", "controls.v_max"),
    ("[[obstacles]]\ncenter = [0.0, 0.0]\nradius = 0.0", "obstacles[0].radius"),
    ("[[obstacles]]\ncenter = [1.5, 0.0]\nradius = 0.3", "x0"),
    ('[reference]\nkind = "spiral"', "reference.kind"),
    ("steps = 0", "steps"),
    ("[weights]\ngamma = 1.0", "weights.gamma"),
    ("[weights]\nheading_cost = \"abs\"", "weights.heading_cost"),
    ("[reference]\nperiod = 50.3", "reference.period"),
    ("speed = 3", "speed"),
    ("[weights]\nQQ = 3", "weights.QQ"),
    ("x0 = [1.0, 2.0]", "x0"),
])
def test_invalid_file_names_the_key(tmp_path, text, field):
    f = tmp_path / "bad.toml"
    f.write_text(text + "\n")
    with pytest.raises(ConfigError) as info:
        Scenario.from_toml(f)
    assert info.value.field == field


def test_malformed_and_missing_files(tmp_path):
    f = tmp_path / "bad.toml"
    f.write_text("dt = = 3\n")
    with pytest.raises(ConfigError, match="malformed TOML"):
        Scenario.from_toml(f)
    with pytest.raises(ConfigError, match="no such file"):
        Scenario.from_toml(tmp_path / "missing.toml")


def test_examples_load():
    from pathlib import Path

    files = sorted(Path(__file__).parents[1].glob("examples/scenarios/*.toml"))
    assert len(files) >= 3
    kinds = {Scenario.from_toml(f).reference.kind for f in files}
    assert {"lissajous", "circle"} <= kinds
    assert max(len(Scenario.from_toml(f).obstacles) for f in files) > 2
    assert Scenario.from_toml(Path(__file__).parents[1] / "examples/scenarios/default.toml") == Scenario.default()


@pytest.mark.parametrize("reference", [Line(start=(-2.0, 0.5), end=(1.5, -1.0), period=30.0),
                                       Waypoints(points=((2.0, 0.0), (0.0, 2.5), (-2.0, 0.0), (0.5, -1.0)),
                                                 period=40.0)], ids=["line", "waypoints"])
def test_toml_round_trip_of_line_and_waypoints(tmp_path, reference):
    sc = Scenario.default().replace(reference=reference, obstacles=(Obstacle((0.0, 0.0), 0.3),))
    path = tmp_path / "s.toml"
    path.write_text(sc.to_toml())
    back = Scenario.from_toml(path)
    assert back == sc and back.reference.kind == reference.kind
    np.testing.assert_array_equal(back.reference_table, sc.reference_table)
