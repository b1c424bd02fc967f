"""The ``trajtrack`` command: a thin layer over the Python API.

Bad input ends with exit status 2 and one line on stderr naming the field, found before
any work starts: arguments, files and outputs (``--out``) are checked, then Ray starts (with
``--ray``) and the work runs. From the first import on, the command runs inside the
interrupt guard (:mod:`trajtrack.interrupts`): a SIGINT or SIGTERM ends it with one line,
status 130 or 143, having written nothing.
"""

from __future__ import annotations

import argparse
import sys
import warnings
from pathlib import Path
from typing import Any, Sequence

from . import __version__, interrupts
from .errors import MOST_PROBLEM, ConfigError, one_line


class UsageError(Exception):
    """A bad command line (argparse's complaint, kept to one line)."""


class _Parser(argparse.ArgumentParser):
    def error(self, message: str) -> None:  # one line, no usage dump
        raise UsageError(message)


def _parse_options(pairs: Sequence[str]) -> dict[str, Any]:
    """``KEY=VALUE`` pairs, VALUE in TOML syntax (bare words are strings)."""
    from .fileio import loads_toml
    from .validation import shown

    options: dict[str, Any] = {}
    for pair in pairs:
        key, sep, text = pair.partition("=")
        key = key.strip()
        if not sep or not key:
            raise ConfigError("--opt", f"expected KEY=VALUE, got {shown(pair)}")
        try:
            options[key] = loads_toml(f"v = {text}", "--opt")["v"]
        except ConfigError:
            options[key] = text
    return options


def _address(text: str) -> str:
    """An argparse type: a Ray address, not blank (its form is checked by cluster.connect)."""
    from .validation import shown

    if not text.strip():
        raise argparse.ArgumentTypeError(f"expected HOST:PORT, ray://HOST:PORT or auto, got {shown(text)}")
    return text


def _integer(least: int, most: int):
    """An argparse type: an integer from ``least`` to ``most``, refused in validation's words."""
    def parse(text: str) -> int:
        from .validation import integer

        try:
            value: Any = int(text)
        except ValueError:
            value = text
        try:
            return integer("", value, least, most)
        except ConfigError as exc:
            raise argparse.ArgumentTypeError(exc.problem) from None
    return parse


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


def _out_folder(args: argparse.Namespace, default: str) -> Path:
    """--out (else ``default``) checked and its parent created, before any work."""
    from .fileio import check_output_folder

    return check_output_folder(default if args.out is None else args.out, "--out")


def _out_file(args: argparse.Namespace, default: str | None) -> Path | None:
    """--out (else ``default``; None: no file) checked and its parent created, before any work."""
    from .fileio import check_output_file

    path = default if args.out is None else args.out
    return None if path is None else check_output_file(path, "--out")


def _caches(controller: str) -> bool:
    """Whether the controller's settings have a ``cache`` option (what --no-cache turns off)."""
    from .controllers import settings_of
    from .validation import field_names

    settings = settings_of(controller, "--controller")
    return settings is not None and "cache" in field_names(settings)


def _begin(args: argparse.Namespace) -> None:
    """Everything checked: start or join Ray if --ray is given, then the work begins."""
    if getattr(args, "ray", False):
        from .cluster import connect

        connect(args.address)
    interrupts.phase("work")


def cmd_run(args: argparse.Namespace) -> int:
    from . import report
    from .experiments import run, write_run

    scenario, defaults = _load(args)
    options = {**defaults.get(args.controller, {}), **_parse_options(args.opt)}
    if args.no_cache and _caches(args.controller):
        options["cache"] = False
    out = _out_folder(args, f"runs/{args.controller}-{args.seed}")
    _begin(args)
    result = run(scenario, args.controller, seed=args.seed, noise=not args.no_noise, options=options,
                 progress=sys.stderr.isatty())
    paths = write_run(scenario, result, out, gif=args.gif, options=options)
    print("\n".join(report.summary_lines(result.metrics)))
    print(f"wrote {', '.join(str(p) for p in paths)}")
    return 0


def _check_ray_flags(args: argparse.Namespace) -> None:
    if args.address and not args.ray:
        raise ConfigError("--address", "needs --ray")


def _add_ray_flags(p: argparse.ArgumentParser, what: str) -> None:
    p.add_argument("--ray", action="store_true", help=f"run {what} on Ray (a local instance unless --address)")
    p.add_argument("--address", metavar="HOST:PORT", default=None, type=_address,
                   help="join this Ray cluster (default: $RAY_ADDRESS, else start a local one)")


def _run_study(args: argparse.Namespace, study, out: Path) -> int:
    """Run a checked study (on Ray with --ray), then write it into ``out`` and print its summary."""
    from .report import summary_table, write_study

    _begin(args)
    study.run(progress=True, use_ray=args.ray)
    paths = write_study(study, out)
    print(summary_table(study.summary()))
    print(f"report: {out / 'report.md'}  ({len(paths)} files in {out})")
    return 0


def cmd_compare(args: argparse.Namespace) -> int:
    from .experiments import compare_study

    _check_ray_flags(args)
    scenario, defaults = _load(args)
    names = [c.strip() for c in args.controllers.split(",") if c.strip()]
    study = compare_study(scenario, names, seeds=args.seeds, options=defaults, noise=not args.no_noise,
                          seed_start=args.seed_start)
    return _run_study(args, study, _out_folder(args, "runs/compare"))


def cmd_sweep(args: argparse.Namespace) -> int:
    from .experiments import sweep_study

    _check_ray_flags(args)
    scenario, defaults = _load(args)
    study = sweep_study(args.file, seeds=args.seeds, scenario=scenario, defaults=defaults, seed_start=args.seed_start)
    return _run_study(args, study, _out_folder(args, f"runs/sweep-{Path(args.file).stem}"))


def cmd_gpi_solve(args: argparse.Namespace) -> int:
    from . import report
    from .controllers.gpi import GPISettings, solve_policy
    from .experiments import load_config

    _check_ray_flags(args)
    scenario, defaults = load_config(args.config)
    settings = GPISettings.make(**defaults.get("gpi", {})).solver   # the solver's part of [controller.gpi]
    chosen = {"grid": args.grid, "transitions": args.transitions, "backend": args.backend}
    if args.ray:
        chosen.update(backend="ray", workers=args.workers)
    settings = settings.with_options(**{k: v for k, v in chosen.items() if v is not None})
    out = _out_file(args, None)
    _begin(args)
    sol = solve_policy(scenario, settings, cache=not args.no_cache, progress=sys.stderr.isatty())
    g = sol.grid
    print(f"gpi solve: grid nt={sol.V.shape[0]} ntheta={g.ntheta} nx={g.nx} ny={g.ny}, "
          f"controls {g.nv}x{g.nomega}, transitions {sol.transitions}")
    print("\n".join(report.gpi_stats_lines(sol.stats)))
    if out is not None:
        sol.save(out)
        print(f"wrote {out}")
    return 0


def cmd_tune(args: argparse.Namespace) -> int:
    from .experiments import load_config
    from .tuning import tune_controller, write_best

    scenario, defaults = load_config(args.config)
    out = _out_file(args, f"runs/tune-{args.controller}.toml")
    interrupts.phase("work")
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
    write_best(result, scenario, out)
    print(f"wrote {out}  (use: trajtrack run --controller {args.controller} --config {out})")
    return 0


def cmd_options(args: argparse.Namespace) -> int:
    import json
    import re
    import textwrap

    from .controllers.options import describe
    from .fileio import jsonable

    scenario, defaults = _load(args)
    rows = describe(args.controller, scenario, {**defaults.get(args.controller, {}), **_parse_options(args.opt)},
                    "--controller")
    if args.json:
        print(json.dumps([jsonable(vars(r)) for r in rows], indent=2, ensure_ascii=False))
        return 0

    def shown(value: Any) -> str:
        return json.dumps(_rounded(jsonable(value)), ensure_ascii=False)

    print(f"options of {args.controller} on {args.config or 'the default scenario'} "
          "(value, → what it resolves to here, default if other):")
    for r in rows:
        resolved = f" → {shown(r.resolved)}" if shown(r.resolved) != shown(r.value) else ""
        default = f"   (default {shown(r.default)})" if shown(r.default) != shown(r.value) else ""
        print(f"  {r.name} = {shown(r.value)}{resolved}{default}")
        if r.doc:
            doc = re.sub(r":\w+:`~?(?:[\w.]*\.)?([^`.]+)`", r"\1", r.doc).replace("``", "")
            print(textwrap.fill(doc, 100, initial_indent=" " * 6, subsequent_indent=" " * 6))
    return 0


def _rounded(value: Any) -> Any:
    """Plain data with its floats to 6 significant digits."""
    if isinstance(value, float):
        return float(f"{value:.6g}")
    if isinstance(value, dict):
        return {k: _rounded(v) for k, v in value.items()}
    return [_rounded(v) for v in value] if isinstance(value, list) else value


def _add_options(sub) -> None:
    """The ``options`` command."""
    p = sub.add_parser("options", help="list a controller's options: defaults, values on a scenario, docs",
                       description="List every option of controller NAME with its value (the scenario file's "
                                   "[controller.NAME] table and --opt over the defaults), what its \"auto\" "
                                   "resolves to on the scenario, its default and its description.")
    p.add_argument("controller", metavar="NAME", help="a registered controller, module:Class or "
                                                      "path/to/file.py:Class")
    _add_scenario_flags(p)
    p.add_argument("--opt", action="append", default=[], metavar="KEY=VALUE",
                   help="controller option, VALUE in TOML syntax (repeatable)")
    p.add_argument("--json", action="store_true", help="print the options as JSON")
    p.set_defaults(func=cmd_options)


def _add_run(sub) -> None:
    """The ``run`` command."""
    from .controllers import REGISTRY
    from .validation import MOST_SEED

    p = sub.add_parser("run", help="simulate one controller on a scenario and write its metrics and figures",
                       description="Simulate one closed-loop run and write metrics.json, trajectory.png, "
                                   "errors.png (and run.gif with --gif) into --out.")
    p.add_argument("--controller", default="simple", metavar="NAME",
                   help=f"controller to run: {', '.join(REGISTRY)}, or your own as module:Class or "
                        "path/to/file.py:Class (default: simple)")
    _add_scenario_flags(p)
    p.add_argument("--seed", type=_integer(0, MOST_SEED), default=0,
                   help="noise seed, an integer >= 0 (default: 0)")
    p.add_argument("--no-noise", action="store_true", help="run without motion noise")
    p.add_argument("--out", metavar="DIR", help="output folder (default: runs/<controller>-<seed>/)")
    p.add_argument("--gif", action="store_true", help="also write an animation run.gif")
    p.add_argument("--opt", action="append", default=[], metavar="KEY=VALUE",
                   help="controller option, VALUE in TOML syntax, e.g. --opt horizon=15 (repeatable)")
    p.add_argument("--no-cache", action="store_true",
                   help="do not read or write cached solutions (for controllers that cache them)")
    p.set_defaults(func=cmd_run)


def _add_gpi(sub) -> None:
    """The ``gpi solve`` command."""
    from .cluster import MOST_WORKERS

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
    p.add_argument("--workers", type=_integer(1, MOST_WORKERS), default=2, metavar="N",
                   help="Ray actors with --ray (default: 2)")
    p.set_defaults(func=cmd_gpi_solve)


def _add_seeds(p, default: int | None, default_help: str) -> None:
    """--seeds and --seed-start: the noise seeds K..K+N-1 of a study."""
    from .validation import MOST_RUNS, MOST_SEED

    p.add_argument("--seeds", type=_integer(1, MOST_RUNS), default=default, metavar="N",
                   help=f"number of noise seeds (default: {default_help}; at most {MOST_RUNS:,})")
    p.add_argument("--seed-start", type=_integer(0, MOST_SEED), default=0, metavar="K",
                   help="first noise seed (default: 0; the defaults were tuned on 0-99, report held-out seeds "
                        "from 1000)")


def _add_compare(sub) -> None:
    """The ``compare`` command."""
    from .controllers import REGISTRY

    p = sub.add_parser("compare", help="run several controllers over many seeds and write a report",
                       description="Run every controller over seeds K..K+N-1 and write results.json, report.md, "
                                   "trajectories.png, errors.png and timing.png into --out.")
    p.add_argument("--controllers", default=",".join(REGISTRY),
                   metavar="A,B", help="comma-separated controllers, each a name, module:Class or "
                                       "path/to/file.py:Class (default: all registered)")
    _add_seeds(p, 20, "20")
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
    _add_seeds(p, None, "the file's, else 5")
    _add_scenario_flags(p, "scenario TOML file (the sweep file's [scenario] table goes on top of it and of --plant)")
    p.add_argument("--out", metavar="DIR", help="output folder (default: runs/sweep-<file name>)")
    _add_ray_flags(p, "each (variant, seed) as a task")
    p.set_defaults(func=cmd_sweep)


def _add_tune(sub) -> None:
    """The ``tune`` command."""
    from .tuning import TUNING_SEEDS
    from .validation import MOST_RUNS, MOST_SEED

    p = sub.add_parser("tune", help="search a controller's cost weights with Ray Tune",
                       description="Search the cost weights (Q and R diagonals, q) and what the controller "
                                   "declares (CEC: horizon; the hybrid: horizon and value weight) with Ray Tune, "
                                   "score each "
                                   "trial on K seeds, reject any trial with an unsafe run, print the best and "
                                   "write it as a scenario TOML.")
    p.add_argument("--controller", default="cec", metavar="NAME",
                   help="controller to tune, one that declares a tuning space: cec, gpi, hybrid, or your own "
                        "(default: cec)")
    p.add_argument("--metric", default="aligned.error_trans", help="metric to minimise (default: aligned.error_trans)")
    p.add_argument("--samples", type=_integer(1, MOST_RUNS), default=16, metavar="N",
                   help=f"number of trials (default: 16; at most {MOST_RUNS:,})")
    p.add_argument("--seeds", type=_integer(1, TUNING_SEEDS), default=3, metavar="K",
                   help=f"noise seeds 0..K-1 per trial (default: 3; at most {TUNING_SEEDS}: tuning uses seeds "
                        f"0-{TUNING_SEEDS - 1} only)")
    p.add_argument("--seed", type=_integer(0, MOST_SEED), default=0, help="seed of the search itself (default: 0)")
    p.add_argument("--config", metavar="FILE", help="scenario TOML file to tune on")
    p.add_argument("--out", metavar="FILE", help="output TOML (default: runs/tune-<controller>.toml)")
    p.add_argument("--address", metavar="HOST:PORT", default=None, type=_address,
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
        "  trajtrack options cec                          CEC's options, defaults and resolved values\n"
        "Each COMMAND has its own --help."))
    parser.add_argument("--version", action="version", version=f"trajtrack {__version__}")
    sub = parser.add_subparsers(dest="command", metavar="COMMAND", parser_class=_Parser)
    sub.required = True

    for add in (_add_run, _add_gpi, _add_compare, _add_sweep, _add_tune, _add_options):
        add(sub)
    return parser


def main(argv: Sequence[str] | None = None) -> int:
    """Entry point; returns the exit status (0 ok, 2 bad input, 130 after SIGINT, 143 after
    SIGTERM).

    The interrupt guard is in place before the parser is built (its imports included). An
    interrupted command prints one line, having written nothing: results are written only
    at the end, each output folder as a whole. Run as the program (no ``argv``), a warning
    is one line on stderr (``trajtrack: warning: ...``).
    """
    if argv is None:
        warnings.showwarning = _show_warning
    try:
        with interrupts.catching_sigint(program=argv is None):
            interrupts.phase("start")
            return _main(argv)
    except KeyboardInterrupt:
        return _interrupted()


def _main(argv: Sequence[str] | None) -> int:
    from .controllers import check_name

    try:
        args = build_parser().parse_args(argv)
        if getattr(args, "controller", None) is not None:
            check_name(args.controller, "--controller")
        return args.func(args)
    except Exception as exc:
        if interrupts.interrupted():  # whatever an interrupt left half-way, e.g. a solver
            raise KeyboardInterrupt from None
        if isinstance(exc, (UsageError, ConfigError)):
            print(f"trajtrack: error: {exc}", file=sys.stderr)
            return 2
        if isinstance(exc, OSError):  # e.g. an output folder that cannot be written
            print(f"trajtrack: error: {exc.filename or ''}: {exc.strerror or exc}", file=sys.stderr)
            return 2
        raise


def _show_warning(message: Warning | str, category: type[Warning], filename: str, lineno: int,
                  file: Any = None, line: str | None = None) -> None:
    """A warning as one line, without the source location and line Python adds."""
    print(f"trajtrack: warning: {one_line(message, MOST_PROBLEM)}", file=file or sys.stderr)


def _interrupted() -> int:
    print("trajtrack: interrupted", file=sys.stderr)
    return interrupts.exit_status() if interrupts.interrupted() else 130


if __name__ == "__main__":
    sys.exit(main())
