"""The cache key of a solved policy: a hash of everything that determines it.

A solution is cached as ``gpi-<key>.npz`` in $TRAJTRACK_CACHE_DIR, else ~/.cache/trajtrack,
with the record that makes it trusted (:mod:`~trajtrack.artefacts`); a file without a
valid record, or that cannot be read, counts as a miss.
"""

from __future__ import annotations

import hashlib
import json
from typing import Any

# Bump whenever the file layout, the key or the numbers a solve gives change: every older
# file then counts as a miss.
FORMAT_VERSION = 5


def cache_key(parts: dict[str, Any]) -> str:
    """SHA-256 hex digest of the JSON form of ``parts`` plus the format version."""
    text = json.dumps({"format": FORMAT_VERSION, **parts}, sort_keys=True, default=str)
    return hashlib.sha256(text.encode()).hexdigest()


def file_name(key: str) -> str:
    """The cache file name of the solution with ``key``."""
    return f"gpi-{key[:24]}.npz"
