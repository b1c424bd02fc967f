"""Which family maps' CEC routes take the second start: the route's NLP finds no route
from the grid's path and starts again from the grid's path with room to turn where it
waits (trajtrack.controllers.route, step 3). Only on those maps can a run of CEC's
defaults differ from the code before that step; every other map's runs are the same.

    python benchmarks/route_starts.py --map-seed 6000 --maps 200 [--out FILE]

Each map is planned as a route (whether or not CEC's defaults route it: a bench's
metrics.json says that, under design.routed); prints one line per map and the list of
those that take the second start. Machine: whatever runs it (the answer does not depend
on it; the time does).
"""

from __future__ import annotations

import argparse
import platform
import sys
import time
import warnings

from trajtrack.controllers import CEC, route
from trajtrack.controllers.cec_design import plan_design_route, resolve
from trajtrack.controllers.cec_settings import CECSettings
from trajtrack.scenarios import random_scenario


def starts(seed: int) -> int:
    """How many times the route's NLP is started on family map ``seed`` (1 or 2)."""
    solves = []
    trajectory = route._trajectory

    def counted(*args):
        solves.append(1)
        return trajectory(*args)

    route._trajectory = counted
    try:
        sc = random_scenario(seed)
        s = CECSettings.make(None, sc)
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            plan_design_route(sc, s, resolve(sc, s, routed=True), CEC.weights_of(sc, s))
    finally:
        route._trajectory = trajectory
    return len(solves)


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--map-seed", type=int, required=True)
    parser.add_argument("--maps", type=int, required=True)
    parser.add_argument("--out", help="also write the list to this file")
    args = parser.parse_args(argv)
    t0, second = time.perf_counter(), []
    for seed in range(args.map_seed, args.map_seed + args.maps):
        n = starts(seed)
        print(f"family-{seed}: {n} start{'s' * (n > 1)}", flush=True)
        second += [seed] * (n > 1)
    line = (f"maps {args.map_seed}-{args.map_seed + args.maps - 1}: {len(second)} take the second start: "
            f"{', '.join(map(str, second)) or 'none'} ({time.perf_counter() - t0:.0f} s, {platform.machine()}, "
            f"python {platform.python_version()})")
    print(line)
    if args.out:
        with open(args.out, "a") as f:
            f.write(f"`python benchmarks/route_starts.py --map-seed {args.map_seed} --maps {args.maps}`: {line}\n")
    return 0


if __name__ == "__main__":
    sys.exit(main())
