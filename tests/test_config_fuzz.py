"""Random mutations of every shipped example TOML: a clean result or one clear line, never
anything else (issue: hardening)."""

import copy
import json
import tomllib
from pathlib import Path

import pytest
import tomli_w
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from trajtrack import Scenario
from trajtrack.cli import main
from trajtrack.errors import ConfigError

EXAMPLES = Path(__file__).resolve().parents[1] / "examples"
SCENARIOS = sorted((EXAMPLES / "scenarios").glob("*.toml"))
OTHERS = sorted((EXAMPLES / "grids").glob("*.toml")) + sorted((EXAMPLES / "sweeps").glob("*.toml"))
METRIC_KEYS = {"controller", "seed", "steps", "official", "aligned", "cost", "mean_stage_cost", "collisions",
               "out_of_bounds", "step_time_ms", "build_time_s"}

VALUES = st.one_of(
    st.floats(allow_nan=True, allow_infinity=True), st.integers(-10**12, 10**12), st.booleans(),
    st.text(max_size=6), st.lists(st.floats(-10, 10), max_size=4), st.just([]), st.just({}),
    st.lists(st.lists(st.floats(-5, 5), min_size=1, max_size=3), min_size=1, max_size=4),
)


def _paths(doc, prefix=()):
    """Every (path, value) in a TOML document; a path is a tuple of keys and list indices."""
    items = doc.items() if isinstance(doc, dict) else enumerate(doc)
    for key, value in items:
        yield prefix + (key,)
        if isinstance(value, (dict, list)):
            yield from _paths(value, prefix + (key,))


@st.composite
def mutated(draw, files):
    path = draw(st.sampled_from(files))
    doc = tomllib.loads(path.read_text())
    out = copy.deepcopy(doc)
    for _ in range(draw(st.integers(1, 3))):
        paths = list(_paths(out))
        kind = draw(st.sampled_from(["replace", "delete", "add"] if paths else ["add"]))
        if kind == "add":
            out[draw(st.sampled_from(["stepz", "dt", "steps", "sigma", "x0", "plant", "robot_radius"]))] = draw(VALUES)
            continue
        where = draw(st.sampled_from(paths))
        parent = out
        for key in where[:-1]:
            parent = parent[key]
        if kind == "delete":
            del parent[where[-1]]
        else:
            parent[where[-1]] = draw(VALUES)
    return path, out


def _dump(doc, path: Path) -> bool:
    try:
        path.write_text(tomli_w.dumps(doc))
    except (TypeError, ValueError):  # not writable as TOML (e.g. an array of mixed tables)
        return False
    return True


@settings(max_examples=60, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture])
@given(case=mutated(SCENARIOS))
def test_mutated_scenarios_load_or_name_the_field(tmp_path, case):
    _, doc = case
    f = tmp_path / "m.toml"
    if not _dump(doc, f):
        return
    try:
        sc = Scenario.from_toml(f)
    except ConfigError as exc:
        assert exc.field and "\n" not in str(exc)
    else:
        assert isinstance(sc, Scenario)


@settings(max_examples=25, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture])
@given(case=mutated(SCENARIOS))
def test_mutated_scenarios_through_the_cli(tmp_path_factory, capsys, case):
    _, doc = case
    tmp = tmp_path_factory.mktemp("fuzz")
    f = tmp / "m.toml"
    if not _dump(doc, f):
        return
    out = tmp / "out"
    rc = main(["run", "--controller", "simple", "--config", str(f), "--out", str(out)])
    err = capsys.readouterr().err.strip().splitlines()
    assert rc in (0, 2), err
    if rc == 2:
        assert len(err) == 1 and err[0].startswith("trajtrack: error: "), err
        assert not out.exists()
    else:
        metrics = json.loads((out / "metrics.json").read_text())
        assert METRIC_KEYS <= set(metrics)
        assert {"trajectory.png", "errors.png"} <= {p.name for p in out.iterdir()}


@settings(max_examples=40, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture])
@given(case=mutated(OTHERS))
def test_mutated_grids_and_sweeps_load_or_name_the_field(tmp_path, case):
    from trajtrack.controllers.gpi import resolve_grid
    from trajtrack.experiments import load_sweep

    path, doc = case
    f = tmp_path / "m.toml"
    if not _dump(doc, f):
        return
    loader = resolve_grid if path.parent.name == "grids" else load_sweep
    try:
        loader(f)
    except ConfigError as exc:
        assert exc.field and "\n" not in str(exc)


@pytest.mark.parametrize("path", SCENARIOS, ids=[p.stem for p in SCENARIOS])
def test_every_shipped_scenario_loads(path):
    assert isinstance(Scenario.from_toml(path), Scenario)
