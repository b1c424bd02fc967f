"""Arbitrary TOML values (any type, any size, any nesting) in every key of every table of
every shipped example file: a valid run (or load), or exit 2 with one short line naming the
problem, never a traceback nor a partial output."""

import copy
import datetime as dt
import json
import tomllib
from pathlib import Path

import pytest
import tomli_w
from hypothesis import HealthCheck, event, example, given, settings
from hypothesis import strategies as st

from trajtrack.cli import main
from trajtrack.config import load_config, load_sweep
from trajtrack.controllers.gpi import Grid, resolve_grid
from trajtrack.errors import ConfigError
from trajtrack.scenario import MAX_STEPS, Scenario
from trajtrack.study import Variant

EXAMPLES = Path(__file__).resolve().parents[1] / "examples"
FILES = {kind: sorted((EXAMPLES / kind).glob("*.toml")) for kind in ("scenarios", "grids", "sweeps")}
MOST_LINE = 500          # characters of the one error line
RUN_STEPS = 5            # steps of a run that a mutation leaves valid
SOLVE_NODES = 9          # nodes along any axis of a grid a real solve may have
METRIC_KEYS = {"controller", "seed", "steps", "official", "aligned", "cost", "collisions", "out_of_bounds"}
COUNTS = ("nx", "ny", "ntheta", "nv", "nomega", "lookahead_nv", "lookahead_nomega")


def _nested(depth: int, table: bool):
    value: object = 1.0
    for _ in range(depth):
        value = {"a": value} if table else [value]
    return value


SCALARS = st.one_of(
    st.text(max_size=12),                                     # any code point but surrogates: control chars too
    st.sampled_from(["", "auto", "default", "fine", "nope.toml", "none", "x" * 100_000, "a\nb", "a\x00b",
                     "\x1b[2J", "\u202e", "1e400"]),
    st.integers(),
    st.sampled_from([0, -1, 2, 2**31, 2**63, -2**63 - 1, 10**18, 10**400, -10**400, 10**399 * 7]),
    st.floats(allow_nan=True, allow_infinity=True),
    st.sampled_from([1e308, -1.7e308, 5e-324, 1e-9, 1e-300, -0.0, 0.5]),
    st.booleans(),
    st.datetimes(timezones=st.one_of(st.none(), st.just(dt.timezone.utc))), st.dates(), st.times(),
)
LARGE = st.sampled_from([
    lambda: [0.5] * 10_000, lambda: list(range(10_000)), lambda: [[1.0, 2.0]] * 5_000,
    lambda: {f"k{i}": i for i in range(2_000)}]).map(lambda make: make())
DEEP = st.tuples(st.integers(2, 150), st.booleans()).map(lambda a: _nested(*a))
VALUES = st.one_of(
    st.recursive(SCALARS, lambda inner: st.lists(inner, max_size=5) | st.dictionaries(st.text(max_size=6), inner,
                                                                                       max_size=4), max_leaves=10),
    LARGE, DEEP)
# values near the valid ones, so that a good share of the runs complete
PLAUSIBLE = st.one_of(st.floats(-4.0, 4.0), st.integers(-2, 300), st.sampled_from(["auto", "uniform", "circle"]),
                      st.lists(st.floats(-3.0, 3.0), min_size=2, max_size=3))


def _tables(doc, path=()):
    """The path of every table in a TOML document (inline tables and array-of-table entries
    included): a tuple of keys and list indices."""
    if isinstance(doc, dict):
        yield path
    for key, value in doc.items() if isinstance(doc, dict) else enumerate(doc):
        if isinstance(value, (dict, list)):
            yield from _tables(value, path + (key,))


def _at(doc, path):
    for key in path:
        doc = doc[key]
    return doc


def _every_table(kind):
    """(file, table path) for every table of every example file of ``kind``."""
    out = []
    for f in FILES[kind]:
        doc = tomllib.loads(f.read_text())
        out += [(f, p) for p in _tables(doc)]
    return out


def _nudged(draw, value):
    """``value`` changed a little: a number scaled by 0.5-1.5 (an integer moved by -2..2),
    each number of a list so; anything else as it is."""
    if isinstance(value, bool) or isinstance(value, (str, dict)):
        return value
    if isinstance(value, int):
        return value + draw(st.integers(-2, 2))
    if isinstance(value, float):
        return value * draw(st.floats(0.5, 1.5))
    return [_nudged(draw, v) for v in value] if isinstance(value, list) else value


@st.composite
def mutated(draw, cases, values=VALUES, nudge=False):
    """An example document with one to two keys of one of its tables (``cases``: a (file,
    table path), or a list to draw from) set to ``values`` (an existing key or, one time in
    four, a new one); with ``nudge``, an existing key's value is as often changed a little
    (so that a good share of the documents stay valid)."""
    f, path = cases if isinstance(cases, tuple) else draw(st.sampled_from(cases))
    doc = tomllib.loads(f.read_text())
    table = _at(doc, path)
    for _ in range(draw(st.integers(1, 2))):
        new = not table or draw(st.integers(0, 3)) == 0
        key = draw(st.text(max_size=8)) if new else draw(st.sampled_from(sorted(table)))
        table[key] = _nudged(draw, table[key]) if nudge and not new and draw(st.booleans()) else draw(values)
    return f, path, doc


def _dump(doc, where: Path) -> bool:
    try:
        where.write_text(tomli_w.dumps(doc), encoding="utf-8")
    except (TypeError, ValueError):           # a value TOML cannot hold (tomli-w refuses it)
        event("not TOML")
        return False
    return True


def _one_line(exc: ConfigError) -> None:
    line = f"trajtrack: error: {exc}"
    assert "\n" not in line and "\x00" not in line and len(line) <= MOST_LINE, line[:600]
    assert exc.field, line


def _short_run(doc):
    """The document with the steps of a valid run capped (a mutation's own value kept where
    it is not a valid step count)."""
    doc = copy.deepcopy(doc)
    steps = doc.get("steps", 240)
    if isinstance(steps, int) and not isinstance(steps, bool) and RUN_STEPS < steps <= MAX_STEPS:
        doc["steps"] = RUN_STEPS
    return doc


def _mutated_file(tmp_path_factory, data, case, prepare=lambda doc: doc) -> Path | None:
    """A mutated document of ``case`` (``prepare``-d) written to a file; None where TOML
    cannot hold it."""
    _, _, doc = data.draw(mutated(case))
    f = tmp_path_factory.mktemp("doc") / "m.toml"
    return f if _dump(prepare(doc), f) else None


def _case_id(case: object) -> str | None:
    """A test id: the example file's stem and the table's path in it."""
    return f"{case[0].stem}:{'.'.join(map(str, case[1]))}" if isinstance(case, tuple) else None


LOAD = settings(max_examples=6, deadline=None, suppress_health_check=list(HealthCheck))


@pytest.mark.parametrize("case", _every_table("scenarios"), ids=_case_id)
@LOAD
@given(data=st.data())
def test_every_scenario_table_loads_or_names_the_field(tmp_path_factory, case, data):
    f = _mutated_file(tmp_path_factory, data, case, _short_run)
    if f is None:
        return
    try:
        scenario, options = load_config(f)
    except ConfigError as exc:
        _one_line(exc)
    else:
        assert isinstance(scenario, Scenario) and isinstance(options, dict)


@pytest.mark.parametrize("case", _every_table("sweeps"), ids=_case_id)
@LOAD
@given(data=st.data())
def test_every_sweep_table_loads_or_names_the_field(tmp_path_factory, case, data):
    f = _mutated_file(tmp_path_factory, data, case)
    if f is None:
        return
    try:
        scenario, variants, extra = load_sweep(f)
    except ConfigError as exc:
        _one_line(exc)
    else:
        assert isinstance(scenario, Scenario) and variants and all(isinstance(v, Variant) for v in variants)
        assert len({v.name for v in variants}) == len(variants) and set(extra) <= {"seeds", "description"}


@pytest.mark.parametrize("case", _every_table("grids"), ids=_case_id)
@settings(max_examples=30, deadline=None, suppress_health_check=list(HealthCheck))
@given(data=st.data())
def test_every_grid_table_loads_or_names_the_field(tmp_path_factory, case, data):
    f = _mutated_file(tmp_path_factory, data, case)
    if f is None:
        return
    try:
        grid = resolve_grid(f)
    except ConfigError as exc:
        _one_line(exc)
        assert exc.field == "grid"
    else:
        assert isinstance(grid, Grid)


def _cli(capsys, argv, out: Path | None):
    """main(argv): exit 0, or exit 2 with one short line on stderr, nothing on stdout and no ``out``."""
    rc = main(argv)
    event(f"exit {rc}")
    captured = capsys.readouterr()
    err = captured.err.splitlines()
    assert rc in (0, 2), captured.err[-2000:]
    assert "Traceback" not in captured.err
    if rc == 2:
        assert len(err) == 1 and err[0].startswith("trajtrack: error: ") and len(err[0]) <= MOST_LINE, err[:3]
        assert captured.out == "" and (out is None or not out.exists())
    return rc


@settings(max_examples=40, deadline=None, suppress_health_check=list(HealthCheck))
@given(case=mutated(_every_table("scenarios"), VALUES | PLAUSIBLE, nudge=True))
def test_mutated_scenarios_run_or_exit_2_with_one_line(tmp_path_factory, capsys, case):
    _, _, doc = case
    tmp = tmp_path_factory.mktemp("run")
    f, out = tmp / "m.toml", tmp / "out"
    if not _dump(_short_run(doc), f):
        return
    if _cli(capsys, ["run", "--controller", "simple", "--no-noise", "--config", str(f), "--out", str(out)], out) == 0:
        metrics = json.loads((out / "metrics.json").read_text())
        assert METRIC_KEYS <= set(metrics) and metrics["controller"] == "simple"
        assert {"metrics.json", "trajectory.png", "errors.png"} <= {p.name for p in out.iterdir()}


TINY_GRID = {"grid": {"nx": 5, "ny": 5, "ntheta": 4, "nv": 2, "nomega": 3, "extent": 2.0,
                      "lookahead_nv": 2, "lookahead_nomega": 3}}


@settings(max_examples=4, deadline=None, suppress_health_check=list(HealthCheck))
@given(key=st.sampled_from(sorted(TINY_GRID["grid"]) + ["spacing", "extra"]),
       value=VALUES | st.integers(1, SOLVE_NODES) | st.floats(0.5, 3.0) | st.sampled_from(["uniform", "quadratic"]))
@example(key="nx", value=3)
def test_a_tiny_grid_solves_or_exits_2_with_one_line(tmp_path_factory, capsys, key, value):
    doc = copy.deepcopy(TINY_GRID)
    if key in COUNTS and isinstance(value, int) and not isinstance(value, bool) and value > SOLVE_NODES:
        value = SOLVE_NODES
    doc["grid"][key] = value
    tmp = tmp_path_factory.mktemp("solve")
    g, cfg = tmp / "g.toml", tmp / "c.toml"
    cfg.write_text("[reference]\nperiod = 2.0\n")
    if not _dump(doc, g):
        return
    _cli(capsys, ["gpi", "solve", "--grid", str(g), "--config", str(cfg), "--no-cache"], None)
