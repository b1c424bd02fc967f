"""Files and output folders: written whole or not at all; TOML read with one error type and
written with tomli-w."""

from __future__ import annotations

import dataclasses
import json
import math
import os
import shutil
import tempfile
import time
import tomllib
from contextlib import contextmanager
from pathlib import Path
from typing import IO, Any, Callable, Iterator

import tomli_w

from .errors import ConfigError
from .validation import shown


def _raise_naming(exc: BaseException, tmp: Path, path: Path) -> None:
    """Raise an OSError about the temporary ``tmp`` (or a file in it) again, naming the
    output ``path`` instead; anything else is left to the caller to re-raise."""
    if isinstance(exc, OSError) and isinstance(exc.filename, str) and str(tmp) in exc.filename:
        names = [n.replace(str(tmp), str(path)) if isinstance(n, str) else n for n in (exc.filename, exc.filename2)]
        raise type(exc)(exc.errno, exc.strerror, names[0], None, names[1]) from None


def _cannot_write(field: str, path: Any, exc: OSError | ValueError) -> ConfigError:
    why = (f"{exc.filename} is not a folder" if isinstance(exc, FileExistsError)   # from mkdir
           else getattr(exc, "strerror", None) or exc)
    return ConfigError(field, f"cannot write {path} ({why})")


def _output_path(path: Any, field: str, folder: bool) -> Path:
    """``path`` checked as an output (see :func:`check_output_folder`, :func:`check_output_file`)."""
    if not isinstance(path, (str, os.PathLike)) or not os.fspath(path):
        raise ConfigError(field, f"must name a {'folder' if folder else 'file'}, got {shown(path)}")
    p = Path(path)
    try:
        there, here = p.resolve(), Path.cwd().resolve()
        other = p.exists() and not (p.is_dir() and not p.is_symlink() if folder else p.is_file())
    except (OSError, ValueError) as exc:     # e.g. a name too long, a NUL
        raise _cannot_write(field, path, exc) from None
    if there == there.parent:
        raise ConfigError(field, f"{path} is the root folder; name a {'folder' if folder else 'file'} inside it")
    if folder and (there == here or there in here.parents):
        raise ConfigError(field, f"{path} holds the working folder, which cannot be replaced; name a new folder")
    if other:
        link = " (it is a link)" if p.is_symlink() else ""
        raise ConfigError(field, f"{path} exists and is not {'a folder' if folder else 'a regular file'}{link}")
    try:   # the writers' temporary goes beside ``p``: make one there and remove it
        p.parent.mkdir(parents=True, exist_ok=True)
        fd, probe = tempfile.mkstemp(dir=p.parent, prefix=f".{p.name}.", suffix=".tmp")
        os.close(fd)
        os.unlink(probe)
    except (OSError, ValueError) as exc:
        raise _cannot_write(field, path, exc) from None
    return p


def check_output_folder(path: Any, field: str) -> Path:
    """``path`` as an output folder :func:`output_folder` can replace, checked before any
    work, its parent folders created: ConfigError naming ``field`` when it is empty, the
    root, the working folder or one holding it, an existing non-folder, or in a folder that
    cannot be created or written."""
    return _output_path(path, field, folder=True)


def check_output_file(path: Any, field: str) -> Path:
    """``path`` as an output file :func:`atomic_write` can replace, checked before any work,
    its parent folders created: ConfigError naming ``field`` when it is empty, the root, an
    existing folder or other non-regular file (/dev/null), or in a folder that cannot be
    created or written."""
    return _output_path(path, field, folder=False)


@contextmanager
def replacing(path: str | Path) -> Iterator[Path]:
    """A temporary file name beside ``path`` (same folder, same suffix, so writers that go
    by the suffix still work) to write to; when the block ends normally it replaces ``path``
    (os.replace, atomic), when it raises it is removed."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    fd, name = tempfile.mkstemp(dir=path.parent, prefix=f".{path.name}.", suffix=f".tmp{path.suffix}")
    os.close(fd)
    tmp = Path(name)
    try:
        yield tmp
        os.chmod(tmp, 0o644)  # mkstemp makes 0600; a result file is for everyone to read
        os.replace(tmp, path)
    except BaseException as exc:
        tmp.unlink(missing_ok=True)
        _raise_naming(exc, tmp, path)
        raise


def atomic_write(path: str | Path, data: bytes | str | Callable[[IO[bytes]], Any]) -> Path:
    """Write ``data`` to ``path`` whole or not at all (see :func:`replacing`).

    ``data`` is text, bytes, or a function that writes to the open binary file."""
    with replacing(path) as tmp, open(tmp, "wb") as f:
        if callable(data):
            data(f)
        else:
            f.write(data.encode("utf-8") if isinstance(data, str) else data)
    return Path(path)


def jsonable(value: Any) -> Any:
    """Options as JSON: objects with ``to_dict`` (Weights, Grid, settings) and other
    dataclasses become dicts, other objects their repr."""
    if hasattr(value, "to_dict") and not isinstance(value, type):
        return jsonable(value.to_dict())
    if dataclasses.is_dataclass(value) and not isinstance(value, type):
        return dataclasses.asdict(value)
    if isinstance(value, dict):
        return {str(k): jsonable(v) for k, v in value.items()}
    if isinstance(value, (list, tuple)):
        return [jsonable(v) for v in value]
    if value is None or isinstance(value, (bool, int, float, str)):
        return value
    return repr(value)


def json_nulls(value: Any) -> Any:
    """Plain data (dicts, lists, numbers) with each inf and nan as None (JSON has neither)."""
    if isinstance(value, float) and not math.isfinite(value):
        return None
    if isinstance(value, dict):
        return {k: json_nulls(v) for k, v in value.items()}
    return [json_nulls(v) for v in value] if isinstance(value, list) else value


def write_json(path: str | Path, obj: Any) -> Path:
    """Atomically write ``obj`` as indented JSON."""
    return atomic_write(path, json.dumps(obj, indent=2, allow_nan=False) + "\n")


MOST_TOML_BYTES = 16 * 2**20   # a configuration file larger than this is refused unread


def loads_toml(text: str, where: str) -> dict[str, Any]:
    """Parse TOML text; malformed text (nested too deep for the parser, integers past
    Python's digit limit included) raises ConfigError naming ``where``."""
    try:
        return tomllib.loads(text)
    except tomllib.TOMLDecodeError as exc:
        raise ConfigError(where, f"malformed TOML: {exc}") from None
    except RecursionError:
        raise ConfigError(where, "malformed TOML: arrays or tables nested too deep") from None
    except ValueError as exc:     # e.g. an integer of over 4300 digits
        raise ConfigError(where, f"malformed TOML: {str(exc).split(';')[0]}") from None


def read_toml(path: str | Path) -> dict[str, Any]:
    """Parse a TOML file; a missing, oversized or malformed file raises ConfigError naming it."""
    p = Path(path)
    if not p.is_file():
        raise ConfigError(str(path), "is a folder, not a file" if p.is_dir() else
                          "is not a regular file" if p.exists() else "no such file")
    if p.stat().st_size > MOST_TOML_BYTES:
        raise ConfigError(str(path), f"larger than {MOST_TOML_BYTES // 2**20} MiB: not a configuration file")
    try:
        text = p.read_text(encoding="utf-8")
    except UnicodeDecodeError as exc:
        raise ConfigError(str(path), f"malformed TOML: {exc}") from None
    return loads_toml(text, str(path))


def dumps_toml(data: dict[str, Any]) -> str:
    """``data`` (scalars, lists, tables, arrays of tables) as TOML text."""
    return tomli_w.dumps(data)


def cache_dir() -> Path:
    """The cache directory of solved policies and compiled NLPs: $TRAJTRACK_CACHE_DIR, else
    ~/.cache/trajtrack (not created here)."""
    env = os.environ.get("TRAJTRACK_CACHE_DIR")
    return Path(env) if env else Path.home() / ".cache" / "trajtrack"


STALE_AFTER_S = 3600.0  # a temporary older than this is left by a killed writer


def remove_stale(folder: str | Path, pattern: str) -> None:
    """Delete files or folders matching ``pattern`` in ``folder`` untouched for over an hour:
    the temporaries of a writer that was killed (a live writer's are minutes old at most)."""
    folder = Path(folder)
    if not folder.is_dir():
        return
    now = time.time()
    for p in folder.glob(pattern):
        try:
            if now - p.lstat().st_mtime > STALE_AFTER_S:
                shutil.rmtree(p) if p.is_dir() and not p.is_symlink() else p.unlink()
        except OSError:
            pass  # another process cleaned it, or it is not ours to remove


@contextmanager
def output_folder(path: str | Path) -> Iterator[Path]:
    """A folder replaced as a whole or not at all.

    Yields a fresh temporary folder beside ``path``; when the block ends normally it takes
    the place of ``path`` (an older folder there is removed), and when it raises (an error,
    Ctrl-C) the temporary is removed and ``path`` stays as it was. Temporaries of killed
    writers are cleaned on the next call.
    """
    path = Path(path)
    parent = path.parent
    parent.mkdir(parents=True, exist_ok=True)
    remove_stale(parent, f".{path.name}.*.tmp*")
    tmp = Path(tempfile.mkdtemp(dir=parent, prefix=f".{path.name}.", suffix=".tmp"))
    try:
        os.chmod(tmp, 0o755)
        yield tmp
        if path.is_dir() and not path.is_symlink():
            old = Path(tempfile.mkdtemp(dir=parent, prefix=f".{path.name}.", suffix=".tmp"))
            os.replace(path, old / path.name)   # both renames are atomic; between them
            os.replace(tmp, path)               # ``path`` is briefly absent, never mixed
            shutil.rmtree(old, ignore_errors=True)
        else:
            os.replace(tmp, path)
    except BaseException as exc:
        shutil.rmtree(tmp, ignore_errors=True)
        _raise_naming(exc, tmp, path)
        raise
