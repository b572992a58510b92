"""Common part of the running costs r(x, u) = Q(x) + W(u) with Q(x) = x^T Q x."""

from __future__ import annotations

from abc import ABC, abstractmethod
from dataclasses import dataclass
from typing import TYPE_CHECKING

import numpy as np
import scipy.linalg as sla

from adpkit._typing import ArrayLike, FloatArray
from adpkit._validation import as_symmetric, check_last_axis, check_psd


@dataclass(frozen=True, eq=False)
class StateQuadraticCost(ABC):
    """r(x, u) = x^T Q x + W(u), Q symmetric PSD, R symmetric PD; subclasses define W(u)."""

    Q: FloatArray
    R: FloatArray

    if TYPE_CHECKING:
        # The dataclass __init__ accepts anything array-like (R may be a scalar);
        # __post_init__ converts Q and R to symmetric float arrays. For type checkers only.
        def __init__(self, Q: ArrayLike, R: ArrayLike) -> None: ...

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

    @abstractmethod
    def input_cost(self, u: ArrayLike) -> FloatArray:
        """W(u), shape (...)."""

    def stage(self, x: ArrayLike, u: ArrayLike) -> FloatArray:
        """r(x, u) = Q(x) + W(u), shape (...)."""
        return self.state_cost(x) + self.input_cost(u)

    def solve_R(self, b: ArrayLike) -> FloatArray:
        """R^{-1} b for b of shape (..., m), by Cholesky.

        NaN or inf in ``b`` (a diverging learner) propagate to the answer instead of raising,
        so that the caller's divergence check names them.
        """
        b = np.asarray(b, dtype=float)
        flat = b.reshape(-1, self.n_inputs).T
        chol = self._R_chol  # type: ignore[attr-defined]
        return sla.cho_solve(chol, flat, check_finite=False).T.reshape(b.shape)
