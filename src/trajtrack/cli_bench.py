"""The ``trajtrack bench`` command (its parser: ``_add_bench`` in :mod:`trajtrack.cli_parser`;
the work: :func:`trajtrack.bench.run_bench`)."""

from __future__ import annotations

import argparse
import shlex
import sys

from .errors import ConfigError


def cmd_bench(args: argparse.Namespace) -> int:
    from .bench import family_maps, run_bench, shipped_maps
    from .cli_commands import _begin, _check_ray_flags, _out_folder
    from .study import check_seeds, compare_variants
    from .validation import MOST_SEED

    _check_ray_flags(args)
    names = [c.strip() for c in args.controllers.split(",") if c.strip()]
    compare_variants(names)
    seeds = check_seeds(args.seeds, "--seeds", args.seed_start)
    if args.maps and args.map_seed + args.maps - 1 > MOST_SEED:
        raise ConfigError("--map-seed", f"must leave room for {args.maps:,} maps below {MOST_SEED:,}")
    if not args.shipped and not args.maps:
        raise ConfigError("--maps", "no maps: give --maps K >= 1 or drop --no-shipped")
    if args.file_options and not args.shipped:
        raise ConfigError("--file-options", "needs the shipped maps (drop --no-shipped)")
    maps = shipped_maps(file_options=args.file_options) if args.shipped else []
    maps += family_maps(args.maps, args.map_seed)
    out = _out_folder(args, "runs/bench")
    _begin(args)
    command = shlex.join(["trajtrack", "bench", "--controllers", ",".join(names),
                          "--shipped" if args.shipped else "--no-shipped", "--maps", str(args.maps), "--map-seed",
                          str(args.map_seed), "--seeds", str(args.seeds), "--seed-start", str(args.seed_start),
                          "--out", str(args.out)] + ["--file-options"] * args.file_options)
    board = run_bench(maps, names, seeds, out, address=args.address, ray=args.ray, progress=sys.stderr.isatty(),
                      command=command)
    for r in board.controllers:
        print(f"{r.controller}: unsafe {r.unsafe_runs}/{r.runs}, per-step error {r.per_step['estimate']:.4f} m, "
              f"{r.bound_ratio:.3f}× the bound")
    print(f"wrote {out / 'leaderboard.md'}, {out / 'leaderboard.json'} ({len(maps)} maps)")
    return 0
