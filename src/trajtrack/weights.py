"""The cost weights of the stage cost (docs/problem.md §3), a frozen, validated value."""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

from . import validation as check

HEADING_COSTS = ("1-cos", "(1-cos)^2")


@dataclass(frozen=True)
class Weights:
    """Stage cost p̃ᵀ diag(Q) p̃ + q·h(θ̃) + uᵀ diag(R) u, discount γ (docs/problem.md §3).

    ``heading_cost`` is "1-cos" (h = 1 − cos θ̃) or "(1-cos)^2" (the original report's form).
    """

    Q: tuple[float, float] = (4.0, 4.0)
    q: float = 2.0
    R: tuple[float, float] = (0.1, 0.1)
    gamma: float = 0.95
    heading_cost: str = "1-cos"

    def __post_init__(self) -> None:
        Q, R = check.vector("weights.Q", self.Q, 2, check.weight), check.vector("weights.R", self.R, 2, check.weight)
        check.set_fields(self, Q=Q, R=R, q=check.weight("weights.q", self.q),
                         gamma=check.number("weights.gamma", self.gamma, 0.0, 1.0, True, True),
                         heading_cost=check.one_of("weights.heading_cost", self.heading_cost, HEADING_COSTS))

    @classmethod
    def from_dict(cls, data: dict[str, Any], base: "Weights", where: str = "weights") -> "Weights":
        """``base`` with the keys of the TOML table ``where`` changed."""
        return check.from_table(cls, data, where, base)

    def to_dict(self) -> dict[str, Any]:
        """The TOML form of these weights."""
        return {"Q": list(self.Q), "q": self.q, "R": list(self.R), "gamma": self.gamma,
                "heading_cost": self.heading_cost}
