"""The map and a run on it: workspace, obstacles and reference; the robot; a path with its
robot body every few steps, its start, end, collisions and exits marked.

The map always shows the workspace (and reference and obstacles), never more: a run that
leaves the workspace is clipped at the view, and crosses on the border mark where it left."""

from __future__ import annotations

import numpy as np
from matplotlib.patches import Circle, Polygon, Rectangle

from ..problem import in_collision, outside_workspace
from ..scenario import Scenario
from ..shapes import Disc
from ..simulate import SimResult
from .style import BODY_ALPHA, MARKERS, REFERENCE, color_of, plt

ROBOT_SIZE = 0.22  # m, length of the drawn triangle
BODIES = 16        # robot bodies drawn along a path (where the robot has a radius)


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
    """Workspace box, obstacles and one period of the reference (a thin dashed black line
    with dots, above the paths) on ``ax``, the view fixed to them (see :func:`draw_path`)."""
    x0, x1, y0, y1 = scenario.workspace
    ax.add_patch(Rectangle((x0, y0), x1 - x0, y1 - y0, fill=False, lw=1.2, ec="0.3"))
    pts = [np.array([[x0, y0], [x1, y1]]), scenario.reference_table[:, :2]]
    for ob in scenario.obstacles:
        patch = Circle(ob.center, ob.radius) if isinstance(ob, Disc) else Polygon(ob.outline(), closed=True)
        patch.set(color="0.6", alpha=0.8, zorder=2)
        ax.add_patch(patch)
        x_lo, x_hi, y_lo, y_hi = ob.bounds()
        pts.append(np.array([[x_lo, y_lo], [x_hi, y_hi]]))
    if reference:
        r = scenario.reference_table
        ax.plot(r[:, 0], r[:, 1], label="reference", **REFERENCE)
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


def collision_steps(scenario: Scenario, states: np.ndarray) -> np.ndarray:
    """The steps t in 1..N whose sample p_t lies in an obstacle grown by the robot's radius
    (what the ``collisions`` metric counts), for states (N+1, ≥ 2)."""
    return 1 + np.flatnonzero(in_collision(scenario, np.asarray(states)[1:, :2]))


def draw_bodies(ax: plt.Axes, scenario: Scenario, states: np.ndarray, color: str, count: int = BODIES) -> None:
    """The robot's body (a translucent disc of its radius) at about ``count`` steps along the path."""
    every = max(1, len(states) // count)
    for p in states[::every, :2]:
        ax.add_patch(Circle(tuple(p), scenario.robot_radius, fc=color, ec="none", alpha=BODY_ALPHA, zorder=3))


def draw_path(ax: plt.Axes, scenario: Scenario, result: SimResult, color: str | None = None,
              label: str | None = None) -> set[str]:
    """The run's path in ``color`` (default :func:`~trajtrack.plots.style.color_of` of
    ``label``, default the controller's name), the robot at start and end, its body along the path
    where it has a radius, an X at each collision, and a cross on the border where it leaves
    the workspace (the first with its time). Returns the marker kinds drawn (for the legend)."""
    s, label = result.states, label or result.controller
    color = color or color_of(label)
    ax.plot(s[:, 0], s[:, 1], "-", lw=1.4, color=color, label=label, zorder=4)
    draw_robot(ax, scenario, s[0], "white", color)
    draw_robot(ax, scenario, s[-1], color)
    kinds = {"start", "end"}
    if scenario.robot_radius > 0:
        draw_bodies(ax, scenario, s, color)
        kinds.add("body")
    hits = collision_steps(scenario, s)
    if len(hits):
        ax.plot(s[hits, 0], s[hits, 1], ls="none", gid="collision", zorder=7,
                **{**MARKERS["collision"], "mfc": color, "label": "_collision"})
        kinds.add("collision")
    x0, x1, y0, y1 = scenario.workspace
    for n, k in enumerate(exit_steps(scenario, s)):
        p = np.clip(s[k, :2], [x0, y0], [x1, y1])
        ax.plot(*p, ls="none", gid="exit", zorder=7, **{**MARKERS["exit"], "color": color, "label": "_exit"})
        kinds.add("exit")
        if n == 0:
            ax.annotate(f"leaves at {k * scenario.dt:g} s", p, xytext=(4, 4), textcoords="offset points",
                        fontsize=7, color=color, zorder=7)
    return kinds


def plot_map(scenario: Scenario, path: np.ndarray | None = None, title: str = "", label: str = "path") -> plt.Figure:
    """The map (workspace, obstacles, reference), its start, and a point ``path`` (N+1, 2) if given."""
    fig, ax = plt.subplots(figsize=(6, 6))
    draw_scene(ax, scenario)
    if path is not None:
        ax.plot(*np.asarray(path).T, "-", lw=1.0, color="tab:blue", label=label, zorder=4)
    draw_robot(ax, scenario, np.asarray(scenario.x0), "tab:green")
    ax.set_title(title)
    ax.legend(loc="upper right", fontsize=8)
    return fig
