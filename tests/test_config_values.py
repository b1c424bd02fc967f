"""Configuration values, sizes and field names: every value bounded where outside it a run is
meaningless or unbounded in time or memory, every count and length bounded before any work,
each refusal one short line naming the field with its full table path."""

import dataclasses
import json
import time
from pathlib import Path

import pytest

from trajtrack import Scenario, Weights
from trajtrack.cli import main
from trajtrack.config import load_config, load_sweep
from trajtrack.controllers.cec_settings import CECSettings
from trajtrack.controllers.gpi import Grid, GPISettings, resolve_grid
from trajtrack.controllers.hybrid import HybridSettings
from trajtrack.errors import ConfigError
from trajtrack.study import Variant, check_seeds
from trajtrack.validation import MOST_RUNS, MOST_SEED

HUGE = "1" + "0" * 400          # a TOML integer far too large for a float
MOST_LINE = 500


def _write(tmp_path: Path, name: str, text: str) -> str:
    path = tmp_path / name
    path.write_text(text)
    return str(path)


def _refused(capsys, argv, field: str, within_s: float = 5.0) -> str:
    """main(argv) exits 2 within ``within_s`` with one short stderr line naming ``field``
    first (``field: problem``, or argparse's ``argument field: problem``) and nothing on stdout."""
    t0 = time.perf_counter()
    assert main(argv) == 2
    assert time.perf_counter() - t0 < within_s
    out, err = capsys.readouterr()
    lines = err.strip().splitlines()
    assert len(lines) == 1 and len(lines[0]) <= MOST_LINE, lines[:3]
    assert lines[0].startswith((f"trajtrack: error: {field}: ", f"trajtrack: error: argument {field}: ")), lines[0]
    assert out == ""
    return lines[0]


def _run_refused(tmp_path, capsys, text: str, field: str, *extra: str) -> str:
    cfg = _write(tmp_path, "c.toml", "steps = 3\n" + text)
    line = _refused(capsys, ["run", "--config", cfg, "--out", str(tmp_path / "o"), *extra], field)
    assert not (tmp_path / "o").exists()
    return line


# ---------------------------------------------------------------- physical bounds (MuJoCo)
@pytest.mark.parametrize("text, field", [
    ("[plant]\nkind = 'mujoco'\n[plant.mujoco]\ntimestep = 1e-9\n", "plant.mujoco.timestep"),
    ("[plant]\nkind = 'mujoco'\n[plant.mujoco]\ntimestep = 2.5e-5\n", "plant.mujoco.timestep"),   # 20,000 a step
    ("[plant]\nkind = 'mujoco'\n[plant.mujoco]\nchassis_mass = 1e-9\n", "plant.mujoco.chassis_mass"),
    ("[plant]\nkind = 'mujoco'\n[plant.mujoco]\nkv = 1e9\n", "plant.mujoco.kv"),
    ("[plant]\nkind = 'mujoco'\n[plant.mujoco]\nwheel_speed_limit = 1e300\n", "plant.mujoco.wheel_speed_limit"),
    ("[plant]\nkind = 'mujoco'\n[plant.mujoco]\nchassis_size = [0.38, 1e-9, 0.15]\n", "plant.mujoco.chassis_size[1]"),
    ("dt = 1e-9\n[reference]\nperiod = 2e-9\n", "dt"),
    ("dt = 1e9\n", "dt"),
])
def test_physical_parameters_are_bounded_from_both_sides(tmp_path, capsys, text, field):
    _run_refused(tmp_path, capsys, text, field)


def test_a_mujoco_table_for_another_plant_is_refused(tmp_path, capsys):
    for text in ("[plant.mujoco]\nkv = 3.0\n", "[plant]\nkind = 'euler'\n[plant.mujoco]\nkv = 3.0\n"):
        assert "plant kind is 'euler'" in _run_refused(tmp_path, capsys, text, "plant.mujoco")


def test_the_mujoco_substeps_are_bounded_relative_to_dt():
    sc = Scenario().replace(plant="mujoco")
    mj = sc.plant_params
    assert sc.replace(dt=0.1, plant_params=dataclasses.replace(mj, timestep=1e-5)).plant_params.timestep == 1e-5
    with pytest.raises(ConfigError) as exc:                            # 10,000 physics steps above, 50,000 here
        sc.replace(plant_params=dataclasses.replace(mj, timestep=1e-5))
    assert exc.value.field == "plant.mujoco.timestep" and "10,000" in exc.value.problem


# ---------------------------------------------------------------- numbers too large for a float
@pytest.mark.parametrize("text, field", [
    (f"dt = {HUGE}\n", "dt"),
    (f"x0 = [{HUGE}, 0.0, 0.0]\n", "x0[0]"),
    (f"sigma = [0.04, {HUGE}, 0.0]\n", "sigma[1]"),
    (f"robot_radius = {HUGE}\n", "robot_radius"),
    (f"[controls]\nv_max = {HUGE}\n", "controls.v_max"),
    (f"[weights]\nQ = [{HUGE}, 1.0]\n", "weights.Q[0]"),
    (f"[weights]\ngamma = {HUGE}\n", "weights.gamma"),
    (f"[reference]\nA = {HUGE}\n", "reference.A"),
    (f"[reference]\nratio = {HUGE}\n", "reference.ratio"),
    (f"[reference]\nperiod = {HUGE}\n", "reference.period"),
    (f"[[obstacles]]\ncenter = [0.0, 0.0]\nradius = {HUGE}\n", "obstacles[0].radius"),
    (f"[workspace]\nx = [-{HUGE}, 3.0]\n", "workspace.x[0]"),
    (f"[controller.cec]\nhorizon = {HUGE}\n", "controller.cec.horizon"),
    (f"[controller.cec]\nmax_iter = {HUGE}\n", "controller.cec.max_iter"),
    (f"[controller.gpi]\ngrid = {{nx = {HUGE}}}\n", "controller.gpi.grid.nx"),
    (f"[controller.gpi]\nmax_iterations = {HUGE}\n", "controller.gpi.max_iterations"),
    (f"[controller.hybrid]\ngpi = {{collision_penalty = {HUGE}}}\n", "controller.hybrid.gpi.collision_penalty"),
])
def test_integers_too_large_for_a_float_are_refused_by_name(tmp_path, capsys, text, field):
    _run_refused(tmp_path, capsys, text, field)


def test_an_option_too_large_for_a_float_is_refused_by_name(tmp_path, capsys):
    _run_refused(tmp_path, capsys, "", "k_v", "--controller", "simple", "--opt", "k_v=" + "9" * 400)


# ---------------------------------------------------------------- seeds
@pytest.mark.parametrize("seeds", ["100000000000", HUGE, str(MOST_RUNS + 1)])
def test_sweep_seeds_are_bounded(tmp_path, capsys, seeds):
    sweep = _write(tmp_path, "s.toml", f'controller = "simple"\nseeds = {seeds}\n[[variant]]\nname = "a"\n')
    _refused(capsys, ["sweep", sweep, "--out", str(tmp_path / "o")], "seeds")
    assert not (tmp_path / "o").exists()


def test_compare_seeds_are_bounded(tmp_path, capsys):
    _refused(capsys, ["compare", "--controllers", "simple", "--seeds", "100000000000", "--out", str(tmp_path / "o")],
             "--seeds")


def test_check_seeds_bounds_the_count_and_the_last_seed():
    assert check_seeds(3, "seeds", 5) == [5, 6, 7]
    assert check_seeds(2, "seeds", MOST_SEED - 1) == [MOST_SEED - 1, MOST_SEED]
    assert len(check_seeds(MOST_RUNS)) == MOST_RUNS
    for n, start, field in ((MOST_RUNS + 1, 0, "seeds"), (10**400, 0, "seeds"), (0, 0, "seeds"),
                            (1, MOST_SEED + 1, "--seed-start"), (3, MOST_SEED - 1, "--seed-start"),
                            (1, -1, "--seed-start"), (1, 10**400, "--seed-start")):
        with pytest.raises(ConfigError) as exc:
            check_seeds(n, "seeds", start)
        assert exc.value.field == field and len(str(exc.value)) < MOST_LINE


# ---------------------------------------------------------------- lengths in metres
@pytest.mark.parametrize("text, field", [
    ("[workspace]\nx = [-1.7e308, 1.7e308]\ny = [-1.7e308, 1.7e308]\n", "workspace.x[0]"),
    ("[workspace]\nx = [-3.0, -2.9999999999]\n", "workspace"),
    ("robot_radius = 3.0\nobstacles = []\n", "robot_radius"),
    ("[reference]\nkind = 'circle'\nradius = 1e300\n", "reference.radius"),
    ("[reference]\nkind = 'circle'\ncenter = [1e300, 0.0]\n", "reference.center[0]"),
    ("[reference]\nkind = 'line'\nend = [0.0, -1e7]\n", "reference.end[1]"),
    ("[reference]\nA = 1.7e308\n", "reference.A"),
    ("[reference]\nphase = 1e300\n", "reference.phase"),
    ("[[obstacles]]\ncenter = [1e300, 0.0]\nradius = 1e300\n", "obstacles[0].center[0]"),
    ("x0 = [1e300, 0.0, 0.0]\n", "x0[0]"),
    ("x0 = [1.5, 0.0, 1e300]\n", "x0[2]"),
    ("[controller.gpi]\ngrid = {extent = 1e300}\n", "controller.gpi.grid.extent"),
    ("[controller.cec]\nnose = 1e300\n", "controller.cec.nose"),
    ("[weights]\nq = 1e300\n", "weights.q"),
    ("[controller.cec]\nslack_weight = 1e300\n", "controller.cec.slack_weight"),
])
def test_lengths_and_weights_are_bounded(tmp_path, capsys, text, field):
    _run_refused(tmp_path, capsys, text, field)


def test_a_run_at_the_largest_workspace_completes_with_its_figures(tmp_path, capsys):
    cfg = _write(tmp_path, "w.toml", "steps = 3\n[workspace]\nx = [-1e6, 1e6]\ny = [-1e6, 1e6]\n")
    assert main(["run", "--config", cfg, "--out", str(tmp_path / "o")]) == 0, capsys.readouterr().err
    assert {"metrics.json", "trajectory.png", "errors.png"} <= {p.name for p in (tmp_path / "o").iterdir()}


# ---------------------------------------------------------------- full table paths
FIELDS = [  # (scenario file text, field named)
    ("[controller.cec]\nweights = {Q = [1.0]}\n", "controller.cec.weights.Q"),
    ("[controller.gpi]\nweights = {R = [1.0, -1.0]}\n", "controller.gpi.weights.R[1]"),
    ("[controller.hybrid]\nweights = {gamma = 2.0}\n", "controller.hybrid.weights.gamma"),
    ("[controller.hybrid]\ngpi = {foo = 1}\n", "controller.hybrid.gpi.foo"),
    ("[controller.hybrid]\ngpi = {grid = {nx = 1}}\n", "controller.hybrid.gpi.grid.nx"),
    ("[controller.gpi]\ngrid = 'nope.toml'\n", "controller.gpi.grid"),
    ("[controller.cec]\nmargin = 5.0\n", "controller.cec.margin"),
    ("[controller.cec]\nroute_speed = 5.0\n", "controller.cec.route_speed"),
    ("[controller.cec]\nhorizn = 5\n", "controller.cec.horizn"),
    ("[controller.cec]\n'my key' = 5\n", 'controller.cec."my key"'),
    ("[controller.'no such']\nx = 1\n", 'controller."no such"'),
]


@pytest.mark.parametrize("text, field", FIELDS, ids=[f for _, f in FIELDS])
def test_fields_carry_their_full_table_path(tmp_path, capsys, text, field):
    _run_refused(tmp_path, capsys, text, field)


def test_a_grid_file_that_fails_names_the_option_and_the_file(tmp_path, capsys):
    grid = _write(tmp_path, "g.toml", "[grid]\nnx = 1\n")
    line = _run_refused(tmp_path, capsys, f"[controller.gpi]\ngrid = '{grid}'\n", "controller.gpi.grid")
    assert "g.toml" in line and "grid.nx" in line


def test_collision_penalty_names_auto():
    with pytest.raises(ConfigError) as exc:
        GPISettings.make(collision_penalty="big")
    assert exc.value.field == "collision_penalty" and '"auto"' in exc.value.problem


SWEEP_FIELDS = [  # (sweep file text after the controller line, field named)
    ("[scenario]\ndt = 'x'\n[[variant]]\nname = 'a'\n", "scenario.dt"),
    ("[scenario]\n[scenario.weights]\nQ = [1.0]\n[[variant]]\nname = 'a'\n", "scenario.weights.Q"),
    ("[[variant]]\nname = 'a'\nweights = {Q = [1.0]}\n", "variant[0].weights.Q"),
    ("[[variant]]\nname = 'a'\n[[variant]]\nname = 'b'\noptions = {margin = 5.0}\n", "variant[1].options.margin"),
    ("options = {margin = 5.0}\n[[variant]]\nname = 'a'\n", "options.margin"),
    ("[[variant]]\nname = 'a'\noptions = {route_speed = 5.0}\n", "variant[0].options.route_speed"),
    ("[[variant]]\nname = 'a'\noptions = {horizon = 0}\n", "variant[0].options.horizon"),
    ("[[variant]]\nname = 'a'\nweights = {q = 1.0}\noptions = {weights = {q = 2.0}}\n", "variant[0].weights"),
]


@pytest.mark.parametrize("text, field", SWEEP_FIELDS, ids=[f for _, f in SWEEP_FIELDS])
def test_sweep_fields_carry_their_full_table_path(tmp_path, text, field):
    f = _write(tmp_path, "s.toml", "controller = 'cec'\n" + text)
    with pytest.raises(ConfigError) as exc:
        load_sweep(f)
    assert exc.value.field == field


# ---------------------------------------------------------------- weights as a table
def test_a_table_of_weights_is_taken_wherever_weights_are():
    sc = Scenario.default().replace(weights=Weights(Q=(1.0, 2.0), q=3.0))
    from trajtrack.controllers import CEC

    ctrl = CEC(sc, weights={"q": 0.5}, horizon=3)
    assert ctrl.weights == dataclasses.replace(sc.weights, q=0.5)              # over the scenario's weights
    assert CECSettings.make(None, sc, weights={"R": [1.0, 1.0]}).weights == dataclasses.replace(sc.weights,
                                                                                              R=(1.0, 1.0))
    assert GPISettings.make(None, sc, weights={"q": 0.5}).solver.weights == dataclasses.replace(sc.weights, q=0.5)
    assert GPISettings.make(weights={"q": 0.5}).solver.weights == Weights(q=0.5)  # no scenario: over the defaults
    with pytest.raises(ConfigError) as exc:
        CEC(sc, weights={"q": -1.0})
    assert exc.value.field == "weights.q"
    with pytest.raises(ConfigError) as exc:
        CECSettings(weights={"Qx": 1.0})
    assert exc.value.field == "weights.Qx"


def test_weights_as_an_option_on_the_command_line(tmp_path, capsys):
    cfg = _write(tmp_path, "c.toml", "steps = 2\n[weights]\ngamma = 0.9\n")
    argv = ["run", "--controller", "cec", "--config", cfg, "--out", str(tmp_path / "o"), "--opt", "horizon=3",
            "--opt", "weights={Q=[16.0,16.0], q=0.5, R=[0.01,0.01]}"]
    assert main(argv) == 0, capsys.readouterr().err
    assert json.loads((tmp_path / "o" / "metrics.json").read_text())["steps"] == 2


# ---------------------------------------------------------------- sizes checked before the work
def test_a_huge_list_is_refused_at_once_with_a_short_message(tmp_path, capsys):
    cfg = _write(tmp_path, "c.toml", "x0 = [" + "0.0, " * 200_000 + "]\n")
    line = _refused(capsys, ["run", "--config", cfg, "--out", str(tmp_path / "o")], "x0")
    assert len(line) < 200
    for make, field in ((lambda: Scenario(x0=[0.0] * 8_000_000), "x0"),
                        (lambda: Scenario(obstacles=[None] * 8_000_000), "obstacles"),
                        (lambda: Scenario(workspace=[1.0] * 8_000_000), "workspace")):
        t0 = time.perf_counter()
        with pytest.raises(ConfigError) as exc:
            make()
        assert time.perf_counter() - t0 < 1.0 and exc.value.field == field and len(str(exc.value)) < 200


@pytest.mark.parametrize("text, field", [
    ("[reference]\nkind = 'waypoints'\npoints = [" + "[0.0, 1.0], " * 20_000 + "]\n", "reference.points"),
    ("obstacles = [" + "{center = [9.0, 9.0], radius = 0.1}, " * 201 + "]\n", "obstacles"),
])
def test_counts_in_a_scenario_are_bounded(tmp_path, capsys, text, field):
    line = _run_refused(tmp_path, capsys, text, field)
    assert "at most" in line or "to 10,000" in line


def test_messages_quote_long_values_elided(tmp_path, capsys):
    line = _run_refused(tmp_path, capsys, "[reference]\nkind = '" + "x" * 100_000 + "'\n", "reference.kind")
    assert "..." in line and len(line) < 300


# ---------------------------------------------------------------- grid files
def test_a_grid_file_refuses_keys_beside_its_grid_table(tmp_path):
    g = tmp_path / "g.toml"
    g.write_text("nx = 5\n[grid]\nny = 5\n")
    with pytest.raises(ConfigError) as exc:
        Grid.from_toml(g)
    assert exc.value.field == "nx" and "beside" in exc.value.problem
    with pytest.raises(ConfigError) as exc:
        resolve_grid(g)
    assert exc.value.field == "grid" and "g.toml" in exc.value.problem and "nx" in exc.value.problem
    g.write_text("[grid]\nny = 5\n")
    assert resolve_grid(g) == Grid(ny=5)


# ---------------------------------------------------------------- one value for one thing
def test_the_hybrid_refuses_its_grid_set_twice(tmp_path, capsys):
    line = _run_refused(tmp_path, capsys, "[controller.hybrid]\ngrid = 'default'\ngpi = {grid = 'fine'}\n",
                        "controller.hybrid.grid")
    assert "gpi.grid" in line
    with pytest.raises(ConfigError) as exc:
        HybridSettings.make(transitions="gaussian", gpi={"transitions": "interp"})
    assert exc.value.field == "transitions" and "gpi.transitions" in exc.value.problem
    with pytest.raises(ConfigError) as exc:
        HybridSettings(gpi={"weights": {"q": 1.0}})
    assert exc.value.field == "gpi.weights"
    assert HybridSettings.make(grid="fine", gpi={"evaluations": 2}).gpi.grid == Grid.preset("fine")  # one each: fine


# ---------------------------------------------------------------- sweeps
@pytest.mark.parametrize("text, field", [
    ("description = 5\n[[variant]]\nname = 'a'\n", "description"),
    ("description = '" + "d" * 3_000 + "'\n[[variant]]\nname = 'a'\n", "description"),
    ('description = "a\\u0000b"\n[[variant]]\nname = "a"\n', "description"),
    ('[[variant]]\nname = "a\\nb"\n', "variant[0].name"),
    ('[[variant]]\nname = "a\\u0000b"\n', "variant[0].name"),
    ("[[variant]]\nname = '" + "n" * 100_000 + "'\n", "variant[0].name"),
    ("[[variant]]\nname = 5\n", "variant[0].name"),
    ("[[variant]]\nname = 'a'\n[[variant]]\nname = 'a'\n", "variant[1].name"),
    ("".join(f"[[variant]]\nname = 'v{i}'\n" for i in range(101)), "variant"),
])
def test_sweep_strings_and_counts_are_bounded(tmp_path, capsys, text, field):
    sweep = _write(tmp_path, "s.toml", "controller = 'simple'\n" + text)
    _refused(capsys, ["sweep", sweep, "--out", str(tmp_path / "o")], field)
    assert not (tmp_path / "o").exists()


def test_a_sweep_at_its_bounds_loads(tmp_path):
    text = "controller = 'simple'\ndescription = '''two\nlines'''\n" + "".join(
        f"[[variant]]\nname = '{i:0>200}'\n" for i in range(100))
    _, variants, extra = load_sweep(_write(tmp_path, "s.toml", text))
    assert len(variants) == 100 and extra["description"] == "two\nlines"


def test_a_variant_name_from_python_is_checked():
    with pytest.raises(ConfigError) as exc:
        Variant("a\x00b", "simple")
    assert exc.value.field == "variant.name"
    assert Variant("ok name", "simple").name == "ok name"


def test_config_tables_are_checked_against_the_scenario(tmp_path):
    cfg = _write(tmp_path, "c.toml", "x0 = [0.5, 0.0, 1.57]\nobstacles = []\n[workspace]\nx = [-1.0, 1.0]\n"
                                     "y = [-1.0, 1.0]\n[reference]\nA = 0.5\nB = 0.5\n[controller.cec]\nmargin = 1.0\n")
    with pytest.raises(ConfigError) as exc:
        load_config(cfg)
    assert exc.value.field == "controller.cec.margin"


# ---------------------------------------------------------------- malformed beyond the parser
@pytest.mark.parametrize("text, says", [
    ("x0 = " + "[" * 5000 + "]" * 5000 + "\n", "nested too deep"),
    ("a = " + "{b = " * 3000 + "1" + "}" * 3000 + "\n", "nested too deep"),
    ("steps = " + "9" * 5000 + "\n", "malformed TOML"),
], ids=["5000-deep arrays", "3000-deep inline tables", "5000-digit integer"])
def test_toml_past_the_parsers_limits_is_malformed_naming_the_file(tmp_path, capsys, text, says):
    cfg = _write(tmp_path, "c.toml", text)
    assert says in _refused(capsys, ["run", "--config", cfg, "--out", str(tmp_path / "o")], cfg)


def test_a_file_over_16_mib_is_refused_unread(tmp_path, capsys):
    cfg = tmp_path / "big.toml"
    with open(cfg, "wb") as f:
        f.truncate(16 * 2**20 + 1)         # sparse: nothing to read if it were read
    assert "larger than 16 MiB" in _refused(capsys, ["run", "--config", str(cfg), "--out", str(tmp_path / "o")],
                                            str(cfg))
