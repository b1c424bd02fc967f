"""Animations: one run, or several controllers' runs together on the same map, as a GIF
legible at its full size (800 px, fonts of 12–15 pt)."""

from __future__ import annotations

from pathlib import Path
from typing import Iterator, Mapping

import numpy as np
from PIL import Image

from ..fileio import replacing
from ..scenario import Scenario
from ..simulate import SimResult
from .scene import draw_robot, draw_scene, robot_triangle
from .style import colors, plt

PIXELS = 800   # width and height of an animation


def _actor(ax: plt.Axes, scenario: Scenario, name: str, result: SimResult, color: str):
    """A run's moving parts (trail, robot triangle, body circle or None) in ``color``."""
    (trail,) = ax.plot([], [], "-", color=color, lw=2.0, zorder=4, label=name)
    robot, body = draw_robot(ax, scenario, result.states[0], color, zorder=6)
    return result.states, trail, robot, body


def _figure(scenario: Scenario, pixels: int) -> tuple[plt.Figure, plt.Axes]:
    """A square figure of ``pixels`` px with the map and fonts sized to be read at that size."""
    fig = plt.figure(figsize=(8, 8), dpi=pixels / 8)
    ax = fig.add_axes((0.1, 0.07, 0.87, 0.8))
    draw_scene(ax, scenario)
    ax.tick_params(labelsize=12)
    ax.xaxis.label.set_fontsize(13)
    ax.yaxis.label.set_fontsize(13)
    return fig, ax


def save_gif(scenario: Scenario, runs: SimResult | Mapping[str, SimResult], path: str | Path, fps: int = 12,
             every: int = 2, pixels: int = PIXELS) -> Path:
    """Animate one run, or several by name together (each in its controller's colour, with
    the reference point they track), every ``every``-th step, to a GIF of ``pixels`` ×
    ``pixels`` (whole or not at all); returns the path."""
    path = Path(path)
    runs = {runs.controller: runs} if isinstance(runs, SimResult) else dict(runs)
    fig, ax = _figure(scenario, pixels)
    cmap = colors(runs)
    actors = [_actor(ax, scenario, name, r, cmap[name]) for name, r in runs.items()]
    refs = next(iter(runs.values())).refs
    reference = [line for line in ax.lines if line.get_label() == "reference"]   # redrawn above the trails
    (target,) = ax.plot([], [], "o", ms=9, mfc="none", mec="k", mew=2, zorder=9, label="reference now")
    ax.legend(loc="lower center", bbox_to_anchor=(0.5, 1.0), ncol=min(len(runs) + 2, 4), fontsize=12, frameon=False)
    clock = fig.text(0.97, 0.975, "", ha="right", va="top", fontsize=15)
    first = next(iter(runs.values()))
    fig.text(0.03, 0.975, ", ".join(runs) if len(runs) > 1 else f"{first.controller}, seed {first.seed}",
             ha="left", va="top", fontsize=15)

    def draw(k: int) -> list:
        moving: list = []
        for s, trail, robot, body in actors:
            j = min(k, len(s) - 1)
            trail.set_data(s[: j + 1, 0], s[: j + 1, 1])
            robot.set_xy(robot_triangle(s[j]))
            if body is not None:
                body.set_center(tuple(s[j, :2]))
            moving += [trail, robot] + ([body] if body is not None else [])
        target.set_data([refs[k, 0]], [refs[k, 1]])
        clock.set_text(f"t = {k * scenario.dt:.1f} s")
        return moving + reference + [target, clock]

    try:
        frames = list(_frames(fig, draw, range(0, len(refs), max(1, int(every)))))
        with replacing(path) as tmp:
            frames[0].save(tmp, format="GIF", save_all=True, append_images=frames[1:], duration=round(1000 / fps),
                           loop=0)
    finally:
        plt.close(fig)
    return path


def _frames(fig: plt.Figure, draw, steps: range) -> Iterator[Image.Image]:
    """The frames of ``steps``: the still part of the figure drawn once, then for each step
    the artists ``draw(k)`` moves drawn over it (blitting), as 8-bit palette images."""
    for artist in draw(steps[0]):
        artist.set_animated(True)
    canvas = fig.canvas
    canvas.draw()
    still = canvas.copy_from_bbox(fig.bbox)
    for k in steps:
        canvas.restore_region(still)
        for artist in draw(k):
            fig.draw_artist(artist)
        rgb = np.asarray(canvas.buffer_rgba())[..., :3]
        yield Image.fromarray(rgb).quantize(colors=128, method=Image.Quantize.FASTOCTREE)
