"""A Gymnasium environment of the tracking problem, registered as ``trajtrack/Tracking-v0``.

Observation (4,) float64: the error state (p̃x, p̃y in m, θ̃ in rad) and the phase of the
reference (k mod period) / period ∈ [0, 1). Action (2,): (v, ω) in a Box of U, two real
numbers (:func:`trajtrack.controllers.base.control`), finite; one outside U is clipped
into it. Reward: minus the stage cost of the scenario's weights. Terminated on an unsafe
step (the robot's centre in an obstacle grown by the robot's radius, or outside the
workspace). The robot moves as the scenario's plant. Episodes are truncated by the
environment itself after ``scenario.steps`` steps, whichever scenario ``gym.make`` or
:func:`make` is given (registered without a fixed ``max_episode_steps``; one passed to
``gym.make`` adds Gymnasium's TimeLimit, which can only cut an episode shorter). The
noise of a run seeded by ``reset(seed=s)`` equals that of ``simulate(..., seed=s)``;
``info`` carries the step index ``t`` and the world ``state`` so a trajtrack controller
can act on it.
"""

from __future__ import annotations

from typing import Any

import gymnasium as gym
import numpy as np
from gymnasium import spaces

from . import validation as check
from .controllers.base import check_scenario, control
from .dynamics import to_error
from .errors import ConfigError
from .plants import make_plant
from .problem import stage_cost, unsafe_positions
from .scenario import Scenario

ENV_ID = "trajtrack/Tracking-v0"


class TrackingEnv(gym.Env):
    """The closed loop of :func:`trajtrack.simulate` as a Gymnasium environment."""

    metadata = {"render_modes": ["rgb_array"], "render_fps": 10}

    def __init__(self, scenario: Scenario | None = None, noise: bool = True, render_mode: str | None = None) -> None:
        self.scenario = Scenario.default() if scenario is None else check_scenario(scenario)
        self.noise = check.boolean("noise", noise)
        if render_mode is not None:
            check.one_of("render_mode", render_mode, self.metadata["render_modes"])
        self.render_mode = render_mode
        sc = self.scenario
        x0, x1, y0, y1 = sc.workspace
        span = 2.0 * max(x1 - x0, y1 - y0)
        self.observation_space = spaces.Box(
            low=np.array([-span, -span, -np.pi, 0.0]), high=np.array([span, span, np.pi, 1.0]), dtype=np.float64)
        self.action_space = spaces.Box(low=sc.u_min, high=sc.u_max, dtype=np.float64)
        self._sigma = np.asarray(sc.sigma)
        self.t = 0
        self.state = np.asarray(sc.x0, dtype=float)
        self._plant = make_plant(sc)
        self._path: list[np.ndarray] = []
        self._ended = False

    def _obs(self) -> np.ndarray:
        sc = self.scenario
        e = to_error(self.state, sc.ref(self.t))
        span = self.observation_space.high[0]
        return np.array([np.clip(e[0], -span, span), np.clip(e[1], -span, span), e[2],
                         (self.t % sc.period_steps) / sc.period_steps])

    def _info(self) -> dict[str, Any]:
        return {"t": self.t, "state": self.state.copy(), "reference": self.scenario.ref(self.t).copy()}

    def reset(self, *, seed: int | None = None, options: dict[str, Any] | None = None):
        """A new episode, its noise drawn from ``seed`` (an integer >= 0, or None); ``options``
        (None or a dict) are not used."""
        if seed is not None:
            seed = check.integer("seed", seed, 0, check.MOST_SEED)
        if options is not None:
            check.instance("options", options, dict, "a dict or None")
        super().reset(seed=seed)
        self.t = 0
        self.state = self._plant.reset(self.scenario.x0)
        self._path = [self.state.copy()]
        self._ended = False
        return self._obs(), self._info()

    def step(self, action):
        """One step. An action that is not two real finite numbers (an int or float array of
        shape (2,), or a sequence of two ints or floats) raises ConfigError (a ValueError)
        naming ``action`` and leaves the state as it was; stepping an ended episode
        (terminated or truncated) raises RuntimeError (call ``reset()``)."""
        if self._ended:
            raise RuntimeError("step() after the episode ended: call reset() first")
        sc = self.scenario
        a = control(action, "action")
        if not np.all(np.isfinite(a)):
            raise ConfigError("action", f"must be finite, got {check.shown(a.tolist())}")
        u = np.clip(a, sc.u_min, sc.u_max)
        reward = -float(stage_cost(to_error(self.state, sc.ref(self.t)), u, sc.weights))
        w = self.np_random.standard_normal(3) * self._sigma if self.noise else None
        self.state = self._plant.step(u, w)
        self.t += 1
        self._path.append(self.state.copy())
        terminated = bool(unsafe_positions(sc, self.state[:2]))
        truncated = not terminated and self.t >= sc.steps
        self._ended = terminated or truncated
        return self._obs(), reward, terminated, truncated, self._info()

    def render(self):
        if self.render_mode != "rgb_array":
            return None
        from . import plots

        fig = plots.plt.figure(figsize=(4, 4), dpi=80)
        ax = fig.add_subplot()
        path = np.array(self._path)
        plots.draw_scene(ax, self.scenario)
        ax.plot(path[:, 0], path[:, 1], "-", color="tab:blue")
        plots.draw_robot(ax, self.scenario, self.state, "tab:blue")
        fig.canvas.draw()
        img = np.asarray(fig.canvas.buffer_rgba())[..., :3].copy()
        plots.plt.close(fig)
        return img


def register() -> None:
    """Register ``trajtrack/Tracking-v0`` with Gymnasium (idempotent), without a fixed
    ``max_episode_steps``: the environment truncates at its scenario's steps."""
    if ENV_ID not in gym.registry:
        gym.register(id=ENV_ID, entry_point="trajtrack.envs:TrackingEnv")


def make(scenario: Scenario | None = None, noise: bool = True, **kwargs: Any) -> gym.Env:
    """``gym.make`` of the environment for ``scenario`` (default: the default scenario),
    its episodes truncated after ``scenario.steps`` steps; ``kwargs`` go to ``gym.make``."""
    return gym.make(ENV_ID, scenario=scenario, noise=noise, **kwargs)


register()
