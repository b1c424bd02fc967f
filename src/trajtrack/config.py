"""Reading configuration files: a scenario with its ``[controller.NAME]`` option tables,
and sweep files of named variants. Every table is checked against the dataclass it
becomes (Scenario, Weights, a controller's settings) and the scenario it runs on, so an
error names the field with its full table path (e.g. ``controller.cec.weights.Q``)."""

from __future__ import annotations

import re
from pathlib import Path
from typing import Any, Sequence

from . import validation as check
from .controllers import check_name, check_options, settings_of
from .controllers.settings import read_weights
from .errors import ConfigError
from .fileio import read_toml
from .scenario import Scenario
from .study import Variant, check_seeds

SWEEP_KEYS = ("controller", "options", "scenario", "seeds", "description", "variant")
VARIANT_KEYS = ("name", "controller", "options", "weights")
MAX_VARIANTS = 100   # variants of one sweep (each is built, run on every seed and drawn)


def controller_options(name: str, layers: Sequence[tuple[str, Any]], scenario: Scenario,
                       name_field: str) -> dict[str, Any]:
    """Keyword options for controller ``name`` (checked, naming ``name_field``) from TOML
    tables ``layers``, pairs (table path, table), each over the ones before it. A
    ``weights`` table becomes Weights over the scenario's; the options are checked against
    the controller's settings and ``scenario``, and an error names its field inside the
    table that set it (the last layer for a cross-field check)."""
    check_name(name, name_field)
    options: dict[str, Any] = {}
    for path, table in layers:
        options.update(check.table(path, table))
    try:
        if isinstance(options.get("weights"), dict):
            options["weights"] = read_weights(options["weights"], scenario.weights)
        settings_type = settings_of(name)
        if settings_type is not None:
            settings_type.make(None, scenario, **options).fits(scenario)
        else:
            check_options(name, options)
    except ConfigError as exc:
        key = re.split(r"[.\[]", exc.field.removeprefix(check.OPTION), maxsplit=1)[0]
        path = next((p for p, table in reversed(layers) if key in table), layers[-1][0])
        raise check.under(path, exc) from None
    return options


def load_config(path: str | Path | None) -> tuple[Scenario, dict[str, dict[str, Any]]]:
    """A scenario file and its optional ``[controller.NAME]`` tables of controller options
    (what ``trajtrack tune`` writes); every table is checked, not only the controller's
    that runs. No path: the default scenario, no options."""
    if path is None:
        return Scenario.default(), {}
    data = read_toml(path)
    tables = check.table("controller", data.pop("controller", {}))
    scenario = Scenario.from_dict(data)
    paths = {name: f"controller.{check.key_name(name)}" for name in tables}
    return scenario, {name: controller_options(name, [(paths[name], raw)], scenario, paths[name])
                      for name, raw in tables.items()}


def load_sweep(path: str | Path, scenario: Scenario | None = None,
               defaults: dict[str, dict[str, Any]] | None = None) -> tuple[Scenario, list[Variant], dict[str, Any]]:
    """Read a sweep file: top-level ``controller`` and ``options`` for all variants, an
    optional ``[scenario]`` table over ``scenario`` (default: the default scenario), ``seeds``
    (see :func:`~trajtrack.study.check_seeds`), a ``description`` and 1 to MAX_VARIANTS
    ``[[variant]]`` tables with a unique ``name`` and optional ``controller``, ``options``
    and ``weights`` (the controller's cost weights, over the scenario's).

    ``defaults[controller]`` (e.g. from :func:`load_config`) go under each variant's options.
    Returns the scenario, the variants and the file's other settings (``seeds``, ``description``).
    """
    data = read_toml(path)
    check.known_keys("", data, SWEEP_KEYS)
    if "seeds" in data:
        check_seeds(data["seeds"], "seeds")
    if "description" in data:
        check.text("description", data["description"])
    if "controller" in data:
        check_name(data["controller"], "controller")
    base = scenario or Scenario.default()
    if "scenario" in data:
        table = check.table("scenario", data["scenario"])
        with check.within("scenario"):
            base = Scenario.from_dict(table, base)
    common = check.table("options", data.get("options", {}))
    raw = check.sequence("variant", data.get("variant"), 1, MAX_VARIANTS, "[[variant]] tables")
    variants = [_variant(i, item, data.get("controller"), common, base, defaults or {}) for i, item in enumerate(raw)]
    first: dict[str, int] = {}
    for i, v in enumerate(variants):
        if first.setdefault(v.name, i) != i:
            raise ConfigError(f"variant[{i}].name", f"{check.shown(v.name)} is also the name of "
                                                    f"variant[{first[v.name]}]: names must be unique")
    return base, variants, {k: data[k] for k in ("seeds", "description") if k in data}


def _variant(i: int, item: Any, controller: str | None, common: dict[str, Any], scenario: Scenario,
             defaults: dict[str, dict[str, Any]]) -> Variant:
    where = f"variant[{i}]"
    item = check.table(where, item)
    check.known_keys(where, item, VARIANT_KEYS)
    if "name" not in item:
        raise ConfigError(f"{where}.name", "each variant needs a name")
    name = check.name(f"{where}.name", item["name"])
    ctrl = item.get("controller", controller)
    if ctrl is None:
        raise ConfigError(f"{where}.controller", "no controller given (set controller at the top or per variant)")
    check_name(ctrl, f"{where}.controller")
    own = check.table(f"{where}.options", item.get("options", {}))
    if "weights" in item and "weights" in own:
        raise ConfigError(f"{where}.weights", f"also given as {where}.options.weights: give it once")
    layers = [(f"controller.{ctrl}", defaults.get(ctrl, {})), ("options", common),
              (f"{where}.options", own), (where, {k: item[k] for k in ("weights",) if k in item})]
    return Variant(name, ctrl, controller_options(ctrl, layers, scenario, f"{where}.controller"))
