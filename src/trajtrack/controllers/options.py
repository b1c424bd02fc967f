"""A controller's options described: each option's default, the value given, what it
resolves to for a scenario (the "auto" values) and its docstring, for ``trajtrack options
NAME`` and for the documentation."""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

from ..scenario import Scenario
from .registry import check_name, check_options, constructor_options, controller_class, settings_of


@dataclass(frozen=True)
class Option:
    """One option of a controller: ``default``, ``value`` (given, else the default),
    ``resolved`` (what ``value`` means on the scenario described) and ``doc``."""

    name: str
    default: Any
    value: Any
    resolved: Any
    doc: str


def describe(name: str, scenario: Scenario, options: dict[str, Any] | None = None,
             field: str = "controller") -> list[Option]:
    """The options of controller ``name`` with keyword ``options`` given, on ``scenario``:
    from its settings class (values resolved by the class's ``resolved_options``), else
    from its constructor's keywords (no docs, nothing resolved). Options are checked first
    (ConfigError naming a bad one)."""
    options = dict(options or {})
    name = check_name(name, field)
    check_options(name, options, field)
    cls, settings_type = controller_class(name), settings_of(name)
    if settings_type is None:
        params, _ = constructor_options(name)
        return [Option(p.name, p.default, options.get(p.name, p.default), options.get(p.name, p.default), "")
                for p in params if p.default is not p.empty]
    defaults, given = settings_type(), settings_type.make(scenario=scenario, **options)
    resolved, docs = cls.resolved_options(scenario, given), settings_type.option_docs()
    return [Option(key, defaults.option(key), given.option(key), resolved.get(key, given.option(key)),
                   docs.get(key, "")) for key in settings_type.option_names()]
