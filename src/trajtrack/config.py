"""Reading configuration files: a scenario with its ``[controller.NAME]`` option tables,
and sweep files of named variants. Every table is checked against the dataclass it
becomes (Scenario, Weights, a controller's settings), so errors name the field."""

from __future__ import annotations

from pathlib import Path
from typing import Any

from . import validation as check
from .controllers import check_name, check_options
from .controllers.settings import Settings
from .errors import ConfigError
from .fileio import read_toml
from .scenario import Scenario
from .study import Variant

SWEEP_KEYS = ("controller", "options", "scenario", "seeds", "description", "variant")
VARIANT_KEYS = ("name", "controller", "options", "weights")


def controller_options(name: str, raw: Any, scenario: Scenario, where: str, name_field: str) -> dict[str, Any]:
    """Keyword options for controller ``name`` (checked, naming ``name_field``) from the
    TOML table ``where``; a ``weights`` table becomes Weights over the scenario's."""
    check_name(name, name_field)
    return Settings.options_from_table(raw, scenario, where)


def load_config(path: str | Path | None) -> tuple[Scenario, dict[str, dict[str, Any]]]:
    """A scenario file and its optional ``[controller.NAME]`` tables of controller options
    (what ``trajtrack tune`` writes). No path: the default scenario, no options."""
    if path is None:
        return Scenario.default(), {}
    data = read_toml(path)
    tables = check.table("controller", data.pop("controller", {}))
    scenario = Scenario.from_dict(data)
    options = {name: controller_options(name, raw, scenario, f"controller.{name}", f"controller.{name}")
               for name, raw in tables.items()}
    for name, opts in options.items():
        try:
            check_options(name, opts)           # every table, not only the controller to run
        except ConfigError as exc:              # named as written: controller.NAME.KEY
            raise ConfigError(f"controller.{name}.{exc.field.removeprefix('option ')}", exc.problem) from None
    return scenario, options


def load_sweep(path: str | Path, scenario: Scenario | None = None,
               defaults: dict[str, dict[str, Any]] | None = None) -> tuple[Scenario, list[Variant], dict[str, Any]]:
    """Read a sweep file: top-level ``controller`` and ``options`` for all variants, an
    optional ``[scenario]`` table over ``scenario`` (default: the default scenario), and
    ``[[variant]]`` tables with ``name`` and optional ``controller``, ``options`` and
    ``weights`` (the controller's cost weights, over the scenario's).

    ``defaults[controller]`` (e.g. from :func:`load_config`) go under each variant's options.
    Returns the scenario, the variants and the file's other settings (``seeds``, ``description``).
    """
    data = read_toml(path)
    check.known_keys("", data, SWEEP_KEYS)
    base = scenario or Scenario.default()
    if "scenario" in data:
        base = Scenario.from_dict(check.table("scenario", data["scenario"]), base)
    common = check.table("options", data.get("options", {}))
    raw = data.get("variant")
    if not isinstance(raw, list) or not raw:
        raise ConfigError("variant", "a sweep needs at least one [[variant]] table")
    variants = [_variant(i, item, data.get("controller"), common, base, defaults or {}) for i, item in enumerate(raw)]
    names = [v.name for v in variants]
    if len(set(names)) != len(names):
        raise ConfigError("variant.name", "variant names must be unique")
    return base, variants, {k: data[k] for k in ("seeds", "description") if k in data}


def _variant(i: int, item: Any, controller: str | None, common: dict[str, Any], scenario: Scenario,
             defaults: dict[str, dict[str, Any]]) -> Variant:
    where = f"variant[{i}]"
    item = check.table(where, item)
    check.known_keys(where, item, VARIANT_KEYS)
    name = item.get("name")
    if not isinstance(name, str) or not name:
        raise ConfigError(f"{where}.name", "each variant needs a name")
    ctrl = item.get("controller", controller)
    if ctrl is None:
        raise ConfigError(f"{where}.controller", "no controller given (set controller at the top or per variant)")
    options = {**common, **check.table(f"{where}.options", item.get("options", {}))}
    if "weights" in item:
        options["weights"] = item["weights"]
    options = controller_options(ctrl, options, scenario, where, f"{where}.controller")
    options = {**defaults.get(ctrl, {}), **options}       # ctrl is a registered name by now
    return Variant(name, ctrl, options)
