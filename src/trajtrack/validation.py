"""Field checks for everything read from Python, TOML or the command line.

Each check takes the field's name (as a user would write it, e.g. ``controls.v_max``)
and the value, and returns the value in its canonical type or raises
``ConfigError(field, problem)``. Scenario, Weights, Obstacle, the references, the GPI
grid and every controller's settings validate through these, so a message reads the same
wherever the field comes from.
"""

from __future__ import annotations

import dataclasses
import math
import os
import reprlib
from typing import Any, Iterable, Sequence, TypeVar

import numpy as np

from .errors import ConfigError

T = TypeVar("T")

MOST_SEED = 2**63 - 1      # the largest noise seed (or first seed) accepted
MOST_RUNS = 100_000        # seeds of one study, trials of one search
MOST_NAME = 200            # characters of a name (a variant's, a controller's)

_SHORT = reprlib.Repr()
_SHORT.maxlevel, _SHORT.maxstring, _SHORT.maxlong, _SHORT.maxother = 3, 60, 40, 60


def shown(value: Any) -> str:
    """``value`` as a message shows it: its repr, shortened (long lists, strings and
    integers elided), cheap however large the value."""
    if isinstance(value, np.ndarray) and value.size > 6:
        return f"array of shape {value.shape}"
    try:
        return _SHORT.repr(value)
    except ValueError:  # an integer past Python's digit limit for str()
        return f"an integer of {value.bit_length()} bits" if isinstance(value, int) else type(value).__name__


def _is_number(value: Any) -> bool:
    return not isinstance(value, bool) and isinstance(value, (int, float, np.integer, np.floating))


def finite(field: str, value: Any) -> float:
    """A finite real number (not a bool); an integer too large for a float is refused."""
    try:
        ok = _is_number(value) and math.isfinite(float(value))
    except OverflowError:
        ok = False
    if not ok:
        raise ConfigError(field, f"must be a finite number, got {shown(value)}")
    return float(value)


def number(field: str, value: Any, low: float | None = None, high: float | None = None,
           low_open: bool = False, high_open: bool = False, what: str = "") -> float:
    """A finite number in [low, high] (an end excluded where ``*_open``); ``what`` names the
    range in the message, e.g. "positive" or "non-negative"."""
    x = finite(field, value)
    below = low is not None and (x <= low if low_open else x < low)
    above = high is not None and (x >= high if high_open else x > high)
    if below or above:
        if not what:
            lo = "" if low is None else f"{'(' if low_open else '['}{low}"
            hi = "" if high is None else f"{high}{')' if high_open else ']'}"
            what = f"in {lo or '(-inf'}, {hi or 'inf)'}"
        raise ConfigError(field, f"must be {what}, got {shown(value)}")
    return x


def positive(field: str, value: Any) -> float:
    """A finite number > 0."""
    return number(field, value, low=0.0, low_open=True, what="a positive finite number")


def non_negative(field: str, value: Any) -> float:
    """A finite number >= 0."""
    return number(field, value, low=0.0, what="a non-negative finite number")


def integer(field: str, value: Any, least: int = 1, most: int | None = None) -> int:
    """An integer in [``least``, ``most``] (not a bool, not a float)."""
    if (isinstance(value, bool) or not isinstance(value, (int, np.integer)) or value < least
            or (most is not None and value > most)):
        what = "a positive integer" if least == 1 else f"an integer >= {least}"
        if most is not None:
            what = f"an integer from {least} to {most:,}"
        raise ConfigError(field, f"must be {what}, got {shown(value)}")
    return int(value)


def name(field: str, value: Any, most: int = MOST_NAME) -> str:
    """A non-empty string of at most ``most`` printable characters (no newline, no NUL)."""
    if not isinstance(value, str) or not value or len(value) > most or not value.isprintable():
        raise ConfigError(field, f"must be a non-empty string of at most {most} printable characters, "
                                 f"got {shown(value)}")
    return value


def boolean(field: str, value: Any) -> bool:
    """true or false (not 0/1)."""
    if not isinstance(value, (bool, np.bool_)):
        raise ConfigError(field, f"must be true or false, got {shown(value)}")
    return bool(value)


def one_of(field: str, value: Any, choices: Sequence[T]) -> T:
    """One of ``choices``."""
    if isinstance(value, bool) or value not in choices:
        raise ConfigError(field, f"must be one of {', '.join(map(str, choices))}, got {shown(value)}")
    return value


def vector(field: str, value: Any, n: int) -> tuple[float, ...]:
    """A sequence of ``n`` finite numbers, as a tuple of floats."""
    if not isinstance(value, (list, tuple, np.ndarray)) or len(value) != n:
        raise ConfigError(field, f"must be a list of {n} numbers, got {shown(value)}")
    return tuple(finite(f"{field}[{i}]", v) for i, v in enumerate(value))


def instance(field: str, value: Any, cls: type[T], what: str = "") -> T:
    """An instance of ``cls``."""
    if not isinstance(value, cls):
        raise ConfigError(field, f"must be {what or 'a ' + cls.__name__}, got {type(value).__name__}")
    return value


def table(field: str, value: Any) -> dict[str, Any]:
    """A TOML table (dict)."""
    if not isinstance(value, dict):
        raise ConfigError(field, "must be a table")
    return value


def known_keys(prefix: str, data: dict[str, Any], allowed: Iterable[str], what: str = "unknown key") -> None:
    """Every key of ``data`` is in ``allowed``; else ConfigError naming ``prefix.key``."""
    allowed = list(allowed)
    for key in data:
        if key not in allowed:
            name = f"{prefix}.{key}" if prefix else key
            raise ConfigError(name, f"{what} (allowed: {', '.join(sorted(allowed)) or 'none'})")


def field_names(cls: type) -> list[str]:
    """The init fields of dataclass ``cls``."""
    return [f.name for f in dataclasses.fields(cls) if f.init]


def from_table(cls: type[T], data: dict[str, Any], prefix: str = "", base: T | None = None) -> T:
    """The dataclass ``cls`` from a table of its fields (over ``base`` where given);
    unknown keys raise ConfigError naming ``prefix.key``."""
    data = table(prefix or cls.__name__, data)
    known_keys(prefix, data, field_names(cls))
    return dataclasses.replace(base, **data) if base is not None else cls(**data)


def set_fields(obj: Any, **values: Any) -> None:
    """Store canonical values on a frozen dataclass (for ``__post_init__``)."""
    for name, value in values.items():
        object.__setattr__(obj, name, value)


MEMORY_SHARE = 0.75  # a run may plan to use at most this share of the machine's memory


def machine_memory() -> int:
    """Physical memory of this machine in bytes."""
    return int(os.sysconf("SC_PAGE_SIZE") * os.sysconf("SC_PHYS_PAGES"))


def fits_memory(field: str, nbytes: float, what: str) -> None:
    """ConfigError naming ``field`` when ``what`` would need more than MEMORY_SHARE of this
    machine's memory (estimated at ``nbytes``), before anything is allocated."""
    limit = MEMORY_SHARE * machine_memory()
    if nbytes > limit:
        raise ConfigError(field, f"{what} needs about {nbytes / 2**30:,.1f} GiB, more than this machine can "
                                 f"hold ({limit / 2**30:.1f} GiB, {MEMORY_SHARE:.0%} of its memory)")
