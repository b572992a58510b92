"""Running costs Q(x) + W(u): quadratic (and, in later modules, tanh-saturated and game costs)."""

from adpkit.costs.quadratic import QuadraticCost

__all__ = ["QuadraticCost"]
