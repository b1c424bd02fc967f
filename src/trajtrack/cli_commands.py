"""The commands of ``trajtrack``, one function each (``cmd_*``, given the parsed
arguments, returning the exit status), and what they share: the scenario read from
``--config``, outputs checked before any work, Ray started after every check. Each is a
thin layer over the Python API (:mod:`trajtrack.experiments`, :mod:`trajtrack.tuning`,
:mod:`trajtrack.controllers`)."""

from __future__ import annotations

import argparse
import sys
from pathlib import Path
from typing import Any, Sequence

from . import interrupts
from .errors import ConfigError


def _parse_options(pairs: Sequence[str]) -> dict[str, Any]:
    """``KEY=VALUE`` pairs, VALUE in TOML syntax (bare words are strings); a dotted KEY
    (``weights.Q``) sets a key of a table option."""
    from .fileio import loads_toml
    from .validation import shown

    options: dict[str, Any] = {}
    for pair in pairs:
        key, sep, text = pair.partition("=")
        parts = [part.strip() for part in key.split(".")]
        if not sep or not all(parts):
            raise ConfigError("--opt", f"expected KEY=VALUE or TABLE.KEY=VALUE, got {shown(pair)}")
        try:
            value = loads_toml(f"v = {text}", "--opt")["v"]
        except ConfigError:
            value = text
        table = options
        for i, part in enumerate(parts[:-1]):
            table = table.setdefault(part, {})
            if not isinstance(table, dict):
                raise ConfigError("--opt", f"{'.'.join(parts[:i + 1])} is given a value and keys: {shown(pair)}")
        table[parts[-1]] = value
    return _over({}, options)


def _over(base: dict[str, Any], given: dict[str, Any]) -> dict[str, Any]:
    """``given`` options over ``base``: a table over a table (or a value with ``to_dict``,
    such as Weights) key by key, anything else replaced."""
    out = dict(base)
    for key, value in given.items():
        old = out.get(key)
        if isinstance(value, dict) and (isinstance(old, dict) or hasattr(old, "to_dict")):
            out[key] = _over(old if isinstance(old, dict) else old.to_dict(), value)
        else:
            out[key] = value
    return out


def _load(args: argparse.Namespace):
    """The scenario of ``--config`` with ``--plant`` over its plant, and its controller
    defaults; a plant whose module is missing (MuJoCo) fails here, before any work."""
    from .experiments import load_config
    from .plants import PLANTS

    scenario, defaults = load_config(args.config)
    if getattr(args, "plant", None) is not None:
        scenario = scenario.replace(plant=args.plant)
    PLANTS[scenario.plant].require()
    return scenario, defaults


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
    """Whether the controller names a ``cache`` option (what --no-cache turns off)."""
    from .controllers import option_names

    return "cache" in (option_names(controller, "--controller") or ())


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
    options = _over(defaults.get(args.controller, {}), _parse_options(args.opt))
    if args.no_cache and _caches(args.controller):
        options["cache"] = False
    out = _out_folder(args, f"runs/{args.controller}-{args.seed}")
    _begin(args)
    result = run(scenario, args.controller, seed=args.seed, noise=not args.no_noise, options=options,
                 progress=not args.quiet)
    paths = write_run(scenario, result, out, gif=args.gif, options=options, fmt=args.format, dpi=args.dpi)
    if not args.quiet:
        print("\n".join(report.summary_lines(result.metrics)))
    print(f"wrote {', '.join(str(p) for p in paths)}")
    return 0


def _check_ray_flags(args: argparse.Namespace) -> None:
    if args.address and not args.ray:
        raise ConfigError("--address", "needs --ray")


def _run_study(args: argparse.Namespace, study, out: Path) -> int:
    """Run a checked study (on Ray with --ray), then write it into ``out`` and print its
    summary (with --quiet only the last line)."""
    from .report import shown_seed, summary_table, write_study

    seed = shown_seed(study.seeds, args.show_seed)
    _begin(args)
    study.run(progress=not args.quiet, use_ray=args.ray)
    paths = write_study(study, out, fmt=args.format, dpi=args.dpi, seed=seed, gif=args.gif)
    if not args.quiet:
        print(summary_table(study.summary()))
    print(f"wrote {out / 'report.html'}, {out / 'report.md'}  ({len(paths)} files in {out})")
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
    from .fileio import check_output_file
    from .report_html import write_tune_html
    from .tuning import tune_controller, write_best

    scenario, defaults = load_config(args.config)
    out = _out_file(args, f"runs/tune-{args.controller}.toml")
    page = check_output_file(out.with_suffix(".html"), "--out")
    interrupts.phase("work")
    result = tune_controller(scenario, args.controller, metric=args.metric, samples=args.samples, seeds=args.seeds,
                             seed=args.seed, options=defaults.get(args.controller), address=args.address,
                             progress=not args.quiet, held_out=args.held_out)
    write_best(result, scenario, out)
    write_tune_html(result, page)
    if not args.quiet:
        _tune_summary(args, result)
    print(f"wrote {out}, {page}  (use: trajtrack run --controller {args.controller} --config {out})")
    return 0


def _tune_summary(args: argparse.Namespace, result) -> None:
    """What ``tune`` prints about its search: trials, the best against the defaults, the options."""
    w = result.best_options["weights"]
    safe = sum(1 for t in result.trials if t["unsafe"] == 0)
    print(f"tune {args.controller}: {len(result.trials)} trials, {safe} safe")
    print("\n".join(f"  {line}" for line in result.lines()))
    print(f"  weights Q = {list(w.Q)}, q = {w.q}, R = {list(w.R)}, gamma = {w.gamma}")
    extra = {k: v for k, v in result.best_options.items() if k != "weights"}
    if extra:
        print("  options " + ", ".join(f"{k} = {v}" for k, v in extra.items()))


def cmd_options(args: argparse.Namespace) -> int:
    import json
    import re
    import textwrap

    from .controllers.options import describe
    from .fileio import jsonable

    scenario, defaults = _load(args)
    rows = describe(args.controller, scenario, _over(defaults.get(args.controller, {}), _parse_options(args.opt)),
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
