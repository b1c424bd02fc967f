"""The argument parser of ``trajtrack``: one ``_add_*`` function per command, each naming
its ``cmd_*`` function (:mod:`trajtrack.cli_commands`); the argument types and the flags
several commands share are in :mod:`trajtrack.cli_flags`."""

from __future__ import annotations

import argparse

from . import __version__
from .cli_bench import cmd_bench
from .cli_commands import cmd_compare, cmd_gpi_solve, cmd_options, cmd_run, cmd_sweep, cmd_tune
from .cli_maps import cmd_bound, cmd_scenario_random
from .cli_flags import add_figure_flags as _add_figure_flags, add_quiet as _add_quiet
from .cli_flags import address as _address, integer as _integer


class UsageError(Exception):
    """A bad command line (argparse's complaint, kept to one line)."""


class _Parser(argparse.ArgumentParser):
    def error(self, message: str) -> None:  # one line, no usage dump
        raise UsageError(message)


def _add_scenario_flags(p: argparse.ArgumentParser,
                        config_help: str = "scenario TOML file overriding the default scenario") -> None:
    """--config and --plant: the scenario the command runs (read by :func:`_load`)."""
    from .plants import PLANTS

    p.add_argument("--config", metavar="FILE", help=config_help)
    p.add_argument("--plant", choices=tuple(PLANTS), help="the plant the runs step, over the scenario's plant.kind "
                   "(mujoco needs: pip install 'trajtrack[mujoco]')")


def _add_ray_flags(p: argparse.ArgumentParser, what: str) -> None:
    p.add_argument("--ray", action="store_true", help=f"run {what} on Ray (a local instance unless --address)")
    p.add_argument("--address", metavar="HOST:PORT", default=None, type=_address,
                   help="join this Ray cluster (default: $RAY_ADDRESS, else start a local one)")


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
    from .controllers import DEFAULT, REGISTRY
    from .validation import MOST_SEED

    p = sub.add_parser("run", help="simulate one controller on a scenario and write its metrics and figures",
                       description="Simulate one closed-loop run and write metrics.json, trajectory.png, "
                                   "errors.png (--format: .pdf or .svg; and run.gif with --gif) into --out.")
    p.add_argument("--controller", default=DEFAULT, metavar="NAME",
                   help=f"controller to run: {', '.join(REGISTRY)}, or your own as module:Class or "
                        f"path/to/file.py:Class (default: {DEFAULT})")
    _add_scenario_flags(p)
    p.add_argument("--seed", type=_integer(0, MOST_SEED), default=0,
                   help="noise seed, an integer >= 0 (default: 0)")
    p.add_argument("--no-noise", action="store_true", help="run without motion noise")
    p.add_argument("--out", metavar="DIR", help="output folder (default: runs/<controller>-<seed>/)")
    p.add_argument("--gif", action="store_true", help="also write an animation run.gif (800 px)")
    p.add_argument("--opt", action="append", default=[], metavar="KEY=VALUE",
                   help="controller option, VALUE in TOML syntax, e.g. --opt horizon=15 (repeatable)")
    p.add_argument("--no-cache", action="store_true",
                   help="do not read or write cached solutions (for controllers that cache them)")
    _add_figure_flags(p)
    p.set_defaults(func=cmd_run)


def _tools(sub, name: str, help: str, description: str):
    """A command ``name`` of subcommands (``trajtrack NAME COMMAND``); returns their subparsers."""
    group = sub.add_parser(name, help=help, description=description)
    tools = group.add_subparsers(dest=f"{name}_command", metavar="COMMAND", parser_class=_Parser)
    tools.required = True
    return tools


def _add_gpi(sub) -> None:
    """The ``gpi solve`` command."""
    from .cluster import MOST_WORKERS

    gsub = _tools(sub, "gpi", "GPI tools: solve a policy ahead of time", "Generalized policy iteration tools.")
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


def _add_seeds(p, default: int | None, default_help: str, start: int = 0) -> None:
    """--seeds and --seed-start: the noise seeds K..K+N-1 of a study."""
    from .validation import MOST_RUNS, MOST_SEED

    p.add_argument("--seeds", type=_integer(1, MOST_RUNS), default=default, metavar="N",
                   help=f"number of noise seeds (default: {default_help}; at most {MOST_RUNS:,})")
    p.add_argument("--seed-start", type=_integer(0, MOST_SEED), default=start, metavar="K",
                   help=f"first noise seed (default: {start}; the defaults were tuned on 0-99, report held-out seeds "
                        "from 1000)")


def _add_compare(sub) -> None:
    """The ``compare`` command."""
    from .controllers import REGISTRY

    p = sub.add_parser("compare", help="run several controllers over many seeds and write a report",
                       description="Run every controller over seeds K..K+N-1 and write results.json, report.md, "
                                   "report.html (sortable tables, the figures, a trajectory viewer; opens "
                                   "offline), trajectories.png, errors.png and timing.png into --out.")
    p.add_argument("--controllers", default=",".join(REGISTRY),
                   metavar="A,B", help="comma-separated controllers, each a name, module:Class or "
                                       "path/to/file.py:Class (default: all registered)")
    _add_seeds(p, 20, "20")
    _add_scenario_flags(p)
    p.add_argument("--no-noise", action="store_true", help="run without motion noise")
    p.add_argument("--out", default="runs/compare", metavar="DIR", help="output folder (default: runs/compare)")
    _add_ray_flags(p, "each (controller, seed) as a task")
    _add_figure_flags(p, study=True)
    p.set_defaults(func=cmd_compare)


def _add_sweep(sub) -> None:
    """The ``sweep`` command."""
    p = sub.add_parser("sweep", help="run named variants of a controller from a sweep file",
                       description="Run the [[variant]] tables of FILE (each overrides controller options or "
                                   "the controller's cost weights) and write the compare files plus sweep.png "
                                   "(each metric per variant with its 95 % interval).")
    p.add_argument("file", metavar="FILE.toml", help="sweep file, e.g. examples/sweeps/cec_tuning.toml")
    _add_seeds(p, None, "the file's, else 5")
    _add_scenario_flags(p, "scenario TOML file (the sweep file's [scenario] table goes on top of it and of --plant)")
    p.add_argument("--out", metavar="DIR", help="output folder (default: runs/sweep-<file name>)")
    _add_ray_flags(p, "each (variant, seed) as a task")
    _add_figure_flags(p, study=True)
    p.set_defaults(func=cmd_sweep)


def _add_tune(sub) -> None:
    """The ``tune`` command."""
    from .controllers import DEFAULT
    from .validation import MOST_RUNS, MOST_SEED, TUNING_SEEDS

    p = sub.add_parser("tune", help="search a controller's cost weights with Ray Tune",
                       description="Search the cost weights (Q and R diagonals, q) and what the controller "
                                   "declares (CEC: horizon; the hybrid: horizon and value weight) with Ray Tune, "
                                   "score each "
                                   "trial on K seeds, reject any trial with an unsafe run, print the best and "
                                   "write it as a scenario TOML, with its trials in a page beside it (.html).")
    p.add_argument("--controller", default=DEFAULT, metavar="NAME",
                   help="controller to tune (its cost weights and the options its tuning space declares), "
                        f"or your own as module:Class (default: {DEFAULT})")
    p.add_argument("--metric", default="aligned.error_trans", help="metric to minimise (default: aligned.error_trans)")
    p.add_argument("--samples", type=_integer(1, MOST_RUNS), default=16, metavar="N",
                   help=f"number of trials (default: 16; at most {MOST_RUNS:,})")
    p.add_argument("--seeds", type=_integer(1, TUNING_SEEDS), default=3, metavar="K",
                   help=f"noise seeds 0..K-1 per trial (default: 3; at most {TUNING_SEEDS}: tuning uses seeds "
                        f"0-{TUNING_SEEDS - 1} only)")
    p.add_argument("--seed", type=_integer(0, MOST_SEED), default=0, help="seed of the search itself (default: 0)")
    p.add_argument("--held-out", type=_integer(0, MOST_RUNS), default=10, metavar="K",
                   help="score the best and the defaults again on the held-out seeds 1000..1000+K-1 (default: 10; "
                        "0: none)")
    p.add_argument("--config", metavar="FILE", help="scenario TOML file to tune on")
    p.add_argument("--out", metavar="FILE", help="output TOML (default: runs/tune-<controller>.toml)")
    p.add_argument("--address", metavar="HOST:PORT", default=None, type=_address,
                   help="join this Ray cluster (default: $RAY_ADDRESS, else start a local one)")
    _add_quiet(p)
    p.set_defaults(func=cmd_tune)


def _number(text: str) -> float | str:
    """An argparse type: a number where the text reads as one (else the text, which the
    command refuses in validation's words, naming the flag)."""
    try:
        return float(text)
    except ValueError:
        return text


def _add_bound(sub) -> None:
    """The ``bound`` command."""
    p = sub.add_parser("bound", help="print the noise-free lower bound on a scenario's mean per-step error",
                       description="Dynamic programming over a grid of positions: no path that keeps --margin m "
                                   "off every obstacle (grown by the robot's radius) and the workspace border at "
                                   "its samples, and moves at most v_max*dt a step, has a smaller mean distance "
                                   "to the reference over steps 1..N (trajtrack.bound.lower_bound).")
    p.add_argument("--config", metavar="FILE", help="scenario TOML file (default: the default scenario)")
    p.add_argument("--margin", type=_number, default=0.0, metavar="M", help="clearance kept, m (default: 0)")
    p.add_argument("--cell", type=_number, default=0.025, metavar="C", help="grid cell, m (default: 0.025)")
    p.add_argument("--json", action="store_true", help="print the bound as JSON")
    p.set_defaults(func=cmd_bound)


def _add_scenario(sub) -> None:
    """The ``scenario random`` command."""
    from .validation import MOST_SEED

    ssub = _tools(sub, "scenario", "scenario tools: draw a random well-posed map", "Scenario tools.")
    p = ssub.add_parser("random", help="draw a well-posed map of the scenario family",
                        description="Draw the map of --seed from the scenario family (trajtrack.scenarios), "
                                    "drawing again where it is not well-posed; write it as TOML to --out and "
                                    "its picture beside it (.png), and print the rejected draws.")
    p.add_argument("--seed", type=_integer(0, MOST_SEED), default=0, help="map seed, an integer >= 0 (default: 0)")
    p.add_argument("--out", metavar="FILE", help="output TOML (default: runs/map-<seed>.toml)")
    p.add_argument("--family", metavar="FILE", help="family TOML file overriding the family's parameters")
    p.set_defaults(func=cmd_scenario_random)


def _add_bench(sub) -> None:
    """The ``bench`` command."""
    from .controllers import REGISTRY
    from .validation import MOST_RUNS, MOST_SEED

    p = sub.add_parser("bench", help="run a suite of maps x controllers x seeds and write a leaderboard",
                       description="Run every controller with its library defaults over the shipped maps and "
                                   "K maps of the family, noise seeds from --seed-start, resuming from "
                                   "--out/runs/, and write leaderboard.md and leaderboard.json into --out.")
    p.add_argument("--controllers", default=",".join(REGISTRY), metavar="A,B",
                   help="comma-separated controllers (default: all registered)")
    p.add_argument("--shipped", action=argparse.BooleanOptionalAction, default=True,
                   help="include the maps of examples/scenarios (default: yes)")
    p.add_argument("--maps", type=_integer(0, MOST_RUNS), default=0, metavar="K",
                   help="maps of the family (default: 0)")
    p.add_argument("--map-seed", type=_integer(0, MOST_SEED), default=0, metavar="M",
                   help="first map seed of the family (default: 0)")
    _add_seeds(p, 10, "10", start=1000)
    p.add_argument("--out", default="runs/bench", metavar="DIR", help="output folder (default: runs/bench)")
    p.add_argument("--file-options", action="store_true",
                   help="use the shipped files' [controller.*] tables (default: library defaults)")
    _add_ray_flags(p, "each (controller, seed) of a map as a task")
    p.set_defaults(func=cmd_bench)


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
        "  trajtrack scenario random --seed 3             a well-posed random map, runs/map-3.toml and .png\n"
        "  trajtrack bound --config runs/map-3.toml       its noise-free lower bound (m a step)\n"
        "  trajtrack bench --maps 20 --seeds 10           a leaderboard in runs/bench/\n"
        "Each COMMAND has its own --help."))
    parser.add_argument("--version", action="version", version=f"trajtrack {__version__}")
    sub = parser.add_subparsers(dest="command", metavar="COMMAND", parser_class=_Parser)
    sub.required = True

    for add in (_add_run, _add_gpi, _add_compare, _add_sweep, _add_tune, _add_options, _add_bound,
                _add_scenario, _add_bench):
        add(sub)
    return parser
