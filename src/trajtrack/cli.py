"""The ``trajtrack`` command: a thin layer over the Python API.

Bad input ends with exit status 2 and one line on stderr naming the field.
"""

from __future__ import annotations

import argparse
import sys
import tomllib
from pathlib import Path
from typing import Any, Sequence

from . import __version__, interrupts
from .controllers import REGISTRY, check_name
from .errors import ConfigError


class UsageError(Exception):
    """A bad command line (argparse's complaint, kept to one line)."""


class _Parser(argparse.ArgumentParser):
    def error(self, message: str) -> None:  # one line, no usage dump
        raise UsageError(message)


def _parse_options(pairs: Sequence[str]) -> dict[str, Any]:
    """``KEY=VALUE`` pairs, VALUE in TOML syntax (bare words are strings)."""
    options: dict[str, Any] = {}
    for pair in pairs:
        key, sep, text = pair.partition("=")
        key = key.strip()
        if not sep or not key:
            raise ConfigError("--opt", f"expected KEY=VALUE, got {pair!r}")
        try:
            options[key] = tomllib.loads(f"v = {text}")["v"]
        except tomllib.TOMLDecodeError:
            options[key] = text
    return options


def _seed(text: str) -> int:
    """A noise seed: an integer >= 0."""
    try:
        value = int(text)
    except ValueError:
        value = -1
    if value < 0:
        raise argparse.ArgumentTypeError(f"must be an integer >= 0, got {text!r}")
    return value


def _load(args: argparse.Namespace):
    """The scenario of ``--config`` with ``--plant`` over its plant, and its controller
    defaults; a MuJoCo plant without MuJoCo installed fails here, before any work."""
    from .experiments import load_config
    from .plants import import_mujoco

    scenario, defaults = load_config(args.config)
    if getattr(args, "plant", None) is not None:
        scenario = scenario.replace(plant=args.plant)
    if scenario.plant == "mujoco":
        import_mujoco()
    return scenario, defaults


def _add_scenario_flags(p: argparse.ArgumentParser,
                        config_help: str = "scenario TOML file overriding the default scenario") -> None:
    """--config and --plant: the scenario the command runs (read by :func:`_load`)."""
    from .plants import PLANTS

    p.add_argument("--config", metavar="FILE", help=config_help)
    p.add_argument("--plant", choices=PLANTS, help="the plant the runs step, over the scenario's plant.kind "
                   "(mujoco needs: pip install 'trajtrack[mujoco]')")


def cmd_run(args: argparse.Namespace) -> int:
    from . import report
    from .experiments import run, write_run

    scenario, defaults = _load(args)
    options = {**defaults.get(args.controller, {}), **_parse_options(args.opt)}
    if args.no_cache:
        options["cache"] = False
    result = run(scenario, args.controller, seed=args.seed, noise=not args.no_noise, options=options,
                 progress=sys.stderr.isatty())
    out = Path(args.out or f"runs/{args.controller}-{args.seed}")
    paths = write_run(scenario, result, out, gif=args.gif, options=options)
    print("\n".join(report.summary_lines(result.metrics)))
    print(f"wrote {', '.join(str(p) for p in paths)}")
    return 0


def _start_ray(args: argparse.Namespace) -> None:
    """Start or join Ray first when --ray is given, so a bad --address fails before any work."""
    if args.address and not args.ray:
        raise ConfigError("--address", "needs --ray")
    if args.ray:
        from .cluster import connect

        connect(args.address)


def _add_ray_flags(p: argparse.ArgumentParser, what: str) -> None:
    p.add_argument("--ray", action="store_true", help=f"run {what} on Ray (a local instance unless --address)")
    p.add_argument("--address", metavar="HOST:PORT", default=None,
                   help="join this Ray cluster (default: $RAY_ADDRESS, else start a local one)")


def _write_study(study, out: Path) -> None:
    from .report import summary_table, write_study

    paths = write_study(study, out)
    print(summary_table(study.summary()))
    print(f"report: {out / 'report.md'}  ({len(paths)} files in {out})")


def cmd_compare(args: argparse.Namespace) -> int:
    from .experiments import compare

    scenario, defaults = _load(args)
    names = [c.strip() for c in args.controllers.split(",") if c.strip()]
    _start_ray(args)
    study = compare(scenario, names, seeds=args.seeds, options=defaults, noise=not args.no_noise,
                    progress=True, use_ray=args.ray, seed_start=args.seed_start)
    _write_study(study, Path(args.out))
    return 0


def cmd_sweep(args: argparse.Namespace) -> int:
    from .experiments import sweep

    scenario, defaults = _load(args)
    _start_ray(args)
    study = sweep(args.file, seeds=args.seeds, scenario=scenario, defaults=defaults, progress=True, use_ray=args.ray,
                  seed_start=args.seed_start)
    _write_study(study, Path(args.out or f"runs/sweep-{Path(args.file).stem}"))
    return 0


def cmd_gpi_solve(args: argparse.Namespace) -> int:
    from . import report
    from .controllers.gpi import GPISettings, solve_policy
    from .experiments import load_config

    scenario, defaults = load_config(args.config)
    settings = GPISettings.make(**defaults.get("gpi", {})).solver   # the solver's part of [controller.gpi]
    chosen = {"grid": args.grid, "transitions": args.transitions, "backend": args.backend}
    if args.ray:
        _start_ray(args)
        chosen.update(backend="ray", workers=args.workers)
    settings = settings.with_options(**{k: v for k, v in chosen.items() if v is not None})
    sol = solve_policy(scenario, settings, cache=not args.no_cache, progress=sys.stderr.isatty())
    g = sol.grid
    print(f"gpi solve: grid nt={sol.V.shape[0]} ntheta={g.ntheta} nx={g.nx} ny={g.ny}, "
          f"controls {g.nv}x{g.nomega}, transitions {sol.transitions}")
    print("\n".join(report.gpi_stats_lines(sol.stats)))
    if args.out:
        sol.save(args.out)
        print(f"wrote {args.out}")
    return 0


def cmd_tune(args: argparse.Namespace) -> int:
    from .experiments import load_config
    from .tuning import tune_controller, write_best

    scenario, defaults = load_config(args.config)
    result = tune_controller(scenario, args.controller, metric=args.metric, samples=args.samples, seeds=args.seeds,
                             seed=args.seed, options=defaults.get(args.controller), address=args.address,
                             progress=True)
    w = result.best_options["weights"]
    safe = sum(1 for t in result.trials if t["unsafe"] == 0)
    print(f"tune {args.controller}: {len(result.trials)} trials, {safe} safe; best mean "
          f"{args.metric} = {result.best_value:.4f} over {args.seeds} seed(s)")
    print(f"  weights Q = {list(w.Q)}, q = {w.q}, R = {list(w.R)}, gamma = {w.gamma}")
    extra = {k: v for k, v in result.best_options.items() if k != "weights"}
    if extra:
        print("  options " + ", ".join(f"{k} = {v}" for k, v in extra.items()))
    out = write_best(result, scenario, args.out or f"runs/tune-{args.controller}.toml")
    print(f"wrote {out}  (use: trajtrack run --controller {args.controller} --config {out})")
    return 0


def _add_run(sub) -> None:
    """The ``run`` command."""
    p = sub.add_parser("run", help="simulate one controller on a scenario and write its metrics and figures",
                       description="Simulate one closed-loop run and write metrics.json, trajectory.png, "
                                   "errors.png (and run.gif with --gif) into --out.")
    p.add_argument("--controller", default="simple", metavar="NAME",
                   help=f"controller to run: {', '.join(REGISTRY)} (default: simple)")
    _add_scenario_flags(p)
    p.add_argument("--seed", type=_seed, default=0, help="noise seed, an integer >= 0 (default: 0)")
    p.add_argument("--no-noise", action="store_true", help="run without motion noise")
    p.add_argument("--out", metavar="DIR", help="output folder (default: runs/<controller>-<seed>/)")
    p.add_argument("--gif", action="store_true", help="also write an animation run.gif")
    p.add_argument("--opt", action="append", default=[], metavar="KEY=VALUE",
                   help="controller option, VALUE in TOML syntax, e.g. --opt horizon=15 (repeatable)")
    p.add_argument("--no-cache", action="store_true", help="do not read or write cached solutions (gpi, hybrid)")
    p.set_defaults(func=cmd_run)


def _add_gpi(sub) -> None:
    """The ``gpi solve`` command."""
    gp = sub.add_parser("gpi", help="GPI tools: solve a policy ahead of time",
                        description="Generalized policy iteration tools.")
    gsub = gp.add_subparsers(dest="gpi_command", metavar="COMMAND", parser_class=_Parser)
    gsub.required = True
    p = gsub.add_parser("solve", help="solve (or load from the cache) a GPI policy and print its statistics",
                        description="Solve the GPI problem of a scenario and print sweeps, residuals, times and "
                                    "memory. The solution goes to the cache (see TRAJTRACK_CACHE_DIR) that "
                                    "`trajtrack run --controller gpi` reads, and to --out if given.")
    p.add_argument("--config", metavar="FILE", help="scenario TOML file ([controller.gpi] options are used)")
    p.add_argument("--grid", metavar="default|fine|FILE", help="grid preset or grid TOML file (default: default)")
    p.add_argument("--transitions", choices=("interp", "gaussian"), help="transition scheme (default: interp)")
    p.add_argument("--backend", choices=("numba", "numpy"), help="sweep kernel (default: numba)")
    p.add_argument("--out", metavar="FILE", help="also save the solution to this .npz file")
    p.add_argument("--no-cache", action="store_true", help="neither read nor write the cache")
    _add_ray_flags(p, "the sweeps on Ray actors")
    p.add_argument("--workers", type=int, default=2, metavar="N", help="Ray actors with --ray (default: 2)")
    p.set_defaults(func=cmd_gpi_solve)


def _add_seed_start(p) -> None:
    p.add_argument("--seed-start", type=int, default=0, metavar="K",
                   help="first noise seed (default: 0; the defaults were tuned on 0-99, report held-out seeds "
                        "from 1000)")


def _add_compare(sub) -> None:
    """The ``compare`` command."""
    p = sub.add_parser("compare", help="run several controllers over many seeds and write a report",
                       description="Run every controller over seeds K..K+N-1 and write results.json, report.md, "
                                   "trajectories.png, errors.png and timing.png into --out.")
    p.add_argument("--controllers", default=",".join(REGISTRY),
                   metavar="A,B", help="comma-separated controllers (default: all registered)")
    p.add_argument("--seeds", type=int, default=20, metavar="N", help="number of noise seeds (default: 20)")
    _add_seed_start(p)
    _add_scenario_flags(p)
    p.add_argument("--no-noise", action="store_true", help="run without motion noise")
    p.add_argument("--out", default="runs/compare", metavar="DIR", help="output folder (default: runs/compare)")
    _add_ray_flags(p, "each (controller, seed) as a task")
    p.set_defaults(func=cmd_compare)


def _add_sweep(sub) -> None:
    """The ``sweep`` command."""
    p = sub.add_parser("sweep", help="run named variants of a controller from a sweep file",
                       description="Run the [[variant]] tables of FILE (each overrides controller options or "
                                   "the controller's cost weights) and write the compare files plus sweep.png.")
    p.add_argument("file", metavar="FILE.toml", help="sweep file, e.g. examples/sweeps/cec_tuning.toml")
    p.add_argument("--seeds", type=int, default=None, metavar="N", help="number of noise seeds (default: the file's, else 5)")
    _add_seed_start(p)
    _add_scenario_flags(p, "scenario TOML file (the sweep file's [scenario] table goes on top of it and of --plant)")
    p.add_argument("--out", metavar="DIR", help="output folder (default: runs/sweep-<file name>)")
    _add_ray_flags(p, "each (variant, seed) as a task")
    p.set_defaults(func=cmd_sweep)


def _add_tune(sub) -> None:
    """The ``tune`` command."""
    from .tuning import TUNABLE

    p = sub.add_parser("tune", help="search a controller's cost weights with Ray Tune",
                       description="Search the cost weights (Q and R diagonals, q; for CEC also horizon and "
                                   "margin, for the hybrid horizon and value weight) with Ray Tune, score each "
                                   "trial on K seeds, reject any trial with an unsafe run, print the best and "
                                   "write it as a scenario TOML.")
    p.add_argument("--controller", default="cec", choices=TUNABLE, help="controller to tune (default: cec)")
    p.add_argument("--metric", default="aligned.error_trans", help="metric to minimise (default: aligned.error_trans)")
    p.add_argument("--samples", type=int, default=16, metavar="N", help="number of trials (default: 16)")
    p.add_argument("--seeds", type=int, default=3, metavar="K",
                   help="noise seeds 0..K-1 per trial (default: 3; at most 100: tuning uses seeds 0-99 only)")
    p.add_argument("--seed", type=int, default=0, help="seed of the search itself (default: 0)")
    p.add_argument("--config", metavar="FILE", help="scenario TOML file to tune on")
    p.add_argument("--out", metavar="FILE", help="output TOML (default: runs/tune-<controller>.toml)")
    p.add_argument("--address", metavar="HOST:PORT", default=None,
                   help="join this Ray cluster (default: $RAY_ADDRESS, else start a local one)")
    p.set_defaults(func=cmd_tune)


def build_parser() -> argparse.ArgumentParser:
    """The argument parser of every command."""
    parser = _Parser(prog="trajtrack", formatter_class=argparse.RawDescriptionHelpFormatter, description=(
        "Safe trajectory tracking for a differential-drive robot: a proportional baseline, "
        "receding-horizon CEC and GPI on a discretised stochastic model."), epilog=(
        "examples:\n"
        "  trajtrack run --controller cec --gif           one run, metrics and figures in runs/cec-0/\n"
        "  trajtrack compare --seeds 20                   all controllers, report in runs/compare/\n"
        "  trajtrack sweep examples/sweeps/cec_tuning.toml\n"
        "  trajtrack gpi solve --grid fine                solve and cache a GPI policy\n"
        "  trajtrack tune --controller cec --samples 32   Ray Tune search of the cost weights\n"
        "Each COMMAND has its own --help."))
    parser.add_argument("--version", action="version", version=f"trajtrack {__version__}")
    sub = parser.add_subparsers(dest="command", metavar="COMMAND", parser_class=_Parser)
    sub.required = True

    for add in (_add_run, _add_gpi, _add_compare, _add_sweep, _add_tune):
        add(sub)
    return parser


def main(argv: Sequence[str] | None = None) -> int:
    """Entry point; returns the exit status (0 ok, 2 bad input, 130 interrupted).

    An interrupted command prints one line and exits 130, having written nothing: results
    are written only at the end, each output folder as a whole.
    """
    parser = build_parser()
    with interrupts.catching_sigint(program=argv is None):
        try:
            args = parser.parse_args(argv)
            if getattr(args, "controller", None) is not None:
                check_name(args.controller, "--controller")
            return args.func(args)
        except KeyboardInterrupt:
            return _interrupted()
        except Exception as exc:
            if interrupts.interrupted():  # whatever an interrupt left half-way, e.g. a solver
                return _interrupted()
            if isinstance(exc, (UsageError, ConfigError)):
                print(f"trajtrack: error: {exc}", file=sys.stderr)
                return 2
            if isinstance(exc, OSError):  # e.g. an output folder that cannot be written
                print(f"trajtrack: error: {exc.filename or ''}: {exc.strerror or exc}", file=sys.stderr)
                return 2
            raise


def _interrupted() -> int:
    print("trajtrack: interrupted", file=sys.stderr)
    return 130


if __name__ == "__main__":
    sys.exit(main())
