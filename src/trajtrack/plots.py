"""Pictures of runs: the trajectory on the workspace, errors against time, an animation."""

from __future__ import annotations

from pathlib import Path
from typing import Sequence

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
from matplotlib.animation import FuncAnimation, PillowWriter  # noqa: E402
from matplotlib.patches import Circle, Polygon, Rectangle  # noqa: E402

from .dynamics import wrap  # noqa: E402
from .scenario import Scenario  # noqa: E402
from .simulate import SimResult  # noqa: E402

ROBOT_SIZE = 0.22  # m, length of the drawn triangle


def robot_triangle(state: np.ndarray, size: float = ROBOT_SIZE) -> np.ndarray:
    """Corners (3, 2) of a triangle at (x, y) pointing along θ."""
    x, y, th = state
    local = np.array([[size, 0.0], [-0.5 * size, 0.4 * size], [-0.5 * size, -0.4 * size]])
    c, s = np.cos(th), np.sin(th)
    return local @ np.array([[c, s], [-s, c]]) + [x, y]


def draw_scene(ax: plt.Axes, scenario: Scenario, reference: bool = True,
               paths: Sequence[np.ndarray] = ()) -> None:
    """Workspace box, obstacle discs and one period of reference points on ``ax``;
    the view holds the workspace and every state array (n, ≥2) in ``paths``."""
    x0, x1, y0, y1 = scenario.workspace
    ax.add_patch(Rectangle((x0, y0), x1 - x0, y1 - y0, fill=False, lw=1.2, ec="0.3"))
    for ob in scenario.obstacles:
        ax.add_patch(Circle(ob.center, ob.radius, color="0.45", alpha=0.8, zorder=2))
    if reference:
        r = scenario.reference_table
        ax.plot(r[:, 0], r[:, 1], ".", ms=3, color="tab:red", alpha=0.6, label="reference", zorder=3)
    pts = np.vstack([np.array([[x0, y0], [x1, y1]])] + [np.asarray(p)[:, :2] for p in paths])
    (lx, ly), (hx, hy) = pts.min(axis=0), pts.max(axis=0)
    pad = 0.05 * max(hx - lx, hy - ly)
    ax.set_xlim(lx - pad, hx + pad)
    ax.set_ylim(ly - pad, hy + pad)
    ax.set_aspect("equal")
    ax.set_xlabel("x [m]")
    ax.set_ylabel("y [m]")


def draw_path(ax: plt.Axes, result: SimResult, color: str | None = None, label: str | None = None) -> None:
    """The run's path with the robot drawn as a triangle at start and end."""
    s = result.states
    (line,) = ax.plot(s[:, 0], s[:, 1], "-", lw=1.4, color=color, label=label or result.controller, zorder=4)
    for state, face in ((s[0], "white"), (s[-1], line.get_color())):
        ax.add_patch(Polygon(robot_triangle(state), closed=True, fc=face, ec=line.get_color(), lw=1.2, zorder=5))


def _title(result: SimResult) -> str:
    m = result.metrics
    return (f"{result.controller}, seed {result.seed}: aligned error {m['aligned']['error_trans']:.1f} m, "
            f"collisions {m['collisions']}")


def plot_trajectory(scenario: Scenario, results: SimResult | Sequence[SimResult], title: str | None = None,
                    ax: plt.Axes | None = None, labels: Sequence[str] | None = None) -> plt.Figure:
    """Trajectory figure: workspace, discs, reference, one path per result (legend: ``labels``,
    default the controller names)."""
    results = [results] if isinstance(results, SimResult) else list(results)
    fig = ax.figure if ax is not None else plt.figure(figsize=(6.4, 6.4))
    ax = ax or fig.add_subplot()
    draw_scene(ax, scenario, paths=[r.states for r in results])
    for r, label in zip(results, labels or [r.controller for r in results]):
        draw_path(ax, r, label=label)
    ax.legend(loc="upper right", fontsize=8)
    ax.set_title(title or (_title(results[0]) if len(results) == 1 else "trajectories"), fontsize=9)
    return fig


def tracking_errors(scenario: Scenario, result: SimResult) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Time (s), position error (m) and |heading error| (rad), each (N+1,), at steps 0..N."""
    e = result.states - result.refs
    return np.arange(len(e)) * scenario.dt, np.linalg.norm(e[:, :2], axis=1), np.abs(wrap(e[:, 2]))


def plot_errors(scenario: Scenario, results: SimResult | Sequence[SimResult]) -> plt.Figure:
    """Position and heading error against time, one line per result."""
    results = [results] if isinstance(results, SimResult) else list(results)
    fig, (a1, a2) = plt.subplots(2, 1, figsize=(8, 5), sharex=True)
    for r in results:
        t, ep, eth = tracking_errors(scenario, r)
        a1.plot(t, ep, lw=1.1, label=r.controller)
        a2.plot(t, eth, lw=1.1, label=r.controller)
    a1.set_ylabel("‖p − r‖ [m]")
    a2.set_ylabel("|θ − α| [rad]")
    a2.set_xlabel("time [s]")
    a1.legend(fontsize=8)
    a1.grid(alpha=0.3)
    a2.grid(alpha=0.3)
    fig.suptitle("tracking errors", fontsize=10)
    fig.tight_layout()
    return fig


def save_gif(scenario: Scenario, result: SimResult, path: str | Path, fps: int = 12, every: int = 2) -> Path:
    """Animate the run (every ``every``-th step) to a GIF with Pillow; returns the path."""
    path = Path(path)
    fig = plt.figure(figsize=(5, 5), dpi=80)
    ax = fig.add_subplot()
    draw_scene(ax, scenario, paths=[result.states])
    s, r = result.states, result.refs
    (trail,) = ax.plot([], [], "-", color="tab:blue", lw=1.4, zorder=4)
    (target,) = ax.plot([], [], "o", color="tab:red", ms=6, zorder=5)
    robot = Polygon(robot_triangle(s[0]), closed=True, fc="tab:blue", ec="k", zorder=6)
    ax.add_patch(robot)
    label = ax.set_title("", fontsize=9)
    frames = range(0, len(s), max(1, int(every)))

    def draw(k: int):
        trail.set_data(s[: k + 1, 0], s[: k + 1, 1])
        target.set_data([r[k, 0]], [r[k, 1]])
        robot.set_xy(robot_triangle(s[k]))
        label.set_text(f"{result.controller}  t = {k * scenario.dt:.1f} s")
        return trail, target, robot, label

    anim = FuncAnimation(fig, draw, frames=frames, blit=False)
    anim.save(path, writer=PillowWriter(fps=fps))
    plt.close(fig)
    return path
