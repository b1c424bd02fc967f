"""The variable layout of CEC's NLP, by name: stage-ordered (x_0, u_0[, s_0], x_1, …, x_T),
x_k (3,) the state, u_k (2,) the control (v, ω), s_k (m,) the slacks of stage k's path
rows, one per point they read (:func:`~trajtrack.controllers.cec_nlp.row_points`). Every index
into a solution or a guess goes through it."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np


@dataclass(frozen=True)
class Layout:
    """The layout of a T-stage NLP (``horizon`` T, ``slack_points`` the points whose rows
    have a slack, in the order of their slacks; empty: hard rows)."""

    horizon: int
    slack_points: tuple[str, ...]

    @property
    def n_slacks(self) -> int:
        """m, the slacks a stage."""
        return len(self.slack_points)

    @property
    def nu(self) -> int:
        """Inputs per stage: (v, ω) and the m slacks."""
        return 2 + self.n_slacks

    @property
    def stride(self) -> int:
        """Variables per stage: the state and the inputs."""
        return 3 + self.nu

    @property
    def size(self) -> int:
        """All variables: T stages and x_T."""
        return self.horizon * self.stride + 3

    def state(self, k: int) -> slice:
        """x_k, k = 0..T."""
        return slice(k * self.stride, k * self.stride + 3)

    def control(self, k: int) -> slice:
        """u_k = (v_k, ω_k), k = 0..T−1."""
        return slice(k * self.stride + 3, k * self.stride + 5)

    def inputs(self, k: int) -> slice:
        """u_k and s_k."""
        return slice(k * self.stride + 3, (k + 1) * self.stride)

    def speed(self, k: int) -> int:
        """The index of v_k."""
        return k * self.stride + 3

    def slacks(self, w: np.ndarray) -> np.ndarray:
        """s_0..s_{T−1} of a solution, (T, m)."""
        return w[:self.horizon * self.stride].reshape(self.horizon, self.stride)[:, 5:]

    def stages(self, w: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """The states (T+1, 3) and the controls (T, 2) of a solution."""
        body = w[:self.horizon * self.stride].reshape(self.horizon, self.stride)
        return np.concatenate([body[:, :3], w[None, -3:]]), body[:, 3:5].copy()

    def uniform(self, state: np.ndarray, v: float, omega: float, slack: float) -> np.ndarray:
        """Every x_k = state, every u_k = (v, ω), every slack ``slack``."""
        stage = np.concatenate([state, [v, omega], [slack] * self.n_slacks])
        return np.tile(stage, self.horizon + 1)[:self.size]
