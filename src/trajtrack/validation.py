"""Field checks for everything read from Python, TOML or the command line.

Each check takes the field's name (as a user would write it, e.g. ``controls.v_max``)
and the value, and returns the value in its canonical type or raises
``ConfigError(field, problem)``. Scenario, Weights, Obstacle, the references, the GPI
grid and every controller's settings validate through these, so a message reads the same
wherever the field comes from.
"""

from __future__ import annotations

import dataclasses
import json
import math
import os
import re
import reprlib
from contextlib import contextmanager
from typing import Any, Callable, Iterable, Iterator, Sequence, TypeVar

import numpy as np

from .errors import ConfigError

T = TypeVar("T")

MOST_SEED = 2**63 - 1      # the largest noise seed (or first seed) accepted
MOST_RUNS = 100_000        # seeds of one study, trials of one search
TUNING_SEEDS = 100         # tuning sees noise seeds 0–99 only; reports use held-out seeds from 1000
HELD_OUT = 1000            # the first held-out noise seed
MOST_NAME = 200            # characters of a name (a variant's, a controller's)
MOST_TEXT = 2_000          # characters of a free text (a sweep's description)
MOST_LENGTH = 1e6          # m: any coordinate or length (float steps stay below 1e-9 m)
MOST_ANGLE = 1e4           # rad: any angle or angular phase
MOST_WEIGHT = 1e12         # any cost weight or penalty (costs stay far below float overflow)
MOST_ITEMS = 10_000        # entries of a list whose entries are checked one by one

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
        raise ConfigError(field, f"must be a finite number (this one is too large for a float), "
                                 f"got {shown(value)}") from None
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
            lo = "" if low is None else f"{'(' if low_open else '['}{low:g}"
            hi = "" if high is None else f"{high:g}{')' if high_open else ']'}"
            what = f"in {lo or '(-inf'}, {hi or 'inf)'}"
        raise ConfigError(field, f"must be {what}, got {shown(value)}")
    return x


def positive(field: str, value: Any) -> float:
    """A finite number > 0."""
    return number(field, value, low=0.0, low_open=True, what="a positive finite number")


def non_negative(field: str, value: Any) -> float:
    """A finite number >= 0."""
    return number(field, value, low=0.0, what="a non-negative finite number")


def coordinate(field: str, value: Any) -> float:
    """A position in m, within ±MOST_LENGTH."""
    return number(field, value, -MOST_LENGTH, MOST_LENGTH,
                  what=f"a coordinate in [-{MOST_LENGTH:g}, {MOST_LENGTH:g}] m")


def length(field: str, value: Any, zero: bool = False) -> float:
    """A length in m: positive (or, with ``zero``, non-negative) and at most MOST_LENGTH."""
    return number(field, value, 0.0, MOST_LENGTH, low_open=not zero,
                  what=f"a length in {'[' if zero else '('}0, {MOST_LENGTH:g}] m")


def angle(field: str, value: Any) -> float:
    """An angle in rad, within ±MOST_ANGLE."""
    return number(field, value, -MOST_ANGLE, MOST_ANGLE, what=f"an angle in [-{MOST_ANGLE:g}, {MOST_ANGLE:g}] rad")


def weight(field: str, value: Any) -> float:
    """A cost weight or penalty: non-negative and at most MOST_WEIGHT."""
    return number(field, value, 0.0, MOST_WEIGHT, what=f"a weight in [0, {MOST_WEIGHT:g}]")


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


PLAIN_NAME = re.compile(r"[A-Za-z_][A-Za-z0-9_.-]*")   # a registered controller's or plant's name


def plain_name(field: str, value: Any) -> str:
    """A plain name (letters, digits, ``_ . -``, not starting with a digit), at most
    MOST_NAME characters: what a controller or a plant is registered under."""
    if not isinstance(value, str) or not PLAIN_NAME.fullmatch(value) or len(value) > MOST_NAME:
        raise ConfigError(field, f"must be a plain name (letters, digits, _ . -), got {shown(value)}")
    return value


def text(field: str, value: Any, most: int = MOST_TEXT) -> str:
    """A string of at most ``most`` characters, none a control character but newline and tab."""
    if (not isinstance(value, str) or len(value) > most
            or not all(c.isprintable() or c in "\n\t" for c in value)):
        raise ConfigError(field, f"must be a text of at most {most:,} characters (no control characters but "
                                 f"newline and tab), got {shown(value)}")
    return value


def boolean(field: str, value: Any) -> bool:
    """true or false (not 0/1)."""
    if not isinstance(value, (bool, np.bool_)):
        raise ConfigError(field, f"must be true or false, got {shown(value)}")
    return bool(value)


def one_of(field: str, value: Any, choices: Sequence[T]) -> T:
    """One of ``choices`` (strings or numbers)."""
    if isinstance(value, bool) or not isinstance(value, (str, int, float)) or value not in choices:
        raise ConfigError(field, f"must be one of {', '.join(map(str, choices))}, got {shown(value)}")
    return value


def vector(field: str, value: Any, n: int,
           each: Callable[[str, Any], float] | Sequence[Callable[[str, Any], float]] = finite) -> tuple[float, ...]:
    """A sequence of ``n`` numbers, as a tuple of floats, entry i checked by ``each`` (one
    check for all, or one per entry; default :func:`finite`) as ``field[i]``."""
    if not isinstance(value, (list, tuple, np.ndarray)) or getattr(value, "ndim", 1) != 1 or len(value) != n:
        raise ConfigError(field, f"must be a list of {n} numbers, got {shown(value)}")
    rules = each if isinstance(each, (list, tuple)) else (each,) * n
    return tuple(rule(f"{field}[{i}]", v) for i, (rule, v) in enumerate(zip(rules, value)))


def sequence(field: str, value: Any, least: int = 0, most: int = MOST_ITEMS, what: str = "entries") -> list[Any]:
    """A list (or tuple) of ``least`` to ``most`` entries, its length checked before any entry."""
    if not isinstance(value, (list, tuple)) or not least <= len(value) <= most:
        size = f"{least:,} to {most:,}" if least else f"at most {most:,}"
        got = f"{len(value):,} entries" if isinstance(value, (list, tuple)) else shown(value)
        raise ConfigError(field, f"must be a list of {size} {what}, got {got}")
    return list(value)


def instance(field: str, value: Any, cls: type[T], what: str = "") -> T:
    """An instance of ``cls``."""
    if not isinstance(value, cls):
        raise ConfigError(field, f"must be {what or 'a ' + cls.__name__}, got {type(value).__name__}")
    return value


def table(field: str, value: Any) -> dict[str, Any]:
    """A TOML table (dict)."""
    if not isinstance(value, dict):
        raise ConfigError(field, f"must be a table, got {shown(value)}")
    return value


OPTION = "option "   # how a settings object names a keyword option of no table (see ``under``)


def under(prefix: str, exc: ConfigError) -> ConfigError:
    """``exc`` with its field named inside table ``prefix`` (a field ``option KEY``, a keyword
    option named as no table has it, becomes ``prefix.KEY``)."""
    inner = exc.field.removeprefix(OPTION)
    return ConfigError(f"{prefix}.{inner}" if prefix else inner, exc.problem)


@contextmanager
def within(prefix: str) -> Iterator[None]:
    """A ConfigError raised inside the block names its field inside table ``prefix`` (e.g.
    ``controller.cec``): the table path is prepended once, where a table is read."""
    try:
        yield
    except ConfigError as exc:
        raise under(prefix, exc) from None


def key_name(key: str) -> str:
    """A table key as TOML writes it in a dotted path: bare, or quoted (e.g. ``"my key"``)."""
    return key if re.fullmatch(r"[A-Za-z0-9_-]+", key) else json.dumps(key, ensure_ascii=False)


def known_keys(prefix: str, data: dict[str, Any], allowed: Iterable[str], what: str = "unknown key") -> None:
    """Every key of ``data`` is in ``allowed``; else ConfigError naming ``prefix.key``."""
    allowed = list(allowed)
    for key in data:
        if key not in allowed:
            name = f"{prefix}.{key_name(key)}" if prefix else key_name(key)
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
