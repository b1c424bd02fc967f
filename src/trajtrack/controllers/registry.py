"""The registered controllers (name -> class), loaded on first use, and the one check of a
controller name.

Three ways in besides the four built-in controllers: :func:`register` (from Python), the
entry-point group ``trajtrack.controllers`` of an installed package (``name =
"module:Class"``, read on first lookup), and a name that is itself a spec,
``module:Class`` (an importable module) or ``path/to/file.py:Class`` (a file, relative to
the working folder), accepted wherever a controller name is (``--controller``, sweep files,
``[controller."spec"]`` tables). The class must be a
:class:`~trajtrack.controllers.base.Controller`; its options are checked against its
``settings_type`` when it declares one, else against its constructor's signature.
"""

from __future__ import annotations

import hashlib
import importlib
import importlib.metadata
import importlib.util
import inspect
import re
import sys
import warnings
from pathlib import Path
from typing import Any

from .. import validation as check
from ..errors import ConfigError, one_line
from .base import Controller

GROUP = "trajtrack.controllers"   # entry-point group of installed packages' controllers
MOST_SPEC = 4 * check.MOST_NAME   # characters of a module:Class or path/to/file.py:Class name
FILE_MODULES: set[str] = set()    # the module names of controllers loaded from files (see distributed)


def load_class(spec: str, field: str = "controller") -> type:
    """The Controller subclass that ``spec`` names: "module:Class" (a module relative to
    this package when it starts with a dot) or "path/to/file.py:Class"; ConfigError naming
    ``field`` when it cannot be imported or is not a Controller class."""
    where, sep, attr = spec.rpartition(":")
    if not (sep and where and attr.isidentifier()):
        raise ConfigError(field, f"expected module:Class or path/to/file.py:Class, got {check.shown(spec)}")
    try:
        module = _file_module(where, field) if where.endswith(".py") else importlib.import_module(where, __package__)
    except ConfigError:
        raise
    except Exception as exc:   # whatever the module raises on import
        raise ConfigError(field, f"cannot import {check.shown(where)} "
                                 f"({one_line(f'{type(exc).__name__}: {exc}', 200)})") from None
    cls = getattr(module, attr, None)
    if not (isinstance(cls, type) and issubclass(cls, Controller)):
        raise ConfigError(field, f"{check.shown(spec)} is not a trajtrack Controller class, got {check.shown(cls)}")
    return cls


def _file_module(path: str, field: str) -> Any:
    """The module of the Python file ``path``, executed once a process."""
    try:
        p = Path(path).resolve()
        found = p.is_file()
    except (OSError, ValueError):   # a NUL, a name too long
        found = False
    if not found:
        raise ConfigError(field, f"{check.shown(path)}: no such file")
    stem, tag = re.sub(r"\W", "_", p.stem), hashlib.sha256(str(p).encode()).hexdigest()[:12]
    name = f"trajtrack_user_{stem}_{tag}"
    if name not in sys.modules:
        spec = importlib.util.spec_from_file_location(name, p)
        module = importlib.util.module_from_spec(spec)
        sys.modules[name] = module           # dataclasses and pickling look a class's module up
        try:
            spec.loader.exec_module(module)
        except BaseException:
            del sys.modules[name]
            raise
        FILE_MODULES.add(name)
    return sys.modules[name]


def _canonical(spec: str) -> str:
    """``spec`` with a file's path made absolute (the same file from any working folder)."""
    where, _, attr = spec.rpartition(":")
    try:
        return f"{Path(where).resolve()}:{attr}" if where.endswith(".py") else spec
    except (OSError, ValueError):   # no such path can exist: load_class says so
        return spec


class _Registry(dict):
    """A dict of name -> controller class whose entries may be "module:Class" strings,
    imported on first access; the entry points of :data:`GROUP` join it on first lookup."""

    def __init__(self, **entries: str) -> None:
        super().__init__(**entries)
        self.plugins_read = False

    def _plugins(self) -> None:
        if self.plugins_read:
            return
        self.plugins_read = True
        for ep in importlib.metadata.entry_points(group=GROUP):
            if dict.__contains__(self, ep.name) or not check.PLAIN_NAME.fullmatch(ep.name):
                warnings.warn(f"controller {ep.name!r} of entry point group {GROUP} ignored: "
                              "the name is taken or not a plain name", RuntimeWarning, stacklevel=3)
            else:
                dict.__setitem__(self, ep.name, ep.value)

    def __getitem__(self, name: str) -> type:
        self._plugins()
        value = super().__getitem__(name)
        if isinstance(value, str):
            value = load_class(value, f"controller {name}")
            super().__setitem__(name, value)
        return value

    def __contains__(self, name: object) -> bool:
        self._plugins()
        return super().__contains__(name)

    def __iter__(self):
        self._plugins()
        return super().__iter__()

    def __len__(self) -> int:
        self._plugins()
        return super().__len__()

    def keys(self):
        return list(iter(self))

    def get(self, name: str, default: Any = None) -> Any:
        return self[name] if name in self else default

    def values(self):
        return [self[k] for k in self]

    def items(self):
        return [(k, self[k]) for k in self]


REGISTRY: dict[str, type] = _Registry(simple=".simple:SimpleController", cec=".cec:CEC", gpi=".gpi:GPI",
                                     hybrid=".hybrid:Hybrid")
DEFAULT = "cec"   # the controller a command runs or tunes when none is named


def register(name: str, cls: type | str, replace: bool = False) -> None:
    """Register controller ``cls`` (a Controller subclass, or "module:Class" imported on first
    use) under ``name`` (letters, digits, ``_ . -``), for every command, study and file that
    names controllers; a name already taken is refused unless ``replace``."""
    check.plain_name("name", name)
    if name in REGISTRY and not replace:
        raise ConfigError("name", f"controller {name!r} is registered already (give replace=True to replace it)")
    if not (isinstance(cls, str) or (isinstance(cls, type) and issubclass(cls, Controller))):
        raise ConfigError("cls", f"must be a Controller subclass or 'module:Class', got {check.shown(cls)}")
    dict.__setitem__(REGISTRY, name, cls)


def check_name(name: Any, field: str = "controller") -> str:
    """``name`` if it names a registered controller, or the name under which the spec
    ``module:Class`` / ``path/to/file.py:Class`` it is was registered; else ConfigError
    naming ``field``."""
    if isinstance(name, str) and name in REGISTRY:
        return name
    if isinstance(name, str) and ":" in name and len(name) <= MOST_SPEC:
        canonical = _canonical(name)
        if canonical not in REGISTRY:
            dict.__setitem__(REGISTRY, canonical, load_class(canonical, field))
        return canonical
    raise ConfigError(field, f"unknown controller {check.shown(name)} (choose from {', '.join(REGISTRY)}, "
                             "or give module:Class or path/to/file.py:Class)")


def controller_class(name: Any, field: str = "controller") -> type:
    """The registered class of controller ``name`` (see :func:`check_name`)."""
    return REGISTRY[check_name(name, field)]


def settings_of(name: Any, field: str = "controller") -> type | None:
    """The settings class controller ``name``'s own class declares (``settings_type``; a
    subclass that declares none takes its constructor's keywords), or None."""
    return vars(controller_class(name, field)).get("settings_type")


def constructor_options(name: Any, field: str = "controller") -> tuple[list[inspect.Parameter], bool]:
    """The parameters of controller ``name``'s constructor that a keyword can set (after the
    scenario), and whether it also takes any keyword (``**options``)."""
    params = list(inspect.signature(controller_class(name, field)).parameters.values())[1:]
    return ([p for p in params if p.kind in (p.POSITIONAL_OR_KEYWORD, p.KEYWORD_ONLY)],
            any(p.kind is p.VAR_KEYWORD for p in params))


def _keywords(name: Any, field: str) -> list[str] | None:
    """The keyword options of controller ``name``'s constructor (after the scenario); None
    when it takes any (``**options``)."""
    params, any_keyword = constructor_options(name, field)
    return None if any_keyword else [p.name for p in params]


def option_names(name: Any, field: str = "controller") -> list[str] | None:
    """The options controller ``name`` accepts: its settings class's, else its
    constructor's keywords (None: any)."""
    settings_type = settings_of(name, field)
    return settings_type.option_names() if settings_type is not None else _keywords(name, field)


def check_options(name: Any, options: dict[str, Any], field: str = "controller") -> None:
    """Check keyword ``options`` of controller ``name`` without building it: against the
    settings its class declares (:func:`settings_of`), else against its constructor's
    parameters; ConfigError names a bad option."""
    settings_type = settings_of(name, field)
    check.instance("options", options, dict, "a dict of keyword options")
    if settings_type is not None:
        with warnings.catch_warnings():    # an idle option is warned of where the controller is built
            warnings.simplefilter("ignore", UserWarning)
            settings_type.make(**options)
        return
    allowed = _keywords(name, field) if options else None
    for key in options if allowed is not None else ():
        if key not in allowed:
            raise ConfigError(f"{check.OPTION}{check.key_name(str(key))}",
                              f"unknown option for controller {check.shown(name)} "
                              f"(allowed: {', '.join(allowed) or 'none'})")
