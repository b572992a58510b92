"""Running costs Q(x) + W(u): quadratic and tanh-saturated."""

from adpkit.costs.base import StateQuadraticCost
from adpkit.costs.quadratic import QuadraticCost
from adpkit.costs.saturated import TanhSaturatedCost

__all__ = ["QuadraticCost", "StateQuadraticCost", "TanhSaturatedCost"]
