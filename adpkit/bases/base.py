"""Feature maps phi: R^n -> R^L with analytic Jacobians (value and policy approximators)."""

from __future__ import annotations

from abc import ABC, abstractmethod
from typing import Any

import numpy as np

from adpkit._typing import ArrayLike, FloatArray
from adpkit._validation import as_float_array, check_last_axis
from adpkit.errors import ShapeError


class Basis(ABC):
    """A feature map with ``__call__`` (..., n) -> (..., L) and ``jacobian`` -> (..., L, n)."""

    n_inputs: int
    n_features: int

    @abstractmethod
    def _features(self, x: FloatArray) -> FloatArray: ...

    @abstractmethod
    def _jacobian(self, x: FloatArray) -> FloatArray: ...

    @property
    @abstractmethod
    def feature_names(self) -> list[str]:
        """Human-readable name of each feature, e.g. ``'x1^2*x2'``."""

    def __call__(self, x: ArrayLike) -> FloatArray:
        """phi(x), shape (..., L)."""
        return self._features(self._check(x))

    def jacobian(self, x: ArrayLike) -> FloatArray:
        """dphi/dx, shape (..., L, n)."""
        return self._jacobian(self._check(x))

    def value(self, W: ArrayLike, x: ArrayLike) -> FloatArray:
        """W^T phi(x) for W of shape (L,) -> (...), or (L, p) -> (..., p)."""
        return self(x) @ self._weights(W, matrix=True)

    def value_gradient(self, W: ArrayLike, x: ArrayLike) -> FloatArray:
        """grad_x (W^T phi(x)) = dphi/dx^T W for W of shape (L,), shape (..., n)."""
        return np.einsum("...li,l->...i", self.jacobian(x), self._weights(W, matrix=False))

    def casadi(self, x: Any) -> Any:
        """phi(x) as a CasADi SX column (L,) of the SX symbol column ``x`` (n,).

        Traced from the numpy features and checked against them
        (:func:`adpkit._casadi.trace`); NotAvailableError where the code cannot be traced.
        """
        from adpkit._casadi import trace

        return trace(self._features, x, what=f"{type(self).__name__} features")

    def _check(self, x: ArrayLike) -> FloatArray:
        x = as_float_array("x", x, finite=False)
        check_last_axis("x", x, self.n_inputs)
        return x

    def _weights(self, W: ArrayLike, matrix: bool) -> FloatArray:
        """W as (L,) (or (L, p) where ``matrix``), NaN allowed; ShapeError otherwise."""
        W = as_float_array("W", W, finite=False)
        if W.ndim not in ((1, 2) if matrix else (1,)) or W.shape[0] != self.n_features:
            want = f"({self.n_features},)" + (f" or ({self.n_features}, p)" if matrix else "")
            raise ShapeError(f"W must have shape {want}, got {W.shape}")
        return W

    def __repr__(self) -> str:
        return f"{type(self).__name__}(n_inputs={self.n_inputs}, n_features={self.n_features})"
