"""Shared numerics: one full-rank least-squares rule, square-root RLS, and random generators.

Full-rank least squares (:func:`full_rank_lstsq`, :func:`full_rank_pinv`). The regressor
A (N, L) is first equilibrated by columns (A D^{-1}, D = column norms, so features of very
different scale do not pass for a rank deficiency), then factored by one SVD. The rule, used
everywhere a weight vector is fitted:

    rank = #{ s_i > rtol * s_1 },   rtol = max(N, L) * eps  unless the caller states another,

and rank < L raises :class:`~adpkit.errors.InsufficientExcitationError` naming the rank, the
number of unknowns and the samples (the default rtol is numpy's ``matrix_rank`` rule: what
double precision can tell apart from zero). The condition number s_1 / s_L of the equilibrated
regressor is returned for the solver's ``stats``.

Recursive least squares in square-root information form (:func:`sqrt_information_prior`,
:func:`sqrt_information_update`, :func:`sqrt_information_solve`): the rows a_k^T w = b_k seen
so far are summarized by the triangular factor R (L, L) of sum a_k a_k^T = R^T R and z with
R^T z = sum a_k b_k (the information form of RLS; the covariance is S = (R^T R)^{-1}), stored
as Rz = [R | z] with one spare row. A new row is written into the spare row and [R | z] is
re-triangularized by one QR; the weights solve R w = z.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import scipy.linalg as sla

from adpkit._typing import FloatArray
from adpkit.errors import InsufficientExcitationError, InvalidParameterError

__all__ = ["LeastSquares", "StackedLeastSquares", "as_generator", "default_rtol",
           "full_rank_lstsq", "full_rank_pinv", "full_rank_rows", "sqrt_information_prior",
           "sqrt_information_solve", "sqrt_information_update"]


@dataclass(frozen=True, eq=False)
class LeastSquares:
    """Outcome of :func:`full_rank_lstsq`: the solution and the regressor's conditioning."""

    w: FloatArray
    rank: int
    condition: float
    singular_values: FloatArray


def default_rtol(N: int, L: int) -> float:
    """max(N, L) * eps: the default relative singular-value cut-off."""
    return float(max(N, L) * np.finfo(float).eps)


@dataclass(frozen=True, eq=False)
class StackedLeastSquares:
    """Outcome of :func:`full_rank_rows` for a stack of B regressors: the weights (NaN rows
    where the rule fails), ``ok`` (B,) where it holds, the conditions (NaN where it fails) and
    the error message of each failed one ({b: message}, the text the one-matrix call raises)."""

    w: FloatArray
    ok: np.ndarray
    condition: FloatArray
    errors: dict[int, str]


def _svd_rows(
    A: FloatArray, what: str, rtol: float | None, hint: str
) -> tuple[FloatArray, FloatArray, FloatArray, FloatArray, np.ndarray, FloatArray,
           dict[int, str]]:
    """The module rule on a stack A (B, N, L): (U, s, Vt, D, ok, condition, errors), one
    stacked SVD of the column-equilibrated A_b (None for U, s, Vt, D when N < L)."""
    B, N, L = A.shape
    if N < L:
        msg = f"{what}: {N} samples for {L} unknowns; need at least {L} exciting samples ({hint})"
        return (None, None, None, None, np.zeros(B, bool), np.full(B, np.nan),  # type: ignore[return-value]
                dict.fromkeys(range(B), msg))
    finite = np.all(np.isfinite(A), axis=(1, 2))
    A = np.where(finite[:, None, None], A, 0.0)
    tol = default_rtol(N, L) if rtol is None else float(rtol)
    D = np.linalg.norm(A, axis=1)
    D = np.where(D > 0, D, 1.0)
    U, s, Vt = np.linalg.svd(A / D[:, None, :], full_matrices=False)
    rank = np.where(s[:, 0] > 0, np.sum(s > tol * s[:, :1], axis=1), 0)
    ok = finite & (rank == L)
    errors = {
        int(i): (f"{what}: the regressor contains NaN or inf ({hint})" if not finite[i] else
                 f"{what}: the regressor has rank {rank[i]} but there are {L} unknowns ({N} "
                 f"samples, singular values below {tol:.2g} x the largest count as zero); "
                 f"{hint}")
        for i in np.flatnonzero(~ok)}
    with np.errstate(divide="ignore", invalid="ignore"):
        cond = np.where(ok, s[:, 0] / s[:, -1], np.nan)
    return U, s, Vt, D, ok, cond, errors


def _svd_checked(
    A: FloatArray, what: str, rtol: float | None, hint: str
) -> tuple[FloatArray, FloatArray, FloatArray, FloatArray, float]:
    A = np.asarray(A, dtype=float)
    if A.ndim != 2:
        raise InvalidParameterError(f"{what}: the regressor must be 2-D, got shape {A.shape}")
    U, s, Vt, D, ok, cond, errors = _svd_rows(A[None], what, rtol, hint)
    if not ok[0]:
        raise InsufficientExcitationError(errors[0])
    return U[0], s[0], Vt[0], D[0], float(cond[0])


def full_rank_rows(
    A: FloatArray,
    b: FloatArray | None,
    *,
    what: str = "least squares",
    rtol: float | None = None,
    hint: str = "the data are not persistently exciting",
) -> StackedLeastSquares:
    """:func:`full_rank_lstsq` for a stack of B independent problems, A (B, N, L), b (B, N) or
    (B, N, p) (None: the rule and the conditions only); problem b fails (``ok[b]`` False, its
    message in ``errors``) where the one-matrix call would raise InsufficientExcitationError."""
    A = np.asarray(A, dtype=float)
    B, N, L = A.shape
    U, s, Vt, D, ok, cond, errors = _svd_rows(A, what, rtol, hint)
    w = np.full((B, L) + (() if b is None else np.shape(b)[2:]), np.nan)
    if b is not None and ok.any():
        b = np.asarray(b, dtype=float)
        k = np.flatnonzero(ok)
        bk = b[k] if b.ndim == 3 else b[k][..., None]
        c = np.swapaxes(U[k], -1, -2) @ bk
        wk = np.swapaxes(Vt[k], -1, -2) @ (c / s[k][..., None]) / D[k][..., None]
        w[k] = wk if b.ndim == 3 else wk[..., 0]
    return StackedLeastSquares(w, ok, cond, errors)


def full_rank_lstsq(
    A: FloatArray,
    b: FloatArray,
    *,
    what: str = "least squares",
    rtol: float | None = None,
    hint: str = "the data are not persistently exciting",
) -> LeastSquares:
    """argmin_w |A w - b| for A (N, L) of full column rank, b (N,) or (N, p) (module rule)."""
    U, s, Vt, D, cond = _svd_checked(A, what, rtol, hint)
    b = np.asarray(b, dtype=float)
    c = U.T @ b
    w = Vt.T @ (c / s[:, None] if c.ndim == 2 else c / s)
    w = w / D[:, None] if w.ndim == 2 else w / D
    return LeastSquares(np.asarray(w, dtype=float), int(s.size), cond, s)


def full_rank_pinv(
    A: FloatArray,
    *,
    what: str = "least squares",
    rtol: float | None = None,
    hint: str = "the data are not persistently exciting",
) -> tuple[FloatArray, float]:
    """(A^+, condition) for A (N, L) of full column rank (module rule): A^+ = (A^T A)^{-1} A^T."""
    U, s, Vt, D, cond = _svd_checked(A, what, rtol, hint)
    return np.asarray(((Vt.T / s) @ U.T) / D[:, None], dtype=float), cond


def as_generator(rng: object, name: str = "rng") -> np.random.Generator:
    """A numpy Generator from a Generator or an int seed; anything else (None too) is refused.

    Nothing in adpkit seeds itself: wherever randomness enters, the caller passes it.
    """
    if isinstance(rng, np.random.Generator):
        return rng
    if isinstance(rng, int | np.integer) and not isinstance(rng, bool) and int(rng) >= 0:
        return np.random.default_rng(int(rng))
    hint = f"; nothing is seeded silently: pass {name}=np.random.default_rng(seed)"
    raise InvalidParameterError(
        f"{name} must be a numpy.random.Generator or a non-negative int seed, got "
        f"{type(rng).__name__} {rng!r}" + (hint if rng is None else "")
    )


def sqrt_information_prior(w0: FloatArray, scale: float) -> FloatArray:
    """Rz (L + 1, L + 1) of the prior S_0 = scale I around w0 (L,): R = I / sqrt(scale), z = R w0.

    The last row is the spare row of :func:`sqrt_information_update`.
    """
    L = w0.shape[0]
    Rz = np.zeros((L + 1, L + 1))
    Rz[:L, :L] = np.eye(L) / np.sqrt(scale)
    Rz[:L, L] = Rz[:L, :L] @ w0
    return Rz


def sqrt_information_update(Rz: FloatArray, row: FloatArray, rhs: FloatArray | float) -> None:
    """One RLS step in place: add the row a^T w = b (a (L,), b scalar or (p,)) to Rz (L + 1, L + p).

    Rz = [R | z] with the spare last row (module docstring); after the call R is the
    triangular factor with the new row included and the spare row is zero again. A stack of
    independent updates: Rz (..., L + 1, L + p), row (..., L), rhs (...) or (..., p) (one
    stacked QR).
    """
    L = Rz.shape[-2] - 1
    b = np.asarray(rhs, dtype=float)
    Rz[..., L, :L] = row
    Rz[..., L, L:] = b[..., None] if b.ndim == Rz.ndim - 2 else b
    Rz[..., :L, :] = np.asarray(np.linalg.qr(Rz, mode="r"))[..., :L, :]
    Rz[..., L, :] = 0.0


def sqrt_information_solve(Rz: FloatArray) -> FloatArray:
    """The RLS weights w (L,) of Rz (L + 1, L + 1): the triangular solve R w = z."""
    L = Rz.shape[0] - 1
    return np.asarray(sla.solve_triangular(Rz[:L, :L], Rz[:L, L]), dtype=float)
