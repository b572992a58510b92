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
from collections.abc import Callable
from dataclasses import dataclass, field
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
from adpkit.costs.quadratic import QuadraticCost
from adpkit.costs.saturated import TanhSaturatedCost
from adpkit.errors import (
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
        self, x0: ArrayLike, *, n_samples: int = 301, rtol: float = 1e-8, atol: float = 1e-10
    ) -> tuple[FloatArray, Any]:
        """Cost phi(x(tf)) + int Q + W dt of the NN feedback u(x, t) from x0 (n,) or (B, n).

        Integrated with :func:`adpkit.simulate.simulate_ct` (no disturbance). Returns the cost
        (scalar or (B,)) and the :class:`~adpkit.simulate.Trajectory`.
        """
        from adpkit.simulate import simulate_ct

        prob = self.problem
        traj = simulate_ct(prob.system, self.control, x0, self.t_final, prob.cost,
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
        return -self.Bproj @ w + self.T2 @ np.outer(w, w).ravel() - self.Dproj  # type: ignore[union-attr]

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
        message=str(sol.message), problem=prob, dense=sol.sol,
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
