"""Finite-horizon LQ oracle: the Riccati differential equation, integrated tightly backward.

For xdot = A x + B u (+ E d) and the fixed-final-time cost

    V(x(t0), t0) = x(tf)^T S x(tf) + int_{t0}^{tf} x^T Q x + u^T R u (- gamma^2 d^T d) dt

the value is V(x, t) = x^T P(t) x with

    -Pdot = A^T P + P A + Q - P (B R^{-1} B^T - gamma^{-2} E E^T) P,     P(tf) = S,

u*(x, t) = -K(t) x with K(t) = R^{-1} B^T P(t) and, for the game (E, gamma given), the worst
disturbance d*(x, t) = gamma^{-2} E^T P(t) x. Without E this is the ordinary Riccati DE
(seed-spec S1-03 "check", tier C2). With the quadratic basis its solution is the exact answer of
the NN least-squares weight ODE (17): [w1, w2, w3] = [P11, 2 P12, P22] for n = 2.

The game Riccati DE can escape to infinity in backward time (gamma below the finite-horizon
attenuation level); that stops with :class:`~adpkit.errors.BackwardEscapeError`.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any, Literal

import numpy as np
from scipy.integrate import solve_ivp

from adpkit._typing import ArrayLike, FloatArray
from adpkit._validation import (
    as_int,
    as_matrix,
    as_real,
    as_symmetric,
    check_option,
    check_positive,
    check_psd,
)
from adpkit.errors import BackwardEscapeError, InaccurateSolutionError, InvalidParameterError
from adpkit.oracles.riccati import _lq_data

IvpMethod = Literal["DOP853", "RK45", "Radau", "LSODA", "BDF"]

class _WorkBoundExceeded(Exception):
    """Internal: riccati_de's right-hand side was called more than max_evaluations times."""


@dataclass(frozen=True, eq=False)
class RiccatiDESolution:
    """Solution P(t) of the (game) Riccati differential equation on [t0, tf].

    Attributes
    ----------
    t : (T,) increasing sample times from t0 to tf
    P : (T, n, n) P(t) at the sample times
    B, R : input matrix and weight (for the gain)
    E, gamma : disturbance matrix and attenuation level, or None
    t0, t_final : horizon
    dense : scipy OdeSolution over the backward integration (dense output)
    """

    t: FloatArray
    P: FloatArray
    B: FloatArray
    R: FloatArray
    E: FloatArray | None
    gamma: float | None
    t0: float
    t_final: float
    dense: Any

    def __call__(self, t: ArrayLike) -> FloatArray:
        """P(t) by dense interpolation; t scalar -> (n, n), t (k,) -> (k, n, n)."""
        t = np.asarray(t, dtype=float)
        if np.any(t < self.t0 - 1e-12) or np.any(t > self.t_final + 1e-12):
            raise InvalidParameterError(
                f"t must lie in [{self.t0}, {self.t_final}], got range "
                f"[{float(np.min(t))}, {float(np.max(t))}]"
            )
        n = self.B.shape[0]
        y = np.asarray(self.dense(np.clip(t, self.t0, self.t_final)))  # (n*n,) or (n*n, k)
        P = np.moveaxis(y.reshape((n, n) + t.shape), (0, 1), (-2, -1))
        return 0.5 * (P + np.swapaxes(P, -1, -2))

    def gain(self, t: ArrayLike) -> FloatArray:
        """K(t) = R^{-1} B^T P(t), shape (m, n) or (k, m, n); u = -K(t) x."""
        P = self(t)
        return np.asarray(np.linalg.solve(self.R, self.B.T @ P), dtype=float)

    def disturbance_gain(self, t: ArrayLike) -> FloatArray:
        """L(t) = gamma^{-2} E^T P(t) with the worst disturbance d = L(t) x (game only)."""
        if self.E is None or self.gamma is None:
            raise InvalidParameterError("disturbance_gain needs a game problem (E and gamma)")
        return (self.E.T @ self(t)) / self.gamma**2

    def cost(self, x0: ArrayLike, t: float | None = None) -> FloatArray:
        """Optimal cost-to-go x0^T P(t) x0 (t defaults to t0), batched over x0 (..., n)."""
        P = self(self.t0 if t is None else t)
        x0 = np.asarray(x0, dtype=float)
        return np.einsum("...i,ij,...j->...", x0, P, x0)


def riccati_de_rhs(
    P: FloatArray, A: FloatArray, Q: FloatArray, S_u: FloatArray
) -> FloatArray:
    """Pdot = -(A^T P + P A + Q - P S_u P) with S_u = B R^{-1} B^T (- gamma^-2 E E^T)."""
    return -(A.T @ P + P @ A + Q - P @ S_u @ P)


def riccati_de(
    A: ArrayLike,
    B: ArrayLike,
    Q: ArrayLike,
    R: ArrayLike,
    t_final: float,
    *,
    terminal_weight: ArrayLike | None = None,
    t0: float = 0.0,
    E: ArrayLike | None = None,
    gamma: float | None = None,
    n_samples: int = 201,
    method: IvpMethod = "DOP853",
    rtol: float = 1e-12,
    atol: float = 1e-12,
    escape_bound: float = 1e10,
    max_evaluations: int = 20_000,
) -> RiccatiDESolution:
    """Integrate the (game) Riccati differential equation backward from P(tf) = S.

    Parameters
    ----------
    A : (n, n), B : (n, m) the linear system xdot = A x + B u (+ E d)
    Q : (n, n) symmetric PSD, R : (m, m) symmetric PD
    t_final : final time tf (> t0)
    terminal_weight : (n, n) symmetric PSD S of the terminal cost x^T S x; default 0
    t0 : initial time
    E : (n, q) disturbance matrix and gamma > 0: the game Riccati DE; both or neither
    n_samples : number of sample times in [t0, tf]
    method, rtol, atol : scipy ``solve_ivp`` settings (tight by default: this is an oracle)
    escape_bound : max |P_ij| beyond which the solution is declared escaped
    max_evaluations : work bound, in right-hand-side evaluations (about 1700 DOP853 steps at
        the default). An integration that needs more (a stiff or badly scaled problem, e.g.
        |A| (tf - t0) >> 1 with an explicit method) raises
        :class:`~adpkit.errors.InaccurateSolutionError` instead of running for hours.

    Returns
    -------
    RiccatiDESolution

    Raises
    ------
    BackwardEscapeError
        when P(t) escapes to infinity before reaching t0 (only possible for the game).

    Examples
    --------
    The linear example of the seed (S1-03/S1-04, tier C2): A = [[2, 3], [5, 6]], B = diag(1, 2),
    Q = R = I, phi = 0, tf = 10; [P11, 2 P12, P22] at t = 0 and t = 9.9:

    >>> import numpy as np
    >>> sol = riccati_de([[2, 3], [5, 6]], [[1, 0], [0, 2]], np.eye(2), np.eye(2), 10.0)
    >>> P0, P99 = sol(0.0), sol(9.9)
    >>> np.round([P0[0, 0], 2 * P0[0, 1], P0[1, 1]], 4)
    array([3.161 , 5.6467, 3.6777])
    >>> np.round([P99[0, 0], 2 * P99[0, 1], P99[1, 1]], 4)
    array([0.1453, 0.1492, 0.2053])
    """
    A, B, Q, R = _lq_data(A, B, Q, R)
    n = A.shape[0]
    check_option("method", method, ("DOP853", "RK45", "Radau", "LSODA", "BDF"))
    tf, t0 = as_real("t_final", t_final), as_real("t0", t0)
    check_positive("t_final - t0", tf - t0)
    n_samples = as_int("n_samples", n_samples, minimum=2)
    rtol, atol = check_positive("rtol", rtol), check_positive("atol", atol)
    escape_bound = check_positive("escape_bound", escape_bound)
    max_evaluations = as_int("max_evaluations", max_evaluations, minimum=1)
    S = np.zeros((n, n)) if terminal_weight is None else as_symmetric("terminal_weight",
                                                                       terminal_weight, n)
    check_psd("terminal_weight", S, strict=False)
    S_u = B @ np.linalg.solve(R, B.T)
    if (E is None) != (gamma is None):
        raise InvalidParameterError("give both E and gamma for the game Riccati DE, or neither")
    Em = None
    g = None
    if E is not None:
        Em = as_matrix("E", E, (n, None))
        g = check_positive("gamma", gamma)  # type: ignore[arg-type]  # None is refused inside
        S_u = S_u - (Em @ Em.T) / g**2

    evaluations = [0]

    def rhs(t: float, y: FloatArray) -> FloatArray:
        evaluations[0] += 1
        if evaluations[0] > max_evaluations:
            raise _WorkBoundExceeded()
        P = y.reshape(n, n)
        return riccati_de_rhs(P, A, Q, S_u).ravel()

    def escaped(t: float, y: FloatArray) -> float:
        return escape_bound - float(np.max(np.abs(y)))

    escaped.terminal = True  # type: ignore[attr-defined]
    t_eval = np.linspace(tf, t0, n_samples)
    try:
        sol = solve_ivp(rhs, (tf, t0), S.ravel(), method=method, t_eval=t_eval, rtol=rtol,
                        atol=atol, dense_output=True, events=escaped)
    except _WorkBoundExceeded:
        raise InaccurateSolutionError(
            f"the Riccati DE needed more than max_evaluations = {max_evaluations} "
            f"right-hand-side evaluations with method {method!r} over [{t0}, {tf}] "
            f"(max |A| = {np.max(np.abs(A)):.3g}): the problem is stiff or badly scaled; "
            "use method='Radau', shorten the horizon, rescale the problem or raise "
            "max_evaluations"
        ) from None
    if sol.status != 0 or sol.y.shape[1] != len(t_eval):
        # with t_eval, sol.t holds only the sample times reached: none when it stopped early
        t_stop, y_stop = (float(sol.t[-1]), sol.y[:, -1]) if len(sol.t) else (tf, S.ravel())
        if sol.status == 1 and sol.t_events[0].size:  # the escape event fired
            t_stop, y_stop = float(sol.t_events[0][0]), sol.y_events[0][0]
        raise BackwardEscapeError(
            f"the Riccati DE escaped in backward time at t = {t_stop:.6g} (horizon "
            f"[{t0}, {tf}], max |P| = {np.max(np.abs(y_stop)):.3g}): {sol.message}. "
            "For the game this means gamma is below the attenuation level achievable over "
            "this horizon; raise gamma or shorten the horizon"
        )
    P = sol.y.T.reshape(-1, n, n)[::-1]
    P = 0.5 * (P + np.swapaxes(P, -1, -2))
    return RiccatiDESolution(
        t=sol.t[::-1].copy(), P=P, B=B, R=R, E=Em, gamma=g, t0=t0, t_final=tf, dense=sol.sol
    )
