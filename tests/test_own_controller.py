"""A user's own controller joins without a patch: register(), an installed package's entry
point, or a ``module:Class`` / ``path/to/file.py:Class`` name wherever a controller is named;
it gets the same runs, statistics and report as ours, and its options are checked."""

import json
import os
import subprocess
import sys
import textwrap

import numpy as np
import pytest

from trajtrack import Scenario, simulate
from trajtrack.cli import main
from trajtrack.controllers import REGISTRY, check_name, make_controller, register
from trajtrack.controllers.registry import FILE_MODULES
from trajtrack.errors import ConfigError
from trajtrack.experiments import compare, sweep
from trajtrack.study import flatten

GREEDY = textwrap.dedent('''
    import numpy as np
    from trajtrack.controllers import Controller
    from trajtrack.dynamics import wrap


    class Greedy(Controller):
        """Head for the reference point at ``gain`` times its distance."""

        name = "greedy"

        def __init__(self, scenario, gain=0.5):
            super().__init__(scenario)
            self.gain = gain

        def __call__(self, t, state):
            r = self.scenario.ref(t)
            d = np.hypot(r[0] - state[0], r[1] - state[1])
            return np.array([self.gain * d, wrap(np.arctan2(r[1] - state[1], r[0] - state[0]) - state[2])])
''')

_NAMESPACE = {"__name__": __name__}
exec(GREEDY, _NAMESPACE)
Greedy = _NAMESPACE["Greedy"]      # the class of GREEDY, defined in this module


SHORT = Scenario.default().replace(steps=20)


@pytest.fixture
def greedy_file(tmp_path):
    path = tmp_path / "greedy.py"
    path.write_text(GREEDY)
    return path


@pytest.fixture
def registered():
    names = set(dict.keys(REGISTRY))
    yield
    for name in set(dict.keys(REGISTRY)) - names:
        dict.pop(REGISTRY, name)


def test_a_registered_controller_runs_through_compare_like_ours(registered):
    register("greedy", Greedy)
    study = compare(SHORT, ["simple", "greedy"], seeds=3, options={"greedy": {"gain": 0.7}}, progress=False)
    direct = simulate(SHORT, Greedy(SHORT, gain=0.7), seed=0)
    np.testing.assert_array_equal(study.results["greedy"][0].states, direct.states)
    summary = study.summary()["greedy"]
    assert summary["runs"] == 3 and set(summary["metrics"]) == set(study.summary()["simple"]["metrics"])


def test_register_refuses_a_taken_name_a_bad_name_and_a_non_controller(registered):
    with pytest.raises(ConfigError, match="registered already"):
        register("cec", Greedy)
    with pytest.raises(ConfigError) as exc:
        register("a b", Greedy)
    assert exc.value.field == "name"
    with pytest.raises(ConfigError) as exc:
        register("greedy", dict)
    assert exc.value.field == "cls"
    register("greedy", Greedy)
    register("greedy", f"{__name__}:Greedy", replace=True)   # a string is imported on first use
    assert REGISTRY["greedy"] is Greedy


def test_options_of_a_controller_without_settings_are_checked_against_its_constructor(registered):
    register("greedy", Greedy)
    assert make_controller("greedy", SHORT, gain=0.9).gain == 0.9
    with pytest.raises(ConfigError) as exc:
        make_controller("greedy", SHORT, gian=0.9)
    assert exc.value.field == "option gian" and "allowed: gain" in exc.value.problem


def test_a_file_spec_runs_from_the_command_line_and_names_its_bad_option(tmp_path, capsys, greedy_file):
    spec = f"{greedy_file}:Greedy"
    assert main(["compare", "--controllers", f"simple,{spec}", "--seeds", "2", "--out", str(tmp_path / "c")]) == 0
    results = json.loads((tmp_path / "c" / "results.json").read_text())
    assert spec in json.dumps(results) and spec in (tmp_path / "c" / "report.md").read_text()
    capsys.readouterr()
    sw = tmp_path / "s.toml"
    sw.write_text(f'controller = "{spec}"\nseeds = 1\n[[variant]]\nname = "a"\noptions = {{gain = 0.8}}\n'
                  '[[variant]]\nname = "b"\noptions = {gian = 0.8}\n')
    assert main(["sweep", str(sw), "--out", str(tmp_path / "s")]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and err[0].startswith("trajtrack: error: variant[1].options.gian: unknown option")


def test_a_file_spec_is_one_controller_from_any_working_folder(tmp_path, greedy_file, monkeypatch):
    first = check_name(f"{greedy_file}:Greedy")
    monkeypatch.chdir(greedy_file.parent)
    assert check_name("greedy.py:Greedy") == first and REGISTRY[first].__module__ in FILE_MODULES
    sw = tmp_path / "s.toml"
    sw.write_text('controller = "greedy.py:Greedy"\nseeds = 2\n[[variant]]\nname = "slow"\noptions = {gain = 0.3}\n'
                  '[[variant]]\nname = "fast"\noptions = {gain = 0.9}\n')
    study = sweep(sw, progress=False)
    slow, fast = (flatten(study.results[n][0].metrics)["aligned.error_trans"] for n in ("slow", "fast"))
    assert slow != fast


def test_a_file_controller_runs_on_ray_as_here(local_ray, greedy_file):
    spec = f"{greedy_file}:Greedy"
    serial = compare(SHORT, [spec], seeds=2, progress=False)
    remote = compare(SHORT, [spec], seeds=2, progress=False, use_ray=True)
    for a, b in zip(serial.results[spec], remote.results[spec], strict=True):
        np.testing.assert_array_equal(a.states, b.states)


@pytest.mark.parametrize("spec, says", [
    ("nofile.py:Greedy", "no such file"),
    ("json:loads", "is not a trajtrack Controller class"),
    ("no_such_module_xyz:Greedy", "cannot import 'no_such_module_xyz' (ModuleNotFoundError"),
    ("BROKEN:Greedy", "cannot import"),
    ("GREEDY:Missing", "is not a trajtrack Controller class, got None"),
    ("json:", "expected module:Class or path/to/file.py:Class"),
])
def test_a_bad_spec_is_one_line_naming_the_flag(tmp_path, capsys, greedy_file, spec, says):
    broken = tmp_path / "broken.py"
    broken.write_text("1 / 0\n")
    spec = spec.replace("BROKEN", str(broken)).replace("GREEDY", str(greedy_file))
    assert main(["run", "--controller", spec, "--out", str(tmp_path / "o")]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and err[0].startswith("trajtrack: error: --controller: ") and says in err[0], err
    assert not (tmp_path / "o").exists()


def test_an_installed_packages_entry_point_is_a_controller_by_name(tmp_path):
    (tmp_path / "plug_greedy.py").write_text(GREEDY)
    info = tmp_path / "plug_greedy-0.1.dist-info"
    info.mkdir()
    (info / "METADATA").write_text("Metadata-Version: 2.1\nName: plug-greedy\nVersion: 0.1\n")
    (info / "entry_points.txt").write_text("[trajtrack.controllers]\nplugged = plug_greedy:Greedy\n")
    env = {**os.environ, "PYTHONPATH": f"{tmp_path}{os.pathsep}{os.environ.get('PYTHONPATH', '')}",
           "TQDM_DISABLE": "1"}
    proc = subprocess.run([sys.executable, "-c", "import sys; from trajtrack.cli import main; sys.exit(main())",
                           "compare", "--seeds", "1", "--controllers", "simple,plugged", "--out", str(tmp_path / "c")],
                          capture_output=True, text=True, timeout=300, env=env, cwd=tmp_path)
    assert proc.returncode == 0, proc.stderr
    assert "plugged" in json.loads((tmp_path / "c" / "results.json").read_text())["summary"]


def test_an_entry_point_that_takes_a_name_is_ignored_with_a_warning(monkeypatch):
    from importlib.metadata import EntryPoint

    from trajtrack.controllers import registry

    points = [EntryPoint("cec", f"{__name__}:Greedy", registry.GROUP),
              EntryPoint("bad name", f"{__name__}:Greedy", registry.GROUP),
              EntryPoint("mine", f"{__name__}:Greedy", registry.GROUP)]
    monkeypatch.setattr(registry.importlib.metadata, "entry_points",
                        lambda group: points if group == registry.GROUP else [])
    fresh = registry._Registry(cec=".cec:CEC")
    with pytest.warns(RuntimeWarning, match="of entry point group") as caught:
        assert list(fresh) == ["cec", "mine"]
    assert sorted(str(w.message).split("'")[1] for w in caught) == ["bad name", "cec"] and fresh["mine"] is Greedy


@pytest.mark.parametrize("spec", ["a\x00b.py:Greedy", "x" * 5000 + ".py:Greedy", ":Greedy"])
def test_a_spec_no_file_system_can_hold_is_one_line(tmp_path, capsys, spec):
    assert main(["run", "--controller", spec, "--out", str(tmp_path / "o")]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and err[0].startswith("trajtrack: error: --controller: ") and len(err[0]) < 500, err


def test_one_file_spec_written_two_ways_is_named_twice(tmp_path, capsys, greedy_file, monkeypatch):
    monkeypatch.chdir(greedy_file.parent)
    twice = f"greedy.py:Greedy,{greedy_file}:Greedy"
    assert main(["compare", "--controllers", twice, "--seeds", "1", "--out", str(tmp_path / "c")]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and err[0].startswith("trajtrack: error: --controllers: ") and "named twice" in err[0], err
