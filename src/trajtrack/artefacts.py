"""Cached artefacts (compiled libraries, solved GPI policies), trusted by their bytes, not
their names.

Each artefact ``<name>`` in the cache (:func:`~trajtrack.fileio.cache_dir`) has a record
``<name>.sha256`` beside it: one JSON line {"key", "sha256"}, the key it was built for and
the SHA-256 of its bytes. :func:`trusted` accepts it only when both match, so a truncated,
emptied, swapped or renamed file, or one without a record, is built again and replaced.
:func:`publish` moves a finished file into place, then writes its record, each by
os.replace (atomic): a reader never trusts bytes its record does not vouch for, and a crash
or a concurrent writer between the two renames costs a rebuild, never a wrong load.

A writer's temporaries live in a private folder (:func:`workspace`) named after its host
and process id, removed when the writer is done, and by the next writer on that host once
the process is gone (SIGTERM and SIGKILL run no cleanup); another host's, and any older
temporary of the cache, are removed after an hour (:func:`~trajtrack.fileio.remove_stale`).

A cache that cannot be written (a read-only folder, a path through a file) is still read;
:func:`store` then warns once (RuntimeWarning) and gives this process's own temporary
folder, removed at exit, for an artefact that must be a file to be used (a library), or
None: nothing is kept.
"""

from __future__ import annotations

import atexit
import glob
import hashlib
import json
import os
import re
import shutil
import socket
import stat
import tempfile
import warnings
from contextlib import contextmanager
from pathlib import Path
from typing import Iterator

from .errors import one_line
from .fileio import cache_dir, remove_stale

RECORD = ".sha256"      # suffix of an artefact's record
MOST_RECORD = 4096      # bytes of a record read at most
_HOST = hashlib.sha256(socket.gethostname().encode()).hexdigest()[:12]   # this host, as private folders name it
_OWNED = re.compile(r"\.trajtrack-([0-9a-f]{12})-(\d{1,9})-")
_OWN: dict[int, Path] = {}          # process id -> that process's own folder (see store)
_WARNED: set[Path] = set()          # cache folders found unwritable (warned once each)


def digest(path: Path) -> str:
    """SHA-256 hex digest of the bytes of the file at ``path``."""
    h = hashlib.sha256()
    with open(path, "rb") as f:
        for block in iter(lambda: f.read(1 << 20), b""):
            h.update(block)
    return h.hexdigest()


def record_path(path: Path) -> Path:
    """Where the record of the artefact at ``path`` lies."""
    return path.with_name(path.name + RECORD)


def trusted(path: Path, key: str) -> bool:
    """Whether ``path`` is a regular file built for ``key``: its record names ``key`` and the
    SHA-256 of its bytes."""
    record = record_path(path)
    try:
        if not all(stat.S_ISREG(os.stat(p).st_mode) for p in (path, record)):
            return False
        with open(record, "rb") as f:
            data = json.loads(f.read(MOST_RECORD))
        return isinstance(data, dict) and data.get("key") == key and data.get("sha256") == digest(path)
    except (OSError, ValueError, RecursionError):
        return False


def publish(tmp: Path, path: Path, key: str) -> None:
    """Move the finished file ``tmp`` (in a :func:`workspace` of path's folder) to ``path``,
    readable by all, then write its record for ``key``: from then on ``trusted(path, key)``."""
    record = tmp.with_name(tmp.name + RECORD)
    record.write_text(json.dumps({"key": key, "sha256": digest(tmp)}) + "\n", encoding="utf-8")
    for p in (tmp, record):
        os.chmod(p, 0o644)
    os.replace(tmp, path)
    os.replace(record, record_path(path))


def find(name: str, key: str) -> Path | None:
    """The trusted artefact ``name`` built for ``key``: in the cache, else in this process's
    own folder (where :func:`store` put it); None if neither holds it."""
    folders = [cache_dir()] + ([_OWN[os.getpid()]] if os.getpid() in _OWN else [])
    return next((folder / name for folder in folders if trusted(folder / name, key)), None)


def _gone(pid: int) -> bool:
    """Whether no process with id ``pid`` runs on this host."""
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return True
    except OSError:              # another user's process
        return False
    return False


def clean(folder: Path, pattern: str) -> None:
    """Remove what matches ``pattern`` in ``folder`` and was left by a writer that is gone: a
    private folder of this host whose process is gone, anything else (another host's, the
    temporaries of older versions) once over an hour old."""
    for p in folder.glob(pattern):
        owner = _OWNED.match(p.name)
        if owner is None or owner[1] != _HOST:
            remove_stale(folder, glob.escape(p.name))
        elif _gone(int(owner[2])):
            shutil.rmtree(p, ignore_errors=True)


def _mkdtemp(folder: Path) -> Path:
    """A new private folder in ``folder`` named after this host and process."""
    return Path(tempfile.mkdtemp(dir=folder, prefix=f".trajtrack-{_HOST}-{os.getpid()}-", suffix=".tmp"))


@contextmanager
def workspace(folder: Path) -> Iterator[Path]:
    """A private temporary folder in ``folder`` (created with its parents if missing) for one
    writer's temporaries, removed when the block ends; the cache's temporaries of writers
    that are gone are cleaned first. OSError where ``folder`` cannot be written."""
    folder.mkdir(parents=True, exist_ok=True)
    clean(folder, ".*.tmp*")
    work = _mkdtemp(folder)
    try:
        yield work
    finally:
        shutil.rmtree(work, ignore_errors=True)


def _private() -> Path:
    """This process's own folder in the system's temporary folder (made once), removed at exit."""
    if os.getpid() not in _OWN:
        root = Path(tempfile.gettempdir())
        clean(root, ".trajtrack-*.tmp")
        _OWN[os.getpid()] = folder = _mkdtemp(root)
        atexit.register(shutil.rmtree, folder, True)
    return _OWN[os.getpid()]


def unwritable(folder: Path, exc: OSError) -> None:
    """Warn, once a process for each folder, that the cache ``folder`` cannot be written."""
    if folder not in _WARNED:
        _WARNED.add(folder)
        warnings.warn(f"cannot write the cache {one_line(folder, 200)} "
                      f"({exc.strerror or type(exc).__name__}); "
                      "running without it (nothing solved or compiled is kept past this process)",
                      RuntimeWarning, stacklevel=2)


def store(private: bool) -> Path | None:
    """The folder new artefacts go to: the cache where a :func:`workspace` can be made in it;
    else, with :func:`unwritable`'s warning, this process's own temporary folder if
    ``private`` (an artefact that must be a file to be used) or None (nothing is kept).
    OSError where that own folder cannot be made either."""
    folder = cache_dir()
    try:
        with workspace(folder):
            return folder
    except OSError as exc:
        unwritable(folder, exc)
    return _private() if private else None
