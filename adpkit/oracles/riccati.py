"""Exact answers for LQ problems: DARE, CARE and Lyapunov policy costs.

DARE (S0-02): A^T P A - P + Q - A^T P B (B^T P B + R)^{-1} B^T P A = 0,
              K = (R + B^T P B)^{-1} B^T P A.
CARE:         A^T P + P A + Q - P B R^{-1} B^T P = 0,                   K = R^{-1} B^T P.
Both with the convention u = -K x and V*(x) = x^T P x.

What the oracles refuse, and why (scale-aware):

- The stabilizing solution exists iff (A, B) is stabilizable and no mode of A on the stability
  boundary (|lambda| = 1 DT, Re lambda = 0 CT) is unobservable through Q^{1/2}. Both are PBH
  tests on a balanced pencil: B and Q^{1/2} are scaled to the norm of A first (the tests are
  invariant under that scaling), so a badly scaled but controllable pair is not refused.
- (A, Q^{1/2}) merely not detectable (an unobservable mode strictly outside the stability
  region): the stabilizing solution still exists and is returned; it is the optimum over
  *stabilizing* feedbacks, while the unconstrained LQ optimum leaves that mode unstable (it costs
  nothing). ``detectable`` is then False and a :class:`~adpkit.errors.DetectabilityWarning` says so.
- Before scipy solves, the input is rescaled (B' = c B, R' = c^2 R leaves P unchanged) so that
  |B'| matches |A|, and Q, R' are divided by s = max(|Q|, |R'|) (P scales by s exactly): large
  or small weights and input gains do not lose digits.
- The answer is plugged back in: the relative residual |Res|_max / (|A^T P A|_max + |P|_max +
  |Q|_max) (DT; CT |A^T P|_max + |Q|_max) above :data:`RELATIVE_RESIDUAL_BOUND` = 1e-8 (six digits
  lost against scipy's usual 1e-14) raises :class:`~adpkit.errors.InaccurateSolutionError`, as
  does a solver failure; so does a "solution" whose closed loop is not stable.
"""

from __future__ import annotations

import warnings
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

import numpy as np
import scipy.linalg as sla
from numpy.typing import NDArray

from adpkit._typing import ArrayLike, FloatArray
from adpkit._validation import as_matrix, as_square, as_symmetric, check_psd
from adpkit.errors import (
    DetectabilityWarning,
    InaccurateSolutionError,
    NotStabilizableError,
    NotStabilizingError,
)

#: the relative Riccati residual above which an oracle answer is refused (module docstring)
RELATIVE_RESIDUAL_BOUND = 1e-8


@dataclass(frozen=True)
class RiccatiSolution:
    """Stabilizing solution of an algebraic Riccati equation.

    Attributes
    ----------
    P : (n, n) symmetric solution, V*(x) = x^T P x
    K : (m, n) optimal gain, u = -K x
    residual : max abs entry of the Riccati residual at P
    closed_loop_eigenvalues : eigenvalues of A - B K (complex where A - B K has complex modes)
    relative_residual : residual relative to the size of the equation's terms (module docstring)
    detectable : whether (A, Q^{1/2}) is detectable (False: P is the best stabilizing answer)
    """

    P: FloatArray
    K: FloatArray
    residual: float
    closed_loop_eigenvalues: NDArray[np.inexact[Any]]
    relative_residual: float = 0.0
    detectable: bool = True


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
    select: Callable[[NDArray[Any]], NDArray[np.bool_]],
    tol: float = 1e-9,
) -> list[complex]:
    """Eigenvalues lam (selected by ``select``) failing the PBH test rank[A - lam I, B] = n.

    B is scaled to the norm of A first (rank is invariant), so a controllable pair of very
    different scales passes; lam is relative to |A| as well.
    """
    n = A.shape[0]
    a = max(float(np.linalg.norm(A, 2)), 1e-300)
    b = float(np.linalg.norm(B, 2))
    if b == 0.0:
        return [complex(lam) for lam in np.linalg.eigvals(A)[select(np.linalg.eigvals(A))]]
    Bs = B / b  # [A - lam I, B |A| / |B|] / |A|, written so that no factor overflows
    bad = []
    ev = np.linalg.eigvals(A)
    for lam in ev[select(ev)]:
        M = np.hstack([(A - lam * np.eye(n)) / a, Bs])
        try:
            s = np.linalg.svd(M, compute_uv=False)
        except np.linalg.LinAlgError as exc:
            raise InaccurateSolutionError(
                f"the PBH test of mode {complex(lam):.6g} failed ({exc}): A is too badly "
                f"scaled for double precision (|A| = {a:.3g}, |B| = {b:.3g})"
            ) from exc
        if s[-1] <= tol * max(1.0, s[0]):
            bad.append(complex(lam))
    return bad


def _check_stabilizable_detectable(
    A: FloatArray, B: FloatArray, Q: FloatArray, discrete: bool
) -> bool:
    """Raise unless the stabilizing solution exists; return whether (A, Q^{1/2}) is detectable."""
    boundary_tol = 1e-9

    def unstable(ev: NDArray[Any]) -> NDArray[np.bool_]:
        return np.abs(ev) >= 1 - 1e-12 if discrete else ev.real >= -1e-12

    def on_boundary(ev: NDArray[Any]) -> NDArray[np.bool_]:
        return (np.abs(np.abs(ev) - 1) <= boundary_tol if discrete
                else np.abs(ev.real) <= boundary_tol * max(1.0, float(np.max(np.abs(ev)))))

    bad = _uncontrollable_modes(A, B, unstable)
    if bad:
        raise NotStabilizableError(
            f"(A, B) is not stabilizable: unstable mode(s) {np.round(bad, 6).tolist()} "
            "cannot be moved by B (PBH test)"
        )
    # observability of (A, Q^{1/2}) is controllability of (A^T, Q^{1/2})
    w, V = np.linalg.eigh(Q)
    C = (V * np.sqrt(np.clip(w, 0, None))) @ V.T
    edge = _uncontrollable_modes(A.T, C, on_boundary)
    region = "on the unit circle" if discrete else "on the imaginary axis"
    if edge:
        raise NotStabilizableError(
            f"no stabilizing Riccati solution exists: mode(s) {np.round(edge, 6).tolist()} "
            f"{region} are not seen by Q^(1/2) (PBH test)"
        )
    hidden = _uncontrollable_modes(A.T, C, unstable)
    if hidden:
        warnings.warn(
            f"(A, Q^(1/2)) is not detectable: unstable mode(s) {np.round(hidden, 6).tolist()} "
            "cost nothing, so the unconstrained LQ optimum leaves them unstable; the returned P "
            "is the stabilizing solution (the optimum over stabilizing feedbacks)",
            DetectabilityWarning,
            stacklevel=3,
        )
        return False
    return True


def _solve_checked(
    solver: Callable[..., FloatArray],
    residual: Callable[[FloatArray], float],
    scale_terms: Callable[[FloatArray], float],
    A: FloatArray, B: FloatArray, Q: FloatArray, R: FloatArray,
    what: str,
) -> tuple[FloatArray, float, float]:
    """(P, residual, relative residual) from scipy on a rescaled problem with the same P.

    Inputs: u = c u' with B' = c B, R' = c^2 R, c = max(1, |A|) / |B| (P is unchanged); then the
    weights: Q, R' divided by s = max(|Q|, |R'|) (P scales by s).
    """
    try:
        with np.errstate(all="ignore"):
            c = np.float64(max(1.0, float(np.linalg.norm(A, 2)))) / max(
                float(np.linalg.norm(B, 2)), 1e-300)
            Bc, Rc = B * c, R * (c * c)
            s = max(float(np.max(np.abs(Q))), float(np.max(np.abs(Rc))))
            if not (np.isfinite(s) and np.all(np.isfinite(Bc))):
                raise ValueError(f"the input scaling c = {c:.3g} overflows")
            P = s * solver(A, Bc, Q / s, Rc / s)
    except (np.linalg.LinAlgError, ValueError, OverflowError) as exc:
        raise InaccurateSolutionError(
            f"{what}: scipy could not solve this problem ({exc}); it is too badly scaled or "
            "conditioned for double precision (rescale states or time)"
        ) from exc
    P = 0.5 * (P + P.T)
    res = residual(P)
    terms = scale_terms(P)
    rel = res / terms if terms > 0 else (0.0 if res == 0 else np.inf)
    if not np.all(np.isfinite(P)) or not np.isfinite(rel) or rel > RELATIVE_RESIDUAL_BOUND:
        raise InaccurateSolutionError(
            f"{what}: the computed P does not solve the equation: relative residual {rel:.3g} "
            f"> {RELATIVE_RESIDUAL_BOUND:g} (the problem is too badly scaled or conditioned "
            "for double precision; rescale states or time)"
        )
    return P, res, float(rel)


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

    Raises :class:`NotStabilizableError` when no stabilizing solution exists and
    :class:`InaccurateSolutionError` when double precision cannot deliver it (module docstring).

    Examples
    --------
    Online example 1 of the seed (S0-02, tier A1/A2):

    >>> import numpy as np
    >>> sol = dare([[0, -0.8], [0.8, 1.8]], [[0], [-1]], np.eye(2), 1.0)
    >>> np.round(sol.K, 6)
    array([[-0.632911, -1.256141]])
    >>> np.round([sol.P[0, 0], 2 * sol.P[0, 1], sol.P[1, 1]], 4)
    array([1.5063, 2.0098, 3.7879])
    >>> round(float(np.abs(sol.closed_loop_eigenvalues).max()), 4)  # spectral radius of A - B K
    0.3656
    """
    A, B, Q, R = _lq_data(A, B, Q, R)
    detectable = _check_stabilizable_detectable(A, B, Q, discrete=True)
    P, res, rel = _solve_checked(
        sla.solve_discrete_are, lambda P: dare_residual(A, B, Q, R, P),
        lambda P: float(np.max(np.abs(A.T @ P @ A)) + np.max(np.abs(P)) + np.max(np.abs(Q))),
        A, B, Q, R, "dare",
    )
    K = np.asarray(np.linalg.solve(R + B.T @ P @ B, B.T @ P @ A), dtype=float)
    ev = np.linalg.eigvals(A - B @ K)
    if not np.max(np.abs(ev)) < 1:
        raise InaccurateSolutionError(
            f"dare: the computed solution does not stabilize: spectral radius of A - B K is "
            f"{np.max(np.abs(ev)):.6g}"
        )
    return RiccatiSolution(P, K, res, ev, rel, detectable)


def care(A: ArrayLike, B: ArrayLike, Q: ArrayLike, R: ArrayLike) -> RiccatiSolution:
    """Stabilizing solution of the continuous algebraic Riccati equation (scipy oracle).

    Refusals as for :func:`dare` (module docstring).

    Examples
    --------
    The double integrator with Q = I, R = 1 has K = [1, sqrt(3)]:

    >>> import numpy as np
    >>> np.round(care([[0, 1], [0, 0]], [[0], [1]], np.eye(2), 1.0).K, 6)
    array([[1.      , 1.732051]])
    """
    A, B, Q, R = _lq_data(A, B, Q, R)
    detectable = _check_stabilizable_detectable(A, B, Q, discrete=False)
    P, res, rel = _solve_checked(
        sla.solve_continuous_are, lambda P: care_residual(A, B, Q, R, P),
        lambda P: float(2 * np.max(np.abs(A.T @ P)) + np.max(np.abs(Q))),
        A, B, Q, R, "care",
    )
    K = np.asarray(np.linalg.solve(R, B.T @ P), dtype=float)
    ev = np.linalg.eigvals(A - B @ K)
    if not np.max(ev.real) < 0:
        raise InaccurateSolutionError(
            f"care: the computed solution does not stabilize: max real part of eig(A - B K) is "
            f"{np.max(ev.real):.6g}"
        )
    return RiccatiSolution(P, K, res, ev, rel, detectable)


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
