"""CT policy iteration on the HJI equation for H-infinity state feedback (seed-spec S1-07).

System and cost (S1-06):  xdot = f(x) + g(x) u + k(x) d,   z^T z = h^T h + W(u),
with h^T h = Q(x) (``cost.state_cost``) and W(u) = u^T R u (QuadraticCost) or the tanh
non-quadratic W(u) = 2 int_0^u phi^{-T}(v) R dv (TanhSaturatedCost, eq. 22, phi = A tanh(./A)).

Algorithm 1 (Abu-Khalaf, Lewis & Huang 2006), gamma fixed, u_0 stabilizing:

    outer j = 0, 1, ...:  d_0 = 0
      inner i = 0, 1, ...:  policy evaluation, V_i^j = w_i^jT sigma(x), from the consistency eq.
            0 = dV_i^j/dx^T (f + g u_j + k d_i) + h^T h + W(u_j) - gamma^2 |d_i|^2          (PE)
        disturbance update   d_{i+1} = 1/(2 gamma^2) k^T dV_i^j/dx                          (D)
      until w_i^j converges (V_inf^j);
    control update  u_{j+1} = the cost's greedy control of V_inf^j                           (U)
                    (-1/2 R^{-1} g^T dV/dx unconstrained; -A tanh(R^{-1} g^T dV/dx / (2A)) for
                    |u| <= A, S1-09)
    until w_inf^j converges: V_inf^inf solves the HJI
            0 = dV/dx^T f + h^T h - 1/4 dV/dx^T (g R^{-1} g^T - k k^T / gamma^2) dV/dx.

The saddle-point disturbance (D) and the Hamiltonian of the HJI residual come from
:mod:`adpkit.hamiltonian`, the greedy control (U) from the cost object.

Policy evaluation (PE) is solved by least squares on a mesh x_1..x_p of the region Omega:
with Theta[p, l] = (d sigma_l/dx (x_p))^T xdot_p and y_p = -(h^T h + W(u_j) - gamma^2 |d_i|^2),
w = argmin |Theta w - y|^2 by :func:`adpkit._linalg.full_rank_lstsq` (the library's one
full-rank rule, tolerance ``rank_rtol``; rank deficiency is status NOT_EXCITED). With a
quadratic basis on a linear system (PE) is a Lyapunov equation and the mesh solution is exact,
so the iteration reaches the game ARE (tier C3).

Properties (slide 34): inner values increase, V_i^j <= V_{i+1}^j (the RAS shrinks); outer values
decrease, V_inf^j >= V_inf^{j+1}. Both are recorded at held-out evaluation states and reported as
``inner_monotone`` / ``outer_monotone``. The caveat of S1-07: a disturbance iterate can make the
closed loop f + g u_j + k d_i unstable (from a pole-placement u_0 in the RTAC trials); every
evaluated closed loop is checked through the eigenvalues of its Jacobian at x = 0 (exact for
linear systems, local otherwise) and a loss of stability is reported (warning, or status
NOT_STABILIZING with ``on_instability="raise"``).

Status: SUCCESS when both loops met their tolerances; MAX_ITER when the outer loop hit
``max_outer`` or an inner loop hit ``max_inner``; NOT_STABILIZING when u_0 (with d = 0) is not
stable at x = 0 (no iteration is run: the weights are NaN) or, with ``on_instability="raise"``,
an evaluated closed loop is not; NOT_EXCITED for a rank-deficient regression; DIVERGED when
the regression (f, g, k or an iterate on the mesh) or the weights are NaN or inf.
``throw=True`` raises the status's error (MAX_ITER warns), ``throw=False`` returns the solution
as far as it got.

Reference: M. Abu-Khalaf, F. L. Lewis, J. Huang, "Policy iterations on the Hamilton-Jacobi-Isaacs
equation for H-infinity state feedback control with input saturation," IEEE TAC 51(12), 2006.
"""

from __future__ import annotations

import warnings
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any, Literal

import numpy as np

from adpkit._linalg import as_generator, full_rank_lstsq
from adpkit._progress import progress
from adpkit._typing import ArrayLike, FloatArray
from adpkit._validation import as_float_array, check_instance
from adpkit.bases.base import Basis
from adpkit.bases.polynomial import QuadraticBasis
from adpkit.costs.quadratic import QuadraticCost
from adpkit.costs.saturated import TanhSaturatedCost
from adpkit.errors import (
    ConvergenceWarning,
    DivergenceError,
    InvalidParameterError,
    NotStabilizingError,
    ShapeError,
)
from adpkit.hamiltonian import check_gamma, optimal_hamiltonian, saddle_point_disturbance
from adpkit.options import Options, option, resolve_options
from adpkit.solution import Solution, Status, finish, status_of
from adpkit.solvers.finite_horizon import casadi_greedy_control
from adpkit.systems.base import ContinuousTimeSystem, numerical_jacobian

__all__ = [
    "HinfPIOptions",
    "HinfPIResult",
    "StabilityLoss",
    "closed_loop_eigenvalues",
    "hinf_policy_iteration",
    "hji_residual",
]

Policy = Callable[[FloatArray], FloatArray]


@dataclass(frozen=True)
class HinfPIOptions(Options):
    """Options of :func:`hinf_policy_iteration`.

    Attributes
    ----------
    max_outer, max_inner : iteration limits of the control and disturbance loops (>= 1).
    tol_outer, tol_inner : stop when max |w_new - w_old| <= tol * max(1, max |w_new|).
    region : half-width of the box Omega = [-region, region]^n (scalar or one per state) from
        which the mesh and the evaluation states are drawn uniformly.
    n_mesh : number of mesh points p (default max(200, 20 L)).
    mesh : explicit (p, n) mesh; overrides ``region`` / ``n_mesh`` for the least squares.
    n_eval : number of held-out evaluation states for the values and the HJI residual.
    monotone_tol : relative slack in the monotonicity checks.
    on_instability : "warn" (default), "raise" (status NOT_STABILIZING) or "ignore" when an
        evaluated closed loop f + g u_j + k d_i is not stable at x = 0.
    rank_rtol : relative singular-value cut-off of the rank check of the regression matrix
        Theta (:func:`adpkit._linalg.full_rank_lstsq`: singular values of the
        column-equilibrated Theta below rank_rtol x the largest count as zero); None: the
        module default max(p, L) eps.
    """

    max_outer: int = option(50, ge=1)
    max_inner: int = option(100, ge=1)
    tol_outer: float = option(1e-11, gt=0)
    tol_inner: float = option(1e-11, gt=0)
    region: float | tuple[float, ...] = option(1.0, gt=0)
    n_mesh: int | None = option(None, ge=1)
    mesh: Any = None
    n_eval: int = option(64, ge=1)
    monotone_tol: float = option(1e-9, ge=0)
    on_instability: Literal["warn", "raise", "ignore"] = "warn"
    rank_rtol: float | None = option(1e-12, gt=0, lt=1)


@dataclass(frozen=True)
class StabilityLoss:
    """An evaluated closed loop that is not stable at x = 0 (outer j, inner i)."""

    outer: int
    inner: int
    max_real_eigenvalue: float


def _dVdx(basis: Basis, w: FloatArray, x: FloatArray) -> FloatArray:
    return np.einsum("...ln,l->...n", basis.jacobian(x), w)


class GreedyControl:
    """u(x) = the cost's greedy control of V = w^T sigma(x) (U), batched (..., n) -> (..., m)."""

    def __init__(self, system: Any, cost: Any, basis: Basis, w: FloatArray) -> None:
        self.system, self.cost, self.basis, self.w = system, cost, basis, w

    def __call__(self, x: FloatArray) -> FloatArray:
        x = np.asarray(x, dtype=float)
        return np.asarray(
            self.cost.greedy_control(self.system.g(x), _dVdx(self.basis, self.w, x)), float
        )


class SaddleDisturbance:
    """d(x) = 1/(2 gamma^2) k^T dV/dx of V = w^T sigma(x) (D), batched (..., n) -> (..., q)."""

    def __init__(self, system: Any, basis: Basis, w: FloatArray, gamma: float) -> None:
        self.system, self.basis, self.w, self.gamma = system, basis, w, gamma

    def __call__(self, x: FloatArray) -> FloatArray:
        x = np.asarray(x, dtype=float)
        return saddle_point_disturbance(self.system.k(x), _dVdx(self.basis, self.w, x),
                                        self.gamma)


class ZeroDisturbance:
    """d(x) = 0, (..., n) -> (..., q)."""

    def __init__(self, q: int) -> None:
        self.q = q

    def __call__(self, x: FloatArray) -> FloatArray:
        return np.zeros(np.shape(x)[:-1] + (self.q,))


class LinearFeedback:
    """u(x) = -K0 x, batched."""

    def __init__(self, K0: FloatArray) -> None:
        self.K0 = K0

    def __call__(self, x: FloatArray) -> FloatArray:
        return -np.asarray(x, float) @ self.K0.T


@dataclass(frozen=True, eq=False, kw_only=True)
class HinfPIResult(Solution):
    """Outcome of :func:`hinf_policy_iteration`.

    ``policy(x, t=None)`` is the control of the final value (U) (time-invariant: t is ignored),
    ``value(x, t=None)`` the final value V(x) = w^T sigma(x).

    Attributes
    ----------
    weights : (L,) final value weights w, V(x) = w^T sigma(x) (NaN when no iteration ran).
    outer_weights : (J, L) w_inf^j for each outer iteration j.
    inner_weights : per outer iteration, (I_j, L) the inner weights w_i^j.
    inner_values : per outer iteration, (I_j, n_eval) V_i^j at ``eval_states``.
    outer_values : (J, n_eval) V_inf^j at ``eval_states``.
    inner_monotone : every inner sequence is nondecreasing at every evaluation state.
    outer_monotone : the outer sequence is nonincreasing at every evaluation state.
    inner_monotone_by_outer : the inner check per outer iteration.
    stability_losses : evaluated closed loops found unstable at x = 0.
    eval_states : (n_eval, n) held-out states.
    gamma, basis, system, cost : the problem solved.
    status, message, n_iter (outer iterations), stats : see :class:`~adpkit.solution.Solution`;
        ``stats``: ``hji_residual`` (max |HJI(V)| at the evaluation states with the saddle
        policies of V; NaN when no iteration ran), ``n_policy_evaluations``,
        ``max_condition`` (largest condition number of the column-equilibrated Theta).
    """

    weights: FloatArray
    outer_weights: FloatArray
    inner_weights: tuple[FloatArray, ...]
    inner_values: tuple[FloatArray, ...]
    outer_values: FloatArray
    inner_monotone: bool
    outer_monotone: bool
    inner_monotone_by_outer: tuple[bool, ...]
    stability_losses: tuple[StabilityLoss, ...]
    eval_states: FloatArray
    gamma: float
    basis: Basis = field(repr=False)
    system: ContinuousTimeSystem = field(repr=False)
    cost: QuadraticCost | TanhSaturatedCost = field(repr=False)

    @property
    def n_outer(self) -> int:
        return int(self.outer_weights.shape[0])

    @property
    def n_inner(self) -> tuple[int, ...]:
        return tuple(int(w.shape[0]) for w in self.inner_weights)

    @property
    def P(self) -> FloatArray:
        """V = x^T P x, for a :class:`QuadraticBasis` only."""
        if not isinstance(self.basis, QuadraticBasis):
            raise InvalidParameterError("P is defined only for a QuadraticBasis")
        return self.basis.P_from_weights(self.weights)

    def value(self, x: ArrayLike, t: float | None = None) -> FloatArray:
        """V(x) = w^T sigma(x), (..., n) -> (...); t is ignored (time-invariant)."""
        return self.basis.value(self.weights, x)

    def policy(self, x: ArrayLike, t: float | None = None) -> FloatArray:
        """u(x) of the final value (U), (..., n) -> (..., m); t is ignored (time-invariant)."""
        return GreedyControl(self.system, self.cost, self.basis, self.weights)(
            np.asarray(x, float))

    def disturbance(self, x: ArrayLike) -> FloatArray:
        """Worst disturbance d(x) = 1/(2 gamma^2) k^T dV/dx of the final value, (..., q)."""
        return SaddleDisturbance(self.system, self.basis, self.weights, self.gamma)(
            np.asarray(x, float))

    def _casadi_n_states(self) -> int:
        return int(self.system.n_states)

    def _casadi_policy(self, x: Any, t: Any) -> Any:
        from adpkit._casadi import require_casadi

        ca = require_casadi()
        return casadi_greedy_control(self.system, self.cost, self.basis, x,
                                     ca.DM(self.weights))


def _as_policy(u0: Any, n: int, m: int) -> Policy:
    if callable(u0):
        return u0  # type: ignore[no-any-return]
    K0 = as_float_array("u0", u0)
    K0 = np.atleast_2d(K0)
    if K0.shape != (m, n):
        raise ShapeError(f"u0 as a gain K0 (u = -K0 x) must have shape ({m}, {n}), got {K0.shape}")
    return LinearFeedback(K0)


def closed_loop_eigenvalues(system: Any, u: Policy, d: Policy) -> FloatArray:
    """Eigenvalues of the Jacobian at x = 0 of xdot = f(x) + g(x) u(x) + k(x) d(x)."""
    n = system.n_states

    def F(x: FloatArray) -> FloatArray:
        return system.rhs(x, u(x), d(x))

    return np.linalg.eigvals(numerical_jacobian(F, np.zeros((1, n)))[0])


def _check_problem(system: Any, cost: Any, basis: Basis, gamma: float) -> tuple[int, int, int]:
    check_instance("system", system, ContinuousTimeSystem)
    check_instance("basis", basis, Basis)
    n, m = int(system.n_states), int(system.n_inputs)
    q = int(getattr(system, "n_disturbances", 0))
    if q < 1:
        raise InvalidParameterError(
            f"system must have a disturbance input k(x) (n_disturbances >= 1), got {q}"
        )
    if not isinstance(cost, QuadraticCost | TanhSaturatedCost):
        raise InvalidParameterError(
            f"cost must be a QuadraticCost or TanhSaturatedCost, got {type(cost).__name__}"
        )
    if cost.n_states != n or cost.n_inputs != m:
        raise ShapeError(
            f"cost is for (n, m) = ({cost.n_states}, {cost.n_inputs}), system has ({n}, {m})"
        )
    if basis.n_inputs != n:
        raise ShapeError(f"basis must take {n} states, takes {basis.n_inputs}")
    return n, m, q


def _mesh_and_eval_states(
    opt: HinfPIOptions, n: int, L: int, rng: np.random.Generator
) -> tuple[FloatArray, FloatArray]:
    region_in = np.asarray(opt.region, dtype=float)
    if region_in.ndim > 1 or region_in.size not in (1, n):
        raise ShapeError(f"region must be a scalar or have {n} entries, got {opt.region!r}")
    region = np.broadcast_to(region_in, (n,))
    if opt.mesh is not None:
        X = as_float_array("mesh", opt.mesh, ndim=2)
        if X.shape[1] != n:
            raise ShapeError(f"mesh must have shape (p, {n}), got {X.shape}")
    else:
        p = max(200, 20 * L) if opt.n_mesh is None else int(opt.n_mesh)
        X = rng.uniform(-region, region, size=(p, n))
    return X, rng.uniform(-region, region, size=(int(opt.n_eval), n))


def hinf_policy_iteration(
    system: ContinuousTimeSystem,
    cost: QuadraticCost | TanhSaturatedCost,
    basis: Basis,
    gamma: float,
    u0: ArrayLike | Policy,
    *,
    rng: np.random.Generator | int | None = None,
    options: HinfPIOptions | None = None,
    throw: bool = True,
    **option_keywords: Any,
) -> HinfPIResult:
    """H-infinity policy iteration (Algorithm 1 of Abu-Khalaf, Lewis & Huang 2006).

    Parameters
    ----------
    system : CT system with f, g and k (``n_disturbances >= 1``).
    cost : QuadraticCost (W = u^T R u) or TanhSaturatedCost (bounded u); h^T h = x^T Q x.
    basis : value basis sigma(x) (no constant term: V(0) = 0).
    gamma : attenuation level > 0.
    u0 : initial stabilizing control, a gain K0 of shape (m, n) (u = -K0 x) or a batched
        callable x (..., n) -> (..., m).
    rng : numpy Generator or int seed for the mesh and the evaluation states (required:
        nothing is seeded silently; the evaluation states are drawn even with ``mesh`` given).
    options : :class:`HinfPIOptions`; or its fields as keywords.
    throw : raise on failure (see the module docstring); False returns the solution with its
        status.

    Returns
    -------
    HinfPIResult

    Raises
    ------
    NotStabilizingError
        u0 (with d = 0) is not stable at x = 0, or an evaluated closed loop loses stability
        with ``on_instability="raise"`` (``throw=True``).
    InsufficientExcitationError
        The mesh regression matrix is rank deficient for the basis (``throw=True``).
    DivergenceError
        A NaN or inf regression or non-finite weights (``throw=True``).
    InvalidParameterError
        Bad input, whatever ``throw``: u0 violates the input bounds of a TanhSaturatedCost on
        the mesh, bad options, a missing rng.
    """
    opt = resolve_options(HinfPIOptions, options, option_keywords)
    gen = as_generator(rng)
    gamma = check_gamma(gamma)
    n, m, q = _check_problem(system, cost, basis, gamma)
    L = basis.n_features
    X, X_eval = _mesh_and_eval_states(opt, n, L, gen)
    u_pol = _as_policy(u0, n, m)

    # mesh quantities that do not change over the iterations
    dsig = basis.jacobian(X)  # (p, L, n)
    fX, gX, kX = system.f(X), system.g(X), system.k(X)
    Theta_f = np.einsum("pln,pn->pl", dsig, fX)
    hX = cost.state_cost(X)
    conditions: list[float] = []

    def evaluate(uX: FloatArray, dX: FloatArray) -> FloatArray:
        """Least-squares solution of the consistency equation (PE) on the mesh."""
        WX = cost.input_cost(uX)
        if np.any(np.isinf(WX)) and np.all(np.isfinite(uX)):
            raise InvalidParameterError(
                "the control exceeds the input bounds at some mesh points (W(u) = inf); use a "
                "saturated initial control or a smaller region"
            )
        gu_kd = np.einsum("pnm,pm->pn", gX, uX) + np.einsum("pnq,pq->pn", kX, dX)
        Theta = Theta_f + np.einsum("pln,pn->pl", dsig, gu_kd)
        y = -(hX + WX - gamma**2 * np.sum(dX**2, axis=-1))
        if not (np.all(np.isfinite(Theta)) and np.all(np.isfinite(y))):
            raise DivergenceError(
                "policy evaluation: the regression is NaN or inf on the mesh (f, g, k, the "
                "control or the disturbance iterate is not finite there)"
            )
        fit = full_rank_lstsq(
            Theta, y, what=f"the mesh regression matrix Theta ({X.shape[0]} x {L})",
            rtol=opt.rank_rtol,
            hint="use more mesh points, a larger region, or a basis without a constant term",
        )
        conditions.append(fit.condition)
        if not np.all(np.isfinite(fit.w)):
            raise DivergenceError("policy evaluation returned non-finite weights")
        return fit.w

    def dV_mesh(w: FloatArray) -> FloatArray:
        return np.einsum("pln,l->pn", dsig, w)

    def close(a: FloatArray, b: FloatArray, tol: float) -> bool:
        return float(np.max(np.abs(a - b))) <= tol * max(1.0, float(np.max(np.abs(a))))

    losses: list[StabilityLoss] = []

    def check_stable(u: Policy, d: Policy, j: int, i: int) -> None:
        lam = float(np.max(closed_loop_eigenvalues(system, u, d).real))
        if lam < 0:
            return
        losses.append(StabilityLoss(j, i, lam))
        if opt.on_instability == "raise":
            raise NotStabilizingError(
                f"the closed loop f + g u_{j} + k d_{i} is not stable at x = 0 (max Re eig "
                f"{lam:.4g}): the disturbance iterate left the region of attraction of u_{j} "
                "(S1-07: the RAS shrinks; Omega* must lie inside Omega_0)"
            )

    def warn_losses(j: int) -> None:
        lost = [s for s in losses if s.outer == j]
        if lost and opt.on_instability == "warn":
            warnings.warn(
                f"outer iteration {j}: {len(lost)} closed loop(s) f + g u_{j} + k d_i unstable at "
                f"x = 0, first at i = {lost[0].inner} (max Re eig "
                f"{lost[0].max_real_eigenvalue:.4g}); the disturbance iterates left the region "
                f"of attraction of u_{j}, so V_i^{j} is not a cost there (S1-07: the RAS "
                "shrinks; Omega* must lie inside Omega_0)",
                ConvergenceWarning,
                stacklevel=3,
            )

    outer_w: list[FloatArray] = []
    inner_w_all: list[FloatArray] = []
    status = Status.MAX_ITER
    message = (f"H-infinity policy iteration: outer loop did not converge in {opt.max_outer} "
               "iterations")
    eig0 = closed_loop_eigenvalues(system, u_pol, ZeroDisturbance(q))
    if np.max(eig0.real) >= 0:
        status = Status.NOT_STABILIZING
        message = (
            "u0 must be stabilizing (Algorithm 1 needs an admissible initial control): the "
            f"closed loop with d = 0 has eigenvalues with Re up to {np.max(eig0.real):.4g} at x = 0"
        )
    else:
        inner_ok = True
        uX = u_pol(X)
        try:
            for j in progress(range(int(opt.max_outer)), total=int(opt.max_outer),
                              desc="H-inf PI"):
                d_pol: Policy = ZeroDisturbance(q)
                dX = np.zeros((X.shape[0], q))
                ws: list[FloatArray] = []
                inner_converged = False
                try:
                    for i in range(int(opt.max_inner)):
                        check_stable(u_pol, d_pol, j, i)
                        w = evaluate(uX, dX)
                        ws.append(w)
                        # (D) d_{i+1} = 1/(2 gamma^2) k^T dV_i^j/dx
                        d_pol = SaddleDisturbance(system, basis, w, gamma)
                        dX = saddle_point_disturbance(kX, dV_mesh(w), gamma)
                        if i > 0 and close(w, ws[-2], opt.tol_inner):
                            inner_converged = True
                            break
                finally:
                    if ws:
                        inner_w_all.append(np.array(ws))
                        outer_w.append(ws[-1])
                inner_ok = inner_ok and inner_converged
                warn_losses(j)
                # (U) u_{j+1} = greedy control of V_inf^j
                u_pol = GreedyControl(system, cost, basis, outer_w[-1])
                uX = cost.greedy_control(gX, dV_mesh(outer_w[-1]))
                if j > 0 and close(outer_w[-1], outer_w[-2], opt.tol_outer):
                    if inner_ok:
                        status, message = (Status.SUCCESS,
                                           f"converged after {j + 1} outer iterations")
                    else:
                        message = ("H-infinity policy iteration: outer loop converged but some "
                                   "inner loop hit max_inner")
                    break
        except (InvalidParameterError, ShapeError):
            raise
        except Exception as exc:
            failed = status_of(exc)
            if failed is None:
                raise
            status, message = failed, str(exc)

    return finish(_result(system, cost, basis, gamma, opt, X_eval, outer_w, inner_w_all,
                          losses, conditions, status, message), throw)


def _result(
    system: Any, cost: Any, basis: Basis, gamma: float, opt: HinfPIOptions, X_eval: FloatArray,
    outer_w: list[FloatArray], inner_w_all: list[FloatArray], losses: list[StabilityLoss],
    conditions: list[float], status: Status, message: str,
) -> HinfPIResult:
    """The solution from the recorded iterates (none: NaN weights)."""
    L = basis.n_features
    sig_eval = basis(X_eval)
    inner_v_all = [W @ sig_eval.T for W in inner_w_all]
    if outer_w:
        w_fin = outer_w[-1]
        outer_vals = np.array([v[-1] for v in inner_v_all])
        res = hji_residual(system, cost, basis, w_fin, gamma, X_eval)
    else:
        w_fin = np.full(L, np.nan)
        outer_vals = np.zeros((0, X_eval.shape[0]))
        res = float("nan")
    scale = max(1.0, float(np.max(np.abs(outer_vals)))) if outer_vals.size else 1.0
    tol_m = opt.monotone_tol * scale
    inner_by = tuple(bool(np.all(np.diff(v, axis=0) >= -tol_m)) for v in inner_v_all)
    outer_mono = bool(np.all(np.diff(outer_vals, axis=0) <= tol_m))
    return HinfPIResult(
        status=status,
        message=message,
        n_iter=len(outer_w),
        stats={
            "hji_residual": res,
            "n_policy_evaluations": int(sum(W.shape[0] for W in inner_w_all)),
            "max_condition": float(max(conditions)) if conditions else float("nan"),
        },
        weights=w_fin,
        outer_weights=np.array(outer_w).reshape(len(outer_w), L),
        inner_weights=tuple(inner_w_all),
        inner_values=tuple(inner_v_all),
        outer_values=outer_vals,
        inner_monotone=all(inner_by),
        outer_monotone=outer_mono,
        inner_monotone_by_outer=inner_by,
        stability_losses=tuple(losses),
        eval_states=X_eval,
        gamma=gamma,
        basis=basis,
        system=system,
        cost=cost,
    )


def hji_residual(
    system: Any,
    cost: QuadraticCost | TanhSaturatedCost,
    basis: Basis,
    w: ArrayLike,
    gamma: float,
    x: ArrayLike,
) -> float:
    """max over x of |H(x, dV/dx, u*, d*)| = |dV/dx^T (f + g u* + k d*) + h^T h + W(u*)
    - gamma^2 |d*|^2| (:func:`adpkit.hamiltonian.optimal_hamiltonian`).

    u*, d* are the saddle policies of V = w^T sigma (U) and (D).
    """
    w = np.asarray(w, dtype=float)
    x = as_float_array("x", x, ndim=2)
    H, _, _ = optimal_hamiltonian(system, cost, x, _dVdx(basis, w, x), gamma)
    return float(np.max(np.abs(H)))
