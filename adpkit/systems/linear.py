"""Linear time-invariant systems x+ = A x + B u (DT) and xdot = A x + B u (+ E d) (CT)."""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import TYPE_CHECKING, Any

import numpy as np

from adpkit._typing import ArrayLike, FloatArray
from adpkit._validation import as_matrix, as_square
from adpkit.errors import InvalidParameterError, missing_dependency
from adpkit.systems.base import ContinuousTimeSystem, DiscreteTimeSystem, as_state


@dataclass(frozen=True, eq=False)
class _LinearMixin:
    A: FloatArray
    B: FloatArray
    E: FloatArray | None = None
    n_states: int = field(init=False)
    n_inputs: int = field(init=False)
    n_disturbances: int = field(init=False)

    def __post_init__(self) -> None:
        A = as_square("A", self.A)
        n = A.shape[0]
        B = as_matrix("B", self.B, (n, None))
        object.__setattr__(self, "A", A)
        object.__setattr__(self, "B", B)
        object.__setattr__(self, "n_states", n)
        object.__setattr__(self, "n_inputs", B.shape[1])
        if self.E is not None:
            E = as_matrix("E", self.E, (n, None))
            object.__setattr__(self, "E", E)
            object.__setattr__(self, "n_disturbances", E.shape[1])
        else:
            object.__setattr__(self, "n_disturbances", 0)

    def f(self, x: FloatArray) -> FloatArray:
        return as_state(x) @ self.A.T

    def g(self, x: FloatArray) -> FloatArray:
        x = as_state(x)
        return np.broadcast_to(self.B, x.shape[:-1] + self.B.shape)

    def k(self, x: FloatArray) -> FloatArray:
        if self.E is None:
            raise NotImplementedError("this linear system has no disturbance matrix E")
        x = as_state(x)
        return np.broadcast_to(self.E, x.shape[:-1] + self.E.shape)

    def f_jacobian(self, x: FloatArray) -> FloatArray:
        x = np.asarray(x, dtype=float)
        return np.broadcast_to(self.A, x.shape[:-1] + self.A.shape)

    def g_jacobian(self, x: FloatArray) -> FloatArray:
        x = np.asarray(x, dtype=float)
        return np.zeros(x.shape[:-1] + self.B.shape + (self.A.shape[0],))

    @classmethod
    def from_statespace(cls, sys: Any) -> Any:
        """Build from a ``control.StateSpace`` (python-control) of the matching time domain."""
        A, B = _from_statespace(sys, discrete=issubclass(cls, DiscreteTimeSystem))
        return cls(A, B)

    def __repr__(self) -> str:
        return (
            f"{type(self).__name__}(n_states={self.n_states}, n_inputs={self.n_inputs}, "
            f"A={self.A.tolist()}, B={self.B.tolist()})"
        )


@dataclass(frozen=True, eq=False, repr=False)
class DiscreteLinearSystem(_LinearMixin, DiscreteTimeSystem):
    """x_{k+1} = A x_k + B u_k.

    Parameters
    ----------
    A : (n, n) array
    B : (n, m) array (a 1-D array is taken as a column)
    E : (n, q) array, optional disturbance input matrix
    """

    if TYPE_CHECKING:
        # The dataclass __init__ accepts anything array-like; __post_init__ converts A, B, E
        # to float arrays, so the attributes are FloatArray. Declared for type checkers only.
        def __init__(self, A: ArrayLike, B: ArrayLike, E: ArrayLike | None = None) -> None: ...


@dataclass(frozen=True, eq=False, repr=False)
class ContinuousLinearSystem(_LinearMixin, ContinuousTimeSystem):
    """xdot = A x + B u (+ E d).

    Parameters
    ----------
    A : (n, n) array
    B : (n, m) array (a 1-D array is taken as a column)
    E : (n, q) array, optional disturbance input matrix
    """

    if TYPE_CHECKING:
        # The dataclass __init__ accepts anything array-like; __post_init__ converts A, B, E
        # to float arrays, so the attributes are FloatArray. Declared for type checkers only.
        def __init__(self, A: ArrayLike, B: ArrayLike, E: ArrayLike | None = None) -> None: ...


def _from_statespace(sys: Any, discrete: bool) -> tuple[FloatArray, FloatArray]:
    try:
        import control
    except ImportError as exc:
        raise missing_dependency("control", "bench") from exc
    if not isinstance(sys, control.StateSpace):
        raise InvalidParameterError(
            f"sys must be a control.StateSpace, got {type(sys).__name__}"
        )
    is_dt = bool(control.isdtime(sys, strict=True))
    if is_dt != discrete:
        want = "discrete" if discrete else "continuous"
        raise InvalidParameterError(f"sys must be a {want}-time StateSpace (dt = {sys.dt!r})")
    return np.asarray(sys.A, dtype=float), np.asarray(sys.B, dtype=float)


def as_linear_dt(system: Any) -> DiscreteLinearSystem:
    """Return ``system`` if it is a :class:`DiscreteLinearSystem`, else raise a clear error."""
    if not isinstance(system, DiscreteLinearSystem):
        raise InvalidParameterError(
            f"system must be a DiscreteLinearSystem, got {type(system).__name__}"
        )
    return system


def random_stabilizable(
    n: int, m: int, rng: np.random.Generator, spectral_scale: float = 1.2
) -> tuple[FloatArray, FloatArray]:
    """A random (A, B) pair, controllable with probability one, possibly open-loop unstable."""
    A = rng.standard_normal((n, n))
    A *= spectral_scale / max(np.max(np.abs(np.linalg.eigvals(A))), 1e-9)
    B = rng.standard_normal((n, m))
    return A, B


