"""Quadratic running cost r(x, u) = x^T Q x + u^T R u and its greedy control."""

from __future__ import annotations

from dataclasses import dataclass
from typing import TYPE_CHECKING, Any

import numpy as np

from adpkit._typing import ArrayLike, FloatArray
from adpkit._validation import check_last_axis
from adpkit.costs.base import StateQuadraticCost


@dataclass(frozen=True, eq=False)
class QuadraticCost(StateQuadraticCost):
    """r(x, u) = x^T Q x + u^T R u with Q >= 0 and R > 0 (symmetric).

    Parameters
    ----------
    Q : (n, n) symmetric positive semidefinite state weight
    R : (m, m) symmetric positive definite input weight (a scalar is taken as 1x1)
    """

    if TYPE_CHECKING:
        # See StateQuadraticCost: array-like in, FloatArray attributes after __post_init__.
        def __init__(self, Q: ArrayLike, R: ArrayLike) -> None: ...

    def input_cost(self, u: ArrayLike) -> FloatArray:
        """W(u) = u^T R u, shape (...)."""
        u = np.asarray(u, dtype=float)
        check_last_axis("u", u, self.n_inputs)
        return np.einsum("...i,ij,...j->...", u, self.R, u)

    def input_cost_gradient(self, u: ArrayLike) -> FloatArray:
        """dW/du = 2 R u (R symmetric), shape (..., m)."""
        u = np.asarray(u, dtype=float)
        return 2.0 * u @ self.R

    def greedy_control(self, g: ArrayLike, dVdx: ArrayLike) -> FloatArray:
        """u = -1/2 R^{-1} g^T dV/dx (CT HJB minimizer; DT with dV evaluated at x+).

        g : (..., n, m), dVdx : (..., n) -> u : (..., m)
        """
        gT_dV = np.einsum("...ij,...i->...j", np.asarray(g, float), np.asarray(dVdx, float))
        return -0.5 * self.solve_R(gT_dV)

    def casadi_greedy_control(self, g: Any, dVdx: Any) -> Any:
        """The greedy control as a CasADi expression: g SX (n, m), dVdx SX (n, 1) -> (m, 1)."""
        from adpkit._casadi import require_casadi

        ca = require_casadi()
        return -0.5 * ca.solve(ca.DM(self.R), g.T @ dVdx)
