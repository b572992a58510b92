"""The Hamiltonian of the HJB and HJI equations and their saddle-point controls, written once.

For xdot = f(x) + g(x) u + k(x) d and a running cost Q(x) + W(u) (- gamma^2 |d|^2 in the game),

    H(x, dV/dx, u, d) = dV/dx^T (f + g u + k d) + Q(x) + W(u) - gamma^2 d^T d,

the HJB is dV/dt + min_u H = 0 (finite horizon) or min_u H = 0 (infinite horizon), and the HJI
replaces min_u by min_u max_d. The minimizing u* is the cost's greedy control
(:meth:`~adpkit.QuadraticCost.greedy_control`: u* = -1/2 R^{-1} g^T dV/dx, or the tanh-saturated
one), and the maximizing disturbance is d* = 1/(2 gamma^2) k^T dV/dx
(Abu-Khalaf, Lewis & Huang, IEEE TAC 51(12), 2006; Cheng, Lewis & Abu-Khalaf 2007, eq. (14)).

Shapes: x, dV/dx, f (..., n); g (..., n, m); k (..., n, q); u (..., m); d (..., q); H (...).
"""

from __future__ import annotations

from typing import Any

import numpy as np

from adpkit._typing import ArrayLike, FloatArray
from adpkit._validation import check_positive
from adpkit.errors import InvalidParameterError

__all__ = ["check_gamma", "hamiltonian", "optimal_hamiltonian", "saddle_point_disturbance"]


def check_gamma(gamma: Any) -> float:
    """The attenuation level gamma as a float: finite, > 0, with 1/(2 gamma^2) finite (the
    saddle-point gain), else :class:`~adpkit.errors.InvalidParameterError`."""
    g = check_positive("gamma", gamma)
    with np.errstate(over="ignore", divide="ignore"):
        gain = 1.0 / (2.0 * np.float64(g) ** 2)
    if not np.isfinite(gain):
        raise InvalidParameterError(
            f"gamma = {g!r} is too small: the saddle-point gain 1/(2 gamma^2) overflows"
        )
    return g


def saddle_point_disturbance(k: ArrayLike, dVdx: ArrayLike, gamma: float) -> FloatArray:
    """d* = 1/(2 gamma^2) k^T dV/dx, the maximizer of H over d; (..., q)."""
    return np.einsum("...nq,...n->...q", np.asarray(k, float), np.asarray(dVdx, float)) / (
        2.0 * float(gamma) ** 2
    )


def hamiltonian(
    cost: Any,
    x: ArrayLike,
    dVdx: ArrayLike,
    f: ArrayLike,
    g: ArrayLike,
    u: ArrayLike,
    *,
    k: ArrayLike | None = None,
    d: ArrayLike | None = None,
    gamma: float | None = None,
    state_cost: ArrayLike | None = None,
) -> FloatArray:
    """H = dV/dx^T (f + g u + k d) + Q(x) + W(u) - gamma^2 |d|^2 at given f, g (and k).

    ``cost`` provides ``state_cost`` and ``input_cost`` (any running cost of :mod:`adpkit.costs`);
    ``state_cost`` may pass Q(x) already evaluated (cached on a mesh). The game terms need all of
    ``k``, ``d`` and ``gamma``.
    """
    p = np.asarray(dVdx, dtype=float)
    u = np.asarray(u, dtype=float)
    xdot = np.asarray(f, dtype=float) + np.einsum("...nm,...m->...n", np.asarray(g, float), u)
    Qx = cost.state_cost(x) if state_cost is None else np.asarray(state_cost, dtype=float)
    H = np.einsum("...n,...n->...", p, xdot) + Qx + cost.input_cost(u)
    if d is not None:
        if k is None or gamma is None:
            raise TypeError("the game Hamiltonian needs k, d and gamma together")
        d = np.asarray(d, dtype=float)
        H = H + np.einsum("...n,...nq,...q->...", p, np.asarray(k, float), d) - float(
            gamma
        ) ** 2 * np.sum(d * d, axis=-1)
    return np.asarray(H, dtype=float)


def optimal_hamiltonian(
    system: Any, cost: Any, x: ArrayLike, dVdx: ArrayLike, gamma: float | None = None
) -> tuple[FloatArray, FloatArray, FloatArray | None]:
    """(H(x, dV/dx, u*, d*), u*, d*) with u* the cost's greedy control and d* the saddle point.

    ``gamma=None``: the HJB (no disturbance, d* is None); otherwise the HJI with ``system.k``.
    """
    x = np.asarray(x, dtype=float)
    p = np.asarray(dVdx, dtype=float)
    g = np.asarray(system.g(x), dtype=float)
    u = cost.greedy_control(g, p)
    if gamma is None:
        return hamiltonian(cost, x, p, system.f(x), g, u), u, None
    k = np.asarray(system.k(x), dtype=float)
    d = saddle_point_disturbance(k, p, gamma)
    return hamiltonian(cost, x, p, system.f(x), g, u, k=k, d=d, gamma=gamma), u, d
