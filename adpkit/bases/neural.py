"""Neural feature maps with fixed input weights: Gaussian RBF and one hidden sigmoid/tanh layer.

These are the "fixed V, tuned W" networks of the seed papers: only the output weights W are
learned, y = W^T phi(x), so every learning law stays linear in W.

RBF:      phi_l(x) = exp(-||x - c_l||^2 / (2 s_l^2)),  dphi_l/dx = -phi_l (x - c_l)^T / s_l^2
Sigmoid:  phi(x) = act(V^T x + b) (+ optional bias unit 1), dphi/dx = diag(act'(V^T x + b)) V^T
"""

from __future__ import annotations

from typing import Literal

import numpy as np

from adpkit._typing import ArrayLike, FloatArray
from adpkit._validation import as_float_array, as_matrix, check_option
from adpkit.bases.base import Basis
from adpkit.errors import InvalidParameterError, ShapeError


class GaussianRBFBasis(Basis):
    """Gaussian radial basis functions with fixed centers (L, n) and widths (L,) or scalar."""

    def __init__(self, centers: ArrayLike, widths: ArrayLike | float) -> None:
        C = as_matrix("centers", centers, (None, None))
        s = as_float_array("widths", widths)
        if s.shape not in ((), (1,), (C.shape[0],)):
            raise ShapeError(
                f"widths must be a scalar or have shape ({C.shape[0]},), got {s.shape}"
            )
        s = np.broadcast_to(s, (C.shape[0],))
        if np.any(s <= 0):
            raise InvalidParameterError(f"widths must be > 0, got {s.tolist()}")
        self.centers = C
        self.widths = np.array(s)
        self.n_inputs = C.shape[1]
        self.n_features = C.shape[0]

    @classmethod
    def grid(cls, low: ArrayLike, high: ArrayLike, per_axis: int,
             width: float | None = None) -> GaussianRBFBasis:
        """Centers on a regular grid of ``per_axis`` points per axis of the box [low, high].

        The default width is the grid spacing (largest over axes).
        """
        from adpkit.mesh import grid_mesh

        lo = np.atleast_1d(np.asarray(low, float))
        hi = np.atleast_1d(np.asarray(high, float))
        C = grid_mesh(lo, hi, per_axis)
        if width is None:
            width = float(np.max((hi - lo) / max(int(per_axis) - 1, 1)))
        return cls(C, width)

    def _features(self, x: FloatArray) -> FloatArray:
        d = x[..., None, :] - self.centers
        return np.exp(-np.sum(d * d, axis=-1) / (2 * self.widths**2))

    def _jacobian(self, x: FloatArray) -> FloatArray:
        d = x[..., None, :] - self.centers
        phi = np.exp(-np.sum(d * d, axis=-1) / (2 * self.widths**2))
        return -(phi / self.widths**2)[..., None] * d

    @property
    def feature_names(self) -> list[str]:
        return [f"rbf{l + 1}" for l in range(self.n_features)]


_ACTIVATIONS = ("tanh", "sigmoid")


class SigmoidLayerBasis(Basis):
    """phi(x) = act(V^T x + b), one hidden layer with fixed input weights V (n, L) and bias b.

    Parameters
    ----------
    V : (n, L) input weights
    b : (L,) hidden biases (default 0)
    activation : "tanh" or "sigmoid" (logistic 1 / (1 + e^-z))
    bias_unit : append a constant feature 1 (L + 1 features)
    """

    def __init__(
        self,
        V: ArrayLike,
        b: ArrayLike | None = None,
        activation: Literal["tanh", "sigmoid"] = "tanh",
        bias_unit: bool = False,
    ) -> None:
        check_option("activation", activation, _ACTIVATIONS)
        V = as_matrix("V", V, (None, None))
        n, L = V.shape
        b = np.zeros(L) if b is None else as_float_array("b", b, ndim=1)
        if b.shape != (L,):
            raise ShapeError(f"b must have shape ({L},), got {b.shape}")
        if not isinstance(bias_unit, bool | np.bool_):
            raise InvalidParameterError(
                f"bias_unit must be a bool, got {bias_unit!r:.60} ({type(bias_unit).__name__})"
            )
        self.V, self.b, self.activation, self.bias_unit = V, b, activation, bool(bias_unit)
        self.n_inputs = n
        self.n_hidden = L
        self.n_features = L + int(self.bias_unit)

    @classmethod
    def random(
        cls,
        n_inputs: int,
        n_hidden: int,
        rng: np.random.Generator,
        scale: float = 1.0,
        activation: Literal["tanh", "sigmoid"] = "tanh",
        bias_unit: bool = False,
        random_bias: bool = True,
    ) -> SigmoidLayerBasis:
        """Input weights (and biases) drawn uniformly from [-scale, scale] (S0-03 default)."""
        V = rng.uniform(-scale, scale, size=(int(n_inputs), int(n_hidden)))
        b = rng.uniform(-scale, scale, size=int(n_hidden)) if random_bias else None
        return cls(V, b, activation=activation, bias_unit=bias_unit)

    def _act(self, z: FloatArray) -> tuple[FloatArray, FloatArray]:
        if self.activation == "tanh":
            a = np.tanh(z)
            return a, 1.0 - a * a
        a = 0.5 * (1.0 + np.tanh(0.5 * z))  # logistic, overflow-free
        return a, a * (1.0 - a)

    def _features(self, x: FloatArray) -> FloatArray:
        a, _ = self._act(x @ self.V + self.b)
        if self.bias_unit:
            a = np.concatenate([a, np.ones(a.shape[:-1] + (1,))], axis=-1)
        return a

    def _jacobian(self, x: FloatArray) -> FloatArray:
        _, da = self._act(x @ self.V + self.b)
        J = da[..., :, None] * self.V.T  # (..., L, n)
        if self.bias_unit:
            J = np.concatenate([J, np.zeros(J.shape[:-2] + (1, self.n_inputs))], axis=-2)
        return J

    @property
    def feature_names(self) -> list[str]:
        names = [f"{self.activation}{l + 1}" for l in range(self.n_hidden)]
        return names + (["1"] if self.bias_unit else [])
