"""Options described: one docstring per settings field, ``trajtrack options NAME`` with
defaults and the values "auto" resolves to, the resolved design in metrics.json, and
controllers that declare what tuning searches."""

import dataclasses
import json
import re
from pathlib import Path

import numpy as np
import pytest

from trajtrack import Scenario, simulate
from trajtrack.cli import main
from trajtrack.controllers import CEC, REGISTRY, Controller, SimpleController, register, settings_of
from trajtrack.controllers.cec_design import resolve
from trajtrack.controllers.cec_settings import CAP_STEPS, CECSettings, default_weights
from trajtrack.controllers.options import describe
from trajtrack.controllers.risk import reaction_steps
from trajtrack.controllers.settings import Settings, field_docs
from trajtrack.errors import ConfigError
from trajtrack.tuning import WEIGHT_SPACE, tuning_space

EXAMPLES = Path(__file__).resolve().parents[1] / "examples" / "scenarios"
COURSE = Scenario.from_toml(EXAMPLES / "course2026.toml")
BUILT_IN = ("simple", "cec", "gpi", "hybrid")


@pytest.mark.parametrize("name", BUILT_IN)
def test_every_option_of_every_controller_has_its_own_docstring_without_history(name):
    settings_type = settings_of(name)
    docs = settings_type.option_docs()
    assert set(settings_type.option_names()) <= set(docs), name
    for option, doc in docs.items():
        assert doc.strip(), option
        assert not re.search(r"issue|#\d|benchmarks/|seeds? \d", doc), (option, doc)   # no history in docs


def test_field_docs_reads_the_string_under_each_field_and_a_subclass_overrides():
    @dataclasses.dataclass(frozen=True)
    class Base(Settings):
        gain: float = 1.0
        """Gain   (1/s),
        over two lines."""
        undocumented: int = 0
        depth: int = 2
        """Depth."""

    @dataclasses.dataclass(frozen=True)
    class Child(Base):
        depth: int = 3
        """A deeper depth."""

    assert field_docs(Base) == {"gain": "Gain (1/s), over two lines.", "depth": "Depth."}
    assert field_docs(Child) == {"gain": "Gain (1/s), over two lines.", "depth": "A deeper depth."}


def test_cec_design_resolves_the_autos_from_the_scenario():
    plain, course = resolve(Scenario.default(), CECSettings()), resolve(COURSE, CECSettings())
    assert not plain.routed and plain.cap_steps == CAP_STEPS
    assert course.routed and course.cap_steps == reaction_steps(COURSE)          # the route's longer tube
    assert course.route_speed == pytest.approx(COURSE.v_max - course.z * course.spreads[0] / COURSE.dt)
    fixed = resolve(Scenario.default(), CECSettings(risk=None, nose=0.05, route_speed=0.5, cap_steps=3))
    assert fixed.risk is None and fixed.nose_length == 0.05 and fixed.nose_speed == 0.0
    assert fixed.route_speed == 0.5 and fixed.cap_steps == 3
    assert np.all(fixed.margins == 0.12)


def test_a_built_cec_holds_the_design_its_settings_resolve_to():
    ctrl = CEC(COURSE, horizon=2)
    again = resolve(COURSE, ctrl.settings)
    assert ctrl.design.to_dict() == again.to_dict()
    np.testing.assert_array_equal(ctrl.design.margins, again.margins)
    run = simulate(COURSE.replace(steps=3), ctrl, seed=0)
    assert run.metrics["design"] == again.to_dict() and run.metrics["design"]["routed"] is True
    assert simulate(Scenario.default().replace(steps=3), SimpleController(Scenario.default())).metrics["design"] is None


def test_describe_gives_default_value_and_resolved_value():
    rows = {r.name: r for r in describe("cec", COURSE, {"horizon": 4})}
    assert list(rows) == CECSettings.option_names()
    assert rows["horizon"].default == 10 and rows["horizon"].value == 4 and rows["horizon"].resolved == 4
    assert rows["route"].value == "auto" and rows["route"].resolved is True
    assert rows["cap_steps"].resolved == reaction_steps(COURSE)
    assert rows["weights"].value is None and rows["weights"].resolved == default_weights(COURSE.weights)
    assert rows["risk"].resolved == pytest.approx(1 / (1000 * COURSE.steps))
    gpi = {r.name: r for r in describe("gpi", Scenario.default())}
    assert gpi["grid"].default.nx == 21 and isinstance(gpi["margin"].resolved, float) and gpi["margin"].resolved > 0
    hybrid = {r.name: r for r in describe("hybrid", Scenario.default(), {"grid": "fine"})}
    assert hybrid["grid"].value.nx > hybrid["grid"].default.nx and hybrid["horizon"].default == 5
    assert hybrid["weights"].resolved == Scenario.default().weights      # the hybrid's None: the scenario's


def test_describe_lists_a_users_constructor_keywords():
    class Plain(Controller):
        def __init__(self, scenario, gain=0.5, depth=2):
            super().__init__(scenario)

        def __call__(self, t, state):
            return np.zeros(2)

    register("plain_described", Plain)
    try:
        rows = describe("plain_described", Scenario.default(), {"gain": 2.0})
        assert [(r.name, r.default, r.value, r.doc) for r in rows] == [("gain", 0.5, 2.0, ""), ("depth", 2, 2, "")]
        with pytest.raises(ConfigError, match="option gian"):
            describe("plain_described", Scenario.default(), {"gian": 2.0})
    finally:
        dict.pop(REGISTRY, "plain_described")


def test_the_options_command_prints_values_resolutions_and_docs(capsys):
    assert main(["options", "cec", "--config", str(EXAMPLES / "course2026.toml"), "--opt", "horizon=4"]) == 0
    out = capsys.readouterr().out
    assert "  horizon = 4   (default 10)\n" in out
    assert '  route = "auto" → true\n' in out
    assert "T, the stages of the receding-horizon NLP." in out and ":func:" not in out and "``" not in out
    assert main(["options", "gpi", "--json"]) == 0
    rows = {r["name"]: r for r in json.loads(capsys.readouterr().out)}
    assert rows["lookup"]["value"] == "lookahead" and rows["grid"]["value"]["nx"] == 21
    assert rows["risk"]["resolved"] == pytest.approx(1 / (1000 * Scenario.default().steps))


@pytest.mark.parametrize("argv, field", [
    (["options", "cec", "--opt", "horizon=0"], "horizon"),
    (["options", "cec", "--opt", "nosee=1"], "option nosee"),
    (["options", "nosuch"], "--controller"),
])
def test_the_options_command_refuses_bad_input_in_one_line(argv, field, capsys):
    assert main(argv) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and field in err


def test_tuning_searches_what_a_users_controller_declares():
    class Tunable(Controller):
        tuning_space = {"gain": ("uniform", 0.1, 2.0)}

        def __init__(self, scenario, weights=None, gain=1.0):
            super().__init__(scenario, weights)

        def __call__(self, t, state):
            return np.zeros(2)

    class NoWeights(Tunable):
        def __init__(self, scenario, gain=1.0):
            super().__init__(scenario)

    register("tunable_user", Tunable)
    register("tunable_noweights", NoWeights)
    try:
        assert tuning_space("tunable_user") == {**WEIGHT_SPACE, "gain": ("uniform", 0.1, 2.0)}
        with pytest.raises(ConfigError, match="takes no weights option"):
            tuning_space("tunable_noweights")
    finally:
        dict.pop(REGISTRY, "tunable_user")
        dict.pop(REGISTRY, "tunable_noweights")


def test_the_report_says_each_variants_resolved_design(tmp_path):
    from trajtrack.experiments import compare
    from trajtrack.report import write_study

    study = compare(COURSE.replace(steps=3), ["simple", "cec"], seeds=1, progress=False,
                    options={"cec": {"horizon": 2}})
    write_study(study, tmp_path / "cmp")
    text = (tmp_path / "cmp" / "report.md").read_text()
    line = next(x for x in text.splitlines() if x.startswith("- cec: "))
    assert "'routed': True" in line and "'cap_steps': 5" in line
    assert not any(x.startswith("- simple: ") for x in text.splitlines())      # no design, no line


@pytest.mark.parametrize("options, idle", [
    ({"margin": 0.3}, "margin"),                                   # the default risk sets the margins
    ({"risk": None, "margin_base": 0.1}, "margin_base"),           # no risk tube: its base does nothing
    ({"retry": False, "retry_max_iter": 80}, "retry_max_iter"),
    ({"soft": False, "slack_weight": 1e3}, "slack_weight"),
    ({"nose": 0.0, "nose_speed": 0.5}, "nose_speed"),
    ({"route": False, "route_speed": 0.5}, "route_speed"),
])
def test_an_option_the_others_switch_off_is_warned_of(options, idle):
    with pytest.warns(UserWarning, match=f"cec option {idle} has no effect"):
        settings = CECSettings.make(**options)
    assert idle in settings.idle()


def test_options_that_take_effect_are_not_warned_of(recwarn):
    CECSettings.make(risk=None, margin=0.3, horizon=8, nose=0.1, nose_speed=0.5)
    assert not [w for w in recwarn if issubclass(w.category, UserWarning)]
    assert CECSettings().idle() == {"margin": CECSettings().idle()["margin"]}   # only margin under the default risk


def test_opt_takes_tables_and_dotted_keys_over_the_files_table(tmp_path, capsys):
    """``--opt weights.Q=[16,16]`` sets one key of the weights table, over the scenario file's
    [controller.cec] table; ``--opt 'weights={...}'`` a whole table."""
    cfg = tmp_path / "c.toml"
    cfg.write_text("[controller.cec]\nhorizon = 8\nweights = { q = 0.5 }\n")
    assert main(["options", "cec", "--config", str(cfg), "--opt", "weights.Q=[16, 16]", "--json"]) == 0
    rows = {r["name"]: r for r in json.loads(capsys.readouterr().out)}
    assert rows["weights"]["value"]["Q"] == [16.0, 16.0] and rows["weights"]["value"]["q"] == 0.5
    assert rows["horizon"]["value"] == 8
    assert main(["options", "cec", "--opt", "weights={Q=[2.0, 3.0], R=[0.01, 0.01]}", "--json"]) == 0
    rows = {r["name"]: r for r in json.loads(capsys.readouterr().out)}
    assert rows["weights"]["value"]["Q"] == [2.0, 3.0] and rows["weights"]["value"]["R"] == [0.01, 0.01]
    assert main(["options", "cec", "--opt", "weights.Q=[1, 2, 3]"]) == 2
    assert "weights.Q" in capsys.readouterr().err
    assert main(["options", "cec", "--opt", "horizon=8", "--opt", "horizon.x=1"]) == 2
    assert "--opt: horizon is given a value and keys" in capsys.readouterr().err


def test_none_is_spelt_none_in_toml_and_opt(tmp_path, capsys):
    """An option that takes None (CEC's risk: the fixed margin) takes "none" from a file or --opt."""
    assert CECSettings.make(risk="none").risk is None and CECSettings.make(cap_steps="none").cap_steps is None
    assert main(["options", "cec", "--opt", "risk=none", "--opt", "margin=0.2", "--json"]) == 0
    out = capsys.readouterr()
    rows = {r["name"]: r for r in json.loads(out.out)}
    assert rows["risk"]["value"] is None and rows["margin"]["value"] == 0.2 and "no effect" not in out.err
    with pytest.raises(ConfigError, match='must be "auto", none or'):
        CECSettings.make(risk="nothing")
