"""Game algebraic Riccati equation of the LQ zero-sum game / H-infinity state feedback.

For xdot = A x + B u + E d with the cost int x^T Q x + u^T R u - gamma^2 |d|^2 dt (seed-spec
S1-06/S1-08, the LQ case of the HJI), V*(x) = x^T P x with P the stabilizing solution of

    A^T P + P A + Q - P (B R^{-1} B^T - E E^T / gamma^2) P = 0,

and the saddle-point policies (u* = -1/2 R^{-1} B^T dV/dx, d* = 1/(2 gamma^2) E^T dV/dx)

    u* = -K x,  K = R^{-1} B^T P;        d* = L x,  L = E^T P / gamma^2.

Sign convention: **u = -K x** (as :func:`adpkit.oracles.care`) and **d = +L x**. The seed prints
the RTAC result (S1-08) as the feedback itself, u = [0.9543, 0.5704, -0.3177, -0.9281] x = -K x
and d = [0.0004, 0.0719, 0.0030, 0.0068] x = L x; this module reproduces both to 4 decimals.

The solution is computed with scipy's ``solve_continuous_are`` on the stacked input [B, E] with
the indefinite weight blkdiag(R, -gamma^2 I), and then checked: it must be symmetric, positive
semidefinite, make A - B K + E L Hurwitz and have a small residual. A stabilizing PSD solution
exists only for gamma above the smallest achievable attenuation gamma*; below it a clear
:class:`InvalidParameterError` says so and reports gamma* (found by bisection,
:func:`min_attenuation`).

Reference: T. Basar & P. Bernhard, *H-infinity optimal control and related minimax design
problems*, Birkhauser 1995; Abu-Khalaf, Lewis & Huang, IEEE TAC 51(12), 2006.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import scipy.linalg as sla

from adpkit._typing import ArrayLike, FloatArray
from adpkit._validation import as_matrix, check_positive
from adpkit.errors import InvalidParameterError
from adpkit.oracles.riccati import _lq_data


@dataclass(frozen=True)
class GameRiccatiSolution:
    """Stabilizing solution of the game ARE.

    Attributes
    ----------
    P : (n, n) symmetric PSD solution, V*(x) = x^T P x
    K : (m, n) control gain, u* = -K x
    L : (q, n) disturbance gain, d* = +L x
    gamma : the attenuation level
    residual : max abs entry of the game-ARE residual at P
    closed_loop_eigenvalues : eigenvalues of A - B K + E L (all in the open left half plane)
    """

    P: FloatArray
    K: FloatArray
    L: FloatArray
    gamma: float
    residual: float
    closed_loop_eigenvalues: FloatArray


def game_care_residual(
    A: FloatArray, B: FloatArray, E: FloatArray, Q: FloatArray, R: FloatArray, gamma: float,
    P: FloatArray,
) -> float:
    """max |A^T P + P A + Q - P (B R^-1 B^T - E E^T / gamma^2) P|."""
    G = B @ np.linalg.solve(R, B.T) - E @ E.T / gamma**2
    return float(np.max(np.abs(A.T @ P + P @ A + Q - P @ G @ P)))


def _try_solve(
    A: FloatArray, B: FloatArray, E: FloatArray, Q: FloatArray, R: FloatArray, gamma: float,
    tol: float,
) -> tuple[GameRiccatiSolution | None, str]:
    """Solve and verify; (solution, "") or (None, reason)."""
    q = E.shape[1]
    Bs = np.hstack([B, E])
    Rs = sla.block_diag(R, -(gamma**2) * np.eye(q))
    try:
        P = sla.solve_continuous_are(A, Bs, Q, Rs)
    except (np.linalg.LinAlgError, ValueError) as exc:
        return None, f"no stabilizing solution ({exc})"
    if not np.all(np.isfinite(P)):
        return None, "the Riccati solver returned non-finite entries"
    P = 0.5 * (P + P.T)
    K = np.linalg.solve(R, B.T @ P)
    L = E.T @ P / gamma**2
    eig = np.linalg.eigvals(A - B @ K + E @ L)
    res = game_care_residual(A, B, E, Q, R, gamma, P)
    scale = max(1.0, float(np.max(np.abs(P))))
    if res > tol * scale**2:
        return None, f"the solution has a large residual {res:.3g}"
    if np.max(eig.real) >= 0:
        return None, f"A - B K + E L is not Hurwitz (max Re eig {np.max(eig.real):.3g})"
    min_eig = float(np.min(np.linalg.eigvalsh(P)))
    if min_eig < -1e-9 * scale:
        return None, f"P is not positive semidefinite (min eigenvalue {min_eig:.3g})"
    sol = GameRiccatiSolution(P=P, K=K, L=L, gamma=float(gamma), residual=res,
                              closed_loop_eigenvalues=eig)
    return sol, ""


def _game_data(
    A: ArrayLike, B: ArrayLike, E: ArrayLike, Q: ArrayLike, R: ArrayLike
) -> tuple[FloatArray, FloatArray, FloatArray, FloatArray, FloatArray]:
    A, B, Q, R = _lq_data(A, B, Q, R)
    E = as_matrix("E", E, (A.shape[0], None))
    return A, B, E, Q, R


def game_care(
    A: ArrayLike,
    B: ArrayLike,
    E: ArrayLike,
    Q: ArrayLike,
    R: ArrayLike,
    gamma: float,
    *,
    tol: float = 1e-8,
) -> GameRiccatiSolution:
    """Stabilizing PSD solution of the game ARE (H-infinity Riccati equation).

    Parameters
    ----------
    A : (n, n), B : (n, m), E : (n, q) system matrices of xdot = A x + B u + E d.
    Q : (n, n) PSD state weight (h^T h = x^T Q x); R : (m, m) PD input weight.
    gamma : attenuation level > 0.
    tol : acceptance threshold on the residual (relative to max |P|^2).

    Returns
    -------
    GameRiccatiSolution
        P, K (u = -K x), L (d = L x), residual, closed-loop eigenvalues.

    Raises
    ------
    InvalidParameterError
        If gamma is at or below the smallest achievable attenuation (no stabilizing PSD
        solution); the message gives the reason and gamma*.
    """
    A, B, E, Q, R = _game_data(A, B, E, Q, R)
    gamma = check_positive("gamma", gamma)
    sol, why = _try_solve(A, B, E, Q, R, gamma, tol)
    if sol is None:
        try:
            g_star = min_attenuation(A, B, E, Q, R)
            hint = f"the smallest achievable attenuation is gamma* ~ {g_star:.6g}"
        except InvalidParameterError as exc:
            hint = str(exc)
        raise InvalidParameterError(
            f"gamma = {gamma:g} is below the achievable attenuation: {why}; {hint}; "
            "choose a larger gamma"
        )
    return sol


def min_attenuation(
    A: ArrayLike,
    B: ArrayLike,
    E: ArrayLike,
    Q: ArrayLike,
    R: ArrayLike,
    *,
    gamma_max: float = 1e6,
    rtol: float = 1e-6,
) -> float:
    """Smallest gamma for which the game ARE has a stabilizing PSD solution, by bisection.

    Returns the upper end of the final bracket (a gamma that works), to relative ``rtol``.
    """
    A, B, E, Q, R = _game_data(A, B, E, Q, R)

    def ok(g: float) -> bool:
        return _try_solve(A, B, E, Q, R, g, 1e-8)[0] is not None

    hi = float(gamma_max)
    if not ok(hi):
        raise InvalidParameterError(
            f"no stabilizing solution even at gamma = {hi:g}: (A, B) may not be stabilizable"
        )
    lo = hi
    while lo > 1e-12 and ok(lo):
        hi, lo = lo, lo / 4
    if lo <= 1e-12:
        return hi
    while hi - lo > rtol * hi:
        mid = 0.5 * (lo + hi)
        if ok(mid):
            hi = mid
        else:
            lo = mid
    return hi
