"""Typed results: frozen dataclasses read by attribute (``m.official.error_trans``) and, like
the JSON they are written as, by key (``m["official"]["error_trans"]``); ``to_dict()`` is
that JSON's form and ``from_dict`` reads it back."""

from __future__ import annotations

import dataclasses
import typing
from collections.abc import Mapping
from functools import cache
from typing import Any, Iterator


class Record(Mapping):
    """Base of a frozen dataclass of results: a read-only mapping of its fields."""

    def __getitem__(self, key: str) -> Any:
        if key not in _names(type(self)):
            raise KeyError(key)
        return getattr(self, key)

    def __iter__(self) -> Iterator[str]:
        return iter(_names(type(self)))

    def __len__(self) -> int:
        return len(_names(type(self)))

    def to_dict(self) -> dict[str, Any]:
        """The plain form (dicts, lists, numbers, strings), as written to JSON."""
        return {name: _plain(getattr(self, name)) for name in _names(type(self))}

    @classmethod
    def from_dict(cls, data: Mapping[str, Any]) -> "Record":
        """The record of a plain form (``to_dict``'s); fields it lacks take their defaults."""
        hints = _hints(cls)
        return cls(**{name: _typed(hints[name], data[name]) for name in _names(cls) if name in data})


def lookup(record: Mapping[str, Any], name: str) -> Any:
    """The value at a dotted ``name`` ("official.error_trans") of a record or its dict."""
    value: Any = record
    for part in name.split("."):
        value = value[part]
    return value


@cache
def _names(cls: type) -> tuple[str, ...]:
    return tuple(f.name for f in dataclasses.fields(cls))


@cache
def _hints(cls: type) -> dict[str, Any]:
    return typing.get_type_hints(cls)


def _plain(value: Any) -> Any:
    if isinstance(value, Record):
        return value.to_dict()
    if isinstance(value, tuple):
        return [_plain(v) for v in value]
    if isinstance(value, dict):
        return {k: _plain(v) for k, v in value.items()}
    return value


def _typed(hint: Any, value: Any) -> Any:
    """``value`` read as ``hint``: a Record from its dict, a tuple of Records from a list."""
    if isinstance(hint, type) and issubclass(hint, Record) and isinstance(value, Mapping):
        return hint.from_dict(value)
    if typing.get_origin(hint) is tuple and isinstance(value, (list, tuple)):
        item = typing.get_args(hint)[0]
        return tuple(_typed(item, v) for v in value)
    return value
