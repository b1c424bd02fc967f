"""Build time of a sweep over CEC's cost weights against one build.

    python benchmarks/bench_sweep_build.py [--variants 4] [--repeats 3] [--out benchmarks/results/sweep_build.md]

Each measurement runs in a fresh process with an empty cache (TRAJTRACK_CACHE_DIR in a
temporary folder): "one build" builds CEC once on the default scenario (the NLP, its code
generation and its compile); "sweep" builds ``--variants`` CECs whose weights differ (Q
scaled 1, 2, 4, 8, ...), as a sweep file of weight variants does. The cost weights, the
margins and the terminal weight are NLP parameters, so the variants share one compiled
library. Median of ``--repeats`` runs each; the ratio is sweep / one build.
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import statistics
import subprocess
import sys
import tempfile
from pathlib import Path

from trajtrack.fileio import atomic_write

ROOT = Path(__file__).resolve().parents[1]
CHILD = """
import json, sys, time
from trajtrack import Scenario, Weights
from trajtrack.controllers import CEC
sc = Scenario.default()
scales = json.loads(sys.argv[1])
t0 = time.perf_counter()
builds = [CEC(sc, weights=Weights(Q=(8.0 * f, 8.0 * f), q=0.5, R=(0.01, 0.01))) for f in scales]
print(json.dumps({"seconds": time.perf_counter() - t0, "compiled": [c.compiled for c in builds]}))
"""


def measure(scales: list[float]) -> float:
    """Seconds to build CECs of weights Q × ``scales`` in a fresh process and cache."""
    with tempfile.TemporaryDirectory(prefix="trajtrack-bench-") as cache:
        out = subprocess.run([sys.executable, "-c", CHILD, json.dumps(scales)], capture_output=True, text=True,
                             env={**os.environ, "TRAJTRACK_CACHE_DIR": cache}, check=True)
    result = json.loads(out.stdout.strip().splitlines()[-1])
    assert all(result["compiled"]), "a build did not run compiled code"
    return float(result["seconds"])


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--variants", type=int, default=4)
    ap.add_argument("--repeats", type=int, default=3)
    ap.add_argument("--out", default=str(ROOT / "benchmarks" / "results" / "sweep_build.md"))
    args = ap.parse_args()
    scales = [2.0 ** i for i in range(args.variants)]
    one = [measure(scales[:1]) for _ in range(args.repeats)]
    sweep = [measure(scales) for _ in range(args.repeats)]
    m1, ms = statistics.median(one), statistics.median(sweep)
    command = "python benchmarks/bench_sweep_build.py " + " ".join(sys.argv[1:])
    lines = [
        "# Sweep of CEC's weights: build time against one build", "",
        f"Machine: {platform.machine()}, {os.cpu_count()} cores, Python {platform.python_version()}.  ",
        f"Command: `{command.strip()}`.  ",
        f"Each a fresh process and an empty cache; median of {args.repeats}.", "",
        "| build | seconds (median) | runs | ratio to one build |", "| --- | --- | --- | --- |",
        f"| one CEC (baseline) | {m1:.2f} | {', '.join(f'{t:.2f}' for t in one)} | 1.00× |",
        f"| {args.variants} weight variants | {ms:.2f} | {', '.join(f'{t:.2f}' for t in sweep)} | {ms / m1:.2f}× |",
        "",
    ]
    text = "\n".join(lines)
    atomic_write(args.out, text)
    print(text)


if __name__ == "__main__":
    main()
