r"""Fixed-final-time HJB / HJI by NN least squares with time-varying weights.

Reference: T. Cheng, F. L. Lewis, M. Abu-Khalaf, Automatica 43(3):482-490, 2007 (unconstrained);
IEEE TNN 18(6):1725-1737, 2007 (constrained inputs); Cheng's 2006 dissertation (H-infinity).
Seed-spec S1-02, S1-03, S1-06, S1-09.

Problem (S1-02). xdot = f(x) + g(x) u (+ k(x) d), cost
V(x(t0), t0) = phi(x(tf)) + int_{t0}^{tf} Q(x) + W(u) (- gamma^2 |d|^2) dt, and the HJB (HJI)

    -dV/dt = min_u max_d H(x, dV/dx, u, d),  H = dV/dx^T (f + g u + k d) + Q + W(u) - gamma^2 |d|^2,

with V(x, tf) = phi(x). Saddle point: u* = -1/2 R^{-1} g^T dV/dx (quadratic W, eq. 5-6) or
u* = -A tanh(R^{-1} g^T dV/dx / (2A)) (tanh W, eq. 23), d* = 1/(2 gamma^2) k^T dV/dx (S1-06).
Unconstrained, H(x, u*, d*) = dV/dx^T f + Q - dV/dx^T ghat ghat^T dV/dx with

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

The ODE is integrated backward from w(tf) = the least-squares projection of phi on sigma.

Right-hand sides. ``rhs="tensor"`` (unconstrained only): (A^T A)^{-1} A^T C(w) contracts the
fixed 3-index tensor T_lab = sum_i [(A^T A)^{-1} A^T]_li M(x_i)_ab, computed once, so one
evaluation costs O(L^3) whatever the mesh size p. ``rhs="points"`` evaluates the Hamiltonian at
every mesh point (O(p L n)); it is the form used with constrained inputs. Both agree to rounding.

Backward escape (section III note 4): for a poor basis, mesh region, horizon or Q the weight ODE
can blow up in backward time; that stops with :class:`~adpkit.errors.BackwardEscapeError`.
"""

from __future__ import annotations

import time
import warnings
from bisect import bisect_right
from collections.abc import Callable
from dataclasses import dataclass, field
from functools import cached_property
from typing import Any, Literal

import numpy as np
from scipy.integrate import solve_ivp

from adpkit._typing import ArrayLike, FloatArray
from adpkit._validation import (
    as_float_array,
    as_symmetric,
    check_last_axis,
    check_option,
    check_positive,
)
from adpkit.bases.base import Basis
from adpkit.bases.polynomial import PolynomialBasis
from adpkit.costs.quadratic import QuadraticCost
from adpkit.costs.saturated import TanhSaturatedCost
from adpkit.errors import (
    AdpkitError,
    BackwardEscapeError,
    InsufficientExcitationError,
    InvalidParameterError,
    ShapeError,
)
from adpkit.mesh import halton_points
from adpkit.systems.base import ContinuousTimeSystem

RhsKind = Literal["auto", "tensor", "points"]
IvpMethod = Literal["RK45", "DOP853", "Radau", "LSODA", "BDF", "RK23"]
TerminalCost = Callable[[FloatArray], FloatArray] | ArrayLike | None


class TerminalProjectionWarning(UserWarning):
    """The terminal cost phi is not representable in the basis (projection residual large)."""


# ----------------------------------------------------------------------------- options, result
@dataclass(frozen=True)
class FiniteHorizonOptions:
    """Options of :func:`solve_finite_horizon`.

    Attributes
    ----------
    rhs : "tensor" (precomputed 3-index tensor, unconstrained only), "points" (per mesh point)
        or "auto" (tensor when possible)
    method, rtol, atol : scipy ``solve_ivp`` settings for the backward integration
    n_samples : number of sample times of the stored weight history on [t0, tf]
    escape_bound : max |w_l| beyond which the ODE is declared escaped (BackwardEscapeError)
    projection_tol : relative residual ||A w(tf) - phi|| / ||phi|| above which the terminal
        cost counts as not representable
    on_unrepresentable : "warn" (TerminalProjectionWarning) or "raise" (InvalidParameterError)
    n_validation : number of held-out states (Halton points in the mesh bounding box) for the
        HJB residual; 0 to skip
    n_validation_times : number of times in [t0, tf] at which the residual is evaluated
    rcond : relative singular-value cut-off for the mesh matrix A (rank check)
    """

    rhs: RhsKind = "auto"
    method: IvpMethod = "RK45"
    rtol: float = 1e-8
    atol: float = 1e-10
    n_samples: int = 201
    escape_bound: float = 1e6
    projection_tol: float = 1e-6
    on_unrepresentable: Literal["warn", "raise"] = "warn"
    n_validation: int = 200
    n_validation_times: int = 11
    rcond: float = 1e-10

    def __post_init__(self) -> None:
        check_option("rhs", self.rhs, ("auto", "tensor", "points"))
        check_option("method", self.method, ("RK45", "DOP853", "Radau", "LSODA", "BDF", "RK23"))
        check_option("on_unrepresentable", self.on_unrepresentable, ("warn", "raise"))
        check_positive("rtol", self.rtol)
        check_positive("atol", self.atol)
        check_positive("escape_bound", self.escape_bound)
        if int(self.n_samples) < 2:
            raise InvalidParameterError(f"n_samples must be >= 2, got {self.n_samples}")


@dataclass(frozen=True, eq=False)
class FiniteHorizonResult:
    """Time-varying NN weights w(t) of V(x, t) = w(t)^T sigma(x) and the feedback they define.

    Attributes
    ----------
    t : (T,) increasing sample times on [t0, tf]
    weights : (T, L) w(t) at the sample times
    terminal_weights : (L,) w(tf), least-squares projection of phi
    projection_residual : ||A w(tf) - phi(mesh)|| / ||phi(mesh)|| (0 when phi = 0)
    hjb_residual_max, hjb_residual_rms : max and rms |e_L(x, t)| over held-out states and times
    hjb_residual_relative : hjb_residual_rms / rms of the running cost Q(x) on the held-out states
    rhs : "tensor" or "points", the right-hand side used
    n_rhs_evaluations : right-hand-side evaluations of the backward integration
    setup_seconds, solve_seconds : mesh matrices / tensor set-up, and the ODE integration
    converged : True (a failed integration raises)
    message : solver message
    method : the ``solve_ivp`` method of the backward integration
    """

    t: FloatArray
    weights: FloatArray
    terminal_weights: FloatArray
    projection_residual: float
    hjb_residual_max: float
    hjb_residual_rms: float
    hjb_residual_relative: float
    rhs: str
    n_rhs_evaluations: int
    setup_seconds: float
    solve_seconds: float
    converged: bool
    message: str
    problem: _Problem = field(repr=False)
    dense: Any = field(repr=False)
    method: str = "RK45"

    @property
    def t0(self) -> float:
        return float(self.t[0])

    @property
    def t_final(self) -> float:
        return float(self.t[-1])

    @property
    def basis(self) -> Basis:
        return self.problem.basis

    def weights_at(self, t: float) -> FloatArray:
        """w(t) by dense interpolation of the ODE solution, (L,); t is clipped to [t0, tf]."""
        tc = min(max(float(t), self.t0), self.t_final)
        return np.asarray(self.dense(tc), dtype=float)

    def value(self, x: ArrayLike, t: float) -> FloatArray:
        """V_L(x, t) = w(t)^T sigma(x), shape (...)."""
        return self.problem.basis(x) @ self.weights_at(t)

    def value_gradient(self, x: ArrayLike, t: float) -> FloatArray:
        """dV_L/dx = grad(sigma)(x)^T w(t), shape (..., n)."""
        return self.problem.basis.value_gradient(self.weights_at(t), x)

    def control(self, x: ArrayLike, t: float) -> FloatArray:
        """Feedback u(x, t): eq. (14) (quadratic W) or eq. (23) (tanh W); shape (..., m)."""
        x = np.asarray(x, dtype=float)
        return self.problem.cost.greedy_control(self.problem.system.g(x),
                                                self.value_gradient(x, t))

    @cached_property
    def fast_feedback(self) -> FastFeedback:
        """The precomputed evaluator of u(x, t) (built on first use): ``fast_feedback(x, t)``.

        Same values as :meth:`control` to rounding, batched over x and t; see
        :class:`FastFeedback`.
        """
        return FastFeedback(self)

    def disturbance(self, x: ArrayLike, t: float) -> FloatArray:
        """Worst disturbance d*(x, t) = 1/(2 gamma^2) k(x)^T dV/dx (HJI only), shape (..., q)."""
        if self.problem.gamma is None:
            raise InvalidParameterError("disturbance() needs an HJI problem (gamma given)")
        x = np.asarray(x, dtype=float)
        k = self.problem.system.k(x)
        return np.einsum("...iq,...i->...q", k, self.value_gradient(x, t)) / (
            2.0 * self.problem.gamma**2
        )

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
        :attr:`fast_feedback` (same feedback to rounding, cheaper) instead of :meth:`control`.
        """
        from adpkit.simulate import simulate_ct

        prob = self.problem
        policy = self.fast_feedback if fast else self.control
        traj = simulate_ct(prob.system, policy, x0, self.t_final, prob.cost,
                           t0=self.t0, n_samples=n_samples, rtol=rtol, atol=atol)
        xf = traj.states[-1]
        phi = prob.terminal(xf.reshape(-1, xf.shape[-1])).reshape(xf.shape[:-1])
        return traj.accumulated_cost + phi, traj

    def hjb_residual(self, x: ArrayLike, t: float) -> FloatArray:
        """e_L(x, t) = wdot^T sigma + H(x, dV/dx, u*, d*) at states x (...), time t."""
        x = np.asarray(x, dtype=float)
        w = self.weights_at(t)
        wdot = self.problem.rhs_points(t, w)
        return self.problem.basis(x) @ wdot + self.problem.hamiltonian(x, w)


# ----------------------------------------------------------------------------- the problem
@dataclass(eq=False)
class _Problem:
    """Mesh matrices of eq. (16)-(17) and the two right-hand sides."""

    system: ContinuousTimeSystem
    cost: Any
    basis: Basis
    mesh: FloatArray
    gamma: float | None
    terminal: Callable[[FloatArray], FloatArray]  # phi at (p, n) states -> (p,)
    pinv: FloatArray = field(init=False)  # (L, p) (A^T A)^{-1} A^T
    Amat: FloatArray = field(init=False)  # (p, L)
    Bproj: FloatArray = field(init=False)  # (L, L) (A^T A)^{-1} A^T B
    Dproj: FloatArray = field(init=False)  # (L,) (A^T A)^{-1} A^T D
    J: FloatArray = field(init=False)  # (p, L, n) grad(sigma) at the mesh
    Bmesh: FloatArray = field(init=False)  # (p, L)
    Qmesh: FloatArray = field(init=False)  # (p,)
    gmesh: FloatArray = field(init=False)  # (p, n, m)
    kmesh: FloatArray | None = field(init=False)
    RinvGt: FloatArray | None = field(default=None, init=False)  # (p, m, n) R^{-1} g^T, quadratic
    T2: FloatArray | None = field(default=None, init=False)  # (L, L*L)
    n_calls: int = field(default=0, init=False)

    def __post_init__(self) -> None:
        X = self.mesh
        self.Amat = self.basis(X)
        self.J = self.basis.jacobian(X)
        U, s, Vt = np.linalg.svd(self.Amat, full_matrices=False)
        L = self.basis.n_features
        if s.size < L or s[-1] <= 1e-10 * s[0]:  # rank of A = [sigma(x_i)]
            raise InsufficientExcitationError(
                f"the mesh does not determine the {L} basis weights: A = [sigma(x_i)] has "
                f"{X.shape[0]} rows and smallest/largest singular value "
                f"{(s[-1] / s[0]) if s.size == L else 0.0:.3g}; use more mesh points or a "
                "larger mesh region"
            )
        self.pinv = (Vt.T / s) @ U.T
        fx = self.system.f(X)
        self.gmesh = np.asarray(self.system.g(X), dtype=float)
        self.kmesh = None if self.gamma is None else np.asarray(self.system.k(X), dtype=float)
        self.Bmesh = np.einsum("pln,pn->pl", self.J, fx)
        self.Qmesh = np.asarray(self.cost.state_cost(X), dtype=float)
        self.Bproj = self.pinv @ self.Bmesh
        self.Dproj = self.pinv @ self.Qmesh
        if not self.saturated:
            self.RinvGt = np.linalg.solve(self.cost.R, np.swapaxes(self.gmesh, -1, -2))

    @property
    def saturated(self) -> bool:
        return isinstance(self.cost, TanhSaturatedCost)

    def ghat(self, g: FloatArray, k: FloatArray | None) -> FloatArray:
        """ghat ghat^T = 1/4 g R^{-1} g^T - 1/(4 gamma^2) k k^T, shape (..., n, n) (S1-06)."""
        RinvGt = np.linalg.solve(self.cost.R, np.swapaxes(g, -1, -2))
        N = 0.25 * g @ RinvGt
        if k is not None and self.gamma is not None:
            N = N - (k @ np.swapaxes(k, -1, -2)) / (4.0 * self.gamma**2)
        return N

    def build_tensor(self) -> None:
        """T_lab = sum_i pinv_li M(x_i)_ab with M = grad(sigma) ghat ghat^T grad(sigma)^T."""
        N = self.ghat(self.gmesh, self.kmesh)  # (p, n, n)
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
            J, g, k, fx_term, Qx = self.J, self.gmesh, self.kmesh, self.Bmesh @ w, self.Qmesh
        else:
            J = self.basis.jacobian(x)
            g = np.asarray(self.system.g(x), dtype=float)
            k = None if self.gamma is None else np.asarray(self.system.k(x), dtype=float)
            fx_term = np.einsum("...ln,...n,l->...", J, self.system.f(x), w)
            Qx = np.asarray(self.cost.state_cost(x), dtype=float)
        dV = np.einsum("...ln,l->...n", J, w)
        if mesh and self.RinvGt is not None:
            u = -0.5 * np.einsum("pmn,pn->pm", self.RinvGt, dV)  # eq. (14), R^{-1} g^T cached
        else:
            u = self.cost.greedy_control(g, dV)
        H = fx_term + Qx + np.einsum("...n,...nm,...m->...", dV, g, u) + self.cost.input_cost(u)
        if k is not None and self.gamma is not None:
            d = np.einsum("...nq,...n->...q", k, dV) / (2.0 * self.gamma**2)
            H = H + np.einsum("...n,...nq,...q->...", dV, k, d) - self.gamma**2 * np.sum(
                d * d, axis=-1
            )
        return H

    def rhs_points(self, t: float, w: FloatArray) -> FloatArray:
        """wdot = -(A^T A)^{-1} A^T [H(x_i, w)]_i, the per-point form of (17) / (26)-(27)."""
        self.n_calls += 1
        return -self.pinv @ self.hamiltonian(self.mesh, w, mesh=True)


def _terminal_values(phi: TerminalCost, X: FloatArray) -> FloatArray:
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
    options: FiniteHorizonOptions | None = None,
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
        or None (phi = 0)
    gamma : attenuation level; when given, solve the HJI (system.k needed)
    t0 : initial time
    validation_states : (v, n) held-out states for the HJB residual; default Halton points in
        the bounding box of the mesh
    options : FiniteHorizonOptions

    Returns
    -------
    FiniteHorizonResult with w(t), the feedback ``control(x, t)`` and the residuals.

    Raises
    ------
    BackwardEscapeError
        when the weights escape (|w| > escape_bound or step size collapse) before reaching t0.
    InsufficientExcitationError
        when the mesh does not determine the weights (rank-deficient A).
    """
    opts = FiniteHorizonOptions() if options is None else options
    if not isinstance(system, ContinuousTimeSystem):
        raise InvalidParameterError(
            f"system must be a ContinuousTimeSystem, got {type(system).__name__}"
        )
    if not isinstance(cost, (QuadraticCost, TanhSaturatedCost)):
        raise InvalidParameterError(
            f"cost must be a QuadraticCost or TanhSaturatedCost, got {type(cost).__name__}"
        )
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
        g_ = check_positive("gamma", float(gamma))
        if system.n_disturbances < 1:
            raise InvalidParameterError("gamma given but the system has no disturbance input k(x)")
    saturated = isinstance(cost, TanhSaturatedCost)
    kind = opts.rhs
    if kind == "auto":
        kind = "points" if saturated else "tensor"
    if kind == "tensor" and saturated:
        raise InvalidParameterError(
            "rhs='tensor' needs a quadratic input cost: with the tanh cost the term C(w) is not "
            "quadratic in w; use rhs='points' (or 'auto')"
        )

    t_setup = time.perf_counter()
    _terminal_values(terminal_cost, X[:1])  # validate phi once, before the set-up

    def phi_of(Z: FloatArray) -> FloatArray:
        return _terminal_values(terminal_cost, Z)

    prob = _Problem(system, cost, basis, X, g_, phi_of)
    if kind == "tensor":
        prob.build_tensor()
    rhs = prob.rhs_tensor if kind == "tensor" else prob.rhs_points

    # boundary condition: least-squares projection of phi on sigma (S1-03)
    phi = phi_of(X)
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
        warnings.warn(msg, TerminalProjectionWarning, stacklevel=2)
    setup_s = time.perf_counter() - t_setup

    tf, t0f = float(t_final), float(t0)

    def escaped(t: float, w: FloatArray) -> float:
        return opts.escape_bound - float(np.max(np.abs(w)))

    escaped.terminal = True  # type: ignore[attr-defined]
    t_eval = np.linspace(tf, t0f, int(opts.n_samples))
    prob.n_calls = 0
    t_solve = time.perf_counter()
    with np.errstate(over="ignore", invalid="ignore"):
        sol = solve_ivp(rhs, (tf, t0f), w_tf, method=opts.method, t_eval=t_eval,
                        rtol=opts.rtol, atol=opts.atol, dense_output=True, events=escaped)
    solve_s = time.perf_counter() - t_solve
    n_calls = prob.n_calls
    if sol.status != 0 or sol.y.shape[1] != len(t_eval) or not np.all(np.isfinite(sol.y)):
        t_stop = float(sol.t[-1]) if sol.t.size else tf
        w_stop = sol.y[:, -1] if sol.y.size else w_tf
        if sol.status == 1 and sol.t_events[0].size:  # the escape event fired
            t_stop, w_stop = float(sol.t_events[0][0]), sol.y_events[0][0]
        raise BackwardEscapeError(
            f"the weight ODE escaped in backward time at t = {t_stop:.6g} before reaching "
            f"t0 = {t0f:g} (horizon [{t0f:g}, {tf:g}], max |w| = "
            f"{float(np.max(np.abs(w_stop))):.3g}, bound {opts.escape_bound:g}; solver: "
            f"{sol.message}). The NN least-squares ODE is only as good as its basis, mesh "
            "and cost (seed-spec section III note 4). Remedies: shrink or move the mesh "
            "region to where the trajectories live, enrich or change the basis, shorten "
            "the horizon tf, or change Q, R or the terminal cost"
        )
    t_grid = sol.t[::-1].copy()
    W = sol.y.T[::-1].copy()

    result = FiniteHorizonResult(
        t=t_grid, weights=W, terminal_weights=w_tf, projection_residual=proj_res,
        hjb_residual_max=float("nan"), hjb_residual_rms=float("nan"),
        hjb_residual_relative=float("nan"), rhs=kind, n_rhs_evaluations=n_calls,
        setup_seconds=setup_s, solve_seconds=solve_s, converged=True,
        message=str(sol.message), problem=prob, dense=sol.sol, method=opts.method,
    )
    # HJB residual on held-out states (Halton points in the mesh box unless given)
    if validation_states is not None:
        V = as_float_array("validation_states", validation_states, ndim=2)
        check_last_axis("validation_states", V, system.n_states)
    elif opts.n_validation > 0:
        V = halton_points(X.min(axis=0), X.max(axis=0), opts.n_validation)
    else:
        V = None
    if V is not None:
        ts = np.linspace(t0f, tf, max(int(opts.n_validation_times), 1))
        E = np.stack([result.hjb_residual(V, float(t)) for t in ts])
        qrms = float(np.sqrt(np.mean(np.asarray(cost.state_cost(V)) ** 2)))
        rms = float(np.sqrt(np.mean(E**2)))
        object.__setattr__(result, "hjb_residual_max", float(np.max(np.abs(E))))
        object.__setattr__(result, "hjb_residual_rms", rms)
        object.__setattr__(result, "hjb_residual_relative", rms / qrms if qrms > 0 else rms)
    return result


# ----------------------------------------------------------------------------- fast feedback
#: polynomial degree (in t) of one step of each solve_ivp method's dense output
_DENSE_DEGREE = {"RK23": 3, "RK45": 4, "DOP853": 7, "Radau": 3, "BDF": 5, "LSODA": 12}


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


class FastFeedback:
    r"""Cheap evaluation of w(t), dV/dx and the feedback u(x, t) of a :class:`FiniteHorizonResult`.

    u(x, t) = -1/2 R^{-1} g(x)^T grad(sigma)(x)^T w(t) (eq. 14), or
    u = -A tanh(R^{-1} g^T dV/dx / (2A)) (eq. 23), evaluated without the generic path:

    - w(t): the ``solve_ivp`` dense output re-expressed, step by step, as polynomials in a
      local time s in [-1, 1] (exact: each step of the dense output is a polynomial of known
      degree; see :func:`_dense_segments`); one segment look-up and a power vector in s.
    - dV/dx for a :class:`~adpkit.bases.PolynomialBasis` sigma_l = x^{E_l}:
      d(w^T sigma)/dx_i = sum_l w_l E_li x^{E_l - e_i}, a fixed linear map from w to the
      coefficients of the M distinct monomials x^{D_k} of the gradient. It is folded into the
      time polynomials, so grad V(x, t) = sum_k s^k G_jk m(x) with m(x) = [x^{D_k}] and
      G_jk (n, M) precomputed per step. Other bases use the interpolated w with
      ``basis.jacobian``.

    Agrees with :meth:`FiniteHorizonResult.control` to rounding. ``__call__`` takes x (n,) or a
    batch (..., n) and a scalar t or times broadcastable to x.shape[:-1].
    """

    def __init__(self, result: FiniteHorizonResult) -> None:
        prob = result.problem
        self.n_states = int(prob.system.n_states)
        self.t0, self.t_final = result.t0, result.t_final
        self._system, self._cost = prob.system, prob.cost
        method = getattr(result, "method", "RK45")
        tb, coef, fit_err = _dense_segments(result.dense, _DENSE_DEGREE.get(method, 12))
        #: largest relative difference of the piecewise polynomials from the dense output
        self.interpolation_error = fit_err
        self._tb = tb
        self._tb_list = tb.tolist()
        self._mid = 0.5 * (tb[1:] + tb[:-1])
        self._inv_half = 2.0 / (tb[1:] - tb[:-1])
        self._mid_list, self._ih_list = self._mid.tolist(), self._inv_half.tolist()
        self._S = coef.shape[0]
        self._K = coef.shape[1]
        self._kpow = np.arange(self._K, dtype=float)
        self._wcoef = coef  # (S, K, L)
        basis = prob.basis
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
        if isinstance(prob.cost, TanhSaturatedCost):
            self._sat = True
            self._a = np.asarray(prob.cost.bounds, dtype=float)
            self._scale = prob.cost.r * 2 * self._a
        else:
            self._sat = False
            self._RinvT = np.linalg.inv(np.asarray(prob.cost.R, dtype=float)).T
            self._Mu = -0.5 * self._RinvT  # u = (g^T p)^T (-1/2 R^{-1})^T, eq. (14)

    # -- time
    def _segment(self, t: FloatArray) -> tuple[np.ndarray, FloatArray]:
        t = np.clip(t, self.t0, self.t_final)
        seg = np.clip(np.searchsorted(self._tb, t, side="right") - 1, 0, self._S - 1)
        return seg, (t - self._mid[seg]) * self._inv_half[seg]

    def _segment1(self, t: float) -> tuple[int, float]:
        tc = min(max(float(t), self.t0), self.t_final)
        j = min(max(bisect_right(self._tb_list, tc) - 1, 0), self._S - 1)
        return j, (tc - self._mid_list[j]) * self._ih_list[j]

    def weights(self, t: ArrayLike) -> FloatArray:
        """w(t), (L,) for a scalar t or (..., L) for times (...); t clipped to [t0, tf]."""
        tt = np.asarray(t, dtype=float)
        seg, s = self._segment(tt)
        sp = s[..., None] ** self._kpow  # (..., K)
        return np.einsum("...k,...kl->...l", sp, self._wcoef[seg])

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
        m = self.monomials(x)
        if tt.ndim == 0:
            j, s = self._segment1(float(tt))
            G = (s ** self._kpow) @ self._gcoef_flat[j]  # (n M,)
            return G.reshape(self.n_states, -1) @ m.T if x.ndim == 1 else (
                m @ G.reshape(self.n_states, -1).T)
        seg, s_seg = self._segment(tt)
        sp = s_seg[..., None] ** self._kpow
        return np.einsum("...k,...kim,...m->...i", sp, self._gcoef[seg], m)

    def __call__(self, x: ArrayLike, t: ArrayLike) -> FloatArray:
        """u(x, t), shape (..., m)."""
        x = np.asarray(x, dtype=float)
        tt = np.asarray(t, dtype=float)
        if x.shape == (self.n_states,) and tt.ndim == 0 and self.polynomial:
            return self._control1(x, float(tt))
        if tt.ndim > 0:
            x = np.broadcast_to(x, np.broadcast_shapes(tt.shape, x.shape[:-1]) + x.shape[-1:])
        p = self.value_gradient(x, tt)
        g = self._system.g(x)
        if x.ndim == 1:
            gTp = p @ g
        else:
            gTp = np.einsum("...nm,...n->...m", g, p)
        if self._sat:
            return -self._a * np.tanh(gTp / self._scale)
        return -0.5 * (gTp @ self._RinvT)


    def _control1(self, x: FloatArray, t: float) -> FloatArray:
        """One state (n,), one time: the same arithmetic with the fewest numpy calls."""
        j, s = self._segment1(t)
        m = (x[:, None] ** self._prange).take(self._flat).prod(axis=1)  # m(x), (M,)
        p = (s ** self._kpow) @ (self._gcoef[j] @ m)  # dV/dx, (n,)
        gTp = p @ self._system.g(x)
        if self._sat:
            return -self._a * np.tanh(gTp / self._scale)
        return gTp @ self._Mu

def hji_hamiltonian(
    system: ContinuousTimeSystem,
    cost: QuadraticCost,
    x: ArrayLike,
    dVdx: ArrayLike,
    gamma: float,
) -> tuple[FloatArray, FloatArray]:
    """The HJI Hamiltonian at the saddle point, directly and through ghat ghat^T (tier C5).

    Returns (H(x, dV/dx, u*, d*) evaluated with u* = -1/2 R^{-1} g^T dV/dx,
    d* = 1/(2 gamma^2) k^T dV/dx, and dV/dx^T f + Q - dV/dx^T ghat ghat^T dV/dx), both (...).
    """
    x = np.asarray(x, dtype=float)
    p = np.asarray(dVdx, dtype=float)
    g, k = system.g(x), system.k(x)
    u = cost.greedy_control(g, p)
    d = np.einsum("...nq,...n->...q", k, p) / (2.0 * gamma**2)
    direct = (
        np.einsum("...n,...n->...", p, system.xdot(x, u, d))
        + cost.state_cost(x) + cost.input_cost(u) - gamma**2 * np.sum(d * d, axis=-1)
    )
    N = 0.25 * g @ np.linalg.solve(cost.R, np.swapaxes(g, -1, -2)) - (
        k @ np.swapaxes(k, -1, -2)
    ) / (4.0 * gamma**2)
    via_ghat = (
        np.einsum("...n,...n->...", p, system.f(x)) + cost.state_cost(x)
        - np.einsum("...i,...ij,...j->...", p, N, p)
    )
    return direct, via_ghat
