"""The map commands: ``trajtrack scenario random`` (a map of the scenario family) and
``trajtrack bound`` (its noise-free lower bound)."""

from __future__ import annotations

import argparse
from contextlib import contextmanager
from typing import Iterator

from . import interrupts
from .errors import ConfigError


def cmd_bound(args: argparse.Namespace) -> int:
    import json

    from .bound import lower_bound
    from .experiments import load_config
    from .fileio import json_nulls

    scenario, _ = load_config(args.config)
    interrupts.phase("work")
    with _flags("margin", "cell"):
        bound = lower_bound(scenario, args.margin, args.cell)
    if args.json:   # JSON has no infinity: where no path exists, the numbers are null
        print(json.dumps(json_nulls(bound.to_dict())))
        return 0
    print(f"bound: {bound.per_step:.4f} m a step (mean over steps 1..{bound.steps}; margin {bound.margin:g} m, "
          f"cell {bound.cell:g} m) on {args.config or 'the default scenario'}")
    return 0


@contextmanager
def _flags(*names: str) -> Iterator[None]:
    """A ConfigError naming one of ``names`` names its flag (``--name``) instead."""
    try:
        yield
    except ConfigError as exc:
        if exc.field in names:
            raise ConfigError(f"--{exc.field}", exc.problem) from None
        raise


def cmd_scenario_random(args: argparse.Namespace) -> int:
    from .fileio import atomic_write, check_output_file
    from .plots import plot_map, save_figure
    from .scenarios import Family, draw

    family = Family() if args.family is None else Family.from_toml(args.family)
    out = check_output_file(args.out or f"runs/map-{args.seed}.toml", "--out")
    picture = check_output_file(out.with_suffix(".png"), "--out")
    interrupts.phase("work")
    drawn = draw(args.seed, family)
    sc = drawn.scenario
    atomic_write(out, sc.to_toml())
    save_figure(plot_map(sc, drawn.witness.path, f"map seed {args.seed}: {drawn.rejected} rejected draws",
                         "the check's path"), picture)
    reasons = ", ".join(f"{drawn.reasons.count(r)} {r}" for r in sorted(set(drawn.reasons)))
    print(f"scenario random --seed {args.seed}: {type(sc.reference).__name__} of period {sc.reference.period:g} s, "
          f"{len(sc.obstacles)} obstacles, robot radius {sc.robot_radius:.3g} m, {sc.plant} plant; "
          f"rejected draws: {drawn.rejected}" + (f" ({reasons})" if reasons else ""))
    print(f"wrote {out}, {picture}")
    return 0
