"""Feature maps phi(x) with analytic Jacobians."""

from adpkit.bases.base import Basis
from adpkit.bases.neural import GaussianRBFBasis, SigmoidLayerBasis
from adpkit.bases.polynomial import PolynomialBasis, QuadraticBasis, monomial_exponents

__all__ = [
    "Basis",
    "GaussianRBFBasis",
    "PolynomialBasis",
    "QuadraticBasis",
    "SigmoidLayerBasis",
    "monomial_exponents",
]
