"""Controller settings as values: each controller's options are one frozen dataclass that
validates itself (through :mod:`trajtrack.validation`) and is the one source of truth for
Python keyword options, ``--opt KEY=VALUE`` and ``[controller.NAME]`` TOML tables.
"""

from __future__ import annotations

import ast
import dataclasses
import functools
import inspect
import textwrap
import warnings
from typing import Any, ClassVar, TypeVar

from .. import validation as check
from ..errors import ConfigError
from ..scenario import Scenario, Weights

S = TypeVar("S", bound="Settings")


@dataclasses.dataclass(frozen=True)
class Settings:
    """Base of the settings dataclasses; ``controller`` names the controller in messages."""

    controller: ClassVar[str] = ""

    @classmethod
    def option_names(cls) -> list[str]:
        """The keyword options these settings accept."""
        return check.field_names(cls)

    @classmethod
    def option_docs(cls) -> dict[str, str]:
        """Each option's one docstring (see :func:`field_docs`)."""
        return field_docs(cls)

    def option(self, name: str) -> Any:
        """The value of option ``name`` (one of :meth:`option_names`)."""
        return getattr(self, name)

    def _unknown(self, key: str) -> ConfigError:
        return ConfigError(f"{check.OPTION}{check.key_name(key)}",
                           f"unknown option for controller {check.shown(self.controller)} "
                           f"(allowed: {', '.join(self.option_names()) or 'none'})")

    def with_options(self: S, **options: Any) -> S:
        """A copy with keyword ``options`` changed (validated again); an unknown one raises
        ConfigError naming it, and one that has no effect under the others (:meth:`idle`)
        is warned of (UserWarning)."""
        names = self.option_names()
        for key in options:
            if key not in names:
                raise self._unknown(key)
        new = dataclasses.replace(self, **options)
        for key, why in new.idle().items():
            if key in options:
                warnings.warn(f"{self.controller} option {key} has no effect: {why}", UserWarning, stacklevel=3)
        return new

    def idle(self) -> dict[str, str]:
        """The options that have no effect under the others' values: name -> why (here none)."""
        return {}

    @classmethod
    def make(cls: type[S], settings: S | None = None, scenario: Scenario | None = None, **options: Any) -> S:
        """``settings`` (default: the defaults) with keyword ``options`` on top; a ``weights``
        table is read over ``scenario``'s weights (see :func:`read_weights`)."""
        base = cls() if settings is None else check.instance("settings", settings, cls)
        if scenario is not None:
            weights = check.instance("scenario", scenario, Scenario).weights
            if isinstance(options.get("weights"), dict):
                options["weights"] = read_weights(options["weights"], weights)
        return base.with_options(**options) if options else base

    def fits(self, scenario: Scenario) -> None:
        """ConfigError naming the option where these settings do not fit ``scenario`` (here:
        none; a controller whose options depend on the scenario checks them)."""

    def to_dict(self) -> dict[str, Any]:
        """The settings as plain data (for reports, TOML and cache keys)."""
        return {f.name: _plain(getattr(self, f.name)) for f in dataclasses.fields(self)}


@functools.cache
def field_docs(cls: type) -> dict[str, str]:
    """The docstring written under each field of ``cls`` and its bases (the string literal
    after the field, as Sphinx and mkdocstrings read it), a subclass's over its base's;
    whitespace collapsed. Classes whose source cannot be read give none."""
    docs: dict[str, str] = {}
    for klass in reversed(cls.__mro__):
        try:
            tree = ast.parse(textwrap.dedent(inspect.getsource(klass)))
        except (OSError, TypeError, SyntaxError):
            continue
        body = tree.body[0].body if tree.body and isinstance(tree.body[0], ast.ClassDef) else []
        for node, after in zip(body, body[1:]):
            if (isinstance(node, ast.AnnAssign) and isinstance(node.target, ast.Name)
                    and isinstance(after, ast.Expr) and isinstance(after.value, ast.Constant)
                    and isinstance(after.value.value, str)):
                docs[node.target.id] = " ".join(after.value.value.split())
    return docs


def _plain(value: Any) -> Any:
    if hasattr(value, "to_dict"):
        return value.to_dict()
    if isinstance(value, tuple):
        return [_plain(v) for v in value]
    return value


def read_weights(value: Any, base: Weights) -> Weights | None:
    """None (the controller's default weights), a Weights, or a table (dict) of Weights
    fields over ``base``, each key checked (errors name ``weights.KEY``)."""
    if isinstance(value, dict):
        return Weights.from_dict(value, base)
    return None if value is None else check.instance("weights", value, Weights,
                                                     "a trajtrack.Weights or a table of its fields")


def check_weights(value: Any) -> Weights | None:
    """:func:`read_weights` over the default weights: where settings are made with no
    scenario, a table of weights changes the defaults."""
    return read_weights(value, Weights())


ACCEPTANCE_RUNS = 1000


def default_risk(scenario: Scenario) -> float:
    """The default per-step risk ε of the noise-aware controllers (CEC's tube, GPI's
    lookahead), 1 / (1000 · N), N = scenario.steps: a run whose every step sat on the
    chance constraint would expect one sample collision in 1,000 runs (the acceptance
    benchmark's count). 240 steps: ε ≈ 4.2e-6, z ≈ 4.46, a 0.18 m first margin at
    σ = 0.04 m."""
    return 1.0 / (ACCEPTANCE_RUNS * scenario.steps)


def risk_level(scenario: Scenario, risk: float | str | None) -> float | None:
    """The per-step risk ε a ``risk`` option means: :func:`default_risk` for "auto", else
    the value (None: off)."""
    return default_risk(scenario) if risk == "auto" else risk


def check_risk(field: str, value: Any) -> float:
    """A per-step risk: a probability in (0, 0.5)."""
    return check.number(field, value, 0.0, 0.5, low_open=True, high_open=True, what="a probability in (0, 0.5)")


def auto_or(value: Any, field: str, rule, none: bool = False) -> Any:
    """"auto", (with ``none``) None — or "none", its spelling in TOML and ``--opt`` — or a
    value checked by ``rule(field, value)``; its ConfigError names "auto" (and none) among
    what the field takes."""
    if (isinstance(value, str) and value == "auto") or (none and value is None):
        return value
    if none and isinstance(value, str) and value == "none":
        return None
    try:
        return rule(field, value)
    except ConfigError as e:
        if not e.problem.startswith("must be "):
            raise
        also = '"auto", none' if none else '"auto"'
        raise ConfigError(field, f"must be {also} or {e.problem[len('must be '):]}") from None
