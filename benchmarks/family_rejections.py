"""How often the scenario family's draws are rejected as not well-posed.

    python benchmarks/family_rejections.py [--seeds 50] [--seed-start 0] [--family FILE.toml]

Draws the map of each seed (trajtrack.scenarios.draw) and prints a Markdown table: the
map's reference, obstacles, robot radius and plant, the draws rejected before it and why,
and the check's path (its margin and mean distance to the reference), then the rate:
rejected draws over all draws.
"""

from __future__ import annotations

import argparse
import sys
import time
from collections import Counter

from provenance import provenance

from trajtrack.scenarios import Family, draw


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--seeds", type=int, default=50)
    ap.add_argument("--seed-start", type=int, default=0)
    ap.add_argument("--family", help="family TOML file (default: the library's family)")
    args = ap.parse_args(argv)
    family = Family() if args.family is None else Family.from_toml(args.family)
    print("\n".join(provenance()) + "\n")
    print("| map seed | reference | period s | obstacles (boxes) | robot radius m | plant | rejected | reasons "
          "| check margin m | check path m a step | s |\n" + "| --- " * 11 + "|")
    reasons: Counter[str] = Counter()
    for seed in range(args.seed_start, args.seed_start + args.seeds):
        start = time.perf_counter()
        d = draw(seed, family)
        sc, seconds = d.scenario, time.perf_counter() - start
        boxes = sum(type(o).__name__ == "Box" for o in sc.obstacles)
        reasons.update(d.reasons)
        print(f"| {seed} | {sc.reference.kind} | {sc.reference.period:g} | {len(sc.obstacles)} ({boxes}) "
              f"| {sc.robot_radius:.3f} | {sc.plant} | {d.rejected} | {', '.join(d.reasons) or '-'} "
              f"| {d.witness.margin:.3g} | {d.witness.per_step:.3f} | {seconds:.2f} |", flush=True)
    rejected = sum(reasons.values())
    print(f"\n{rejected} rejected of {rejected + args.seeds} draws ({rejected / (rejected + args.seeds):.1%})"
          + (": " + ", ".join(f"{n} {r}" for r, n in reasons.most_common()) if rejected else ""))
    return 0


if __name__ == "__main__":
    sys.exit(main())
