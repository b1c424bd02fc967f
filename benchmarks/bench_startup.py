"""How long the command and the package take to start: `trajtrack --help` and
`python -c "import trajtrack"`, each a fresh process, against a bare interpreter
(`python -c pass`) measured in the same run; wall time, median of --repeats.

    python benchmarks/bench_startup.py [--repeats 7] [--out results/startup.md]
"""

from __future__ import annotations

import argparse
import statistics
import subprocess
import sys
import time
from pathlib import Path

from provenance import emit, provenance

ROOT = Path(__file__).resolve().parents[1]
CASES = {"python -c pass (baseline)": [sys.executable, "-c", "pass"],
         'python -c "import trajtrack"': [sys.executable, "-c", "import trajtrack"],
         "trajtrack --help": [sys.executable, "-m", "trajtrack.cli", "--help"]}
TARGET_S = 0.5


def seconds(argv: list[str]) -> float:
    """Wall seconds of one run of ``argv`` (its output discarded; it must succeed)."""
    t0 = time.perf_counter()
    subprocess.run(argv, check=True, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL, cwd=ROOT)
    return time.perf_counter() - t0


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeats", type=int, default=7)
    ap.add_argument("--out", type=Path, help="results file (relative to benchmarks/)")
    args = ap.parse_args()
    for argv in CASES.values():
        seconds(argv)                                  # warm the file cache
    times = {name: [seconds(argv) for _ in range(args.repeats)] for name, argv in CASES.items()}
    base = statistics.median(times["python -c pass (baseline)"])
    lines = ["# Start-up time", "", *provenance(), "",
             f"Wall time of a fresh process, median of {args.repeats} (target ≤ {TARGET_S:g} s).", "",
             "| command | median s | min s | max s | ratio to the bare interpreter |", "| --- | --- | --- | --- | --- |"]
    for name, ts in times.items():
        lines.append(f"| {name} | {statistics.median(ts):.3f} | {min(ts):.3f} | {max(ts):.3f} "
                     f"| {statistics.median(ts) / base:.1f}× |")
    emit(lines, args.out)


if __name__ == "__main__":
    main()
