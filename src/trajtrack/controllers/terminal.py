"""CEC's terminal cost, pluggable (as do-mpc's ``set_objective(mterm, lterm)``): what
stands in for the discounted tail Σ_{k≥T} γ^k ℓ after the horizon. CEC's own is
:class:`QuadraticTerminal`; the hybrid's is GPI's value
(:class:`~trajtrack.controllers.hybrid.ValueTerminal`)."""

from __future__ import annotations

from typing import Any

import casadi as ca
import numpy as np

from ..problem import state_cost
from ..scenario import Weights


class TerminalCost:
    """A terminal cost: :meth:`prepare` before each build, :meth:`problem` to close the NLP
    and :meth:`parameters` at each step."""

    def prepare(self, compiled: bool) -> None:
        """Get ready for a build on compiled code (``compiled``) or on CasADi's virtual
        machine (here: nothing)."""

    def problem(self, w: ca.SX, p: ca.SX, J: ca.SX, g: ca.SX, e_T: ca.SX, discount: float) -> dict[str, Any]:
        """The nlpsol problem {"x", "p", "f", "g"} from the variables w, the parameters p,
        the stages' cost J, the rows g and the terminal error e_T = x_T − r_T (3,), with
        the tail discounted by ``discount`` = γ^T; its own parameters go after p."""
        raise NotImplementedError

    def parameters(self, t: int) -> np.ndarray:
        """Its parameters at step t (after the stages'; here none)."""
        return np.empty(0)


class QuadraticTerminal(TerminalCost):
    """γ^T·w_T·(p̃_Tᵀ Q p̃_T + q h(θ̃_T)), ``weight`` w_T, in ``weights``."""

    def __init__(self, weight: float, weights: Weights) -> None:
        self.weight, self.weights = weight, weights

    def cost(self, e_T: Any) -> Any:
        """w_T·(p̃_Tᵀ Q p̃_T + q h(θ̃_T)) of the terminal error e_T (3,), SX or MX."""
        return self.weight * state_cost(e_T, self.weights, ca.cos)

    def problem(self, w: ca.SX, p: ca.SX, J: ca.SX, g: ca.SX, e_T: ca.SX, discount: float) -> dict[str, Any]:
        return {"x": w, "p": p, "f": J + discount * self.cost(e_T), "g": g}
