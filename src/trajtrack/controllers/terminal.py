"""CEC's terminal cost, pluggable (as do-mpc's ``set_objective(mterm, lterm)``): what
stands in for the discounted tail Σ_{k≥T} γ^k ℓ after the horizon. Every NLP has the
quadratic γ^T·w_T·(p̃_Tᵀ Q p̃_T + q h(θ̃_T)) (w_T, Q and q NLP parameters); CEC's own
terminal, :class:`QuadraticTerminal`, is that alone; the hybrid's adds GPI's value
(:class:`~trajtrack.controllers.hybrid.ValueTerminal`)."""

from __future__ import annotations

from typing import Any

import casadi as ca
import numpy as np


class TerminalCost:
    """A terminal cost: :meth:`prepare` before each build, :meth:`problem` to close the NLP
    and :meth:`parameters` at each step."""

    def prepare(self, compiled: bool) -> None:
        """Get ready for a build on compiled code (``compiled``) or on CasADi's virtual
        machine (here: nothing)."""

    def problem(self, w: ca.SX, p: ca.SX, J: ca.SX, g: ca.SX, e_T: ca.SX, quadratic: ca.SX,
                discount: float) -> dict[str, Any]:
        """The nlpsol problem {"x", "p", "f", "g"} from the variables w, the parameters p,
        the stages' cost J, the rows g, the terminal error e_T = x_T − r_T (3,) and the
        quadratic terminal cost (discounted), its tail discounted by ``discount`` = γ^T;
        its own parameters go after p."""
        raise NotImplementedError

    def parameters(self, t: int) -> np.ndarray:
        """Its parameters at step t (after the stages'; here none)."""
        return np.empty(0)


class QuadraticTerminal(TerminalCost):
    """The quadratic terminal cost alone: CEC's."""

    def problem(self, w: ca.SX, p: ca.SX, J: ca.SX, g: ca.SX, e_T: ca.SX, quadratic: ca.SX,
                discount: float) -> dict[str, Any]:
        return {"x": w, "p": p, "f": J + quadratic, "g": g}
