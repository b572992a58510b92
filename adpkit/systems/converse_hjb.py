"""The converse-HJB benchmark of Vamvoudakis & Lewis (Automatica 46 (2010) 878-888, example 2).

State x in R^2, input u in R:

    xdot = f(x) + g(x) u,
    f(x) = [-x1 + x2, -0.5 x1 - 0.5 x2 (1 - (cos(2 x1) + 2)^2)],
    g(x) = [0, cos(2 x1) + 2]^T,

with Q(x) = x^T x and R = 1. The dynamics were built ("converse HJB") so that the optimal value is
known in closed form:

    V*(x) = 0.5 x1^2 + x2^2,   u*(x) = -1/2 R^{-1} g^T dV*/dx = -(cos(2 x1) + 2) x2,

so in the quadratic basis [x1^2, x1 x2, x2^2] the optimal critic weights are [0.5, 0, 1].
Check: dV*/dx^T f + Q - 1/4 dV*/dx^T g R^{-1} g^T dV*/dx = 0 identically (see the tests).
Equilibrium x = 0, open-loop unstable: the linearization [[-1, 1], [-0.5, 4]] has the
eigenvalues 3.90 and -0.90, so u = 0 is not a stabilizing initial control.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from adpkit._typing import FloatArray
from adpkit.systems.base import ContinuousTimeSystem, as_state, zeros_like_state

OPTIMAL_WEIGHTS = np.array([0.5, 0.0, 1.0])
"""V* in the quadratic basis [x1^2, x1 x2, x2^2] (QuadraticBasis(2), order "lex")."""


@dataclass(frozen=True)
class ConverseHJBSystem(ContinuousTimeSystem):
    """Vamvoudakis-Lewis converse-HJB system with known V* = 0.5 x1^2 + x2^2 (Q = I, R = 1)."""

    n_states: int = 2
    n_inputs: int = 1

    def f(self, x: FloatArray) -> FloatArray:
        x = as_state(x)
        x1, x2 = x[..., 0], x[..., 1]
        h = 1.0 - (np.cos(2 * x1) + 2.0) ** 2
        return np.stack([-x1 + x2, -0.5 * x1 - 0.5 * x2 * h], axis=-1)

    def g(self, x: FloatArray) -> FloatArray:
        x = as_state(x)
        out = zeros_like_state(x, (2, 1))
        out[..., 1, 0] = np.cos(2 * x[..., 0]) + 2.0
        return out

    def f_jacobian(self, x: FloatArray) -> FloatArray:
        x = np.asarray(x, dtype=float)
        x1, x2 = x[..., 0], x[..., 1]
        c2 = np.cos(2 * x1) + 2.0
        J = np.zeros(x.shape[:-1] + (2, 2))
        J[..., 0, 0] = -1.0
        J[..., 0, 1] = 1.0
        # d/dx1 [-0.5 x2 (1 - c2^2)] = -0.5 x2 * (-2 c2 * (-2 sin 2x1)) = -2 x2 c2 sin(2 x1)
        J[..., 1, 0] = -0.5 - 2.0 * x2 * c2 * np.sin(2 * x1)
        J[..., 1, 1] = -0.5 * (1.0 - c2**2)
        return J

    def optimal_value(self, x: FloatArray) -> FloatArray:
        """V*(x) = 0.5 x1^2 + x2^2, shape (...)."""
        x = np.asarray(x, dtype=float)
        return 0.5 * x[..., 0] ** 2 + x[..., 1] ** 2

    def optimal_value_gradient(self, x: FloatArray) -> FloatArray:
        """dV*/dx = [x1, 2 x2], shape (..., 2)."""
        x = np.asarray(x, dtype=float)
        return np.stack([x[..., 0], 2.0 * x[..., 1]], axis=-1)

    def optimal_control(self, x: FloatArray) -> FloatArray:
        """u*(x) = -(cos(2 x1) + 2) x2, shape (..., 1)."""
        x = np.asarray(x, dtype=float)
        return (-(np.cos(2 * x[..., 0]) + 2.0) * x[..., 1])[..., None]
