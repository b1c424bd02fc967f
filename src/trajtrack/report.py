"""Writing results: a run's metrics.json and figures, a study's results.json, report.md,
report.html (:mod:`trajtrack.report_html`) and figures, the summary table, and the
environment a report was made in."""

from __future__ import annotations

import os
import platform
from importlib import metadata
from pathlib import Path
from typing import Any, Iterable, Sequence

from . import plots
from .controllers.gpi.stats import SolveStats
from .errors import ConfigError
from .fileio import atomic_write, jsonable, output_folder, write_json
from .metrics import RunMetrics
from .scenario import Scenario
from .simulate import SimResult
from .report_html import write_html
from .study import Study, paired_differences

# (summary metric, column title, decimals, with its 95 % interval)
COLUMNS = [("aligned.error_trans", "aligned err", 1, True), ("official.error_trans", "official err", 1, True),
           ("aligned.error_rot", "heading err", 1, True), ("mean_stage_cost", "mean stage cost", 3, True),
           ("cost", "cost J", 2, True), ("min_clearance", "min clearance m", 3, True),
           ("step_time_ms.median", "median ms", 3, False), ("step_time_ms.p99", "p99 ms", 2, False),
           ("build_time_s", "build s", 2, False), ("compile_time_s", "of it compiling s", 2, False)]


def _pct(x: float) -> str:
    return f"{100 * x:.3g} %" if x else "0 %"


def unsafe_cell(s: dict[str, Any]) -> str:
    """Unsafe runs k/n, the rate's 95 % Clopper–Pearson interval and one-sided upper bound."""
    r = s["unsafe_rate"]
    return f"{s['unsafe_runs']}/{s['runs']} [{_pct(r['low'])}, {_pct(r['high'])}], ≤ {_pct(r['upper'])}"


def summary_table(summary: dict[str, dict[str, Any]]) -> str:
    """Markdown table of the main metrics, one row per variant: means over seeds with their
    95 % bootstrap intervals [low, high] (step times: means of the per-run statistic), and
    the unsafe runs (metrics.is_unsafe) with the rate's interval and upper bound."""
    head = "| variant | " + " | ".join(c[1] for c in COLUMNS) + " | unsafe runs [95 % CI], 95 % upper | status |"
    rows = [head, "|" + " --- |" * (len(COLUMNS) + 3)]
    for name, s in summary.items():
        m = s["metrics"]
        cells = [f"{m[k]['mean']:.{d}f} [{m[k]['low']:.{d}f}, {m[k]['high']:.{d}f}]" if ci else f"{m[k]['mean']:.{d}f}"
                 for k, _, d, ci in COLUMNS]
        status = ", ".join(f"{k} {v}" for k, v in s["solver"].items() if v)
        rows.append(f"| {name} | " + " | ".join(cells) + f" | {unsafe_cell(s)} | {status} |")
    return "\n".join(rows)


def paired_table(pairs: list[dict[str, Any]]) -> str:
    """Markdown table of paired differences a − b on the same seeds: mean with its 95 %
    interval and the Wilcoxon signed-rank p-value, per metric."""
    if not pairs:
        return "(one variant, or too few seeds: no paired comparison)"
    keys = [k for k in pairs[0] if k not in ("a", "b")]
    rows = ["| a − b | " + " | ".join(keys) + " |", "|" + " --- |" * (len(keys) + 1)]
    for p in pairs:
        cells = [f"{p[k]['difference_estimate']:+.3f} [{p[k]['difference_low']:+.3f}, {p[k]['difference_high']:+.3f}], "
                 f"p = {p[k]['p_value']:.2g}" for k in keys]
        rows.append(f"| {p['a']} − {p['b']} | " + " | ".join(cells) + " |")
    return "\n".join(rows)


def _fmt(x: float) -> str:
    return f"{x:.3f}" if abs(x) < 10 else f"{x:.2f}"


def summary_lines(m: RunMetrics) -> list[str]:
    """The short table ``trajtrack run`` prints for one run's metrics."""
    st, off, al = m.step_time_ms, m.official, m.aligned
    lines = [
        f"controller {m.controller}   seed {m.seed}   noise {'on' if m.noise else 'off'}   steps {m.steps}",
        f"  {'':10s}{'error_trans':>14s}{'error_rot':>12s}",
        f"  {'official':10s}{_fmt(off.error_trans):>14s}{_fmt(off.error_rot):>12s}"
        f"   avg iteration {off.avg_iter_ms:.3f} ms",
        f"  {'aligned':10s}{_fmt(al.error_trans):>14s}{_fmt(al.error_rot):>12s}",
        f"  cost {_fmt(m.cost)}   mean stage cost {_fmt(m.mean_stage_cost)}",
        f"  collisions {m.collisions}   out of bounds {m.out_of_bounds}   clipped controls {m.clipped_controls}"
        f"   non-finite controls {m.non_finite_controls}",
        f"  step time median {st.median:.3f} ms   p99 {st.p99:.3f} ms   max {st.max:.3f} ms"
        f"   build {m.build_time_s:.2f} s ({m.compile_time_s:.2f} s of it compiling C)",
        "  status " + ", ".join(f"{k} {v}" for k, v in m.solver.items()),
    ]
    if m.design:
        lines.append("  design " + ", ".join(f"{k} {v:.4g}" if isinstance(v, float) else f"{k} {v}"
                                             for k, v in m.design.items()))
    return lines


def _bytes(n: float) -> str:
    """A byte count in B, KB, MB, GB or TB (powers of 1000), one decimal."""
    for unit in ("B", "KB", "MB", "GB"):
        if n < 1000:
            return f"{n:.1f} {unit}"
        n /= 1000
    return f"{n:.1f} TB"


def gpi_stats_lines(stats: SolveStats) -> list[str]:
    """What ``trajtrack gpi solve`` prints about a solution's statistics."""
    lines = [f"cache {stats.cache}   converged {stats.converged}   sweeps: "
             + ", ".join(f"{k} {v}" for k, v in stats.sweeps.items())]
    lines.append("time [s]: " + ", ".join(f"{k} {v:.3f}" for k, v in stats.time_s.items() if v is not None))
    mem = stats.memory_bytes
    lines.append(f"memory: tables {_bytes(mem.tables)}, value+policy {_bytes(mem.value)}; "
                 f"an explicit transition tensor would take {_bytes(mem.explicit_tensor)}")
    lines.append("residuals (sup-norm change of V per sweep):")
    for r in stats.residuals:
        changed = f", {r.changed} controls changed" if r.kind == "improve" else ""
        lines.append(f"  {r.sweep:3d} {r.kind:<9s} {r.residual:.3e}{changed}")
    return lines


def write_run(scenario: Scenario, result: SimResult, out: str | Path, gif: bool = False,
              options: dict[str, Any] | None = None, fmt: str = "png", dpi: int = plots.DPI) -> list[Path]:
    """Write metrics.json, trajectory.FMT, errors.FMT (``fmt`` png, pdf or svg, at ``dpi``)
    and with ``gif`` run.gif into the folder ``out``, replacing it as a whole (see
    :func:`~trajtrack.fileio.output_folder`); returns the paths."""
    doc = {**result.metrics.to_dict(), "options": jsonable(options or {}), "scenario": scenario.to_dict()}
    with output_folder(out) as tmp:
        names = [write_json(tmp / "metrics.json", doc).name]
        for stem, draw in (("trajectory", plots.plot_trajectory), ("errors", plots.plot_errors)):
            names.append(plots.save_figure(draw(scenario, result), tmp / f"{stem}.{fmt}", fmt, dpi).name)
        if gif:
            names.append(plots.save_gif(scenario, result, tmp / "run.gif").name)
    return [Path(out) / name for name in names]


def shown_seed(seeds: Sequence[int], seed: int | None) -> int:
    """The seed whose runs a study's figures and viewer show: ``seed`` (one of ``seeds``,
    else ConfigError naming --show-seed), default the first."""
    if seed is None:
        return seeds[0]
    if seed not in seeds:
        raise ConfigError("--show-seed", f"must be one of the study's seeds {seeds[0]}–{seeds[-1]}, got {seed}")
    return seed


def shown_runs(study: Study, seed: int) -> dict[str, SimResult]:
    """Each variant's run on ``seed``, by variant name."""
    return {name: next(r for r in runs if r.seed == seed) for name, runs in study.results.items()}


def study_figures(study: Study, fmt: str = "png", seed: int | None = None,
                  summary: dict[str, Any] | None = None) -> dict[str, Any]:
    """The figures of a study by file name (suffix ``fmt``): the trajectories of ``seed``
    (default the first; one panel per variant past two), errors, timing, and for a sweep
    each metric per variant with its interval."""
    seed = shown_seed(study.seeds, seed)
    figures = {
        f"trajectories.{fmt}": plots.plot_trajectories(study.scenario, shown_runs(study, seed),
                                                        title=f"trajectories, seed {seed}"),
        f"errors.{fmt}": plots.plot_errors(study.scenario, study.results),
        f"timing.{fmt}": plots.plot_timing(study.results),
    }
    if study.kind == "sweep":
        figures[f"sweep.{fmt}"] = plots.plot_sweep(summary or study.summary(), seeds=len(study.seeds))
    return figures


def render_figures(figures: dict[str, Any], fmt: str, dpi: int) -> tuple[dict[str, bytes], dict[str, bytes]]:
    """Each figure's file bytes (``fmt`` at ``dpi``) and the image report.html embeds (the
    same, or a PNG for a PDF), by name; the figures are closed."""
    files, images = {}, {}
    for name, fig in figures.items():
        try:
            files[name] = plots.render(fig, fmt, dpi)
            images[name] = files[name] if fmt != "pdf" else plots.render(fig, "png", min(dpi, 150))
        finally:
            plots.plt.close(fig)
    return files, images


def write_study(study: Study, out: str | Path, fmt: str = "png", dpi: int = plots.DPI, seed: int | None = None,
                gif: bool = False) -> list[Path]:
    """Write results.json, report.md, report.html and the figures of ``study`` (``fmt`` png,
    pdf or svg at ``dpi``; trajectories and viewer of ``seed``, default the first; with
    ``gif`` an animation of every variant on that seed, KIND.gif) into the folder ``out``,
    replacing it as a whole (see :func:`~trajtrack.fileio.output_folder`); returns the paths."""
    summary = study.summary()
    pairs = paired_differences(study.results)
    seed = shown_seed(study.seeds, seed)
    doc = {
        "kind": study.kind, "seeds": study.seeds, "noise": study.noise,
        "variants": [{"name": v.name, "controller": v.controller, "options": jsonable(v.options)}
                     for v in study.variants],
        "summary": summary,
        "paired": pairs,
        "runs": {name: [r.metrics.to_dict() for r in runs] for name, runs in study.results.items()},
        "scenario": study.scenario.to_dict(),
        "environment": environment(),
    }
    files, images = render_figures(study_figures(study, fmt, seed, summary), fmt, dpi)
    names = ["results.json", *files, *([f"{study.kind}.gif"] if gif else []), "report.md", "report.html"]
    with output_folder(out) as tmp:
        write_json(tmp / "results.json", doc)
        for name, data in files.items():
            atomic_write(tmp / name, data)
        if gif:
            plots.save_gif(study.scenario, shown_runs(study, seed), tmp / f"{study.kind}.gif")
        atomic_write(tmp / "report.md", study_report(study, summary, names[1:-2], pairs))
        write_html(tmp / "report.html", f"trajtrack {study.kind}", study_tables(study, summary, pairs), images,
                   runs=shown_runs(study, seed), scenario=study.scenario,
                   notes=[study_line(study), UNSAFE_NOTE, f"The trajectories and the viewer show seed {seed}."],
                   blocks={"Scenario (TOML)": study.scenario.to_toml(), "Environment": _environment_text()})
    return [Path(out) / name for name in names]


SUMMARY_CAPTION = "Summary (mean over seeds [95 % bootstrap interval])"
PAIRED_CAPTION = "Paired differences (same seeds; mean [95 % interval], Wilcoxon signed-rank p)"
UNSAFE_NOTE = ("An unsafe run has a sample in an obstacle or outside the workspace, or a step whose segment meets "
               "an obstacle or leaves it (metrics.is_unsafe); its rate has the exact Clopper–Pearson interval and "
               "the one-sided 95 % upper bound.")


def study_line(study: Study) -> str:
    """What a study ran: variants, seeds, noise, steps."""
    return (f"{len(study.variants)} variant(s) × {len(study.seeds)} seed(s) ({study.seeds[0]}–{study.seeds[-1]}), "
            f"noise {'on' if study.noise else 'off'}, {study.scenario.steps} steps of {study.scenario.dt} s.")


def setup_table(study: Study) -> str:
    """Markdown table of each variant's controller and options."""
    rows = ["| variant | controller | options |", "| --- | --- | --- |"]
    return "\n".join(rows + [f"| {v.name} | {v.controller} | `{jsonable(v.options)}` |" for v in study.variants])


def study_tables(study: Study, summary: dict[str, Any], pairs: list[dict[str, Any]]) -> dict[str, str]:
    """The tables of a study's reports by caption: summary, paired differences, set-up."""
    return {SUMMARY_CAPTION: summary_table(summary), PAIRED_CAPTION: paired_table(pairs), "Set-up": setup_table(study)}


def study_report(study: Study, summary: dict[str, Any], figures: Iterable[str],
                 pairs: list[dict[str, Any]] | None = None) -> str:
    """report.md: the table with its intervals, the paired differences, the figures and the
    set-up needed to repeat the study."""
    sc = study.scenario
    lines = [f"# trajtrack {study.kind}", "", study_line(study), "", "Open report.html for sortable tables and a "
             "trajectory viewer.", ""]
    for caption, table in study_tables(study, summary, pairs or []).items():
        lines += [f"## {caption}", "", *([UNSAFE_NOTE, ""] if caption == SUMMARY_CAPTION else []), table, ""]
        if caption == PAIRED_CAPTION:
            lines += [f"![{f}]({f})" if not f.endswith(".pdf") else f"[{f}]({f})" for f in figures] + [""]
    designs = {name: runs[0].metrics.design for name, runs in study.results.items() if runs}
    if any(designs.values()):
        lines += ["Resolved design (the options' \"auto\" values for this scenario):", ""]
        lines += [f"- {name}: `{d}`" for name, d in designs.items() if d] + [""]
    lines += ["Environment: " + ", ".join(f"{k} {v}" for k, v in environment().items()), "",
              "Scenario:", "", "```toml", sc.to_toml().rstrip(), "```", ""]
    return "\n".join(lines)


def _environment_text() -> str:
    return "\n".join(f"{k}: {v}" for k, v in environment().items())


def environment() -> dict[str, str]:
    """Versions and machine, so that a report can be repeated."""
    env = {"trajtrack": _version("trajtrack"), "python": platform.python_version()}
    for pkg in ("numpy", "scipy", "casadi", "numba", "ray"):
        v = _version(pkg)
        if v != "absent":
            env[pkg] = v
    env["machine"] = f"{platform.machine()} {platform.system()}, {os.cpu_count()} cores"
    return env


def versions() -> str:
    """:func:`environment` but the machine, as one line: "trajtrack 0.1.0, python 3.11.7, ..."."""
    return ", ".join(f"{k} {v}" for k, v in environment().items() if k != "machine")


def _version(pkg: str) -> str:
    try:
        return metadata.version(pkg)
    except metadata.PackageNotFoundError:
        return "absent"
