"""Pictures of runs and studies: trajectories on the workspace, errors against time, step
times, one panel per variant, an animation.

The map always shows the workspace (and reference and discs), never more: a run that
leaves the workspace is clipped at the view, and crosses on the border mark where it left."""

from __future__ import annotations

from pathlib import Path
from typing import Mapping, Sequence

import math

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
from matplotlib.animation import FuncAnimation, PillowWriter  # noqa: E402
from matplotlib.patches import Circle, Polygon, Rectangle  # noqa: E402

from .dynamics import wrap  # noqa: E402
from .fileio import atomic_write, replacing  # noqa: E402
from .problem import outside_workspace  # noqa: E402
from .scenario import Scenario  # noqa: E402
from .shapes import Disc  # noqa: E402
from .simulate import SimResult  # noqa: E402

ROBOT_SIZE = 0.22  # m, length of the drawn triangle


def robot_triangle(state: np.ndarray, size: float = ROBOT_SIZE) -> np.ndarray:
    """Corners (3, 2) of a triangle at (x, y) pointing along θ."""
    x, y, th = state
    local = np.array([[size, 0.0], [-0.5 * size, 0.4 * size], [-0.5 * size, -0.4 * size]])
    c, s = np.cos(th), np.sin(th)
    return local @ np.array([[c, s], [-s, c]]) + [x, y]


def draw_robot(ax: plt.Axes, scenario: Scenario, state: np.ndarray, face: str, edge: str = "k",
               zorder: int = 5) -> tuple:
    """The robot at ``state``: a triangle pointing along θ and, with a robot radius, its
    body as a circle of that radius about the centre (the disc the safety test keeps out
    of the obstacles). Returns (triangle, body or None) for animation."""
    tri = ax.add_patch(Polygon(robot_triangle(state), closed=True, fc=face, ec=edge, lw=1.2, zorder=zorder))
    body = None
    if scenario.robot_radius > 0:
        body = ax.add_patch(Circle(tuple(state[:2]), scenario.robot_radius, fill=False, ec=edge, lw=1.0,
                                   ls="--", zorder=zorder))
    return tri, body


def draw_scene(ax: plt.Axes, scenario: Scenario, reference: bool = True) -> None:
    """Workspace box, obstacles and one period of reference points on ``ax``, the
    view fixed to them (a run that leaves is clipped at the view, see :func:`draw_path`)."""
    x0, x1, y0, y1 = scenario.workspace
    ax.add_patch(Rectangle((x0, y0), x1 - x0, y1 - y0, fill=False, lw=1.2, ec="0.3"))
    pts = [np.array([[x0, y0], [x1, y1]]), scenario.reference_table[:, :2]]
    for ob in scenario.obstacles:
        patch = Circle(ob.center, ob.radius) if isinstance(ob, Disc) else Polygon(ob.outline(), closed=True)
        patch.set(color="0.45", alpha=0.8, zorder=2)
        ax.add_patch(patch)
        x_lo, x_hi, y_lo, y_hi = ob.bounds()
        pts.append(np.array([[x_lo, y_lo], [x_hi, y_hi]]))
    if reference:
        r = scenario.reference_table
        ax.plot(r[:, 0], r[:, 1], ".", ms=3, color="tab:red", alpha=0.6, label="reference", zorder=3)
    pts = np.vstack(pts)
    (lx, ly), (hx, hy) = pts.min(axis=0), pts.max(axis=0)
    pad = 0.05 * max(hx - lx, hy - ly)
    ax.set_xlim(lx - pad, hx + pad)
    ax.set_ylim(ly - pad, hy + pad)
    ax.set_aspect("equal")
    ax.set_xlabel("x [m]")
    ax.set_ylabel("y [m]")


def exit_steps(scenario: Scenario, states: np.ndarray) -> np.ndarray:
    """The steps at which the run leaves the workspace (outside there, inside the step before)."""
    out = outside_workspace(scenario, np.asarray(states)[:, :2])
    return np.flatnonzero(out & ~np.concatenate([[False], out[:-1]]))


def draw_path(ax: plt.Axes, scenario: Scenario, result: SimResult, color: str | None = None,
              label: str | None = None) -> None:
    """The run's path with the robot drawn as a triangle at start and end; where it leaves
    the workspace, a cross on the border (the first with its time; the view stays on the map)."""
    s = result.states
    (line,) = ax.plot(s[:, 0], s[:, 1], "-", lw=1.4, color=color, label=label or result.controller, zorder=4)
    for state, face in ((s[0], "white"), (s[-1], line.get_color())):
        draw_robot(ax, scenario, state, face, line.get_color())
    x0, x1, y0, y1 = scenario.workspace
    for n, k in enumerate(exit_steps(scenario, s)):
        p = np.clip(s[k, :2], [x0, y0], [x1, y1])
        ax.plot(*p, "x", ms=9, mew=2.2, color=line.get_color(), zorder=6)
        if n == 0:
            ax.annotate(f"leaves at {k * scenario.dt:g} s", p, xytext=(4, 4), textcoords="offset points",
                        fontsize=7, color=line.get_color(), zorder=6)


def _title(result: SimResult) -> str:
    m = result.metrics
    return (f"{result.controller}, seed {result.seed}: aligned error {m.aligned.error_trans:.1f} m, "
            f"collisions {m.collisions}")


def plot_trajectory(scenario: Scenario, results: SimResult | Sequence[SimResult], title: str | None = None,
                    ax: plt.Axes | None = None, labels: Sequence[str] | None = None) -> plt.Figure:
    """Trajectory figure: workspace, discs, reference, one path per result (legend: ``labels``,
    default the controller names)."""
    results = [results] if isinstance(results, SimResult) else list(results)
    fig = ax.figure if ax is not None else plt.figure(figsize=(6.4, 6.4))
    ax = ax or fig.add_subplot()
    draw_scene(ax, scenario)
    for r, label in zip(results, labels or [r.controller for r in results]):
        draw_path(ax, scenario, r, label=label)
    ax.legend(loc="upper right", fontsize=8)
    ax.set_title(title or (_title(results[0]) if len(results) == 1 else "trajectories"), fontsize=9)
    return fig


def tracking_errors(scenario: Scenario, result: SimResult) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Time (s), position error (m) and |heading error| (rad), each (N+1,), at steps 0..N."""
    e = result.states - result.refs
    return np.arange(len(e)) * scenario.dt, np.linalg.norm(e[:, :2], axis=1), np.abs(wrap(e[:, 2]))


def plot_errors(scenario: Scenario, runs: SimResult | Sequence[SimResult] | Mapping[str, Sequence[SimResult]]
                ) -> plt.Figure:
    """Position and heading error against time: one line per result, or for a mapping
    name -> runs over seeds, the median and the 10–90 % band of each."""
    if isinstance(runs, SimResult):
        runs = [runs]
    groups = dict(runs) if isinstance(runs, Mapping) else {r.controller: [r] for r in runs}
    fig, (a1, a2) = plt.subplots(2, 1, figsize=(8, 5.5), sharex=True)
    seeds = max(len(g) for g in groups.values())
    for name, group in groups.items():
        errs = [tracking_errors(scenario, r) for r in group]
        t = errs[0][0]
        for ax, k in ((a1, 1), (a2, 2)):
            e = np.array([x[k] for x in errs])
            (line,) = ax.plot(t, np.median(e, axis=0), lw=1.2, label=name)
            if len(group) > 1:
                ax.fill_between(t, np.percentile(e, 10, axis=0), np.percentile(e, 90, axis=0),
                                color=line.get_color(), alpha=0.2, lw=0)
    a1.set_ylabel("‖p − r‖ [m]")
    a2.set_ylabel("|θ − α| [rad]")
    a2.set_xlabel("time [s]")
    for ax in (a1, a2):
        ax.grid(alpha=0.3)
    a1.legend(fontsize=8)
    fig.suptitle("tracking errors" + (f": median and 10–90 % over {seeds} seeds" if seeds > 1 else ""), fontsize=10)
    fig.tight_layout()
    return fig


def plot_timing(runs: Mapping[str, Sequence[SimResult]]) -> plt.Figure:
    """Distribution of the controller's own step time per name, log scale."""
    fig, ax = plt.subplots(figsize=(max(5.0, 1.3 * len(runs) + 2), 4))
    data = [np.concatenate([1e3 * r.step_time_s for r in group]) for group in runs.values()]
    ax.boxplot([np.maximum(d, 1e-4) for d in data], whis=(1, 99), showfliers=True,
               flierprops={"markersize": 2, "alpha": 0.4})
    ax.set_xticks(range(1, len(data) + 1), list(runs), rotation=15, fontsize=8)
    ax.set_yscale("log")
    ax.set_ylabel("controller time per step [ms]")
    ax.set_title("step time (box: quartiles, whiskers: 1–99 %)", fontsize=10)
    ax.grid(alpha=0.3, axis="y", which="both")
    fig.tight_layout()
    return fig


def plot_panels(scenario: Scenario, results: Mapping[str, SimResult], titles: Mapping[str, str]) -> plt.Figure:
    """One trajectory panel per name (e.g. a sweep's variants, first seed), titled."""
    n = len(results)
    cols = min(n, 4)
    rows = math.ceil(n / cols)
    fig, axes = plt.subplots(rows, cols, figsize=(3.6 * cols, 3.8 * rows), squeeze=False)
    for ax, (name, r) in zip(axes.flat, results.items()):
        draw_scene(ax, scenario)
        draw_path(ax, scenario, r)
        ax.set_title(titles.get(name, name), fontsize=8)
        ax.set_xlabel("")
        ax.set_ylabel("")
    for ax in list(axes.flat)[n:]:
        ax.set_visible(False)
    fig.tight_layout()
    return fig


def save_figure(fig: plt.Figure, path: str | Path) -> Path:
    """Save ``fig`` as PNG at ``path`` (whole or not at all) and close it."""
    try:
        atomic_write(path, lambda f: fig.savefig(f, format="png", dpi=110, bbox_inches="tight"))
    finally:
        plt.close(fig)
    return Path(path)


def save_gif(scenario: Scenario, result: SimResult, path: str | Path, fps: int = 12, every: int = 2) -> Path:
    """Animate the run (every ``every``-th step) to a GIF with Pillow; returns the path."""
    path = Path(path)
    fig = plt.figure(figsize=(5, 5), dpi=80)
    ax = fig.add_subplot()
    draw_scene(ax, scenario)
    s, r = result.states, result.refs
    (trail,) = ax.plot([], [], "-", color="tab:blue", lw=1.4, zorder=4)
    (target,) = ax.plot([], [], "o", color="tab:red", ms=6, zorder=5)
    robot, body = draw_robot(ax, scenario, s[0], "tab:blue", zorder=6)
    label = ax.set_title("", fontsize=9)
    frames = range(0, len(s), max(1, int(every)))

    def draw(k: int):
        trail.set_data(s[: k + 1, 0], s[: k + 1, 1])
        target.set_data([r[k, 0]], [r[k, 1]])
        robot.set_xy(robot_triangle(s[k]))
        if body is not None:
            body.set_center(tuple(s[k, :2]))
        label.set_text(f"{result.controller}  t = {k * scenario.dt:.1f} s")
        return trail, target, robot, label

    anim = FuncAnimation(fig, draw, frames=frames, blit=False)
    try:
        with replacing(path) as tmp:
            anim.save(tmp, writer=PillowWriter(fps=fps))
    finally:
        plt.close(fig)
    return path
