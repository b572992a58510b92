r"""Fixed-final-time HJB / HJI by NN least squares with time-varying weights.

Reference: T. Cheng, F. L. Lewis, M. Abu-Khalaf, Automatica 43(3):482-490, 2007 (unconstrained);
IEEE TNN 18(6):1725-1737, 2007 (constrained inputs); Cheng's 2006 dissertation (H-infinity).
Seed-spec S1-02, S1-03, S1-06, S1-09.

Problem (S1-02). xdot = f(x) + g(x) u (+ k(x) d), cost
V(x(t0), t0) = phi(x(tf)) + int_{t0}^{tf} Q(x) + W(u) (- gamma^2 |d|^2) dt, and the HJB (HJI)

    -dV/dt = min_u max_d H(x, dV/dx, u, d),  H = dV/dx^T (f + g u + k d) + Q + W(u) - gamma^2 |d|^2,

with V(x, tf) = phi(x). The Hamiltonian, the saddle-point disturbance d* = 1/(2 gamma^2) k^T dV/dx
(S1-06) and the greedy control (u* = -1/2 R^{-1} g^T dV/dx for quadratic W, eq. 5-6, or
u* = -A tanh(R^{-1} g^T dV/dx / (2A)) for the tanh W, eq. 23) come from
:mod:`adpkit.hamiltonian` and the cost objects. Unconstrained, H(x, u*, d*) has the closed form
dV/dx^T f + Q - dV/dx^T ghat ghat^T dV/dx with

    ghat ghat^T = 1/4 g R^{-1} g^T - 1/(4 gamma^2) k k^T        (no disturbance: the first term).

Approximation (9)-(13). V_L(x, t) = w(t)^T sigma(x), dV/dx = grad(sigma)^T w; the HJB residual

    e_L(x, t) = wdot^T sigma(x) + H(x, grad(sigma)^T w, u*, d*).

Galerkin condition (15): <e_L, sigma>_Omega = 0. With the integral over Omega taken by a
quadrature on mesh points x_1..x_p (equal weights: a grid or uniform random samples on a box),
it is the mesh least-squares form (16)-(17):

    A^T A wdot + A^T B w - A^T C(w) + A^T D = 0,
    wdot = -(A^T A)^{-1} A^T B w + (A^T A)^{-1} A^T C(w) - (A^T A)^{-1} A^T D,        (17)

A = [sigma(x_i)^T] (p x L), B = [(grad(sigma)(x_i) f(x_i))^T], C(w)_i = w^T M(x_i) w with
M = grad(sigma) ghat ghat^T grad(sigma)^T, D = [Q(x_i)]. Constrained (25)-(27) replaces
-C(w) by the saturated terms W(u*(x_i)) + dV/dx^T g u*(x_i); in general

    wdot = -(A^T A)^{-1} A^T [H(x_i, grad(sigma)(x_i)^T w, u*, d*)]_{i=1..p}.

(A^T A)^{-1} A^T is computed by :func:`adpkit._linalg.full_rank_pinv`, the library's one
full-rank rule (a rank-deficient A raises InsufficientExcitationError, whatever ``throw``
says: the mesh is input). The ODE is integrated backward from w(tf) = the least-squares
projection of phi on sigma.

Right-hand sides. ``rhs="tensor"`` (quadratic input cost only): (A^T A)^{-1} A^T C(w) contracts
the fixed 3-index tensor T_lab = sum_i [(A^T A)^{-1} A^T]_li M(x_i)_ab, computed once, so one
evaluation costs O(L^3) whatever the mesh size p. ``rhs="points"`` evaluates the Hamiltonian at
every mesh point (O(p L n)) with f, g, k and Q cached on the mesh; it is the form used with
constrained inputs. Both agree to rounding.

Status (:class:`~adpkit.solution.Status`). ESCAPED when the weights leave ``escape_bound`` or the
step size collapses before t0 (section III note 4: a poor basis, mesh region, horizon or Q makes
the weight ODE blow up in backward time; :class:`~adpkit.errors.BackwardEscapeError` with
``throw=True``, the partial solution on [t_escape, tf] with ``throw=False``); DIVERGED when the
right-hand side is NaN or inf at w(tf) or the integrated weights are not finite (NaN in the
problem data, not growth); INACCURATE when the integrated answer fails a check below
(:class:`~adpkit.errors.InaccurateSolutionError` with ``throw=True``); SUCCESS otherwise.

What the solver checks after integrating (issue 9: it reports what it can know).

- Sign. With Q >= 0 (every cost here), W(u) >= 0 (quadratic and tanh W alike) and phi >= 0,
  the value V(x, t) = min_u (max_d) J is >= 0: every admissible input has J >= 0 (for the game,
  d = 0 is one choice of the maximizer, so V >= min_u J(u, 0) >= 0). A negative value is
  therefore wrong, not merely inaccurate, and is a status, not a warning: INACCURATE when
  min V_L(x_i, t_k) < -``negative_value_tol`` x max |V_L(x_i, t_k)| over the mesh states x_i
  and the stored times t_k (default 1e-3: the weights are integrated to rtol 1e-8, so a dip
  of 0.1 % of the value's scale is approximation error of the sign the problem excludes, not
  rounding). phi >= 0 is known for phi = 0 and for a PSD matrix S; a callable phi is checked
  at the mesh and the held-out states (samples: a phi negative only between them is the
  user's to know). When phi is not >= 0 the sign check is skipped (``stats["sign_check"]``
  says so). Van der Pol (mu = 1) with a degree-8 even basis on
  [-2, 2]^2 and |u| <= 1 gives V(x, 0) of -1e5 on the mesh and is INACCURATE.
- HJB residual. INACCURATE when ``stats["hjb_residual_relative"]`` (the rms of e_L over
  held-out states and ``n_validation_times`` times, divided by the rms of Q(x) there) exceeds
  ``hjb_residual_tol`` (default 1: the residual is then as large as the state cost, the one
  term of the equation fixed by the problem, so V_L does not solve the HJB even roughly; for
  scale, the cheng2007 reproductions measure 0.02 to 0.63). Not evaluated (no threshold) when
  ``n_validation = 0``.
- Terminal projection. ``projection_tol`` (default 1e-6, above rounding: phi is not in the span
  of sigma, so V_L(x, tf) = sigma^T w(tf) differs from phi) warns
  :class:`TerminalProjectionWarning` by default: the solution is then the exact-as-possible
  answer for the projected terminal cost, which is often what the user wants (a quadratic basis
  for a quartic phi), so it is not a failure by default; ``on_unrepresentable="inaccurate"``
  makes it the status INACCURATE and ``"raise"`` an InvalidParameterError before integrating.
- Closed loop leaving the training box. Outside the mesh's bounding box V_L is an
  extrapolation: no residual was fitted there. Given ``x0`` states, the solver simulates the
  NN feedback from them (:func:`adpkit.simulate_ct`) and warns
  :class:`~adpkit.errors.ExtrapolationWarning` when a trajectory spends more than
  ``outside_fraction_tol`` (default 0: any excursion) of [t0, tf] outside the box; the stats
  hold ``closed_loop_outside_fraction`` (the largest over x0) and ``closed_loop_max_excess``.
  A warning, not a status: outside the box the answer may still be right (a quadratic basis is
  exact everywhere for an LQ problem), and the solver cannot tell. The same check is
  :meth:`FiniteHorizonResult.check_trajectory` / :meth:`FiniteHorizonResult.check_closed_loop`;
  :func:`adpkit.suggest_mesh` proposes a box from sampled trajectories.

The stored weight history w(t) is the ODE solver's dense output re-expressed, step by step, as
polynomials in a local time (:class:`PiecewisePolynomial`, exact to rounding), so the solution
holds only arrays and pickles, saves and loads.
"""

from __future__ import annotations

import dataclasses
import math
import time
import warnings
from bisect import bisect_right
from collections.abc import Callable
from dataclasses import dataclass, field
from functools import cached_property
from typing import Any, Literal, cast

import numpy as np
from scipy.integrate import solve_ivp

from adpkit._linalg import full_rank_pinv
from adpkit._typing import ArrayLike, FloatArray
from adpkit._validation import (
    as_float_array,
    as_symmetric,
    check_instance,
    check_last_axis,
    check_positive,
)
from adpkit.bases.base import Basis
from adpkit.bases.polynomial import PolynomialBasis
from adpkit.costs.quadratic import QuadraticCost
from adpkit.costs.saturated import TanhSaturatedCost
from adpkit.errors import (
    AdpkitError,
    DivergenceError,
    ExtrapolationWarning,
    InvalidParameterError,
    NonFiniteError,
    NotAvailableError,
    ShapeError,
)
from adpkit.hamiltonian import (
    check_gamma,
    hamiltonian,
    optimal_hamiltonian,
    saddle_point_disturbance,
)
from adpkit.mesh import BoxExcursion, box_excursion, halton_points
from adpkit.options import Options, option, resolve_options
from adpkit.solution import Solution, Status, finish
from adpkit.systems.base import ContinuousTimeSystem

__all__ = [
    "CompiledFeedback",
    "FastFeedback",
    "FiniteHorizonOptions",
    "FiniteHorizonResult",
    "PiecewisePolynomial",
    "TerminalProjectionWarning",
    "casadi_greedy_control",
    "ghat_gram",
    "hji_hamiltonian",
    "solve_finite_horizon",
]

RhsKind = Literal["auto", "tensor", "points"]
IvpMethod = Literal["RK45", "DOP853", "Radau", "LSODA", "BDF", "RK23"]
TerminalCost = Callable[[FloatArray], FloatArray] | ArrayLike | None


class TerminalProjectionWarning(UserWarning):
    """The terminal cost phi is not representable in the basis (projection residual large)."""


# ----------------------------------------------------------------------------- options
@dataclass(frozen=True)
class FiniteHorizonOptions(Options):
    """Options of :func:`solve_finite_horizon`.

    Attributes
    ----------
    rhs : "tensor" (precomputed 3-index tensor, quadratic cost only), "points" (per mesh point)
        or "auto" (tensor when possible)
    method, rtol, atol : scipy ``solve_ivp`` settings for the backward integration
    n_samples : number of sample times of the stored weight history on [t0, tf]
    escape_bound : max |w_l| beyond which the ODE is declared escaped (status ESCAPED)
    projection_tol : relative residual ||A w(tf) - phi|| / ||phi|| above which the terminal
        cost counts as not representable
    on_unrepresentable : "warn" (TerminalProjectionWarning), "raise" (InvalidParameterError,
        before integrating) or "inaccurate" (status INACCURATE after integrating)
    n_validation : number of held-out states (Halton points in the mesh bounding box) for the
        HJB residual; 0 to skip
    n_validation_times : number of times in [t0, tf] at which the residual is evaluated
    rank_rtol : relative singular-value cut-off of the rank check of the mesh matrix
        A = [sigma(x_i)] (:func:`adpkit._linalg.full_rank_pinv`: singular values of the
        column-equilibrated A below rank_rtol x the largest count as zero); None: the module
        default max(p, L) eps
    hjb_residual_tol : relative HJB residual above which the status is INACCURATE (default 1:
        the residual as large as the state cost Q; see the module docstring); inf disables
    negative_value_tol : INACCURATE when min V < -negative_value_tol x max |V| on the mesh at
        the stored times while V >= 0 must hold (default 1e-3); inf disables
    outside_fraction_tol : with ``x0`` given, ExtrapolationWarning when a closed-loop
        trajectory spends more than this fraction of [t0, tf] outside the mesh box (default
        0: any excursion)
    """

    rhs: RhsKind = "auto"
    method: IvpMethod = "RK45"
    rtol: float = option(1e-8, gt=0)
    atol: float = option(1e-10, gt=0)
    n_samples: int = option(201, ge=2)
    escape_bound: float = option(1e6, gt=0)
    projection_tol: float = option(1e-6, ge=0)
    on_unrepresentable: Literal["warn", "raise", "inaccurate"] = "warn"
    n_validation: int = option(200, ge=0)
    n_validation_times: int = option(11, ge=1)
    rank_rtol: float | None = option(1e-10, gt=0, lt=1)
    hjb_residual_tol: float = option(1.0, gt=0, allow_inf=True)
    negative_value_tol: float = option(1e-3, ge=0, allow_inf=True)
    outside_fraction_tol: float = option(0.0, ge=0, lt=1)


# ----------------------------------------------------------------------------- weight history
def _dense_segments(dense: Any, degree: int) -> tuple[FloatArray, FloatArray, float]:
    """The ``solve_ivp`` dense output as piecewise polynomials in a local variable.

    On step j (ascending breakpoints tb_j < tb_{j+1}) the interpolant is exactly a polynomial
    of degree ``degree`` in t, so K = degree + 1 Chebyshev nodes determine it:
    w(t) = sum_k c_jk s^k with s = (2 t - tb_j - tb_{j+1}) / (tb_{j+1} - tb_j) in [-1, 1].
    Returns tb (S+1,), coefficients (S, K, L) and the largest relative disagreement with the
    dense output at points between the nodes (rounding level when ``degree`` is right).
    """
    ts = np.asarray(dense.ts, dtype=float)
    interps = list(dense.interpolants)
    if ts[-1] < ts[0]:  # backward integration: store ascending
        ts, interps = ts[::-1].copy(), interps[::-1]
    K = degree + 1
    nodes = np.cos(np.pi * (2 * np.arange(K) + 1) / (2 * K))
    Vinv = np.linalg.inv(nodes[:, None] ** np.arange(K))
    check = np.linspace(-0.95, 0.95, 4)
    Vchk = check[:, None] ** np.arange(K)
    coef = np.empty((len(interps), K, np.asarray(dense(ts[0])).shape[0]))
    worst, scale = 0.0, 0.0
    for j, itp in enumerate(interps):
        mid, half = 0.5 * (ts[j] + ts[j + 1]), 0.5 * (ts[j + 1] - ts[j])
        coef[j] = Vinv @ np.asarray(itp(mid + half * nodes)).T
        ref = np.asarray(itp(mid + half * check)).T
        worst = max(worst, float(np.max(np.abs(Vchk @ coef[j] - ref))))
        scale = max(scale, float(np.max(np.abs(ref))))
    return ts, coef, worst / scale if scale > 0 else worst


#: polynomial degree (in t) of one step of each solve_ivp method's dense output
_DENSE_DEGREE = {"RK23": 3, "RK45": 4, "DOP853": 7, "Radau": 3, "BDF": 5, "LSODA": 12}


class PiecewisePolynomial:
    """w(t) = sum_k c_jk s^k on step j, s = (t - mid_j) / half_j in [-1, 1]; t clipped.

    Parameters
    ----------
    breaks : (S+1,) increasing step boundaries tb_0 = t0 < ... < tb_S = tf
    coefficients : (S, K, L) the coefficients c_jk of each step
    """

    def __init__(self, breaks: ArrayLike, coefficients: ArrayLike) -> None:
        self.breaks = np.asarray(breaks, dtype=float)
        self.coefficients = np.asarray(coefficients, dtype=float)
        tb = self.breaks
        self._mid = 0.5 * (tb[1:] + tb[:-1])
        self._inv_half = 2.0 / (tb[1:] - tb[:-1])
        self._tb_list = tb.tolist()
        self._mid_list, self._ih_list = self._mid.tolist(), self._inv_half.tolist()
        self.n_segments = int(self.coefficients.shape[0])
        self.kpow = np.arange(self.coefficients.shape[1], dtype=float)

    @property
    def t0(self) -> float:
        return float(self.breaks[0])

    @property
    def t_final(self) -> float:
        return float(self.breaks[-1])

    def segment(self, t: FloatArray) -> tuple[np.ndarray, FloatArray]:
        """(step index, local time s) for times t (...) (clipped to [t0, tf])."""
        t = np.clip(t, self.t0, self.t_final)
        seg = np.clip(np.searchsorted(self.breaks, t, side="right") - 1, 0, self.n_segments - 1)
        return seg, (t - self._mid[seg]) * self._inv_half[seg]

    def segment1(self, t: float) -> tuple[int, float]:
        """(step index, local time s) for one time, with the fewest numpy calls."""
        tc = min(max(float(t), self.t0), self.t_final)
        j = min(max(bisect_right(self._tb_list, tc) - 1, 0), self.n_segments - 1)
        return j, (tc - self._mid_list[j]) * self._ih_list[j]

    def __call__(self, t: ArrayLike) -> FloatArray:
        """w(t), (L,) for a scalar t or (..., L) for times (...)."""
        tt = np.asarray(t, dtype=float)
        if tt.ndim == 0:
            j, s1 = self.segment1(float(tt))
            return np.asarray((s1**self.kpow) @ self.coefficients[j], dtype=float)
        seg, s = self.segment(tt)
        return np.einsum("...k,...kl->...l", s[..., None] ** self.kpow, self.coefficients[seg])

    def casadi(self, t: Any) -> Any:
        """w(t) as a CasADi SX column (L,) of the scalar SX ``t`` (same polynomials, clipped)."""
        from adpkit._casadi import require_casadi

        ca = require_casadi()
        tb = self.breaks
        tc = ca.fmin(ca.fmax(t, tb[0]), tb[-1])
        hi = tb[1:].copy()
        hi[-1] = np.inf  # the last step includes tf
        onehot = (tc >= ca.DM(tb[:-1])) - (tc >= ca.DM(hi))  # (S,) indicator of the step
        s = (tc - ca.DM(self._mid)) * ca.DM(self._inv_half)  # (S,) local time of every step
        w = ca.SX.zeros(self.coefficients.shape[2], 1)
        sk = onehot
        for k in range(self.coefficients.shape[1]):
            w = w + ca.DM(self.coefficients[:, k, :]).T @ sk
            sk = sk * s
        return w

    def __getstate__(self) -> dict[str, Any]:
        return {"breaks": self.breaks, "coefficients": self.coefficients}

    def __setstate__(self, state: dict[str, Any]) -> None:
        self.__init__(state["breaks"], state["coefficients"])  # type: ignore[misc]


# ----------------------------------------------------------------------------- shared formulas
def ghat_gram(
    cost: QuadraticCost, g: FloatArray, k: FloatArray | None = None, gamma: float | None = None
) -> FloatArray:
    """ghat ghat^T = 1/4 g R^{-1} g^T (- 1/(4 gamma^2) k k^T), shape (..., n, n) (S1-06).

    R^{-1} g^T by the cost's Cholesky solve (``cost.solve_R``). This is the closed form of the
    unconstrained saddle-point Hamiltonian, H(x, p, u*, d*) = p^T f + Q - p^T ghat ghat^T p.
    """
    RinvGt = np.swapaxes(cost.solve_R(g), -1, -2)  # rows of g solved by R: (..., m, n)
    N = 0.25 * g @ RinvGt
    if k is not None and gamma is not None:
        N = N - (k @ np.swapaxes(k, -1, -2)) / (4.0 * gamma**2)
    return np.asarray(N, dtype=float)


def casadi_greedy_control(system: Any, cost: Any, basis: Basis, x: Any, w: Any) -> Any:
    """The greedy control of V = w^T sigma(x) as a CasADi expression of the SX column ``x``.

    sigma(x) from ``basis.casadi``, dV/dx by CasADi's exact differentiation, g(x) traced from
    the numpy ``system.g`` (:func:`adpkit._casadi.trace`; NotAvailableError where it cannot be
    traced), and u = ``cost.casadi_greedy_control(g, dV/dx)``.
    """
    from adpkit._casadi import require_casadi, trace

    ca = require_casadi()
    if not hasattr(cost, "casadi_greedy_control"):
        raise NotAvailableError(f"{type(cost).__name__} has no CasADi greedy control")
    n = int(system.n_states)
    m = int(system.n_inputs)
    sigma = basis.casadi(x)
    dV = ca.jacobian(sigma, x).T @ w
    g_flat = trace(system.g, x, what=f"{type(system).__name__}.g")  # (n, m) as traced
    g_sx = ca.reshape(g_flat, n, m) if g_flat.shape != (n, m) else g_flat
    return cost.casadi_greedy_control(g_sx, dV)


def hji_hamiltonian(
    system: ContinuousTimeSystem,
    cost: QuadraticCost,
    x: ArrayLike,
    dVdx: ArrayLike,
    gamma: float,
) -> tuple[FloatArray, FloatArray]:
    """The HJI Hamiltonian at the saddle point, directly and through ghat ghat^T (tier C5).

    Returns (H(x, dV/dx, u*, d*) by :func:`adpkit.hamiltonian.optimal_hamiltonian`, and the
    closed form dV/dx^T f + Q - dV/dx^T ghat ghat^T dV/dx of :func:`ghat_gram`), both (...).
    The second is a distinct identity (u* and d* substituted by hand, for a quadratic W), kept
    as an independent check of the first.
    """
    x = np.asarray(x, dtype=float)
    p = np.asarray(dVdx, dtype=float)
    direct, _, _ = optimal_hamiltonian(system, cost, x, p, gamma)
    N = ghat_gram(cost, np.asarray(system.g(x), float), np.asarray(system.k(x), float), gamma)
    via_ghat = (
        np.einsum("...n,...n->...", p, system.f(x)) + cost.state_cost(x)
        - np.einsum("...i,...ij,...j->...", p, N, p)
    )
    return direct, via_ghat


def _terminal_values(phi: TerminalCost, X: FloatArray) -> FloatArray:
    """phi at states X (p, n) -> (p,): None (0), a matrix S (x^T S x) or a callable."""
    n = X.shape[-1]
    if phi is None:
        return np.zeros(X.shape[0])
    if callable(phi):
        v = np.asarray(phi(X), dtype=float)
        if v.shape != (X.shape[0],):
            raise ShapeError(
                f"terminal_cost(x) must return shape ({X.shape[0]},) for x of shape {X.shape}, "
                f"got {v.shape}"
            )
        return v
    S = as_symmetric("terminal_cost", phi, n)
    return np.einsum("pi,ij,pj->p", X, S, X)


# ----------------------------------------------------------------------------- the problem
@dataclass(eq=False)
class _Problem:
    """Mesh matrices of eq. (16)-(17) and the two right-hand sides."""

    system: ContinuousTimeSystem
    cost: Any
    basis: Basis
    mesh: FloatArray
    gamma: float | None
    rank_rtol: float | None = None
    pinv: FloatArray = field(init=False)  # (L, p) (A^T A)^{-1} A^T
    condition: float = field(init=False)  # of the column-equilibrated A
    Amat: FloatArray = field(init=False)  # (p, L)
    Bproj: FloatArray = field(init=False)  # (L, L) (A^T A)^{-1} A^T B
    Dproj: FloatArray = field(init=False)  # (L,) (A^T A)^{-1} A^T D
    J: FloatArray = field(init=False)  # (p, L, n) grad(sigma) at the mesh
    fmesh: FloatArray = field(init=False)  # (p, n)
    Qmesh: FloatArray = field(init=False)  # (p,)
    gmesh: FloatArray = field(init=False)  # (p, n, m)
    kmesh: FloatArray | None = field(init=False)
    T2: FloatArray | None = field(default=None, init=False)  # (L, L*L)
    n_calls: int = field(default=0, init=False)

    def __post_init__(self) -> None:
        X = self.mesh
        self.Amat = self.basis(X)
        self.J = self.basis.jacobian(X)
        L = self.basis.n_features
        self.pinv, self.condition = full_rank_pinv(
            self.Amat, what=f"the mesh matrix A = [sigma(x_i)] ({X.shape[0]} x {L})",
            rtol=self.rank_rtol,
            hint="the mesh does not determine the basis weights; use more mesh points or a "
            "larger mesh region",
        )
        self.fmesh = np.asarray(self.system.f(X), dtype=float)
        self.gmesh = np.asarray(self.system.g(X), dtype=float)
        self.kmesh = None if self.gamma is None else np.asarray(self.system.k(X), dtype=float)
        self.Qmesh = np.asarray(self.cost.state_cost(X), dtype=float)
        self.Bproj = self.pinv @ np.einsum("pln,pn->pl", self.J, self.fmesh)
        self.Dproj = self.pinv @ self.Qmesh

    def build_tensor(self) -> None:
        """T_lab = sum_i pinv_li M(x_i)_ab with M = grad(sigma) ghat ghat^T grad(sigma)^T."""
        N = ghat_gram(self.cost, self.gmesh, self.kmesh, self.gamma)  # (p, n, n)
        H = np.einsum("pln,pnk->plk", self.J, N)
        M = np.einsum("pak,pbk->pab", H, self.J)  # (p, L, L)
        L = self.basis.n_features
        T = (self.pinv @ M.reshape(M.shape[0], L * L)).reshape(L, L, L)
        self.T2 = (0.5 * (T + np.swapaxes(T, 1, 2))).reshape(L, L * L)

    def rhs_tensor(self, t: float, w: FloatArray) -> FloatArray:
        """Eq. (17) with the precomputed tensor: -Bproj w + T(w, w) - Dproj; O(L^3)."""
        self.n_calls += 1
        if self.T2 is None:
            raise AdpkitError("internal error: rhs_tensor called before build_tensor")
        return -self.Bproj @ w + self.T2 @ np.outer(w, w).ravel() - self.Dproj

    def hamiltonian(self, x: FloatArray, w: FloatArray, *, mesh: bool = False) -> FloatArray:
        """H(x, grad(sigma)^T w, u*, d*) at states x (..., n) (or at the mesh, cached)."""
        if mesh:
            J, f, g, k, Qx = self.J, self.fmesh, self.gmesh, self.kmesh, self.Qmesh
        else:
            J = self.basis.jacobian(x)
            f = np.asarray(self.system.f(x), dtype=float)
            g = np.asarray(self.system.g(x), dtype=float)
            k = None if self.gamma is None else np.asarray(self.system.k(x), dtype=float)
            Qx = np.asarray(self.cost.state_cost(x), dtype=float)
        dV = np.einsum("...ln,l->...n", J, w)
        u = self.cost.greedy_control(g, dV)
        if k is None or self.gamma is None:
            return hamiltonian(self.cost, x, dV, f, g, u, state_cost=Qx)
        d = saddle_point_disturbance(k, dV, self.gamma)
        return hamiltonian(self.cost, x, dV, f, g, u, k=k, d=d, gamma=self.gamma,
                           state_cost=Qx)

    def rhs_points(self, t: float, w: FloatArray) -> FloatArray:
        """wdot = -(A^T A)^{-1} A^T [H(x_i, w)]_i, the per-point form of (17) / (26)-(27)."""
        self.n_calls += 1
        return -self.pinv @ self.hamiltonian(self.mesh, w, mesh=True)


# ----------------------------------------------------------------------------- the solution
@dataclass(frozen=True, eq=False, kw_only=True)
class FiniteHorizonResult(Solution):
    """Time-varying NN weights w(t) of V(x, t) = w(t)^T sigma(x) and the feedback they define.

    The policy and the value are time-varying: ``policy(x, t)`` and ``value(x, t)`` need the
    time t (``t=None`` raises InvalidParameterError rather than guessing one); times outside
    [t0, tf] are clipped to it. With status ESCAPED the weights cover only [t_escape, tf].

    Attributes
    ----------
    t : (T,) increasing sample times on [t0, tf] (on [t_escape, tf] when escaped)
    weights : (T, L) w(t) at the sample times
    terminal_weights : (L,) w(tf), least-squares projection of phi
    weight_history : w(t) between the samples, the ODE solver's dense output as piecewise
        polynomials (:class:`PiecewisePolynomial`)
    system, cost, basis, mesh, gamma, terminal_cost : the problem solved
    rhs : "tensor" or "points", the right-hand side used
    method : the ``solve_ivp`` method of the backward integration
    status, message, n_iter (accepted integration steps), stats : see
        :class:`~adpkit.solution.Solution`. ``stats``: ``projection_residual``
        (||A w(tf) - phi(mesh)|| / ||phi(mesh)||, 0 when phi = 0), ``hjb_residual_max``,
        ``hjb_residual_rms`` (max and rms |e_L(x, t)| over held-out states and times; NaN when
        not evaluated), ``hjb_residual_relative`` (rms / rms of Q(x) on the held-out states),
        ``mesh_condition`` (of the column-equilibrated A), ``interpolation_error`` (of the
        piecewise polynomials against the dense output), ``escape_time`` (NaN unless
        ESCAPED), ``n_rhs_evaluations``, ``setup_seconds``, ``solve_seconds``, ``value_min``,
        ``value_max`` (of V_L on the mesh at the stored times), ``sign_check`` ("passed",
        "failed", "skipped: ..." or "not run"), ``closed_loop_outside_fraction`` and
        ``closed_loop_max_excess`` (with ``x0`` given: the largest fraction of [t0, tf] a
        trajectory spends outside the mesh box, and the largest distance beyond it; NaN
        otherwise).
    """

    t: FloatArray
    weights: FloatArray
    terminal_weights: FloatArray
    weight_history: PiecewisePolynomial = field(repr=False)
    system: ContinuousTimeSystem = field(repr=False)
    cost: Any = field(repr=False)
    basis: Basis = field(repr=False)
    mesh: FloatArray = field(repr=False)
    gamma: float | None = None
    terminal_cost: Any = field(default=None, repr=False)
    rhs: str = "tensor"
    method: str = "RK45"
    rank_rtol: float | None = None

    def __getstate__(self) -> dict[str, Any]:
        """The fields only (not the cached :attr:`fast_feedback` and :attr:`problem`)."""
        return {f: self.__dict__[f] for f in self.__dataclass_fields__}

    def __setstate__(self, state: dict[str, Any]) -> None:
        self.__dict__.update(state)

    @property
    def t0(self) -> float:
        return float(self.t[0])

    @property
    def t_final(self) -> float:
        return float(self.t[-1])

    @cached_property
    def problem(self) -> _Problem:
        """The mesh matrices of eq. (16)-(17) (rebuilt from the stored problem on first use)."""
        prob = _Problem(self.system, self.cost, self.basis, self.mesh, self.gamma,
                        self.rank_rtol)
        if self.rhs == "tensor":
            prob.build_tensor()
        return prob

    def weights_at(self, t: float) -> FloatArray:
        """w(t), (L,), from :attr:`weight_history`; t is clipped to [t0, tf]."""
        return self.weight_history(float(t))

    @staticmethod
    def _time(t: float | None, what: str) -> float:
        if t is None:
            raise InvalidParameterError(
                f"{what}(x, t) of a finite-horizon solution needs the time t: the weights "
                "w(t) vary over [t0, tf]"
            )
        return float(t)

    def value(self, x: ArrayLike, t: float | None = None) -> FloatArray:
        """V_L(x, t) = w(t)^T sigma(x), shape (...)."""
        return self.basis(x) @ self.weights_at(self._time(t, "value"))

    def value_gradient(self, x: ArrayLike, t: float) -> FloatArray:
        """dV_L/dx = grad(sigma)(x)^T w(t), shape (..., n)."""
        return self.basis.value_gradient(self.weights_at(float(t)), x)

    def policy(self, x: ArrayLike, t: float | None = None) -> FloatArray:
        """Feedback u(x, t) = the cost's greedy control of V_L(., t): eq. (14) or (23), (..., m)."""
        tt = self._time(t, "policy")
        x = np.asarray(x, dtype=float)
        return self.cost.greedy_control(self.system.g(x), self.value_gradient(x, tt))

    @cached_property
    def fast_feedback(self) -> FastFeedback:
        """The precomputed evaluator of u(x, t) (built on first use): ``fast_feedback(x, t)``.

        Same values as :meth:`policy` to rounding, batched over x and t; see
        :class:`FastFeedback`.
        """
        return FastFeedback(self)

    def compiled_feedback(self, *, disturbance: bool = False) -> CompiledFeedback:
        """The feedback as a compiled callable ``u = fb(x, t)`` (numba; built once, cached).

        The same values as :meth:`policy` (to rounding) at a few microseconds per state from
        Python; batches (..., n) run in one compiled loop. See :class:`CompiledFeedback` for
        what it supports (polynomial basis, quadratic or tanh cost, a linear or CasADi-traceable
        g) and :attr:`fast_feedback` for the numpy evaluator of any basis.

        Parameters
        ----------
        disturbance : evaluate the saddle-point disturbance d*(x, t) of the HJI (``gamma``
            given) instead of the control

        Returns
        -------
        CompiledFeedback
            ``fb(x, t)``: x (n,) and a scalar t -> u (m,) (numpy float64)

        Raises
        ------
        MissingDependencyError
            when numba is not installed (``pip install 'adpkit[fast]'``), or casadi when g must
            be traced.
        NotAvailableError
            for a basis, cost or plant the compiled path does not cover.

        Examples
        --------
        >>> import numpy as np, adpkit
        >>> from adpkit.mesh import grid_mesh
        >>> system = adpkit.ContinuousLinearSystem([[0, 1], [-1, -1]], [[0], [1]])
        >>> cost = adpkit.QuadraticCost(np.eye(2), np.eye(1))
        >>> res = solve_finite_horizon(system, cost, adpkit.QuadraticBasis(2),
        ...                            grid_mesh(-1, 1, 5, 2), 2.0)
        >>> fb = res.compiled_feedback()
        >>> x = np.array([0.5, -0.2])
        >>> bool(np.allclose(fb(x, 0.3), res.policy(x, 0.3), rtol=1e-12, atol=1e-14))
        True
        """
        key = "_compiled_disturbance" if disturbance else "_compiled_feedback"
        fb = self.__dict__.get(key)
        if fb is None:
            fb = CompiledFeedback(self, disturbance=disturbance)
            self.__dict__[key] = fb
        return fb

    def disturbance(self, x: ArrayLike, t: float) -> FloatArray:
        """Worst disturbance d*(x, t) = 1/(2 gamma^2) k(x)^T dV/dx (HJI only), shape (..., q)."""
        if self.gamma is None:
            raise InvalidParameterError("disturbance() needs an HJI problem (gamma given)")
        x = np.asarray(x, dtype=float)
        return saddle_point_disturbance(self.system.k(x), self.value_gradient(x, t), self.gamma)

    def closed_loop_cost(
        self,
        x0: ArrayLike,
        *,
        n_samples: int = 301,
        rtol: float = 1e-8,
        atol: float = 1e-10,
        fast: bool = False,
    ) -> tuple[FloatArray, Any]:
        """Cost phi(x(tf)) + int Q + W dt of the NN feedback u(x, t) from x0 (n,) or (B, n).

        Integrated with :func:`adpkit.simulate.simulate_ct` (no disturbance). Returns the cost
        (scalar or (B,)) and the :class:`~adpkit.simulate.Trajectory`. ``fast=True`` uses
        :attr:`fast_feedback` (same feedback to rounding, cheaper) instead of :meth:`policy`.
        """
        from adpkit.simulate import simulate_ct

        policy = self.fast_feedback if fast else self.policy
        traj = simulate_ct(self.system, policy, x0, self.t_final, self.cost,
                           t0=self.t0, n_samples=n_samples, rtol=rtol, atol=atol)
        xf = traj.states[-1]
        phi = _terminal_values(self.terminal_cost, xf.reshape(-1, xf.shape[-1]))
        running = cast(FloatArray, traj.accumulated_cost)  # not None: a cost was given
        return running + phi.reshape(xf.shape[:-1]), traj

    @property
    def box(self) -> tuple[FloatArray, FloatArray]:
        """(low, high), the bounding box of the mesh: the region the weights were fitted on."""
        return self.mesh.min(axis=0), self.mesh.max(axis=0)

    def check_trajectory(self, trajectory: Any, *, warn: bool = True) -> BoxExcursion:
        """How long and how far a trajectory leaves the mesh box (:attr:`box`).

        ``trajectory`` is a :class:`~adpkit.simulate.Trajectory` or a states array (T, n) or
        (T, B, n) (equally spaced samples). Returns the :class:`~adpkit.mesh.BoxExcursion`;
        with ``warn`` it also warns :class:`~adpkit.errors.ExtrapolationWarning` when a state
        leaves the box (there V is an extrapolation).
        """
        low, high = self.box
        if hasattr(trajectory, "states") and hasattr(trajectory, "t"):
            report = box_excursion(trajectory.states, low, high, trajectory.t)
        else:
            report = box_excursion(trajectory, low, high)
        if warn and not report.inside:
            warnings.warn(_extrapolation_message(report), ExtrapolationWarning, stacklevel=2)
        return report

    def check_closed_loop(
        self, x0: ArrayLike, *, n_samples: int = 201, warn: bool = True
    ) -> BoxExcursion:
        """Simulate the NN feedback from x0 (n,) or (B, n) over [t0, tf] (no disturbance) and
        :meth:`check_trajectory` it. A simulation that diverges raises DivergenceError."""
        from adpkit.simulate import simulate_ct

        traj = simulate_ct(self.system, self.fast_feedback, x0, self.t_final, t0=self.t0,
                           n_samples=n_samples)
        report = self.check_trajectory(traj, warn=False)
        if warn and not report.inside:
            warnings.warn(_extrapolation_message(report), ExtrapolationWarning, stacklevel=2)
        return report

    def hjb_residual(self, x: ArrayLike, t: float) -> FloatArray:
        """e_L(x, t) = wdot^T sigma + H(x, dV/dx, u*, d*) at states x (...), time t."""
        x = np.asarray(x, dtype=float)
        w = self.weights_at(t)
        wdot = self.problem.rhs_points(t, w)
        return self.basis(x) @ wdot + self.problem.hamiltonian(x, w)

    def _casadi_n_states(self) -> int:
        return int(self.system.n_states)

    def _casadi_policy(self, x: Any, t: Any) -> Any:
        """The greedy control with w(t) from the same piecewise polynomials, as CasADi."""
        return casadi_greedy_control(self.system, self.cost, self.basis, x,
                                     self.weight_history.casadi(t))


# ----------------------------------------------------------------------------- the solver
def _check_problem(
    system: Any, cost: Any, basis: Basis, mesh: ArrayLike, t_final: float, t0: float,
    gamma: float | None,
) -> tuple[FloatArray, float | None]:
    check_instance("system", system, ContinuousTimeSystem)
    check_instance("cost", cost, (QuadraticCost, TanhSaturatedCost))
    check_instance("basis", basis, Basis)
    if cost.n_states != system.n_states or cost.n_inputs != system.n_inputs:
        raise ShapeError(
            f"cost is for (n, m) = ({cost.n_states}, {cost.n_inputs}) but the system has "
            f"({system.n_states}, {system.n_inputs})"
        )
    if basis.n_inputs != system.n_states:
        raise ShapeError(f"basis takes {basis.n_inputs} states, the system has {system.n_states}")
    X = as_float_array("mesh", mesh, ndim=2)
    check_last_axis("mesh", X, system.n_states)
    check_positive("t_final - t0", float(t_final) - float(t0))
    g_ = None
    if gamma is not None:
        g_ = check_gamma(gamma)
        if system.n_disturbances < 1:
            raise InvalidParameterError("gamma given but the system has no disturbance input k(x)")
    return X, g_


def _escaped_event(bound: float) -> Callable[[float, FloatArray], float]:
    """The terminal solve_ivp event max |w| = bound."""

    def escaped(t: float, w: FloatArray) -> float:
        return bound - float(np.max(np.abs(w)))

    escaped.terminal = True  # type: ignore[attr-defined]
    return escaped


def solve_finite_horizon(
    system: ContinuousTimeSystem,
    cost: QuadraticCost | TanhSaturatedCost,
    basis: Basis,
    mesh: ArrayLike,
    t_final: float,
    *,
    terminal_cost: TerminalCost = None,
    gamma: float | None = None,
    t0: float = 0.0,
    validation_states: ArrayLike | None = None,
    x0: ArrayLike | None = None,
    options: FiniteHorizonOptions | None = None,
    throw: bool = True,
    **option_keywords: Any,
) -> FiniteHorizonResult:
    """Solve the fixed-final-time HJB (or HJI with ``gamma``) by the weight ODE (17).

    Parameters
    ----------
    system : continuous-time control-affine system xdot = f + g u (+ k d)
    cost : QuadraticCost (W = u^T R u) or TanhSaturatedCost (W of eq. 22, |u_i| < a_i)
    basis : the features sigma(x) with analytic Jacobian, L terms
    mesh : (p, n) quadrature / collocation states x_1..x_p in Omega (see
        :func:`adpkit.mesh.grid_mesh`, :func:`adpkit.mesh.random_mesh`); p >= L and
        A = [sigma(x_i)] of full column rank
    t_final : final time tf
    terminal_cost : phi(x) as a callable (p, n) -> (p,), an (n, n) matrix S (phi = x^T S x),
        or None (phi = 0). A callable is stored in the solution: a module-level function
        keeps it picklable and savable (a lambda does not)
    gamma : attenuation level; when given, solve the HJI (system.k needed)
    t0 : initial time
    validation_states : (v, n) held-out states for the HJB residual; default Halton points in
        the bounding box of the mesh
    x0 : (B, n) or (n,) initial states to check the closed loop from: the NN feedback is
        simulated from them over [t0, tf] and ExtrapolationWarning is issued when a trajectory
        leaves the mesh box (see the module docstring); None: no closed-loop check
    options : :class:`FiniteHorizonOptions`; or its fields as keywords
    throw : raise on failure (BackwardEscapeError for ESCAPED, DivergenceError for DIVERGED,
        InaccurateSolutionError for INACCURATE); False returns the solution with its status
        (ESCAPED: the partial weights on [t_escape, tf])

    Returns
    -------
    FiniteHorizonResult with w(t), the feedback ``policy(x, t)`` and the residuals in ``stats``.

    Raises
    ------
    BackwardEscapeError
        when the weights escape (|w| > escape_bound or step size collapse) before reaching t0
        (``throw=True``).
    DivergenceError
        when the right-hand side is not finite at w(tf) or the weights are not (``throw=True``).
    InaccurateSolutionError
        when the value is negative on the mesh, the relative HJB residual exceeds
        ``hjb_residual_tol``, or (``on_unrepresentable="inaccurate"``) the terminal cost is not
        representable (``throw=True``).
    InsufficientExcitationError
        when the mesh does not determine the weights (rank-deficient A), whatever ``throw``.

    Examples
    --------
    The linear example of the seed (S1-04) with the quadratic basis: the weight ODE (17) is the
    Riccati differential equation, so w(0) = [P11, 2 P12, P22](0) (tier C2):

    >>> import numpy as np, adpkit
    >>> from adpkit.mesh import grid_mesh
    >>> system = adpkit.ContinuousLinearSystem([[2, 3], [5, 6]], [[1, 0], [0, 2]])
    >>> cost = adpkit.QuadraticCost(np.eye(2), np.eye(2))
    >>> res = solve_finite_horizon(system, cost, adpkit.QuadraticBasis(2), grid_mesh(-1, 1, 5, 2),
    ...                            10.0)
    >>> res.status.name
    'SUCCESS'
    >>> np.round(res.weights_at(0.0), 4)
    array([3.161 , 5.6467, 3.6777])
    >>> u = res.policy(np.array([1.0, -1.0]), 0.0)  # the time-varying feedback u(x, t)
    >>> u.shape
    (2,)
    """
    opts = resolve_options(FiniteHorizonOptions, options, option_keywords)
    X, g_ = _check_problem(system, cost, basis, mesh, t_final, t0, gamma)
    saturated = not isinstance(cost, QuadraticCost)
    kind = opts.rhs
    if kind == "auto":
        kind = "points" if saturated else "tensor"
    if kind == "tensor" and saturated:
        raise InvalidParameterError(
            "rhs='tensor' needs a quadratic input cost: with the tanh cost the term C(w) is not "
            "quadratic in w; use rhs='points' (or 'auto')"
        )

    V_given = None
    if validation_states is not None:
        V_given = as_float_array("validation_states", validation_states, ndim=2)
        check_last_axis("validation_states", V_given, system.n_states)
    X0 = None
    if x0 is not None:
        X0 = np.atleast_2d(as_float_array("x0", x0))
        check_last_axis("x0", X0, system.n_states)
        if X0.ndim != 2:
            raise ShapeError(f"x0 must have shape (B, {system.n_states}) or "
                             f"({system.n_states},), got {X0.shape}")

    t_setup = time.perf_counter()
    _terminal_values(terminal_cost, X[:1])  # validate phi once, before the set-up
    prob = _Problem(system, cost, basis, X, g_, opts.rank_rtol)
    if kind == "tensor":
        prob.build_tensor()
    rhs = prob.rhs_tensor if kind == "tensor" else prob.rhs_points

    # boundary condition: least-squares projection of phi on sigma (S1-03)
    phi = _terminal_values(terminal_cost, X)
    w_tf = prob.pinv @ phi
    nphi = float(np.linalg.norm(phi))
    proj_res = float(np.linalg.norm(prob.Amat @ w_tf - phi) / nphi) if nphi > 0 else 0.0
    if proj_res > opts.projection_tol:
        msg = (
            f"the terminal cost is not representable in the basis: relative least-squares "
            f"projection residual {proj_res:.3g} > projection_tol {opts.projection_tol:g}; "
            "w(tf) is its best approximation on the mesh"
        )
        if opts.on_unrepresentable == "raise":
            raise InvalidParameterError(msg)
        if opts.on_unrepresentable == "warn":
            warnings.warn(msg, TerminalProjectionWarning, stacklevel=2)
    setup_s = time.perf_counter() - t_setup

    tf, t0f = float(t_final), float(t0)
    t_eval = np.linspace(tf, t0f, int(opts.n_samples))
    with np.errstate(over="ignore", invalid="ignore"):
        rhs_tf = np.asarray(rhs(tf, w_tf))
    prob.n_calls = 0
    status, message, t_escape = Status.SUCCESS, "", math.nan
    t_solve = time.perf_counter()
    if not (np.all(np.isfinite(w_tf)) and np.all(np.isfinite(rhs_tf))):
        status = Status.DIVERGED
        message = (
            "the weight ODE right-hand side is NaN or inf at the terminal weights w(tf): f, g, "
            "Q or the terminal cost is not finite on the mesh"
        )
        sol = None
    else:
        with np.errstate(over="ignore", invalid="ignore"):
            sol = solve_ivp(rhs, (tf, t0f), w_tf, method=opts.method, t_eval=t_eval,
                            rtol=opts.rtol, atol=opts.atol, dense_output=True,
                            events=_escaped_event(opts.escape_bound))
    solve_s = time.perf_counter() - t_solve
    n_calls = prob.n_calls
    if sol is not None and (sol.status != 0 or sol.y.shape[1] != len(t_eval)):
        t_stop = float(sol.t[-1]) if sol.t.size else tf
        w_stop = sol.y[:, -1] if sol.y.size else w_tf
        if sol.status == 1 and sol.t_events[0].size:  # the escape event fired
            t_stop, w_stop = float(sol.t_events[0][0]), sol.y_events[0][0]
        status, t_escape = Status.ESCAPED, t_stop
        message = (
            f"the weight ODE escaped in backward time at t = {t_stop:.6g} before reaching "
            f"t0 = {t0f:g} (horizon [{t0f:g}, {tf:g}], max |w| = "
            f"{float(np.max(np.abs(w_stop))):.3g}, bound {opts.escape_bound:g}; solver: "
            f"{sol.message}). The NN least-squares ODE is only as good as its basis, mesh "
            "and cost (seed-spec section III note 4). Remedies: shrink or move the mesh "
            "region to where the trajectories live, enrich or change the basis, shorten "
            "the horizon tf, or change Q, R or the terminal cost"
        )
    elif sol is not None and not np.all(np.isfinite(sol.y)):
        status = Status.DIVERGED
        message = "the integrated weights are NaN or inf"
    elif sol is not None:
        message = f"integrated the weight ODE from tf = {tf:g} to t0 = {t0f:g}: {sol.message}"

    if sol is None or sol.sol is None or not len(sol.sol.interpolants):
        # no step was taken: the history is one degree-0 piece, w(t) = w(tf) at every time
        history = PiecewisePolynomial([tf, tf + 1.0], w_tf[None, None, :])
        t_grid, W, interp_err, n_steps = np.array([tf]), w_tf[None, :].copy(), 0.0, 0
    else:
        tb, coef, interp_err = _dense_segments(sol.sol, _DENSE_DEGREE.get(opts.method, 12))
        history = PiecewisePolynomial(tb, coef)
        n_steps = int(coef.shape[0])
        t_grid = sol.t[::-1].copy()
        W = sol.y.T[::-1].copy()
        if status is Status.ESCAPED and t_grid[0] > history.t0:  # samples end before the escape
            t_grid = np.concatenate([[history.t0], t_grid])
            W = np.vstack([history(history.t0)[None, :], W])
    stats: dict[str, Any] = {
        "projection_residual": proj_res,
        "hjb_residual_max": math.nan,
        "hjb_residual_rms": math.nan,
        "hjb_residual_relative": math.nan,
        "value_min": math.nan,
        "value_max": math.nan,
        "sign_check": "not run",
        "closed_loop_outside_fraction": math.nan,
        "closed_loop_max_excess": math.nan,
        "mesh_condition": float(prob.condition),
        "interpolation_error": float(interp_err),
        "escape_time": float(t_escape),
        "n_rhs_evaluations": int(n_calls),
        "setup_seconds": float(setup_s),
        "solve_seconds": float(solve_s),
    }
    result = FiniteHorizonResult(
        status=status, message=message, n_iter=n_steps, stats=stats,
        t=t_grid, weights=W, terminal_weights=w_tf, weight_history=history, system=system,
        cost=cost, basis=basis, mesh=X, gamma=g_, terminal_cost=terminal_cost, rhs=kind,
        method=opts.method, rank_rtol=opts.rank_rtol,
    )
    result.__dict__["problem"] = prob  # the set-up already built: cache it
    if status is Status.SUCCESS:
        held_out = _validate(result, V_given, opts, stats)
        failures = _check_answer(result, held_out, proj_res, opts, stats)
        if failures:
            result = dataclasses.replace(
                result, status=Status.INACCURATE,
                message=f"{message}; but the answer failed its checks: " + "; ".join(failures),
            )
            result.__dict__["problem"] = prob
        if X0 is not None:
            _check_closed_loop_from(result, X0, opts, stats)
    return finish(result, throw)


def _terminal_nonnegative(phi: TerminalCost, states: FloatArray) -> bool:
    """Whether phi >= 0 is known: phi = 0, a PSD matrix S, or a callable >= 0 at ``states``."""
    if phi is None:
        return True
    if callable(phi):
        return bool(np.all(_terminal_values(phi, states) >= 0))
    S = as_symmetric("terminal_cost", phi, states.shape[-1])
    ev = np.linalg.eigvalsh(S)
    return bool(ev.min() >= -1e-12 * max(float(np.abs(ev).max()), 1.0))


def _check_answer(
    result: FiniteHorizonResult, held_out: FloatArray | None, proj_res: float,
    opts: FiniteHorizonOptions, stats: dict[str, Any],
) -> list[str]:
    """The sign, HJB-residual and projection checks of the module docstring: failure texts."""
    failures = []
    Vm = result.basis(result.mesh) @ result.weights.T  # (p, T): the mesh at the stored times
    vmin, scale = float(np.min(Vm)), float(np.max(np.abs(Vm)))
    stats["value_min"], stats["value_max"] = vmin, float(np.max(Vm))
    probe = result.mesh if held_out is None else np.vstack([result.mesh, held_out])
    if not _terminal_nonnegative(result.terminal_cost, probe):
        stats["sign_check"] = "skipped: the terminal cost is not >= 0"
    elif vmin < -opts.negative_value_tol * scale:
        stats["sign_check"] = "failed"
        i, k = np.unravel_index(int(np.argmin(Vm)), Vm.shape)
        failures.append(
            f"the value is negative on the mesh, V(x, t) = {vmin:.6g} at x = "
            f"{np.array2string(result.mesh[i], precision=4)}, t = {result.t[k]:.4g} (below "
            f"-negative_value_tol x max |V| = {-opts.negative_value_tol * scale:.3g}), although "
            "Q >= 0, W >= 0 and phi >= 0 make V >= 0: the basis or the mesh box does not fit "
            "this value function (shrink the box to where the trajectories go, see "
            "adpkit.suggest_mesh, or change the basis)"
        )
    else:
        stats["sign_check"] = "passed"
    rel = float(stats["hjb_residual_relative"])
    if rel > opts.hjb_residual_tol:  # NaN (not evaluated) compares False
        failures.append(
            f"the relative HJB residual on held-out states is {rel:.3g} > hjb_residual_tol "
            f"{opts.hjb_residual_tol:g} (1 means the residual is as large as the state cost): "
            "V_L does not solve the HJB on the mesh box"
        )
    if opts.on_unrepresentable == "inaccurate" and proj_res > opts.projection_tol:
        failures.append(
            f"the terminal cost is not representable in the basis: relative projection "
            f"residual {proj_res:.3g} > projection_tol {opts.projection_tol:g}"
        )
    return failures


def _check_closed_loop_from(
    result: FiniteHorizonResult, X0: FloatArray, opts: FiniteHorizonOptions,
    stats: dict[str, Any],
) -> None:
    """Simulate the NN feedback from X0 and record (and warn about) box excursions."""
    try:
        report = result.check_closed_loop(X0, warn=False)
    except DivergenceError as exc:
        stats["closed_loop_outside_fraction"] = 1.0
        stats["closed_loop_max_excess"] = math.inf
        warnings.warn(f"the closed loop from x0 diverges, far outside the mesh box: {exc}",
                      ExtrapolationWarning, stacklevel=3)
        return
    stats["closed_loop_outside_fraction"] = float(np.max(report.fraction_outside))
    stats["closed_loop_max_excess"] = float(np.max(report.max_excess))
    tol = opts.outside_fraction_tol
    if not report.inside and (tol == 0 or np.max(report.fraction_outside) > tol):
        warnings.warn(_extrapolation_message(report), ExtrapolationWarning, stacklevel=3)


def _extrapolation_message(report: BoxExcursion) -> str:
    return (
        f"the closed loop leaves the mesh box the weights were fitted on: {report.describe()}; "
        "there V(x, t) is an extrapolation. Enlarge or move the mesh (adpkit.suggest_mesh "
        "proposes a box from sampled trajectories)"
    )


def _validate(
    result: FiniteHorizonResult, V_given: FloatArray | None,
    opts: FiniteHorizonOptions, stats: dict[str, Any],
) -> FloatArray | None:
    """HJB residual on held-out states (Halton points in the mesh box unless given); returns
    the held-out states (None when not evaluated)."""
    X = result.mesh
    if V_given is not None:
        V = V_given
    elif opts.n_validation > 0:
        V = halton_points(X.min(axis=0), X.max(axis=0), opts.n_validation)
    else:
        return None
    ts = np.linspace(result.t0, result.t_final, max(int(opts.n_validation_times), 1))
    E = np.stack([result.hjb_residual(V, float(t)) for t in ts])
    qrms = float(np.sqrt(np.mean(np.asarray(result.cost.state_cost(V)) ** 2)))
    rms = float(np.sqrt(np.mean(E**2)))
    stats["hjb_residual_max"] = float(np.max(np.abs(E)))
    stats["hjb_residual_rms"] = rms
    stats["hjb_residual_relative"] = rms / qrms if qrms > 0 else rms
    return V


# ----------------------------------------------------------------------------- fast feedback
class FastFeedback:
    r"""Cheap evaluation of w(t), dV/dx and the feedback u(x, t) of a :class:`FiniteHorizonResult`.

    u(x, t) = ``cost.greedy_control(g(x), dV/dx)`` (eq. 23 for the tanh cost, or whatever
    the cost defines), except for a :class:`~adpkit.costs.QuadraticCost`, whose greedy control
    (eq. 14) is linear in g^T dV/dx: u = (g^T dV/dx)^T M with M = -1/2 R^{-1} precomputed once
    by the cost's Cholesky solve (``cost.solve_R``). dV/dx is evaluated without the generic
    path:

    - w(t): :attr:`FiniteHorizonResult.weight_history`, one segment look-up and a power vector
      in the local time s.
    - dV/dx for a :class:`~adpkit.bases.PolynomialBasis` sigma_l = x^{E_l}:
      d(w^T sigma)/dx_i = sum_l w_l E_li x^{E_l - e_i}, a fixed linear map from w to the
      coefficients of the M distinct monomials x^{D_k} of the gradient. It is folded into the
      time polynomials, so grad V(x, t) = sum_k s^k G_jk m(x) with m(x) = [x^{D_k}] and
      G_jk (n, M) precomputed per step. Other bases use the interpolated w with
      ``basis.jacobian``.

    Agrees with :meth:`FiniteHorizonResult.policy` to rounding. ``__call__`` takes x (n,) or a
    batch (..., n) and a scalar t or times broadcastable to x.shape[:-1].
    """

    def __init__(self, result: FiniteHorizonResult) -> None:
        self.n_states = int(result.system.n_states)
        self._system, self._cost = result.system, result.cost
        self._history = history = result.weight_history
        self.t0, self.t_final = history.t0, history.t_final
        #: largest relative difference of the piecewise polynomials from the dense output
        self.interpolation_error = float(result.stats.get("interpolation_error", math.nan))
        coef = history.coefficients  # (S, K, L)
        self._S, self._K = coef.shape[0], coef.shape[1]
        self._kpow = history.kpow
        basis = result.basis
        n = self.n_states
        self.polynomial = False
        if isinstance(basis, PolynomialBasis):
            E = np.asarray(basis.exponents, dtype=np.int64)  # (L, n)
            rows: dict[tuple[int, ...], int] = {}
            entries = []  # (i, k, l, E_li)
            for l_, e in enumerate(E):
                for i in range(n):
                    if e[i] > 0:
                        d = e.copy()
                        d[i] -= 1
                        k = rows.setdefault(tuple(int(v) for v in d), len(rows))
                        entries.append((i, k, l_, float(e[i])))
            D = np.array(list(rows), dtype=np.int64).reshape(len(rows), n)
            G = np.zeros((n, len(rows), E.shape[0]))  # dV/dx_i = sum_k (G_i w)_k x^{D_k}
            for i, k, l_, c in entries:
                G[i, k, l_] += c
            self.gradient_exponents = D
            self._D = D
            self._maxp = int(D.max()) if D.size else 0
            self._cols = np.arange(n)
            # per step: (S, K, n, M), the time polynomial of the gradient coefficients
            self._gcoef = np.einsum("skl,iml->skim", coef, G)
            self._gcoef_flat = self._gcoef.reshape(self._S, self._K, n * len(rows))
            # single-state path: flat indices of x_i^{D_ki} in the (n, maxp + 1) power table
            self._prange = np.arange(self._maxp + 1, dtype=float)
            self._flat = (np.arange(n) * (self._maxp + 1) + D).astype(np.intp)  # (M, n)
            self.polynomial = True
        self._basis = basis
        #: -1/2 R^{-1} (m, m) for a QuadraticCost (u = (g^T p)^T M, eq. 14); None otherwise
        self._Mu: FloatArray | None = None
        if type(result.cost) is QuadraticCost:
            m = int(result.cost.n_inputs)
            self._Mu = -0.5 * np.asarray(result.cost.solve_R(np.eye(m)), dtype=float)

    def weights(self, t: ArrayLike) -> FloatArray:
        """w(t), (L,) for a scalar t or (..., L) for times (...); t clipped to [t0, tf]."""
        return self._history(t)

    def monomials(self, x: FloatArray) -> FloatArray:
        """m(x) = [x^{D_k}]_k, the monomials of the gradient (polynomial bases), (..., M)."""
        pw = x[..., :, None] ** np.arange(self._maxp + 1)
        return np.prod(pw[..., self._cols, self._D], axis=-1)

    def value_gradient(self, x: ArrayLike, t: ArrayLike) -> FloatArray:
        """dV/dx = grad(sigma)(x)^T w(t), shape (..., n)."""
        x = np.asarray(x, dtype=float)
        if x.shape[-1:] != (self.n_states,):
            raise ShapeError(f"x must have shape (..., {self.n_states}), got {x.shape}")
        tt = np.asarray(t, dtype=float)
        if tt.ndim > 0:  # times per state: broadcast x and t together
            shape = np.broadcast_shapes(tt.shape, x.shape[:-1])
            x, tt = np.broadcast_to(x, shape + x.shape[-1:]), np.broadcast_to(tt, shape)
        if not self.polynomial:
            return np.einsum("...ln,...l->...n", self._basis.jacobian(x), self.weights(tt))
        if x.ndim == 1 and tt.ndim == 0:
            return self._gradient1(x, float(tt))
        m = self.monomials(x)
        if tt.ndim == 0:
            j, s = self._history.segment1(float(tt))
            G = (s ** self._kpow) @ self._gcoef_flat[j]  # (n M,)
            return m @ G.reshape(self.n_states, -1).T
        seg, s_seg = self._history.segment(tt)
        sp = s_seg[..., None] ** self._kpow
        return np.einsum("...k,...kim,...m->...i", sp, self._gcoef[seg], m)

    def _gradient1(self, x: FloatArray, t: float) -> FloatArray:
        """dV/dx for one state (n,) and one time (polynomial bases), fewest numpy calls."""
        j, s = self._history.segment1(t)
        m1 = (x[:, None] ** self._prange).take(self._flat).prod(axis=1)  # m(x), (M,)
        return np.asarray((s**self._kpow) @ (self._gcoef[j] @ m1), dtype=float)

    def __call__(self, x: ArrayLike, t: ArrayLike) -> FloatArray:
        """u(x, t), shape (..., m)."""
        x = np.asarray(x, dtype=float)
        tt = np.asarray(t, dtype=float)
        if x.shape == (self.n_states,) and tt.ndim == 0 and self.polynomial:
            p = self._gradient1(x, float(tt))
        else:
            if tt.ndim > 0:
                x = np.broadcast_to(x, np.broadcast_shapes(tt.shape, x.shape[:-1])
                                    + x.shape[-1:])
            p = self.value_gradient(x, tt)
        g = self._system.g(x)
        if self._Mu is not None:
            gTp = p @ g if x.ndim == 1 else np.einsum("...nm,...n->...m", g, p)
            return np.asarray(gTp @ self._Mu, dtype=float)
        return np.asarray(self._cost.greedy_control(g, p), dtype=float)


# ----------------------------------------------------------------------------- compiled feedback
class CompiledFeedback:
    r"""The feedback u(x, t) of a :class:`FiniteHorizonResult` as one compiled call per state.

    Built by :meth:`FiniteHorizonResult.compiled_feedback`. Evaluates exactly the formula of
    :meth:`FiniteHorizonResult.policy` (agreement to rounding, about 1e-15 relative): the
    weights' piecewise polynomials in t (t clipped to [t0, tf]) mapped through the polynomial
    basis' gradient (:class:`FastFeedback`'s precomputed form), g(x) by a register program
    traced from the plant's own ``g``, and the greedy control of eq. (14) (quadratic cost) or
    eq. (23) (tanh-saturated cost, |u_i| <= a_i); with
    ``disturbance=True`` the saddle-point disturbance d* = 1/(2 gamma^2) k^T dV/dx of the HJI
    instead. The steps are in ``adpkit.solvers._finite_horizon_numba``.

    Needs numba (the kernels are compiled once per machine with ``cache=True``, whatever the
    problem: the plant's g enters as data, a register program), a
    :class:`~adpkit.bases.PolynomialBasis`, a :class:`~adpkit.costs.QuadraticCost` or
    :class:`~adpkit.costs.TanhSaturatedCost`, and a plant whose ``g`` (``k``) is a
    :class:`~adpkit.systems.linear.ContinuousLinearSystem`'s or can be traced into CasADi
    (:func:`adpkit._casadi.trace`: numpy operators and ufuncs, no float conversion, no value
    branches); otherwise use :attr:`FiniteHorizonResult.fast_feedback` (numpy, any basis and
    cost).

    Calling it: ``fb(x, t)`` with x (n,) and a scalar t returns u (m,), a new float64 array;
    x (..., n) with a scalar t or times broadcastable to x.shape[:-1] returns (..., m) (one
    compiled loop over the states). A state of the wrong shape raises ShapeError; NaN or inf
    in x or t raises NonFiniteError.

    Attributes
    ----------
    n_states : n
    n_outputs : m (the inputs; q, the disturbances, with ``disturbance=True``)
    t0, t_final : the time range of the weights (times outside are clipped)
    gain_source : "linear" (the constant B or E of a linear plant) or "traced" (CasADi trace)
    """

    def __init__(self, result: FiniteHorizonResult, *, disturbance: bool = False) -> None:
        from adpkit.solvers import _finite_horizon_numba as gen
        from adpkit.systems.linear import ContinuousLinearSystem

        gen.require_numba()
        system, cost, basis = result.system, result.cost, result.basis
        if not isinstance(basis, PolynomialBasis):
            raise NotAvailableError(
                f"compiled_feedback needs a PolynomialBasis, got {type(basis).__name__}; use "
                "fast_feedback (numpy, any basis)")
        n = int(system.n_states)
        if disturbance:
            if result.gamma is None:
                raise InvalidParameterError(
                    "compiled_feedback(disturbance=True) needs an HJI solution (gamma given)")
            q = int(system.n_disturbances)
            self.n_outputs, fun, name, matrix = q, system.k, "k", "E"
            mode = 0
            cmat = np.eye(q) / (2.0 * float(result.gamma) ** 2)  # d* = 1/(2 gamma^2) k^T p
            cvec = np.zeros((2, q))
        else:
            m = int(system.n_inputs)
            self.n_outputs, fun, name, matrix = m, system.g, "g", "B"
            if type(cost) is QuadraticCost:
                mode, cvec = 0, np.zeros((2, m))
                cmat = -0.5 * np.asarray(cost.solve_R(np.eye(m)), dtype=float)  # eq. (14)
            elif type(cost) is TanhSaturatedCost:
                mode, cmat = 1, np.zeros((m, m))
                cvec = np.stack([cost.bounds, cost.r * 2 * cost.bounds])  # eq. (23)
            else:
                raise NotAvailableError(
                    f"compiled_feedback supports QuadraticCost and TanhSaturatedCost, got "
                    f"{type(cost).__name__}; use fast_feedback")
        linear = (isinstance(system, ContinuousLinearSystem)
                  and getattr(type(system), name) is getattr(ContinuousLinearSystem, name))
        if linear:
            program = gen.matrix_program(np.asarray(getattr(system, matrix), dtype=float))
        else:
            program = gen.traced_program(fun, n, n, self.n_outputs,
                                         f"{type(system).__name__}.{name}")
        self.gain_source = "linear" if linear else "traced"
        self.n_states = n
        history = result.weight_history
        self.t0, self.t_final = history.t0, history.t_final
        self._one, self._batch = gen.feedback1, gen.feedback_batch
        ff = result.fast_feedback  # the gradient folded into the time polynomials
        self._data = gen.pack(history.breaks, ff._gcoef, ff.gradient_exponents, cmat, cvec,
                              mode, program)
        self._check(result, disturbance)

    def _check(self, result: FiniteHorizonResult, disturbance: bool) -> None:
        """The compiled values against the numpy formula at mesh states and times: a mismatch
        (a code-generation fault) raises NotAvailableError instead of serving wrong values.

        The first single-state call compiles (or loads from numba's cache) the one signature
        the fast path uses (float64 C-contiguous x, float t); after it the kernel compiles
        nothing more, so any other argument type fails the fast path's dispatch at once and is
        converted (:meth:`__call__`)."""
        X = np.array(result.mesh[:: max(1, result.mesh.shape[0] // 5)][:5], dtype=np.float64)
        ref_fn = result.disturbance if disturbance else result.policy
        for t in np.linspace(self.t0, self.t_final, 3):
            ref = np.asarray(ref_fn(X, float(t)), dtype=float)
            got = np.stack([self._one(np.array(x), float(t), self._data) for x in X])
            self._one.disable_compile()
            for u in (got, self(X, float(t))):
                if not np.allclose(u, ref, rtol=1e-9, atol=1e-12 * max(1.0, np.abs(ref).max())):
                    raise NotAvailableError(
                        "the compiled feedback disagrees with policy() (max |du| = "
                        f"{float(np.max(np.abs(u - ref))):.3g}); use fast_feedback")

    def __call__(self, x: ArrayLike, t: ArrayLike) -> FloatArray:
        """u(x, t): x (n,) and scalar t -> (m,); x (..., n) and t scalar or (...) -> (..., m).

        Parameters
        ----------
        x : state (n,) or states (..., n)
        t : time (clipped to [t0, tf]); for a batch, a scalar or times broadcastable to
            x.shape[:-1]

        Returns
        -------
        numpy.ndarray
            u(x, t), (m,) or (..., m) (d*(x, t) for a disturbance evaluator)
        """
        try:  # fast path: x float64 C-contiguous (n,), t a float; no conversion at all
            return self._one(x, t, self._data)  # type: ignore[no-any-return]
        except (TypeError, ValueError) as exc:
            return self._convert(x, t, exc)

    def _convert(self, x: Any, t: Any, exc: Exception) -> FloatArray:
        """The slow path of :meth:`__call__`: errors named, other argument types converted."""
        if type(exc) is ValueError:  # raised by the kernel (or a conversion below)
            msg = str(exc)
            if "not finite" in msg:
                raise NonFiniteError(f"compiled feedback: {msg} (x = {x!r:.200}, t = "
                                     f"{t!r:.60})") from None
            if "wrong shape" in msg:
                raise ShapeError(f"x must have shape ({self.n_states},) or (..., "
                                 f"{self.n_states}), got {np.shape(x)}") from None
        # one compiled type (C-contiguous, writable float64): no recompilation per layout
        x = np.array(x, dtype=np.float64, order="C")
        try:
            if x.ndim == 1 and x.shape[0] == self.n_states:
                try:
                    tf = float(t)
                except TypeError:  # times for one state: ShapeError from _many
                    return self._many(x, t)
                return self._one(x, tf, self._data)  # type: ignore[no-any-return]
            return self._many(x, t)
        except ValueError as err:
            if type(err) is not ValueError or "not finite" not in str(err):
                raise
            raise NonFiniteError(f"compiled feedback: {err} (x = {x!r:.200}, t = {t!r:.60})") \
                from None

    def _many(self, x: FloatArray, t: ArrayLike) -> FloatArray:
        n = self.n_states
        if x.ndim == 0 or x.shape[-1] != n:
            raise ShapeError(f"x must have shape ({n},) or (..., {n}), got {x.shape}")
        tt = np.ascontiguousarray(t, dtype=np.float64)
        if x.ndim == 1 and tt.ndim > 0:
            raise ShapeError(f"one state x ({n},) takes one time t, got t of shape {tt.shape}")
        batch = x.shape[:-1]
        if tt.ndim > 0:
            try:
                batch = np.broadcast_shapes(batch, tt.shape)
            except ValueError as exc:
                raise ShapeError(f"times t of shape {tt.shape} do not broadcast with states x "
                                 f"of shape {x.shape}") from exc
            tt = np.array(np.broadcast_to(tt, batch), order="C").reshape(-1)
        else:
            tt = np.array(tt, order="C").reshape(1)
        X = x.reshape(-1, n) if x.shape[:-1] == batch else np.broadcast_to(x, batch + (n,))
        if not (X.flags.c_contiguous and X.flags.writeable):
            X = np.array(X, order="C")
        U = self._batch(X, tt, self._data)
        return np.asarray(U, dtype=float).reshape(batch + (self.n_outputs,))
