"""Exact answers for LQ problems: DARE, CARE and Lyapunov policy costs.

DARE (S0-02): A^T P A - P + Q - A^T P B (B^T P B + R)^{-1} B^T P A = 0,
              K = (R + B^T P B)^{-1} B^T P A.
CARE:         A^T P + P A + Q - P B R^{-1} B^T P = 0,                   K = R^{-1} B^T P.
Both with the convention u = -K x and V*(x) = x^T P x.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

import numpy as np
import scipy.linalg as sla
from numpy.typing import NDArray

from adpkit._typing import ArrayLike, FloatArray
from adpkit._validation import as_matrix, as_square, as_symmetric, check_psd
from adpkit.errors import NotStabilizableError, NotStabilizingError


@dataclass(frozen=True)
class RiccatiSolution:
    """Stabilizing solution of an algebraic Riccati equation.

    Attributes
    ----------
    P : (n, n) symmetric solution, V*(x) = x^T P x
    K : (m, n) optimal gain, u = -K x
    residual : max abs entry of the Riccati residual at P
    closed_loop_eigenvalues : eigenvalues of A - B K (complex where A - B K has complex modes)
    """

    P: FloatArray
    K: FloatArray
    residual: float
    closed_loop_eigenvalues: NDArray[np.inexact[Any]]


def _lq_data(
    A: ArrayLike, B: ArrayLike, Q: ArrayLike, R: ArrayLike
) -> tuple[FloatArray, FloatArray, FloatArray, FloatArray]:
    A = as_square("A", A)
    n = A.shape[0]
    B = as_matrix("B", B, (n, None))
    Q = as_symmetric("Q", Q, n)
    R = as_symmetric("R", R, B.shape[1])
    check_psd("Q", Q, strict=False)
    check_psd("R", R, strict=True)
    return A, B, Q, R


def _uncontrollable_modes(
    A: FloatArray,
    B: FloatArray,
    unstable: Callable[[NDArray[Any]], NDArray[np.bool_]],
    tol: float = 1e-9,
) -> list[complex]:
    """Eigenvalues lam (selected by ``unstable``) failing the PBH test rank[A - lam I, B] = n."""
    n = A.shape[0]
    bad = []
    for lam in np.linalg.eigvals(A)[unstable(np.linalg.eigvals(A))]:
        M = np.hstack([A - lam * np.eye(n), B])
        s = np.linalg.svd(M, compute_uv=False)
        if s[-1] <= tol * max(1.0, s[0]):
            bad.append(complex(lam))
    return bad


def _check_stabilizable_detectable(
    A: FloatArray, B: FloatArray, Q: FloatArray, discrete: bool
) -> None:
    def unstable(ev: NDArray[Any]) -> NDArray[np.bool_]:
        return np.abs(ev) >= 1 - 1e-12 if discrete else ev.real >= -1e-12

    bad = _uncontrollable_modes(A, B, unstable)
    if bad:
        raise NotStabilizableError(
            f"(A, B) is not stabilizable: unstable mode(s) {np.round(bad, 6).tolist()} "
            "cannot be moved by B (PBH test)"
        )
    # detectability of (A, Q^{1/2}) is stabilizability of (A^T, Q^{1/2})
    w, V = np.linalg.eigh(Q)
    C = (V * np.sqrt(np.clip(w, 0, None))) @ V.T
    bad = _uncontrollable_modes(A.T, C, unstable)
    if bad:
        raise NotStabilizableError(
            f"(A, Q^(1/2)) is not detectable: unstable mode(s) {np.round(bad, 6).tolist()} "
            "are not seen by Q, so no stabilizing Riccati solution exists"
        )


def dare_residual(
    A: FloatArray, B: FloatArray, Q: FloatArray, R: FloatArray, P: FloatArray
) -> float:
    """Max abs entry of A^T P A - P + Q - A^T P B (R + B^T P B)^{-1} B^T P A."""
    BtPA = B.T @ P @ A
    res = A.T @ P @ A - P + Q - BtPA.T @ np.linalg.solve(R + B.T @ P @ B, BtPA)
    return float(np.max(np.abs(res)))


def care_residual(
    A: FloatArray, B: FloatArray, Q: FloatArray, R: FloatArray, P: FloatArray
) -> float:
    """Max abs entry of A^T P + P A + Q - P B R^{-1} B^T P."""
    PB = P @ B
    res = A.T @ P + P @ A + Q - PB @ np.linalg.solve(R, PB.T)
    return float(np.max(np.abs(res)))


def dare(A: ArrayLike, B: ArrayLike, Q: ArrayLike, R: ArrayLike) -> RiccatiSolution:
    """Stabilizing solution of the discrete algebraic Riccati equation (scipy oracle).

    Raises :class:`NotStabilizableError` when (A, B) is not stabilizable or (A, Q) not detectable.
    """
    A, B, Q, R = _lq_data(A, B, Q, R)
    _check_stabilizable_detectable(A, B, Q, discrete=True)
    P = sla.solve_discrete_are(A, B, Q, R)
    P = 0.5 * (P + P.T)
    K = np.linalg.solve(R + B.T @ P @ B, B.T @ P @ A)
    return RiccatiSolution(P, K, dare_residual(A, B, Q, R, P), np.linalg.eigvals(A - B @ K))


def care(A: ArrayLike, B: ArrayLike, Q: ArrayLike, R: ArrayLike) -> RiccatiSolution:
    """Stabilizing solution of the continuous algebraic Riccati equation (scipy oracle)."""
    A, B, Q, R = _lq_data(A, B, Q, R)
    _check_stabilizable_detectable(A, B, Q, discrete=False)
    P = sla.solve_continuous_are(A, B, Q, R)
    P = 0.5 * (P + P.T)
    K = np.linalg.solve(R, B.T @ P)
    return RiccatiSolution(P, K, care_residual(A, B, Q, R, P), np.linalg.eigvals(A - B @ K))


def spectral_radius(M: ArrayLike) -> float:
    """max |eig(M)|."""
    return float(np.max(np.abs(np.linalg.eigvals(np.asarray(M, dtype=float)))))


def dt_policy_cost(
    A: ArrayLike, B: ArrayLike, Q: ArrayLike, R: ArrayLike, K: ArrayLike
) -> FloatArray:
    """P_K with x^T P_K x = sum_k r(x_k, -K x_k) under x+ = (A - B K) x (discrete Lyapunov).

    Raises :class:`NotStabilizingError` if A - B K is not Schur.
    """
    A, B, Q, R = _lq_data(A, B, Q, R)
    K = as_matrix("K", K, (B.shape[1], A.shape[0]))
    Acl = A - B @ K
    rho = spectral_radius(Acl)
    if rho >= 1.0:
        raise NotStabilizingError(
            f"K is not stabilizing: spectral radius of A - B K is {rho:.6g} (must be < 1)"
        )
    P = sla.solve_discrete_lyapunov(Acl.T, Q + K.T @ R @ K)
    return 0.5 * (P + P.T)


def ct_policy_cost(
    A: ArrayLike, B: ArrayLike, Q: ArrayLike, R: ArrayLike, K: ArrayLike
) -> FloatArray:
    """P_K with x^T P_K x = int r(x, -K x) dt under xdot = (A - B K) x (Lyapunov equation)."""
    A, B, Q, R = _lq_data(A, B, Q, R)
    K = as_matrix("K", K, (B.shape[1], A.shape[0]))
    Acl = A - B @ K
    alpha = float(np.max(np.linalg.eigvals(Acl).real))
    if alpha >= 0.0:
        raise NotStabilizingError(
            f"K is not stabilizing: max real part of eig(A - B K) is {alpha:.6g} (must be < 0)"
        )
    P = sla.solve_continuous_lyapunov(Acl.T, -(Q + K.T @ R @ K))
    return 0.5 * (P + P.T)
