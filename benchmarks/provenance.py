"""The machine and command lines at the head of a benchmark's results file."""

from __future__ import annotations

import os
import platform
import shlex
import sys
import time
from pathlib import Path


def provenance() -> list[str]:
    """Three markdown lines (each ending in a line break): this machine and the date, the
    command that ran the calling script with its arguments (quoted for a shell), and the
    versions of trajtrack, Python and the packages its runs depend on."""
    from trajtrack.report import versions

    command = shlex.join([".venv/bin/python", f"benchmarks/{Path(sys.argv[0]).name}", *sys.argv[1:]])
    return [f"machine: {platform.machine()}, {os.cpu_count()} cores, {platform.python_version()}, "
            f"{time.strftime('%Y-%m-%d %H:%M')}  ",
            f"command: `{command}`  ",
            f"versions: {versions()}  "]


def emit(lines: list[str], out: Path | None) -> None:
    """Print the report ``lines`` and, with ``out`` (relative to benchmarks/), write them there."""
    text = "\n".join(lines) + "\n"
    print(text)
    if out:
        (Path(__file__).parent / out).write_text(text, encoding="utf-8")
