"""RTAC / TORA benchmark (Bupp, Bernstein & Coppola 1998; seed-spec S1-08).

Dimensionless equations of motion (translational oscillator with a rotational actuator):

    xi'' + xi = eps (theta'^2 sin theta - theta'' cos theta) + w
    theta''   = -eps xi'' cos theta + u

State x = [xi, xi', theta, theta'] = [r, r', theta, theta'], control u (torque), disturbance
d = w (force on the cart). Solving the two coupled equations for (xi'', theta'') gives, with
D(x3) = 1 - eps^2 cos^2 x3,

    f(x) = [x2, (-x1 + eps x4^2 sin x3) / D, x4, eps cos x3 (x1 - eps x4^2 sin x3) / D]
    g(x) = [0, -eps cos x3 / D, 0, 1 / D]
    k(x) = [0, 1 / D, 0, -eps cos x3 / D]

Parameters: eps = m e / sqrt((I + m e^2)(M + m)), 0.2 in the seed (dimensionless).
Equilibrium: x = 0, u = 0. Known optimal solution: none in closed form; the game ARE of the
linearization is the LQ reference (S1-08). Reference: Int. J. Robust Nonlinear Control 8:307-310.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from adpkit._typing import FloatArray
from adpkit.errors import InvalidParameterError
from adpkit.systems.base import ContinuousTimeSystem, as_state


@dataclass(frozen=True)
class RTAC(ContinuousTimeSystem):
    """Rotational/translational actuator benchmark, xdot = f(x) + g(x) u + k(x) d."""

    eps: float = 0.2
    n_states: int = 4
    n_inputs: int = 1
    n_disturbances: int = 1

    def __post_init__(self) -> None:
        if not 0.0 <= self.eps < 1.0:
            raise InvalidParameterError(f"eps must lie in [0, 1), got {self.eps}")

    def _D(self, x: FloatArray) -> FloatArray:
        return 1.0 - self.eps**2 * np.cos(x[..., 2]) ** 2

    def f(self, x: FloatArray) -> FloatArray:
        x = as_state(x)
        e, D = self.eps, self._D(x)
        x1, x2, x3, x4 = np.moveaxis(x, -1, 0)
        s, c = np.sin(x3), np.cos(x3)
        return np.stack(
            [x2, (-x1 + e * x4**2 * s) / D, x4, e * c * (x1 - e * x4**2 * s) / D], axis=-1
        )

    def g(self, x: FloatArray) -> FloatArray:
        x = as_state(x)
        e, D = self.eps, self._D(x)
        z = np.zeros_like(D)
        return np.stack([z, -e * np.cos(x[..., 2]) / D, z, 1.0 / D], axis=-1)[..., None]

    def k(self, x: FloatArray) -> FloatArray:
        x = as_state(x)
        e, D = self.eps, self._D(x)
        z = np.zeros_like(D)
        return np.stack([z, 1.0 / D, z, -e * np.cos(x[..., 2]) / D], axis=-1)[..., None]

    def f_jacobian(self, x: FloatArray) -> FloatArray:
        """Analytic df/dx, shape (..., 4, 4)."""
        x = np.asarray(x, dtype=float)
        e, D = self.eps, self._D(x)
        x1, x2, x3, x4 = np.moveaxis(x, -1, 0)
        s, c = np.sin(x3), np.cos(x3)
        dD3 = 2 * e**2 * c * s  # dD/dx3
        N2 = -x1 + e * x4**2 * s  # f2 = N2 / D
        N4 = e * c * (x1 - e * x4**2 * s)  # f4 = N4 / D
        dN4_3 = -e * s * (x1 - e * x4**2 * s) - e**2 * c**2 * x4**2
        J = np.zeros(x.shape + (4,))
        J[..., 0, 1] = 1.0
        J[..., 1, 0] = -1.0 / D
        J[..., 1, 2] = e * x4**2 * c / D - N2 * dD3 / D**2
        J[..., 1, 3] = 2 * e * x4 * s / D
        J[..., 2, 3] = 1.0
        J[..., 3, 0] = e * c / D
        J[..., 3, 2] = dN4_3 / D - N4 * dD3 / D**2
        J[..., 3, 3] = -2 * e**2 * c * x4 * s / D
        return J

    def linearization(self) -> tuple[FloatArray, FloatArray, FloatArray]:
        """(A, B, E) of the linearization at x = 0."""
        e = self.eps
        D0 = 1.0 - e**2
        A = np.array([[0, 1, 0, 0], [-1 / D0, 0, 0, 0], [0, 0, 0, 1], [e / D0, 0, 0, 0]])
        B = np.array([[0.0], [-e / D0], [0.0], [1 / D0]])
        E = np.array([[0.0], [1 / D0], [0.0], [-e / D0]])
        return A, B, E
