"""Pictures of runs and studies, for reports and papers: trajectories on the workspace
(small multiples past two controllers), errors against time, step times, each metric per
variant with its interval, a tuning search's trials, animations.

Every figure gives a controller the same colour (:func:`colors`), draws the reference as
a thin dashed black line above the paths, and names every marker in its legend. The map
shows the workspace, never more: a run that leaves it is clipped at the view, and crosses
on the border mark where it left. :func:`save_figure` writes PNG, PDF or SVG.
"""

from .animation import PIXELS, save_gif
from .runs import plot_errors, plot_timing, plot_trajectories, plot_trajectory, run_title, tracking_errors
from .scene import collision_steps, draw_path, draw_robot, draw_scene, exit_steps, plot_map, robot_triangle
from .style import DPI, FORMATS, color_of, colors, legend_handles, plt, render, save_figure
from .sweep import SWEEP_METRICS, plot_sweep, plot_trials

__all__ = ["DPI", "FORMATS", "PIXELS", "SWEEP_METRICS", "collision_steps", "color_of", "colors", "draw_path", "draw_robot",
           "draw_scene", "exit_steps", "legend_handles", "plot_errors", "plot_map", "plot_sweep", "plot_timing",
           "plot_trajectories", "plot_trajectory", "plot_trials", "plt", "render", "robot_triangle", "run_title",
           "save_figure", "save_gif", "tracking_errors"]
