"""How long the test suite takes: `make test`'s command (a worker per core, pytest-xdist),
warm and with Numba's cache empty (as in a fresh clone: NUMBA_CACHE_DIR a new folder),
against the same suite run serially in the same script; wall and CPU seconds (the
children's user + system time, pytest's start included), each run once per --repeats,
median.

    python benchmarks/bench_tests.py [--repeats 1] [--out results/tests.md]
"""

from __future__ import annotations

import argparse
import os
import resource
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

from provenance import emit, provenance

ROOT = Path(__file__).resolve().parents[1]
PYTEST = [sys.executable, "-m", "pytest", "-q", "-p", "no:cacheprovider"]
XDIST = [*PYTEST, "-n", "auto", "--dist", "worksteal"]
# name: (command, whether Numba's cache starts empty)
CASES = {"serial (baseline)": ([*PYTEST, "-n", "0"], False),
         "make test: -n auto --dist worksteal": (XDIST, False),
         "make test, Numba's cache empty": (XDIST, True)}
TARGET_S = 180.0


def run(argv: list[str], cold: bool) -> tuple[float, float, str]:
    """Wall seconds, CPU seconds and pytest's summary line of one run (its failures, if
    any, are in that line and in the table); ``cold``: with Numba's cache in a new folder."""
    with tempfile.TemporaryDirectory() as numba_cache:
        env = {**os.environ, **({"NUMBA_CACHE_DIR": numba_cache} if cold else {})}
        before = resource.getrusage(resource.RUSAGE_CHILDREN)
        t0 = time.perf_counter()
        proc = subprocess.run(argv, cwd=ROOT, capture_output=True, text=True, env=env)
        wall = time.perf_counter() - t0
    after = resource.getrusage(resource.RUSAGE_CHILDREN)
    cpu = (after.ru_utime - before.ru_utime) + (after.ru_stime - before.ru_stime)
    return wall, cpu, proc.stdout.strip().splitlines()[-1]


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeats", type=int, default=1)
    ap.add_argument("--out", type=Path, help="results file (relative to benchmarks/)")
    args = ap.parse_args()
    runs = {name: [run(argv, cold) for _ in range(args.repeats)] for name, (argv, cold) in CASES.items()}
    base = statistics.median(r[0] for r in runs["serial (baseline)"])
    lines = ["# Test suite time", "", *provenance(), "",
             f"The whole suite, wall and CPU seconds, median of {args.repeats} run(s) each "
             f"(target ≤ {TARGET_S:.0f} s wall); {os.cpu_count()} cores.", "",
             "| command | wall s | CPU s | ratio to serial | pytest says |", "| --- | --- | --- | --- | --- |"]
    for name, rs in runs.items():
        wall = statistics.median(r[0] for r in rs)
        lines.append(f"| {name} | {wall:.0f} | {statistics.median(r[1] for r in rs):.0f} | "
                     f"{wall / base:.2f}× | {rs[-1][2]} |")
    emit(lines, args.out)


if __name__ == "__main__":
    main()
