r"""Heuristic dynamic programming (HDP, value iteration) for x_{k+1} = F(x_k, u_k).

Problem (S0-01, gamma = 1): minimize V(x_0) = sum_k Q(x_k) + u_k^T R u_k subject to
x_{k+1} = F(x_k, u_k); F is either the true control-affine map f(x) + g(x) u (Al-Tamimi, Lewis &
Abu-Khalaf, IEEE TSMC-B 38(4):943-949, 2008; S0-05b) or a trained NN identifier
x_hat_{k+1} = w_s^T sigma(z_k) with g estimated by g_hat = dx_hat_{k+1}/du (Dierks, Thumati &
Jagannathan, Neural Networks 22 (2009) 851-860; S0-05, eqs. 13-19).

Value iteration, V_0 = 0 (S0-05, steps 1-3):

    u_i(x)     = argmin_u { Q(x) + u^T R u + V_i(F(x, u)) }                 (improvement)
    V_{i+1}(x) = Q(x) + u_i^T R u_i + V_i(F(x, u_i(x)))                       (value update)

with V_i(x) = W_V^T phi(x) (critic basis) and u_i(x) = W_A^T sigma(x) (actor basis), eqs. (13)-(16).

- Critic, eq. (17): W_V,i+1 = (sum phi phi^T)^-1 sum phi d,  d = Q(x) + u_hat^T R u_hat +
  W_V,i^T phi(F(x, u_hat)), u_hat the actor output: the weighted-residual integral on a mesh (or
  on sampled states) is batch least squares.
- Actor, two options:
  * ``actor="minimize"`` (default; S0-05b and section III note 3): at every training state the
    implicit DT control u = -1/2 R^-1 G^T dV_i/dx(F(x, u)) (III note 5) is found by a *bounded*
    minimization of Q + u^T R u + V_i(F(x, u)) (a grid seed for m = 1, then projected Newton with
    backtracking; no naive fixed point), followed by least squares for W_A.
  * ``actor="gradient"``: the normalized gradient loop (19) on the action error (18),
    e_a = W_A^T sigma(x) + 1/2 R^-1 G^T dphi^T(x_hat_{k+1})/dx W_V with x_hat_{k+1} the model
    prediction under the current actor, W_A <- W_A - alpha sum_k sigma(x_k) e_a,k^T /
    (sigma_k^T sigma_k + 1), alpha = 0.01; the sum runs over the training states (batched).

G(x, u) = dF/du is g(x) for a control-affine system and the identifier's g_hat(x, u) (eq. 11).
Stops when max|W_V,i+1 - W_V,i| <= tol * max(1, max|W_V,i+1|); otherwise warns
:class:`~adpkit.errors.ConvergenceWarning` and returns ``converged=False``.

Shapes: training states (N, n); phi (N, L_V); sigma (N, L_A); W_V (L_V,); W_A (L_A, m).
"""

from __future__ import annotations

import warnings
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any, Literal

import numpy as np
from numpy.typing import NDArray

from adpkit._progress import progress
from adpkit._typing import ArrayLike, FloatArray
from adpkit._validation import as_float_array, check_option, check_positive
from adpkit.bases.base import Basis
from adpkit.errors import (
    ConvergenceWarning,
    DivergenceError,
    InsufficientExcitationError,
    InvalidParameterError,
    ShapeError,
)
from adpkit.systems.base import DiscreteTimeSystem

ActorUpdate = Literal["minimize", "gradient"]


@dataclass(frozen=True)
class HDPOptions:
    """Options of :func:`hdp` (see its docstring)."""

    max_iter: int = 300
    tol: float = 1e-11
    actor: ActorUpdate = "minimize"
    alpha: float = 0.01
    actor_iter: int = 2000
    actor_tol: float = 1e-10
    u_bounds: tuple[float, float] | None = None
    n_grid: int = 41
    newton_iter: int = 30
    divergence_bound: float = 1e12
    actor_interpolation: bool = True


@dataclass(frozen=True)
class HDPResult:
    """Outcome of :func:`hdp`.

    Attributes
    ----------
    W_V : (L_V,) critic weights, V(x) = W_V^T phi(x)
    W_A : (L_A, m) actor weights, u(x) = W_A^T sigma(x)
    converged : whether the critic change met ``tol`` within ``max_iter``
    n_iter : number of value-iteration steps performed
    W_V_history : (n_iter + 1, L_V), starting with the initial critic
    W_A_history : (n_iter + 1, L_A, m)
    bellman_residual : max_k |V(x_k) - Q(x_k) - u^T R u - V(F(x_k, u))| at the final weights,
        u the actor output, over the training states
    actor_fit_residual : max abs error of the actor least-squares fit to the pointwise minimizers
        in the last iteration (0 for ``actor="gradient"``, which has no pointwise targets)
    message : why the iteration stopped
    critic_basis, actor_basis : the bases the weights belong to
    options : the :class:`HDPOptions` used
    """

    W_V: FloatArray
    W_A: FloatArray
    converged: bool
    n_iter: int
    W_V_history: FloatArray
    W_A_history: FloatArray
    bellman_residual: float
    actor_fit_residual: float
    message: str
    critic_basis: Basis
    actor_basis: Basis
    options: HDPOptions

    def policy(self, x: ArrayLike) -> FloatArray:
        """u = W_A^T sigma(x), batched: x (..., n) -> (..., m)."""
        return self.actor_basis(x) @ self.W_A

    def value(self, x: ArrayLike) -> FloatArray:
        """V(x) = W_V^T phi(x), batched: x (..., n) -> (...)."""
        return self.critic_basis(x) @ self.W_V


class _Model:
    """F(x, u) and G(x, u) = dF/du from a DT system or from an identified model."""

    def __init__(self, model: Any) -> None:
        if isinstance(model, DiscreteTimeSystem):
            self.F: Callable[[FloatArray, FloatArray], FloatArray] = model.step
            self.G: Callable[[FloatArray, FloatArray], FloatArray] = (
                lambda x, u: np.broadcast_to(
                    model.g(x), x.shape[:-1] + (model.n_states, model.n_inputs)
                )
            )
        else:
            step = getattr(model, "x_next", None) or getattr(model, "predict", None)
            g_hat = getattr(model, "g_hat", None)
            if not (callable(step) and callable(g_hat)):
                raise InvalidParameterError(
                    "model must be a DiscreteTimeSystem or provide x_next(x, u) (or predict(x, u)) "
                    f"and g_hat(x, u); got {type(model).__name__}"
                )
            self.F, self.G = step, g_hat
        try:
            self.n, self.m = int(model.n_states), int(model.n_inputs)
        except AttributeError as exc:
            raise InvalidParameterError(
                f"model must have n_states and n_inputs attributes; {type(model).__name__} has not"
            ) from exc


def hdp(
    model: Any,
    cost: Any,
    critic_basis: Basis,
    actor_basis: Basis,
    training_states: ArrayLike,
    *,
    max_iter: int = 300,
    tol: float = 1e-11,
    actor: ActorUpdate = "minimize",
    alpha: float = 0.01,
    actor_iter: int = 2000,
    actor_tol: float = 1e-10,
    u_bounds: tuple[float, float] | None = None,
    n_grid: int = 41,
    newton_iter: int = 30,
    W_V0: ArrayLike | None = None,
    W_A0: ArrayLike | None = None,
    equilibrium: ArrayLike | None = None,
    divergence_bound: float = 1e12,
    actor_interpolation: bool = True,
) -> HDPResult:
    """HDP / value iteration with a critic and an actor basis (module docstring, eqs. 13-19).

    Parameters
    ----------
    model : a :class:`~adpkit.DiscreteTimeSystem` (known dynamics, F = f + g u, G = g) or an
        object with ``n_states``, ``n_inputs``, ``x_next(x, u)`` (or ``predict``) and
        ``g_hat(x, u)`` -> (..., n, m), e.g. :meth:`adpkit.learners.identifier.NNIdentifier.model`.
    cost : quadratic cost with ``state_cost``, ``input_cost``, ``solve_R`` and ``R``
        (:class:`~adpkit.QuadraticCost`).
    critic_basis : phi, ``n_inputs == n_states`` (S0-05: 15 even monomials of orders 2, 4, 6).
    actor_basis : sigma, ``n_inputs == n_states`` (S0-05: 12 odd monomials of orders 1, 3, 5).
    training_states : (N, n) mesh or sampled states of the training region Omega; Omega must
        contain the equilibrium (per-axis min <= x_e <= max).
    max_iter, tol : outer value iterations and the stopping rule on W_V.
    actor : ``"minimize"`` (bounded pointwise minimization + least squares) or ``"gradient"``
        (normalized gradient loop (19) with rate ``alpha``, at most ``actor_iter`` inner steps,
        stopping when max |e_a| <= ``actor_tol``).
    u_bounds : (low, high) box for the pointwise minimization (III note 3: the 6th-order critic
        is unbounded below outside Omega, so a wide box lets the minimizer push F(x, u) out of
        Omega, and the iteration diverges). Default: +-4 max_k ||x_k||_inf (not in the source;
        +-2 on [-0.5, 0.5]^2, where the optimal |u| of the examples stays below 1.1).
    n_grid : grid points of the m = 1 seed search over ``u_bounds``; 0 disables the grid, so
        Newton starts from the previous actor output only.
    newton_iter : projected Newton iterations of the pointwise minimization.
    W_V0, W_A0 : initial weights (default zeros, V_0 = 0 as in S0-05 step 1).
    equilibrium : x_e (default 0).
    divergence_bound : weights beyond this (or NaN) raise :class:`DivergenceError`.
    actor_interpolation : ``actor="gradient"`` with m = 1 only: evaluate the model term of the
        action error (18) through a per-state Chebyshev interpolant in u on ``u_bounds``
        (accepted at relative accuracy 1e-13, else exact evaluation), which makes the inner
        loop (19) much cheaper; the iterates agree with ``False`` to rounding level.

    Returns
    -------
    HDPResult

    Raises
    ------
    ShapeError
        Basis input size or training-state shape that does not match the model.
    InvalidParameterError
        A training region that does not contain the equilibrium, a bad option value.
    InsufficientExcitationError
        Too few / degenerate training states for the critic or actor least squares.
    DivergenceError
        Non-finite or exploding weights.
    """
    opts = HDPOptions(
        max_iter=int(max_iter), tol=check_positive("tol", tol), actor=actor,
        alpha=check_positive("alpha", alpha), actor_iter=int(actor_iter),
        actor_tol=check_positive("actor_tol", actor_tol), u_bounds=u_bounds,
        n_grid=int(n_grid), newton_iter=int(newton_iter),
        divergence_bound=check_positive("divergence_bound", divergence_bound),
        actor_interpolation=bool(actor_interpolation),
    )
    check_option("actor", actor, ("minimize", "gradient"))
    bad_grid = opts.n_grid == 1 or opts.n_grid < 0
    if opts.max_iter < 1 or opts.actor_iter < 1 or opts.newton_iter < 0 or bad_grid:
        raise InvalidParameterError(
            "need max_iter >= 1, actor_iter >= 1, newton_iter >= 0 and n_grid = 0 or >= 2; got "
            f"{max_iter}, {actor_iter}, {newton_iter}, {n_grid}"
        )
    mdl = _Model(model)
    n, m = mdl.n, mdl.m
    X = as_float_array("training_states", training_states, ndim=2)
    if X.shape[1] != n:
        raise ShapeError(f"training_states must have shape (N, {n}), got {X.shape}")
    for name, basis in (("critic_basis", critic_basis), ("actor_basis", actor_basis)):
        if not isinstance(basis, Basis):
            raise InvalidParameterError(f"{name} must be a Basis, got {type(basis).__name__}")
        if basis.n_inputs != n:
            raise ShapeError(
                f"{name} takes {basis.n_inputs} inputs but the model has n_states = {n}"
            )
    if cost.n_inputs != m or cost.n_states != n:
        raise ShapeError(
            f"cost is for (n, m) = ({cost.n_states}, {cost.n_inputs}) but the model has ({n}, {m})"
        )
    x_e = np.zeros(n) if equilibrium is None else as_float_array("equilibrium", equilibrium)
    if x_e.shape != (n,):
        raise ShapeError(f"equilibrium must have shape ({n},), got {x_e.shape}")
    lo_x, hi_x = X.min(axis=0), X.max(axis=0)
    outside = np.flatnonzero((x_e < lo_x) | (x_e > hi_x))
    if outside.size:
        i = int(outside[0])
        raise InvalidParameterError(
            f"the training region must contain the equilibrium x_e = {x_e.tolist()}, but axis "
            f"{i + 1} of training_states spans [{lo_x[i]:.4g}, {hi_x[i]:.4g}]"
        )

    Phi, Sig = critic_basis(X), actor_basis(X)
    Phi_pinv = _pinv_full_rank("critic", Phi)
    Sig_pinv = _pinv_full_rank("actor", Sig) if actor == "minimize" else None
    L_V, L_A = Phi.shape[1], Sig.shape[1]
    W_V = np.zeros(L_V) if W_V0 is None else as_float_array("W_V0", W_V0).reshape(L_V)
    W_A = np.zeros((L_A, m)) if W_A0 is None else as_float_array("W_A0", W_A0).reshape(L_A, m)
    lo_u, hi_u = _u_box(u_bounds, X, m)
    Qx = cost.state_cost(X)

    def critic_target(W: FloatArray, U: FloatArray) -> FloatArray:
        # d(x, W_V,i, W_A,i) of eq. (17)
        return Qx + cost.input_cost(U) + critic_basis(mdl.F(X, U)) @ W

    W_V_hist, W_A_hist = [W_V.copy()], [W_A.copy()]
    converged, message, fit_res = False, "", 0.0
    for i in progress(range(1, opts.max_iter + 1), total=opts.max_iter, desc="HDP"):
        if actor == "minimize":
            U0 = np.clip(Sig @ W_A, lo_u, hi_u)
            U_star = _bounded_argmin(mdl, cost, critic_basis, W_V, X, Qx, U0, lo_u, hi_u, opts)
            W_A = Sig_pinv @ U_star  # type: ignore[operator]
            fit_res = float(np.max(np.abs(Sig @ W_A - U_star)))
        else:
            W_A = _gradient_actor(mdl, cost, critic_basis, W_V, X, Sig, W_A, opts, lo_u, hi_u)
        W_V_new = Phi_pinv @ critic_target(W_V, Sig @ W_A)
        if not (np.all(np.isfinite(W_V_new)) and np.all(np.isfinite(W_A))) or max(
            np.max(np.abs(W_V_new)), np.max(np.abs(W_A))
        ) > opts.divergence_bound:
            raise DivergenceError(
                f"HDP diverged at iteration {i}: max |W_V| = {np.max(np.abs(W_V_new)):.3g}, "
                f"max |W_A| = {np.max(np.abs(W_A)):.3g} (bound {opts.divergence_bound:g})"
            )
        change = float(np.max(np.abs(W_V_new - W_V)))
        W_V = W_V_new
        W_V_hist.append(W_V.copy())
        W_A_hist.append(W_A.copy())
        if change <= opts.tol * max(1.0, float(np.max(np.abs(W_V)))):
            converged = True
            message = f"converged after {i} iterations (max |dW_V| = {change:.3g})"
            break
    n_iter = len(W_V_hist) - 1
    if not converged:
        message = (
            f"not converged after {opts.max_iter} iterations: max |dW_V| = {change:.3g} "
            f"> tol {opts.tol:g} (relative)"
        )
        warnings.warn(f"hdp: {message}", ConvergenceWarning, stacklevel=2)
    U = Sig @ W_A
    bellman = float(np.max(np.abs(Phi @ W_V - critic_target(W_V, U))))
    return HDPResult(
        W_V=W_V, W_A=W_A, converged=converged, n_iter=n_iter,
        W_V_history=np.array(W_V_hist), W_A_history=np.array(W_A_hist),
        bellman_residual=bellman, actor_fit_residual=fit_res, message=message,
        critic_basis=critic_basis, actor_basis=actor_basis, options=opts,
    )


def _pinv_full_rank(which: str, M: FloatArray) -> FloatArray:
    """Pseudo-inverse of the (N, L) regressor; rank < L means the LS problem is not determined."""
    N, L = M.shape
    s = np.linalg.svd(M, compute_uv=False)
    if N < L or s[-1] <= 1e-12 * max(s[0], 1e-300):
        raise InsufficientExcitationError(
            f"the {which} least squares needs {L} independent features over the training states, "
            f"but the (N, L) = ({N}, {L}) regressor has smallest singular value "
            f"{(s[-1] if s.size else 0.0):.3g} (largest {(s[0] if s.size else 0.0):.3g}); "
            "use more (or more spread) training states"
        )
    return np.asarray(np.linalg.pinv(M), dtype=float)


def _u_box(u_bounds: tuple[float, float] | None, X: FloatArray, m: int) -> tuple[Any, Any]:
    if u_bounds is None:
        b = 4.0 * max(float(np.max(np.abs(X))), 1e-3)
        return np.full(m, -b), np.full(m, b)
    lo = np.broadcast_to(np.asarray(u_bounds[0], float), (m,))
    hi = np.broadcast_to(np.asarray(u_bounds[1], float), (m,))
    if not (np.all(np.isfinite(lo)) and np.all(np.isfinite(hi)) and np.all(lo < hi)):
        raise InvalidParameterError(f"u_bounds must be finite with low < high, got {u_bounds!r}")
    return lo, hi


def _objective_gradient(
    mdl: _Model, cost: Any, critic: Basis, W_V: FloatArray, X: FloatArray, U: FloatArray
) -> FloatArray:
    """d/du [u^T R u + V(F(x, u))] = 2 R u + G^T dphi^T(F) W_V, shape (..., m)."""
    dV = critic.value_gradient(W_V, mdl.F(X, U))
    return 2.0 * U @ cost.R + np.einsum("...ij,...i->...j", mdl.G(X, U), dV)


def _bounded_argmin(
    mdl: _Model, cost: Any, critic: Basis, W_V: FloatArray, X: FloatArray, Qx: FloatArray,
    U0: FloatArray, lo: FloatArray, hi: FloatArray, opts: HDPOptions,
) -> FloatArray:
    """Batched argmin_{lo <= u <= hi} Q(x) + u^T R u + V(F(x, u)) (III notes 3 and 5).

    For m = 1 (and ``n_grid >= 2``) the start is the best of ``n_grid`` points of [lo, hi] and
    the previous actor output ``U0``; then projected Newton steps (Hessian by central
    differences of the analytic gradient, made positive definite) with backtracking, so J never
    increases.
    """
    N, m = U0.shape

    def J(U: FloatArray) -> FloatArray:
        return Qx + cost.input_cost(U) + critic.value(W_V, mdl.F(X, U))

    U = U0.copy()
    Ju = J(U)
    if m == 1 and opts.n_grid >= 2:
        grid = np.linspace(lo[0], hi[0], opts.n_grid)
        Ug = np.broadcast_to(grid[None, :, None], (N, opts.n_grid, 1))
        Xg = np.broadcast_to(X[:, None, :], (N, opts.n_grid, X.shape[1]))
        Jg = Qx[:, None] + cost.input_cost(Ug) + critic.value(W_V, mdl.F(Xg, Ug))
        best = np.argmin(Jg, axis=1)
        Jb = Jg[np.arange(N), best]
        better = Jb < Ju
        U[better, 0] = grid[best[better]]
        Ju = np.where(better, Jb, Ju)
    R_min = float(np.linalg.eigvalsh(cost.R)[0])
    eye = np.eye(m)
    for _ in range(opts.newton_iter):
        grad = _objective_gradient(mdl, cost, critic, W_V, X, U)
        h = 1e-5 * (1.0 + np.abs(U))
        H = np.empty((N, m, m))
        for j in range(m):  # m central differences of the analytic gradient
            e = eye[j] * h[:, j : j + 1]
            H[:, :, j] = (
                _objective_gradient(mdl, cost, critic, W_V, X, U + e)
                - _objective_gradient(mdl, cost, critic, W_V, X, U - e)
            ) / (2.0 * h[:, j : j + 1])
        H = 0.5 * (H + np.swapaxes(H, -1, -2))
        w, V = np.linalg.eigh(H)
        w = np.maximum(w, 1e-3 * R_min)  # positive-definite modification
        step = -np.einsum("nij,nj,nkj,nk->ni", V, 1.0 / w, V, grad)
        t = np.ones(N)
        active = np.ones(N, dtype=bool)
        U_new = U.copy()
        for _ls in range(40):  # backtracking: accept only decreases of J
            cand = np.clip(U + t[:, None] * step, lo, hi)
            Jc = J(cand)
            ok = active & (Jc <= Ju + 1e-14 * np.abs(Ju))
            U_new[ok], Ju[ok] = cand[ok], Jc[ok]
            active &= ~ok
            if not active.any():
                break
            t[active] *= 0.5
        moved = float(np.max(np.abs(U_new - U)))
        U = U_new
        if moved <= 1e-13 * (1.0 + float(np.max(np.abs(U)))):
            break
    return U


def _gradient_actor(
    mdl: _Model, cost: Any, critic: Basis, W_V: FloatArray, X: FloatArray, Sig: FloatArray,
    W_A: FloatArray, opts: HDPOptions, lo_u: FloatArray | None = None,
    hi_u: FloatArray | None = None,
) -> FloatArray:
    """Inner loop j of eqs. (18)-(19), summed over the training states (batched).

    e_a = u + h(x, u) with h(x, u) = 1/2 R^-1 G^T(x, u) dphi^T(F(x, u))/dx W_V (eq. 18). For
    m = 1 and ``opts.actor_interpolation``, h(x_k, .) is replaced on [lo_u, hi_u] by its
    Chebyshev interpolant per training state (built once per call, see :func:`_chebyshev_h`),
    so an inner step costs two small matrix products and a Clenshaw sum instead of model and
    basis evaluations; an iteration with some u outside the box uses the exact h.
    """

    def h(XX: FloatArray, U: FloatArray) -> FloatArray:
        dV = critic.value_gradient(W_V, mdl.F(XX, U))
        return 0.5 * cost.solve_R(np.einsum("...ij,...i->...j", mdl.G(XX, U), dV))

    S_norm = Sig / (1.0 + np.sum(Sig * Sig, axis=1))[:, None]
    interp = None
    if opts.actor_interpolation and mdl.m == 1 and lo_u is not None and hi_u is not None:
        interp = _chebyshev_h(h, X, float(lo_u[0]), float(hi_u[0]))
    W = W_A.copy()
    for _ in range(opts.actor_iter):
        U = Sig @ W
        if (interp is not None and lo_u is not None and hi_u is not None
                and np.all((U >= lo_u) & (U <= hi_u))):
            e_a = U + interp(U)
        else:
            e_a = U + h(X, U)  # eq. (18)
        W = W - opts.alpha * S_norm.T @ e_a  # eq. (19)
        if not np.all(np.isfinite(W)):
            raise DivergenceError("the actor gradient loop (19) produced non-finite weights")
        if float(np.max(np.abs(e_a))) <= opts.actor_tol:
            break
    return W


def _chebyshev_h(
    h: Callable[[FloatArray, FloatArray], FloatArray], X: FloatArray, lo: float, hi: float,
    rel_tol: float = 1e-13, degrees: tuple[int, ...] = (16, 32, 64),
) -> Callable[[FloatArray], FloatArray] | None:
    """Per-state Chebyshev interpolant of u -> h(x_k, u) on [lo, hi] (m = 1), or None.

    n nodes t_j = cos(pi (j + 1/2) / n) (first kind), coefficients by one (n, n) solve for all
    N states; accepted when it reproduces h at the n - 1 interleaved points cos(pi j / n)
    within ``rel_tol * max(1, max |h|)``, trying n = 16, 32, 64. For a polynomial critic and a
    control-affine model h is a polynomial in u of degree < 16, so it is exact to rounding; for
    the NN identifier h is analytic and the interpolant converges geometrically. None (exact
    evaluation) when no n meets the tolerance.
    """
    N = X.shape[0]
    mid, half = 0.5 * (hi + lo), 0.5 * (hi - lo)
    for n in degrees:
        t = np.cos(np.pi * (np.arange(n) + 0.5) / n)
        tm = np.cos(np.pi * np.arange(1, n) / n)
        tt = np.concatenate([t, tm])
        Xb = np.broadcast_to(X[:, None, :], (N, tt.size, X.shape[1]))
        H = h(Xb, (mid + half * tt)[None, :, None] * np.ones((N, 1, 1)))[..., 0]  # (N, 2n-1)
        coef = np.linalg.solve(np.polynomial.chebyshev.chebvander(t, n - 1), H[:, :n].T)
        approx = np.polynomial.chebyshev.chebval(tm, coef, tensor=True)  # (N, n-1)
        err = float(np.max(np.abs(approx - H[:, n:])))
        if err <= rel_tol * max(1.0, float(np.max(np.abs(H)))):

            def interpolant(U: FloatArray, c: NDArray[Any] = coef) -> FloatArray:
                h_U = np.polynomial.chebyshev.chebval((U[:, 0] - mid) / half, c, tensor=False)
                return np.asarray(h_U, dtype=float)[:, None]

            return interpolant
    return None
