"""Training and quadrature states on a box: tensor grids, uniform samples, Halton points.

Used as the mesh x_1..x_p of the least-squares / Galerkin solvers (HDP eq. 17, the
finite-horizon weight ODE eq. 17 of deck 001, H-infinity policy evaluation) and as held-out
states for residuals.
"""

from __future__ import annotations

import numpy as np

from adpkit._typing import ArrayLike, FloatArray
from adpkit._validation import as_float_array
from adpkit.errors import InvalidParameterError, ShapeError

__all__ = ["grid_mesh", "halton_points", "random_mesh"]


def _box(low: ArrayLike, high: ArrayLike, n: int | None) -> tuple[FloatArray, FloatArray]:
    lo = np.atleast_1d(as_float_array("low", low))
    hi = np.atleast_1d(as_float_array("high", high))
    if n is not None:
        lo, hi = np.broadcast_to(lo, (n,)).copy(), np.broadcast_to(hi, (n,)).copy()
    if lo.shape != hi.shape or lo.ndim != 1:
        raise ShapeError(f"low and high must have the same shape (n,), got {lo.shape}, {hi.shape}")
    if np.any(hi <= lo):
        raise InvalidParameterError(f"need high > low on every axis, got {lo} and {hi}")
    return lo, hi


def grid_mesh(
    low: ArrayLike, high: ArrayLike, per_axis: int, n_states: int | None = None
) -> FloatArray:
    """Tensor grid of ``per_axis`` equally spaced points per axis on the box [low, high].

    ``low``/``high`` are scalars (with ``n_states``) or (n,) arrays; returns (per_axis^n, n).
    The grid includes the box corners; equal weights make it a product trapezoid-like
    quadrature for the Galerkin inner products of eq. (15).
    """
    lo, hi = _box(low, high, n_states)
    if int(per_axis) < 2:
        raise InvalidParameterError(f"per_axis must be >= 2, got {per_axis}")
    axes = [np.linspace(a, b, int(per_axis)) for a, b in zip(lo, hi, strict=True)]
    return np.stack(np.meshgrid(*axes, indexing="ij"), axis=-1).reshape(-1, lo.size)


def random_mesh(
    low: ArrayLike,
    high: ArrayLike,
    n_points: int,
    rng: np.random.Generator,
    n_states: int | None = None,
) -> FloatArray:
    """``n_points`` uniform random samples on the box [low, high] (Monte Carlo quadrature)."""
    lo, hi = _box(low, high, n_states)
    if int(n_points) < 1:
        raise InvalidParameterError(f"n_points must be >= 1, got {n_points}")
    return lo + (hi - lo) * rng.random((int(n_points), lo.size))


def halton_points(low: ArrayLike, high: ArrayLike, n_points: int) -> FloatArray:
    """Deterministic (unscrambled) Halton points on the box: held-out states for residuals."""
    from scipy.stats import qmc

    lo, hi = _box(low, high, None)
    u = qmc.Halton(d=lo.size, scramble=False).random(int(n_points) + 1)[1:]
    return lo + (hi - lo) * u
