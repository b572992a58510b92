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
    control update  u_{j+1} = -1/2 R^{-1} g^T dV_inf^j/dx        (unconstrained)             (U)
                    u_{j+1} = -A tanh(R^{-1} g^T dV_inf^j/dx / (2A))   (|u| <= A, S1-09)
    until w_inf^j converges: V_inf^inf solves the HJI
            0 = dV/dx^T f + h^T h - 1/4 dV/dx^T (g R^{-1} g^T - k k^T / gamma^2) dV/dx.

Policy evaluation (PE) is solved by least squares on a mesh x_1..x_p of the region Omega:
with Theta[p, l] = (d sigma_l/dx (x_p))^T xdot_p and y_p = -(h^T h + W(u_j) - gamma^2 |d_i|^2),
w = argmin |Theta w - y|^2 (``numpy.linalg.lstsq``; rank deficiency raises
InsufficientExcitationError). With a quadratic basis on a linear system (PE) is a Lyapunov
equation and the mesh solution is exact, so the iteration reaches the game ARE (tier C3).

Properties (slide 34): inner values increase, V_i^j <= V_{i+1}^j (the RAS shrinks); outer values
decrease, V_inf^j >= V_inf^{j+1}. Both are recorded at held-out evaluation states and reported as
``inner_monotone`` / ``outer_monotone``. The caveat of S1-07: a disturbance iterate can make the
closed loop f + g u_j + k d_i unstable (from a pole-placement u_0 in the RTAC trials); every
evaluated closed loop is checked through the eigenvalues of its Jacobian at x = 0 (exact for
linear systems, local otherwise) and a loss of stability is reported (warning, or an error with
``on_instability="raise"``). A non-stabilizing u_0 is refused with NotStabilizingError.

Reference: M. Abu-Khalaf, F. L. Lewis, J. Huang, "Policy iterations on the Hamilton-Jacobi-Isaacs
equation for H-infinity state feedback control with input saturation," IEEE TAC 51(12), 2006.
"""

from __future__ import annotations

import warnings
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any, Literal

import numpy as np

from adpkit._progress import progress
from adpkit._typing import ArrayLike, FloatArray
from adpkit._validation import as_float_array, check_option, check_positive
from adpkit.bases.base import Basis
from adpkit.bases.polynomial import QuadraticBasis
from adpkit.costs.quadratic import QuadraticCost
from adpkit.costs.saturated import TanhSaturatedCost
from adpkit.errors import (
    ConvergenceWarning,
    DivergenceError,
    InsufficientExcitationError,
    InvalidParameterError,
    NotStabilizingError,
    ShapeError,
)
from adpkit.systems.base import ContinuousTimeSystem, numerical_jacobian

Policy = Callable[[FloatArray], FloatArray]


@dataclass(frozen=True)
class HinfPIOptions:
    """Options of :func:`hinf_policy_iteration`.

    Attributes
    ----------
    max_outer, max_inner : iteration limits of the control and disturbance loops.
    tol_outer, tol_inner : stop when max |w_new - w_old| <= tol * max(1, max |w_new|).
    region : half-width of the box Omega = [-region, region]^n (scalar or one per state) from
        which the mesh and the evaluation states are drawn uniformly.
    n_mesh : number of mesh points p (default max(200, 20 L)).
    mesh : explicit (p, n) mesh; overrides ``region`` / ``n_mesh`` for the least squares.
    n_eval : number of held-out evaluation states for the values and the HJI residual.
    monotone_tol : relative slack in the monotonicity checks.
    on_instability : "warn" (default), "raise" (NotStabilizingError) or "ignore" when an
        evaluated closed loop f + g u_j + k d_i is not stable at x = 0.
    rank_rtol : smallest admissible singular value ratio of the regression matrix.
    """

    max_outer: int = 50
    max_inner: int = 100
    tol_outer: float = 1e-11
    tol_inner: float = 1e-11
    region: float | tuple[float, ...] = 1.0
    n_mesh: int | None = None
    mesh: Any = None
    n_eval: int = 64
    monotone_tol: float = 1e-9
    on_instability: Literal["warn", "raise", "ignore"] = "warn"
    rank_rtol: float = 1e-12


@dataclass(frozen=True)
class StabilityLoss:
    """An evaluated closed loop that is not stable at x = 0 (outer j, inner i)."""

    outer: int
    inner: int
    max_real_eigenvalue: float


@dataclass(frozen=True)
class HinfPIResult:
    """Outcome of :func:`hinf_policy_iteration`.

    Attributes
    ----------
    weights : (L,) final value weights w, V(x) = w^T sigma(x).
    outer_weights : (J, L) w_inf^j for each outer iteration j.
    inner_weights : per outer iteration, (I_j, L) the inner weights w_i^j.
    inner_values : per outer iteration, (I_j, n_eval) V_i^j at ``eval_states``.
    outer_values : (J, n_eval) V_inf^j at ``eval_states``.
    inner_monotone : every inner sequence is nondecreasing at every evaluation state.
    outer_monotone : the outer sequence is nonincreasing at every evaluation state.
    inner_monotone_by_outer : the inner check per outer iteration.
    stability_losses : evaluated closed loops found unstable at x = 0.
    hji_residual : max |HJI(V)| at the evaluation states with the saddle policies of V.
    eval_states : (n_eval, n) held-out states.
    converged : both loops met their tolerances.
    message : how the run ended.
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
    hji_residual: float
    eval_states: FloatArray
    converged: bool
    message: str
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

    def value(self, x: ArrayLike) -> FloatArray:
        """V(x) = w^T sigma(x), (..., n) -> (...)."""
        return self.basis.value(self.weights, x)

    def control(self, x: ArrayLike) -> FloatArray:
        """u(x) of the final value (U), (..., n) -> (..., m)."""
        return _control(self.system, self.cost, self.basis, self.weights)(np.asarray(x, float))

    def disturbance(self, x: ArrayLike) -> FloatArray:
        """Worst disturbance d(x) = 1/(2 gamma^2) k^T dV/dx of the final value, (..., q)."""
        return _disturbance(self.system, self.basis, self.weights, self.gamma)(
            np.asarray(x, float)
        )


def _dVdx(basis: Basis, w: FloatArray, x: FloatArray) -> FloatArray:
    return np.einsum("...ln,l->...n", basis.jacobian(x), w)


def _control(system: Any, cost: Any, basis: Basis, w: FloatArray) -> Policy:
    def u(x: FloatArray) -> FloatArray:
        return cost.greedy_control(system.g(x), _dVdx(basis, w, x))

    return u


def _disturbance(system: Any, basis: Basis, w: FloatArray, gamma: float) -> Policy:
    def d(x: FloatArray) -> FloatArray:
        return np.einsum("...nq,...n->...q", system.k(x), _dVdx(basis, w, x)) / (2 * gamma**2)

    return d


def _zero_disturbance(q: int) -> Policy:
    def d(x: FloatArray) -> FloatArray:
        return np.zeros(x.shape[:-1] + (q,))

    return d


def _as_policy(u0: Any, n: int, m: int) -> Policy:
    if callable(u0):
        return u0  # type: ignore[no-any-return]
    K0 = as_float_array("u0", u0)
    K0 = np.atleast_2d(K0)
    if K0.shape != (m, n):
        raise ShapeError(f"u0 as a gain K0 (u = -K0 x) must have shape ({m}, {n}), got {K0.shape}")

    def u(x: FloatArray) -> FloatArray:
        return -np.asarray(x, float) @ K0.T

    return u


def closed_loop_eigenvalues(system: Any, u: Policy, d: Policy) -> FloatArray:
    """Eigenvalues of the Jacobian at x = 0 of xdot = f(x) + g(x) u(x) + k(x) d(x)."""
    n = system.n_states

    def F(x: FloatArray) -> FloatArray:
        return system.rhs(x, u(x), d(x))

    return np.linalg.eigvals(numerical_jacobian(F, np.zeros((1, n)))[0])


def hinf_policy_iteration(
    system: ContinuousTimeSystem,
    cost: QuadraticCost | TanhSaturatedCost,
    basis: Basis,
    gamma: float,
    u0: ArrayLike | Policy,
    *,
    options: HinfPIOptions | None = None,
    rng: np.random.Generator | None = None,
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
    options : :class:`HinfPIOptions`.
    rng : numpy Generator for the mesh and the evaluation states (default seed 0).

    Returns
    -------
    HinfPIResult

    Raises
    ------
    NotStabilizingError
        u0 (with d = 0) is not stable at x = 0, or an evaluated closed loop loses stability
        with ``on_instability="raise"``.
    InvalidParameterError
        u0 violates the input bounds of a TanhSaturatedCost on the mesh.
    InsufficientExcitationError
        The mesh regression matrix is rank deficient for the basis.
    DivergenceError
        Non-finite weights.
    """
    opt = HinfPIOptions() if options is None else options
    check_option("on_instability", opt.on_instability, ("warn", "raise", "ignore"))
    rng = np.random.default_rng(0) if rng is None else rng
    gamma = check_positive("gamma", float(gamma))
    n, m = int(system.n_states), int(system.n_inputs)
    q = int(getattr(system, "n_disturbances", 0))
    if q < 1:
        raise InvalidParameterError(
            f"system must have a disturbance input k(x) (n_disturbances >= 1), got {q}"
        )
    if not isinstance(cost, (QuadraticCost, TanhSaturatedCost)):
        raise InvalidParameterError(
            f"cost must be a QuadraticCost or TanhSaturatedCost, got {type(cost).__name__}"
        )
    if cost.n_states != n or cost.n_inputs != m:
        raise ShapeError(
            f"cost is for (n, m) = ({cost.n_states}, {cost.n_inputs}), system has ({n}, {m})"
        )
    if basis.n_inputs != n:
        raise ShapeError(f"basis must take {n} states, takes {basis.n_inputs}")
    L = basis.n_features

    region = np.broadcast_to(np.asarray(opt.region, dtype=float), (n,))
    if np.any(region <= 0):
        raise InvalidParameterError(f"region must be > 0, got {np.asarray(opt.region).tolist()}")
    if opt.mesh is not None:
        X = as_float_array("mesh", opt.mesh, ndim=2)
        if X.shape[1] != n:
            raise ShapeError(f"mesh must have shape (p, {n}), got {X.shape}")
    else:
        p = max(200, 20 * L) if opt.n_mesh is None else int(opt.n_mesh)
        X = rng.uniform(-region, region, size=(p, n))
    X_eval = rng.uniform(-region, region, size=(int(opt.n_eval), n))

    u_pol = _as_policy(u0, n, m)
    d_pol = _zero_disturbance(q)
    eig0 = closed_loop_eigenvalues(system, u_pol, d_pol)
    if np.max(eig0.real) >= 0:
        raise NotStabilizingError(
            "u0 must be stabilizing (Algorithm 1 needs an admissible initial control): the "
            f"closed loop with d = 0 has eigenvalues with Re up to {np.max(eig0.real):.4g} at x = 0"
        )

    # mesh quantities that do not change over the iterations
    dsig = basis.jacobian(X)  # (p, L, n)
    fX, gX, kX = system.f(X), system.g(X), system.k(X)
    Theta_f = np.einsum("pln,pn->pl", dsig, fX)
    hX = cost.state_cost(X)

    def evaluate(uX: FloatArray, dX: FloatArray) -> FloatArray:
        """Least-squares solution of the consistency equation (PE) on the mesh."""
        WX = cost.input_cost(uX)
        if not np.all(np.isfinite(WX)):
            raise InvalidParameterError(
                "the control exceeds the input bounds at some mesh points (W(u) = inf); use a "
                "saturated initial control or a smaller region"
            )
        gu_kd = np.einsum("pnm,pm->pn", gX, uX) + np.einsum("pnq,pq->pn", kX, dX)
        Theta = Theta_f + np.einsum("pln,pn->pl", dsig, gu_kd)
        y = -(hX + WX - gamma**2 * np.sum(dX**2, axis=-1))
        w, _, rank, sv = np.linalg.lstsq(Theta, y, rcond=None)
        if rank < L or sv[-1] < opt.rank_rtol * sv[0]:
            raise InsufficientExcitationError(
                f"the mesh regression matrix ({X.shape[0]} x {L}) is rank deficient "
                f"(rank {rank}, singular value ratio {sv[-1] / sv[0]:.3g}): use more mesh "
                "points, a larger region, or a basis without a constant term"
            )
        if not np.all(np.isfinite(w)):
            raise DivergenceError("policy evaluation returned non-finite weights")
        return w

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

    sig_eval = basis(X_eval)
    outer_w: list[FloatArray] = []
    inner_w_all: list[FloatArray] = []
    inner_v_all: list[FloatArray] = []
    converged = False
    message = f"outer loop did not converge in {opt.max_outer} iterations"
    inner_ok = True
    uX = u_pol(X)
    for j in progress(range(int(opt.max_outer)), total=int(opt.max_outer), desc="H-inf PI"):
        d_pol = _zero_disturbance(q)
        dX = np.zeros((X.shape[0], q))
        ws: list[FloatArray] = []
        inner_converged = False
        for i in range(int(opt.max_inner)):
            check_stable(u_pol, d_pol, j, i)
            w = evaluate(uX, dX)
            ws.append(w)
            # (D) d_{i+1} = 1/(2 gamma^2) k^T dV_i^j/dx
            d_pol = _disturbance(system, basis, w, gamma)
            dX = np.einsum("pnq,pn->pq", kX, dV_mesh(w)) / (2 * gamma**2)
            if i > 0 and close(w, ws[-2], opt.tol_inner):
                inner_converged = True
                break
        inner_ok = inner_ok and inner_converged
        warn_losses(j)
        W_in = np.array(ws)
        inner_w_all.append(W_in)
        inner_v_all.append(W_in @ sig_eval.T)
        outer_w.append(W_in[-1])
        # (U) u_{j+1} = greedy control of V_inf^j
        u_pol = _control(system, cost, basis, W_in[-1])
        uX = cost.greedy_control(gX, dV_mesh(W_in[-1]))
        if j > 0 and close(outer_w[-1], outer_w[-2], opt.tol_outer):
            converged = inner_ok
            message = (
                f"converged after {j + 1} outer iterations"
                if inner_ok
                else "outer loop converged but some inner loop hit max_inner"
            )
            break

    if not converged:
        warnings.warn(f"H-infinity policy iteration: {message}", ConvergenceWarning, stacklevel=2)

    w_fin = outer_w[-1]
    outer_vals = np.array([v[-1] for v in inner_v_all])
    scale = max(1.0, float(np.max(np.abs(outer_vals))))
    tol_m = opt.monotone_tol * scale
    inner_by = tuple(bool(np.all(np.diff(v, axis=0) >= -tol_m)) for v in inner_v_all)
    outer_mono = bool(np.all(np.diff(outer_vals, axis=0) <= tol_m))
    return HinfPIResult(
        weights=w_fin,
        outer_weights=np.array(outer_w),
        inner_weights=tuple(inner_w_all),
        inner_values=tuple(inner_v_all),
        outer_values=outer_vals,
        inner_monotone=all(inner_by),
        outer_monotone=outer_mono,
        inner_monotone_by_outer=inner_by,
        stability_losses=tuple(losses),
        hji_residual=hji_residual(system, cost, basis, w_fin, gamma, X_eval),
        eval_states=X_eval,
        converged=converged,
        message=message,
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
    """max over x of |dV/dx^T (f + g u* + k d*) + h^T h + W(u*) - gamma^2 |d*|^2|.

    u*, d* are the saddle policies of V = w^T sigma (U) and (D).
    """
    w = np.asarray(w, dtype=float)
    x = as_float_array("x", x, ndim=2)
    u = _control(system, cost, basis, w)(x)
    d = _disturbance(system, basis, w, gamma)(x)
    H = (
        np.einsum("pn,pn->p", _dVdx(basis, w, x), system.rhs(x, u, d))
        + cost.state_cost(x)
        + cost.input_cost(u)
        - gamma**2 * np.sum(d**2, axis=-1)
    )
    return float(np.max(np.abs(H)))
