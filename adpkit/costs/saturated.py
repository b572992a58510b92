"""Non-quadratic input cost for bounded inputs (Abu-Khalaf & Lewis 2005; seed-spec S1-09).

W(u) = 2 int_0^u (A tanh^{-1}(v / A))^T R dv with A = diag(a) the input bounds and diagonal R:

    W(u) = sum_i 2 r_i a_i [u_i atanh(u_i / a_i) + (a_i / 2) ln(1 - u_i^2 / a_i^2)]     (22)
    dW/du_i = 2 r_i a_i atanh(u_i / a_i),     sup W = sum_i 2 r_i a_i^2 ln 2.

Greedy control (23): u = -A tanh((1 / (2A)) R^{-1} g^T dV/dx), so |u_i| < a_i always.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import TYPE_CHECKING, Any

import numpy as np

from adpkit._typing import ArrayLike, FloatArray
from adpkit._validation import as_float_array, check_last_axis
from adpkit.costs.base import StateQuadraticCost
from adpkit.errors import InvalidParameterError, ShapeError


@dataclass(frozen=True, eq=False)
class TanhSaturatedCost(StateQuadraticCost):
    """r(x, u) = x^T Q x + W(u) with the tanh non-quadratic W of eq. (22).

    Parameters
    ----------
    Q : (n, n) symmetric PSD state weight
    R : (m, m) diagonal positive definite input weight
    bounds : (m,) input bounds a_i > 0 (|u_i| <= a_i)
    """

    bounds: FloatArray

    if TYPE_CHECKING:
        # Array-like in (bounds may be a list or scalar); __post_init__ converts to FloatArray.
        def __init__(self, Q: ArrayLike, R: ArrayLike, bounds: ArrayLike) -> None: ...

    def __post_init__(self) -> None:
        super().__post_init__()
        R = self.R
        if np.any(np.abs(R - np.diag(np.diag(R))) > 0):
            raise InvalidParameterError("R must be diagonal for the closed-form tanh cost W(u)")
        a = np.atleast_1d(as_float_array("bounds", self.bounds))
        if a.ndim != 1 or a.shape[0] != R.shape[0]:
            raise ShapeError(f"bounds must have shape ({R.shape[0]},), got {a.shape}")
        if np.any(a <= 0):
            raise InvalidParameterError(f"bounds must be > 0, got {a.tolist()}")
        object.__setattr__(self, "bounds", a)

    @property
    def r(self) -> FloatArray:
        return np.diag(self.R)

    def input_cost(self, u: ArrayLike) -> FloatArray:
        """W(u) of eq. (22); inf outside the open box |u_i| < a_i."""
        u = np.asarray(u, dtype=float)
        check_last_axis("u", u, self.n_inputs)
        a, r = self.bounds, self.r
        with np.errstate(divide="ignore", invalid="ignore"):
            z = np.clip(u / a, -1.0, 1.0)
            term = u * np.arctanh(z) + 0.5 * a * np.log1p(-z * z)
            # the limit |u| -> a is finite: a ln 2 per unit of 2 r a
            term = np.where(np.abs(z) >= 1.0, a * np.log(2.0), term)
        W = np.sum(2 * r * a * term, axis=-1)
        return np.where(np.any(np.abs(u) > a, axis=-1), np.inf, W)

    def input_cost_gradient(self, u: ArrayLike) -> FloatArray:
        """dW/du_i = 2 r_i a_i atanh(u_i / a_i)."""
        u = np.asarray(u, dtype=float)
        return 2 * self.r * self.bounds * np.arctanh(u / self.bounds)

    def greedy_control(self, g: ArrayLike, dVdx: ArrayLike) -> FloatArray:
        """u = -A tanh(R^{-1} g^T dV/dx / (2A)) (eq. 23); g (..., n, m), dVdx (..., n)."""
        gT_dV = np.einsum("...ij,...i->...j", np.asarray(g, float), np.asarray(dVdx, float))
        return -self.bounds * np.tanh(gT_dV / (self.r * 2 * self.bounds))

    def casadi_greedy_control(self, g: Any, dVdx: Any) -> Any:
        """Eq. (23) as a CasADi expression: g SX (n, m), dVdx SX (n, 1) -> (m, 1)."""
        from adpkit._casadi import require_casadi

        ca = require_casadi()
        a = ca.DM(self.bounds)
        return -a * ca.tanh((g.T @ dVdx) / (ca.DM(self.r) * 2 * a))

    @property
    def input_cost_supremum(self) -> float:
        """sup W = sum_i 2 r_i a_i^2 ln 2."""
        return float(np.sum(2 * self.r * self.bounds**2 * np.log(2.0)))
