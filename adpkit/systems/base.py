"""Control-affine systems.

Discrete time (DT):   x_{k+1} = f(x_k) + g(x_k) u_k
Continuous time (CT): xdot   = f(x) + g(x) u (+ k(x) d for games)

A system is a description: it holds parameters only. Time, state and learned weights live
elsewhere. Every method is batched over leading axes: x (..., n) -> f (..., n), g (..., n, m).
"""

from __future__ import annotations

from abc import ABC, abstractmethod
from dataclasses import dataclass

import numpy as np

from adpkit._typing import ArrayLike, FloatArray
from adpkit._validation import as_float_array, check_last_axis
from adpkit.errors import ShapeError


class ControlAffineSystem(ABC):
    """Common interface of DT and CT control-affine systems.

    Subclasses define ``n_states``, ``n_inputs``, :meth:`f` and :meth:`g`; analytic
    Jacobians (:meth:`f_jacobian`) are optional and checked by :func:`check_system`.
    """

    n_states: int
    n_inputs: int
    #: number of disturbance inputs (0 when the system has no k(x))
    n_disturbances: int = 0

    @abstractmethod
    def f(self, x: FloatArray) -> FloatArray:
        """Drift, shape (..., n)."""

    @abstractmethod
    def g(self, x: FloatArray) -> FloatArray:
        """Input matrix, shape (..., n, m)."""

    def k(self, x: FloatArray) -> FloatArray:
        """Disturbance input matrix, shape (..., n, q); only for systems with disturbances."""
        raise NotImplementedError(f"{type(self).__name__} has no disturbance input k(x)")

    def f_jacobian(self, x: FloatArray) -> FloatArray:
        """Analytic df/dx, shape (..., n, n). Default: central differences."""
        return numerical_jacobian(self.f, x)

    def rhs(self, x: ArrayLike, u: ArrayLike, d: ArrayLike | None = None) -> FloatArray:
        """f(x) + g(x) u (+ k(x) d), batched."""
        x, u = self._check_xu(x, u)
        out = self.f(x) + np.einsum("...ij,...j->...i", self.g(x), u)
        if d is not None:
            d = np.asarray(d, dtype=float)
            check_last_axis("d", d, self.n_disturbances)
            out = out + np.einsum("...ij,...j->...i", self.k(x), d)
        return out

    def _check_xu(self, x: ArrayLike, u: ArrayLike) -> tuple[FloatArray, FloatArray]:
        x = np.asarray(x, dtype=float)
        u = np.asarray(u, dtype=float)
        check_last_axis("x", x, self.n_states)
        check_last_axis("u", u, self.n_inputs)
        return x, u


class DiscreteTimeSystem(ControlAffineSystem):
    """x_{k+1} = f(x_k) + g(x_k) u_k."""

    time_domain = "discrete"

    def step(self, x: ArrayLike, u: ArrayLike) -> FloatArray:
        """One step of the map, batched: x (..., n), u (..., m) -> x+ (..., n)."""
        return self.rhs(x, u)


class ContinuousTimeSystem(ControlAffineSystem):
    """xdot = f(x) + g(x) u (+ k(x) d)."""

    time_domain = "continuous"

    def xdot(self, x: ArrayLike, u: ArrayLike, d: ArrayLike | None = None) -> FloatArray:
        """Vector field, batched."""
        return self.rhs(x, u, d)


def numerical_jacobian(fun, x: ArrayLike, eps: float = 1e-6) -> FloatArray:  # type: ignore[no-untyped-def]
    """Central-difference Jacobian of a batched map ``fun``.

    ``fun`` maps (..., n) -> (..., p); the result has shape (..., p, n).
    """
    x = np.asarray(x, dtype=float)
    n = x.shape[-1]
    cols = []
    for i in range(n):
        e = np.zeros(n)
        e[i] = eps
        cols.append((np.asarray(fun(x + e)) - np.asarray(fun(x - e))) / (2 * eps))
    return np.stack(cols, axis=-1)


@dataclass(frozen=True)
class SystemCheck:
    """Outcome of :func:`check_system`: max abs errors of the analytic Jacobians."""

    f_jacobian_error: float
    shapes_ok: bool


def check_system(
    system: ControlAffineSystem,
    x: ArrayLike | None = None,
    rng: np.random.Generator | None = None,
    atol: float = 1e-5,
) -> SystemCheck:
    """Check a system's shapes and analytic Jacobian against central differences.

    Raises :class:`ShapeError` on inconsistent shapes and ``AssertionError``-free
    :class:`ValueError` when the Jacobian error exceeds ``atol``.
    """
    rng = np.random.default_rng(0) if rng is None else rng
    if x is None:
        x = rng.uniform(-1, 1, size=(7, system.n_states))
    x = as_float_array("x", x)
    n, m = system.n_states, system.n_inputs
    fx, gx = system.f(x), system.g(x)
    if fx.shape != x.shape:
        raise ShapeError(f"f(x) must have shape {x.shape}, got {fx.shape}")
    if gx.shape != x.shape[:-1] + (n, m):
        raise ShapeError(f"g(x) must have shape {x.shape[:-1] + (n, m)}, got {gx.shape}")
    err = float(np.max(np.abs(system.f_jacobian(x) - numerical_jacobian(system.f, x))))
    if err > atol:
        raise ValueError(f"analytic f_jacobian differs from central differences by {err:.3g}")
    return SystemCheck(f_jacobian_error=err, shapes_ok=True)
