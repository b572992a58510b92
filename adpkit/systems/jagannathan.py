"""Discrete-time benchmark systems of deck 000 (Jagannathan; Dierks & Jagannathan).

The linear examples are plain :class:`~adpkit.DiscreteLinearSystem` objects built by
:func:`online_example1` (S0-02/S0-06) and :func:`offline_example1` (S0-05a), with the canonical
sign convention B = [0, -1]^T of seed-spec 0.4. The nonlinear ones are below.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from adpkit._typing import FloatArray
from adpkit.systems.base import DiscreteTimeSystem, as_state
from adpkit.systems.linear import DiscreteLinearSystem


def online_example1() -> DiscreteLinearSystem:
    """S0-06 example 1: A = [[0, -0.8], [0.8, 1.8]], B = [0, -1]^T (open-loop unstable).

    DARE (Q = I, R = 1): P = [[1.506329, 1.004913], [1.004913, 3.787880]],
    u = [0.632911, 1.256141] x; initial stabilizing control u0 = [0.5, 1.4] x (K0 = -[0.5, 1.4]).
    """
    return DiscreteLinearSystem([[0.0, -0.8], [0.8, 1.8]], [[0.0], [-1.0]])


def offline_example1() -> DiscreteLinearSystem:
    """S0-05a example 1: A = [[0.3, -0.8], [0.8, 1.8]], B = [0, -1]^T.

    DARE (Q = I, R = 1): u = [0.690966, 1.340499] x,
    P = [[1.733707, 0.761247], [0.761247, 4.242634]].
    """
    return DiscreteLinearSystem([[0.3, -0.8], [0.8, 1.8]], [[0.0], [-1.0]])


@dataclass(frozen=True)
class DierksOfflineNonlinear(DiscreteTimeSystem):
    """S0-05b example 2: x1+ = -sin(0.5 x2), x2+ = -cos(1.4 x2) sin(0.9 x1) + u.

    State x in R^2, input u in R, g = [0, 1]^T, equilibrium 0. Linearization
    A = [[0, -0.5], [-0.9, 0]]; its DARE (Q = I, R = 1) is P = diag(1.4678, 1.3669).
    Reference: Dierks, Thumati & Jagannathan, Neural Networks 22 (2009) 851-860.
    """

    n_states: int = 2
    n_inputs: int = 1

    def f(self, x: FloatArray) -> FloatArray:
        x = as_state(x)
        x1, x2 = x[..., 0], x[..., 1]
        return np.stack([-np.sin(0.5 * x2), -np.cos(1.4 * x2) * np.sin(0.9 * x1)], axis=-1)

    def g(self, x: FloatArray) -> FloatArray:
        x = as_state(x)
        return np.broadcast_to(np.array([[0.0], [1.0]]), x.shape[:-1] + (2, 1))

    def f_jacobian(self, x: FloatArray) -> FloatArray:
        x = np.asarray(x, dtype=float)
        x1, x2 = x[..., 0], x[..., 1]
        J = np.zeros(x.shape[:-1] + (2, 2))
        J[..., 0, 1] = -0.5 * np.cos(0.5 * x2)
        J[..., 1, 0] = -0.9 * np.cos(1.4 * x2) * np.cos(0.9 * x1)
        J[..., 1, 1] = 1.4 * np.sin(1.4 * x2) * np.sin(0.9 * x1)
        return J


@dataclass(frozen=True)
class DierksOnlineNonlinear(DiscreteTimeSystem):
    """S0-06 example 2: x1+ = x1 x2, x2+ = x1^2 + 1.8 x2 - u (g = [0, -1]^T, spec sign convention).

    Initial stabilizing control u0 = [0.4, 1.24] x (local spectral radius 0.56, A5). Linearization
    A = [[0, 0], [0, 1.8]]; its DARE (Q = I, R = 1) has [P11, 2P12, P22] = [1.0, 0, 3.5238].
    Reference: Dierks & Jagannathan, IEEE TNNLS 23(7):1118-1129, 2012.
    """

    n_states: int = 2
    n_inputs: int = 1

    def f(self, x: FloatArray) -> FloatArray:
        x = as_state(x)
        x1, x2 = x[..., 0], x[..., 1]
        return np.stack([x1 * x2, x1**2 + 1.8 * x2], axis=-1)

    def g(self, x: FloatArray) -> FloatArray:
        x = as_state(x)
        return np.broadcast_to(np.array([[0.0], [-1.0]]), x.shape[:-1] + (2, 1))

    def f_jacobian(self, x: FloatArray) -> FloatArray:
        x = np.asarray(x, dtype=float)
        x1, x2 = x[..., 0], x[..., 1]
        J = np.zeros(x.shape[:-1] + (2, 2))
        J[..., 0, 0] = x2
        J[..., 0, 1] = x1
        J[..., 1, 0] = 2 * x1
        J[..., 1, 1] = 1.8
        return J


@dataclass(frozen=True)
class DierksTrackingSystem(DiscreteTimeSystem):
    """S0-07 tracking example: x1+ = -sin(0.5 x2) + u1, x2+ = -cos(1.4 x2) sin(0.9 x1) + u2.

    g = I_2 (square and invertible, as eq. (37) needs). The minus signs are RECONSTRUCTED from
    S0-05b (not visible on the tracking slide). Reference: Dierks & Jagannathan, CDC 2009.
    """

    n_states: int = 2
    n_inputs: int = 2

    def f(self, x: FloatArray) -> FloatArray:
        return DierksOfflineNonlinear().f(x)

    def g(self, x: FloatArray) -> FloatArray:
        x = as_state(x)
        return np.broadcast_to(np.eye(2), x.shape[:-1] + (2, 2))

    def f_jacobian(self, x: FloatArray) -> FloatArray:
        return DierksOfflineNonlinear().f_jacobian(x)
