"""On-disk cache of solved policies, keyed by a hash of everything that determines them.

Directory: $TRAJTRACK_CACHE_DIR, else ~/.cache/trajtrack. Files are written atomically
(temporary file in the same directory, then os.replace; a temporary left by a killed
writer is removed after an hour); a file that cannot be read, or whose stored key differs
from the expected one, counts as a miss.
"""

from __future__ import annotations

import hashlib
import json
from pathlib import Path
from typing import Any

from ...fileio import cache_dir, remove_stale

# Bump whenever the file layout, the key or the numbers a solve gives change: every older
# file then counts as a miss.
FORMAT_VERSION = 2


def cache_key(parts: dict[str, Any]) -> str:
    """SHA-256 hex digest of the JSON form of ``parts`` plus the format version."""
    text = json.dumps({"format": FORMAT_VERSION, **parts}, sort_keys=True, default=str)
    return hashlib.sha256(text.encode()).hexdigest()


def cache_path(key: str) -> Path:
    """Where the solution with ``key`` is stored (temporaries of killed writers are cleaned)."""
    folder = cache_dir()
    remove_stale(folder, ".gpi-*.tmp*")
    return folder / f"gpi-{key[:24]}.npz"
