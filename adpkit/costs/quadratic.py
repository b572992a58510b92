"""Quadratic running cost r(x, u) = x^T Q x + u^T R u and its greedy control."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import scipy.linalg as sla

from adpkit._typing import ArrayLike, FloatArray
from adpkit._validation import as_symmetric, check_last_axis, check_psd


@dataclass(frozen=True, eq=False)
class QuadraticCost:
    """r(x, u) = x^T Q x + u^T R u with Q >= 0 and R > 0 (symmetric).

    Parameters
    ----------
    Q : (n, n) symmetric positive semidefinite state weight
    R : (m, m) symmetric positive definite input weight (a scalar is taken as 1x1)
    """

    Q: FloatArray
    R: FloatArray

    def __post_init__(self) -> None:
        Q = as_symmetric("Q", self.Q)
        R = as_symmetric("R", self.R)
        check_psd("Q", Q, strict=False)
        check_psd("R", R, strict=True)
        object.__setattr__(self, "Q", Q)
        object.__setattr__(self, "R", R)
        object.__setattr__(self, "_R_chol", sla.cho_factor(R))

    @property
    def n_states(self) -> int:
        return self.Q.shape[0]

    @property
    def n_inputs(self) -> int:
        return self.R.shape[0]

    def state_cost(self, x: ArrayLike) -> FloatArray:
        """Q(x) = x^T Q x, shape (...)."""
        x = np.asarray(x, dtype=float)
        check_last_axis("x", x, self.n_states)
        return np.einsum("...i,ij,...j->...", x, self.Q, x)

    def input_cost(self, u: ArrayLike) -> FloatArray:
        """W(u) = u^T R u, shape (...)."""
        u = np.asarray(u, dtype=float)
        check_last_axis("u", u, self.n_inputs)
        return np.einsum("...i,ij,...j->...", u, self.R, u)

    def stage(self, x: ArrayLike, u: ArrayLike) -> FloatArray:
        """r(x, u) = Q(x) + W(u), shape (...)."""
        return self.state_cost(x) + self.input_cost(u)

    def solve_R(self, b: ArrayLike) -> FloatArray:
        """R^{-1} b for b of shape (..., m), by Cholesky."""
        b = np.asarray(b, dtype=float)
        flat = b.reshape(-1, self.n_inputs).T
        return sla.cho_solve(self._R_chol, flat).T.reshape(b.shape)  # type: ignore[attr-defined]

    def greedy_control(self, g: ArrayLike, dVdx: ArrayLike) -> FloatArray:
        """u = -1/2 R^{-1} g^T dV/dx (CT HJB minimizer; DT with dV evaluated at x+).

        g : (..., n, m), dVdx : (..., n) -> u : (..., m)
        """
        gT_dV = np.einsum("...ij,...i->...j", np.asarray(g, float), np.asarray(dVdx, float))
        return -0.5 * self.solve_R(gT_dV)
