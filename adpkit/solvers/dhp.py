r"""Dual heuristic programming (DHP) and globalized DHP (GDHP) for x_{k+1} = F(x_k, u_k), offline.

Problem (as :mod:`adpkit.solvers.hdp`, gamma = 1): minimize V(x_0) = sum_k r(x_k, u_k),
r(x, u) = x^T Q x + W(u) (W(u) = u^T R u, or the tanh W of :class:`~adpkit.TanhSaturatedCost`),
subject to x_{k+1} = F(x_k, u_k), F the true map f(x) + g(x) u of a
:class:`~adpkit.DiscreteTimeSystem` or an identified model (:class:`~adpkit.NNIdentifier`).

DHP (Werbos, "Approximate dynamic programming for real-time control and neural modeling",
Handbook of Intelligent Control, 1992; Prokhorov & Wunsch, "Adaptive critic designs", IEEE TNN
8(5):997-1007, 1997, sec. III-B; Lewis & Vrabie, "Reinforcement learning and adaptive dynamic
programming for feedback control", IEEE CAS Magazine 9(3):32-50, 2009, sec. "DHP"). The critic
learns the costate lambda(x) = dV/dx. Differentiating the value update of HDP,
V_{j+1}(x) = r(x, u(x)) + V_j(F(x, u(x))), along the closed loop gives (derived, the chain rule)

    lambda_{j+1}(x) = dr/dx + (du/dx)^T dr/du + (dF/dx + dF/du du/dx)^T lambda_j(x'),   (D1)
    x' = F(x, u(x)),

and the greedy actor of V_j solves the stationarity condition (derived: d/du of HDP's
r + V_j(F(x, u)))

    0 = dr/du + (dF/du)^T lambda_j(F(x, u)).                                           (D2)

With dr/dx = 2 Q x and dr/du = dW/du. At the exact greedy u the du/dx terms of (D1) cancel by
(D2); (D1) is used with the fitted actor's du/dx, as Prokhorov & Wunsch write it, so the target
is the derivative of the value of the policy actually represented.

Approximators (chosen): lambda(x) = W_L^T sigma_c(x) (critic basis sigma_c, L_c features,
W_L (L_c, n): one least-squares problem with n right-hand sides, the weighted-residual form of
(D1) on the training states, as eq. (17) of :mod:`adpkit.solvers.hdp` is for V) and
u(x) = W_A^T sigma(x) (actor basis), fitted by least squares to the pointwise roots of (D2).
The roots are found per training state by Newton's method on (D2) from the previous actor
output (Jacobian d(D2)/du by central differences, made positive definite as a Hessian of
r + V_j(F) would be, |D2| never increasing along the backtracking line search, the box
``u_bounds`` as in HDP; stopping once max |D2| <= 1e-10 of its value at the start, or when a
step moves u by less than rounding); there is no global grid search, since DHP has no V to
compare roots with. Iteration from lambda_0 = 0 (V_0 = 0), i.e. value iteration on the costate.

The dynamics' Jacobians: dF/du = G(x, u) as in HDP (g(x), or the identifier's g_hat, eq. 11
of Dierks et al. 2009); dF/dx from :meth:`~adpkit.ControlAffineSystem.dynamics_jacobian` for a
system, from the identifier's basis for an :class:`~adpkit.learners.identifier.IdentifiedModel`
(dx_hat'/dx = w_hat^T dsigma/dz dz/dx, derived like eq. 11), from a model's
``x_jacobian(x, u)`` where it has one, else by central differences of F (step 1e-6,
``stats["jacobian_method"]`` says which).

GDHP (Prokhorov & Wunsch 1997, sec. III-C; Werbos 1992): the critic is V(x) = w^T phi(x) and is
trained on both HDP's value target and DHP's costate target (D1) with lambda_j = dphi^T w_j:

    min_w  beta sum_k (w^T phi(x_k) - d_V,k)^2 + (1 - beta) sum_k |dphi(x_k)^T w - d_L,k|^2,
    d_V = r(x, u) + V_j(x'),   d_L = (D1),

one weighted least-squares problem per iteration, beta in [0, 1] (chosen: no further per-row
normalization; beta = 1 is HDP exactly, beta = 0 fits the gradient only, so a constant feature
of phi is then not determined and is refused as rank deficient). GDHP's actor is HDP's
pointwise bounded minimization of r + V_j(F(x, u)) (:func:`adpkit.solvers.hdp._bounded_argmin`).

LQR form (derived): for x' = A x + B u, r = x^T Q x + u^T R u, a linear costate basis
(``PolynomialBasis(n, (1,))``, lambda = Lambda x) and a linear actor (u = -K x), (D1) is
Lambda_{j+1} = 2 (Q + K^T R K) + (A - B K)^T Lambda_j (A - B K) and (D2) is
K = (2 R + B^T Lambda_j B)^{-1} B^T Lambda_j A: the Riccati value iteration of
:func:`adpkit.value_iteration` on Lambda = 2 P, so DHP returns the DARE solution. GDHP with a
quadratic critic (``QuadraticBasis``) is the same iteration on P for every beta. Both results
then carry ``P`` and ``K`` (u = -K x) as :class:`~adpkit.solvers.lqr.LQRResult` does.

Stopping and status (:class:`~adpkit.Solution` contract): SUCCESS when the largest weight change
is <= tol * max(1, max |W|) and the checks pass: the residual of (D1) is finite; the value on
the training states is >= -1e-8 max(1, max V) (DHP: V(x) = int_0^1 lambda(x_e + s (x - x_e))
. (x - x_e) ds by 8-point Gauss-Legendre, exact when lambda is a gradient field; a failed sign
check is INACCURATE); the closed loop linearized at the equilibrium, dF/dx + dF/du du/dx at
(x_e, u(x_e)), has spectral radius < 1 (else NOT_STABILIZING; for a linear plant and a linear
actor this is A - B K itself). MAX_ITER, DIVERGED and NOT_EXCITED as in HDP.

Online form (:func:`dhp_online`, chosen): the plant is stepped sample by sample under the
current actor with random state resets; each sample adds the row sigma_c(x_k) -> (D1)_k, with the
*measured* x_{k+1} and the model's Jacobians at (x_k, u_k), to a square-root information (QR)
least-squares update; every ``period`` samples the critic becomes lambda_{j+1} and the actor is
refitted to the roots of (D2) at the period's states (value iteration per period; no admissible
initial policy needed). On a nonlinear plant each period's fresh data move the weights at the
level of the fit's error, so the relative tolerance is met only for exactly representable
problems (LQR); cap ``max_iter`` there.

Per-sample gradient critic (``critic_update="gradient"``; Prokhorov & Wunsch 1997, sec. III-B:
the critic is adapted by gradient descent on E_k = 1/2 |lambda(x_k) - lambda*_k|^2, lambda*_k
the target (D1)): instead of the period's least squares, each sample takes one step

    W_L <- W_L + eta / (1 + |sigma_k|^2) sigma_k (lambda*_k - W_L^T sigma_k)^T,             (D3)

sigma_k = sigma_c(x_k), from W_L = lambda_j at the start of the period. Chosen: the step is
normalized by 1 + |sigma_k|^2 (normalized LMS: eta in (0, 2) independent of the state scale;
the paper's rate is unnormalized), and the targets keep lambda_j of the period (value
iteration with an inexact fit, as the RLS form) rather than the critic being adapted: with the
critic's own current output in the target the per-sample iteration diverged on an open-loop
unstable random plant (``random_problem(0)`` of tests/solvers/test_online_batches.py: at
eta = 0.5 and 1, and at eta = 0.05 to 0.2 with 60-sample periods), while the frozen target
converged on all six plants tried (eta = 0.5, 1, 1.5). The period's full-rank check still applies
(the data must excite every feature); the fixed point is the LQR form's DARE as before, with
more periods (105 to 124 at eta = 1, tol 1e-11, on the six 3-state test plants
``random_problem(0..5)``, P within 7e-10 of the DARE; 15 to 25 with RLS).

Batches (chosen; :func:`dhp_online` with ``rng`` a sequence of B Generators or seeds, and
:func:`adpkit.adhdp` online the same way): B independent learners in one call, learner b the
single-learner iteration with ``rng[b]`` (its draws in the same order, its own ``x0`` and
``W_A0`` when given per learner), returned as a :class:`SolutionBatch` of B solutions. Each
sample is one call over the B active learners: the plant's ``step`` on x (B, n), the bases,
the Jacobians and the (D1) targets with per-learner weights (stacked matmuls
(B, 1, L) @ (B, L, p)), and the B square-root information updates as one stacked QR
(B, L_c + 1, L_c + n). Each period: the full-rank rule of :mod:`adpkit._linalg` on the B
regressors by one stacked SVD, the B triangular solves, and the roots of (D2) for all the
learners' states in one pointwise Newton solve (each learner's box, and each learner stopped
by its own rule, :class:`_LearnerStops`), the B actor fits by one stacked SVD. A learner that
converges or fails (DIVERGED, NOT_EXCITED, ...) leaves the batch with its own status; the
others go on. The batch's status is SUCCESS when every learner's is (else the first failed
learner's). The single-learner call is this code with B = 1 (its solution unwrapped, the
batch's model work its own); learner b of a larger batch agrees with its own call to rounding
(the BLAS of a (B, n) block and of one row differ in the last bit).

Shapes: training states (N, n); sigma_c (N, L_c); W_L (L_c, n); phi (N, L); sigma (N, L_A);
W_A (L_A, m).
"""

from __future__ import annotations

import dataclasses
from collections.abc import Callable, Iterator, Sequence
from dataclasses import dataclass
from typing import Any, Literal, cast, overload

import numpy as np

from adpkit._linalg import full_rank_pinv, full_rank_rows, sqrt_information_update
from adpkit._progress import progress
from adpkit._typing import ArrayLike, FloatArray
from adpkit._validation import as_float_array, batched_weights
from adpkit.bases.base import Basis
from adpkit.bases.polynomial import PolynomialBasis
from adpkit.errors import (
    DivergenceError,
    InsufficientExcitationError,
    InvalidParameterError,
    ShapeError,
)
from adpkit.options import option, resolve_options
from adpkit.oracles.riccati import spectral_radius
from adpkit.solution import Solution, Status, finish, status_of
from adpkit.solvers.hdp import (
    _COST_METHODS,
    VALUE_SIGN_RTOL,
    HDPOptions,
    _ActorBoxOptions,
    _ActorPolicy,
    _bounded_argmin,
    _box_newton,
    _check_hdp_inputs,
    _check_model_scale,
    _equilibrium,
    _initial,
    _Model,
    _ModelScaleOptions,
    _u_box,
)
from adpkit.systems.base import numerical_jacobian

__all__ = ["DHPOnlineOptions", "DHPOptions", "DHPSolution", "GDHPOptions", "GDHPSolution",
           "SolutionBatch", "dhp", "dhp_online", "gdhp"]

#: Gauss-Legendre nodes of the line integral V(x) = int_0^1 lambda(x_e + s dx) . dx ds (DHP)
_GL_NODES = 8


@dataclass(frozen=True)
class DHPOptions(_ModelScaleOptions, _ActorBoxOptions):
    """Options of :func:`dhp` (and, with ``beta``, of :func:`gdhp`).

    Attributes
    ----------
    max_iter, tol : outer iterations and the relative stopping rule on the critic weights.
    u_bounds : (low, high) box of the actor's pointwise solve (default as
        :class:`~adpkit.solvers.hdp.HDPOptions`: +-4 max_k ||x_k||_inf).
    newton_iter : Newton iterations of the pointwise actor solve per outer iteration.
    n_grid : GDHP only: grid points of the m = 1 seed search of HDP's minimization (0: none).
    divergence_bound : weights beyond this (or NaN) end the run with status DIVERGED.
    rank_rtol : relative singular-value cut-off of the regressors (the rule of
        :mod:`adpkit._linalg`; None: max(N, L) eps); a rank below the number of weights is
        NOT_EXCITED.
    max_model_scale, max_model_amplification : the scale check of an identified model before
        iterating (as :class:`~adpkit.solvers.hdp.HDPOptions`; ModelScaleWarning).
    """

    max_iter: int = option(1000, ge=1)
    tol: float = option(1e-11, gt=0)
    newton_iter: int = option(30, ge=1)
    divergence_bound: float = option(1e12, gt=0)
    rank_rtol: float | None = option(None, gt=0, lt=1)

    def _hdp(self) -> HDPOptions:
        """The fields :func:`~adpkit.solvers.hdp._bounded_argmin` reads, as HDPOptions."""
        return HDPOptions(u_bounds=self.u_bounds, n_grid=self.n_grid,
                          newton_iter=self.newton_iter, rank_rtol=self.rank_rtol,
                          max_model_scale=self.max_model_scale,
                          max_model_amplification=self.max_model_amplification)


@dataclass(frozen=True)
class GDHPOptions(DHPOptions):
    """Options of :func:`gdhp`: those of :class:`DHPOptions` and the weighting ``beta``.

    Attributes
    ----------
    beta : weight in [0, 1] of the value targets against the costate targets (1 - beta) in
        the critic's least squares (module docstring; default 0.5, chosen).
    """

    beta: float = option(0.5, ge=0.0, le=1.0)


def _lqr_parts(critic_P: FloatArray | None, W_A: FloatArray, actor: Basis
               ) -> tuple[FloatArray | None, FloatArray | None]:
    """(P, K) of an LQR-form result (linear actor and a critic with a P), else (None, None)."""
    E = linear_map(actor)
    if critic_P is None or E is None:
        return None, None
    return critic_P, -(W_A.T @ E)


def linear_map(basis: Basis) -> FloatArray | None:
    """E (L, n) with basis(x) = E x when ``basis`` is a degree-1 monomial basis, else None."""
    if isinstance(basis, PolynomialBasis) and basis.degrees == (1,):
        return np.asarray(basis.exponents, dtype=float)
    return None


def quadratic_P(basis: Basis, w: FloatArray) -> FloatArray | None:
    """Symmetric P with w^T basis(x) = x^T P x for a degree-2 monomial basis, else None."""
    if not (isinstance(basis, PolynomialBasis) and basis.degrees == (2,)):
        return None
    n = basis.n_inputs
    P = 0.5 * basis.value_gradient(w, np.eye(n))  # row i: grad at e_i = 2 P e_i
    return np.asarray(0.5 * (P + P.T), dtype=float)


@dataclass(frozen=True, eq=False)
class DHPSolution(_ActorPolicy, Solution):
    """Outcome of :func:`dhp` (an :class:`adpkit.Solution`).

    Attributes
    ----------
    W_L : (L_c, n) costate critic weights, lambda(x) = W_L^T sigma_c(x)
    W_A : (L_A, m) actor weights, u(x) = W_A^T sigma(x)
    W_L_history, W_A_history : (n_iter + 1, ...), starting with the initial weights
    critic_basis, actor_basis : the bases the weights belong to
    equilibrium : x_e (n,), the lower limit of the line integral of :meth:`value`
    P, K : LQR form only (linear costate and actor bases): P = (Lambda + Lambda^T) / 4 with
        lambda(x) = Lambda x, and u = -K x; None otherwise
    options : the :class:`DHPOptions` used
    stats : ``costate_residual`` (max abs residual of (D1) on the training states at the final
        weights), ``actor_stationarity`` (max |(D2)| at the pointwise roots, last iteration),
        ``actor_fit_residual``, ``final_change``, ``min_value``, ``spectral_radius`` (closed
        loop linearized at x_e), ``critic_condition``, ``actor_condition``, the model work
        (``model_calls``, ``model_jacobian_calls``, ``model_x_jacobian_calls``,
        ``model_points``), ``jacobian_method``, ``newton_iterations``; for LQR forms
        ``costate_asymmetry`` |Lambda - Lambda^T|_F / |Lambda|_F
    """

    W_L: FloatArray
    W_A: FloatArray
    W_L_history: FloatArray
    W_A_history: FloatArray
    critic_basis: Basis
    actor_basis: Basis
    equilibrium: FloatArray
    options: DHPOptions
    P: FloatArray | None = None
    K: FloatArray | None = None

    def costate(self, x: ArrayLike) -> FloatArray:
        """lambda(x) = W_L^T sigma_c(x), batched: x (..., n) -> (..., n)."""
        return self.critic_basis(x) @ self.W_L

    def value(self, x: ArrayLike, t: float | None = None) -> FloatArray:
        """V(x): x^T P x (LQR form), else the line integral of the costate from x_e.

        V(x) = int_0^1 lambda(x_e + s (x - x_e)) . (x - x_e) ds (8-point Gauss-Legendre);
        exact when lambda is a gradient field and polynomial of degree <= 15.
        """
        x = as_float_array("x", x, finite=False)
        if self.P is not None:
            d = x - self.equilibrium
            return np.asarray(np.einsum("...i,ij,...j->...", d, self.P, d), dtype=float)
        return _line_integral(self.costate, x, self.equilibrium)


@dataclass(frozen=True, eq=False)
class GDHPSolution(_ActorPolicy, Solution):
    """Outcome of :func:`gdhp` (an :class:`adpkit.Solution`).

    Attributes
    ----------
    W_V : (L,) critic weights, V(x) = W_V^T phi(x)
    W_A : (L_A, m) actor weights, u(x) = W_A^T sigma(x)
    W_V_history, W_A_history : (n_iter + 1, ...), starting with the initial weights
    critic_basis, actor_basis : the bases the weights belong to
    beta : the weighting used
    P, K : LQR form only (a degree-2 critic and a linear actor): V = x^T P x, u = -K x
    options : the :class:`GDHPOptions` used
    stats : ``value_residual`` and ``costate_residual`` (max abs residuals of the two targets
        at the final weights), ``bellman_residual`` (= value_residual, HDP's name),
        ``actor_fit_residual``, ``final_change``, ``min_value``, ``spectral_radius``,
        ``critic_condition``, ``actor_condition``, the model work, ``jacobian_method``,
        ``newton_iterations``
    """

    W_V: FloatArray
    W_A: FloatArray
    W_V_history: FloatArray
    W_A_history: FloatArray
    critic_basis: Basis
    actor_basis: Basis
    beta: float
    options: GDHPOptions
    P: FloatArray | None = None
    K: FloatArray | None = None

    def value(self, x: ArrayLike, t: float | None = None) -> FloatArray:
        """V(x) = W_V^T phi(x), batched: x (..., n) -> (...); ``t`` is ignored."""
        return self.critic_basis(x) @ self.W_V

    def costate(self, x: ArrayLike) -> FloatArray:
        """lambda(x) = dphi/dx^T W_V, batched: x (..., n) -> (..., n)."""
        return self.critic_basis.value_gradient(self.W_V, x)


def _line_integral(lam: Callable[[FloatArray], FloatArray], x: FloatArray,
                   x_e: FloatArray) -> FloatArray:
    """int_0^1 lam(x_e + s (x - x_e)) . (x - x_e) ds by Gauss-Legendre, batched over x."""
    s, w = np.polynomial.legendre.leggauss(_GL_NODES)
    s, w = 0.5 * (s + 1.0), 0.5 * w
    d = x - x_e
    pts = x_e + s.reshape((-1,) + (1,) * x.ndim) * d  # (nodes, ..., n)
    return np.asarray(np.einsum("k,k...i,...i->...", w, lam(pts), d), dtype=float)


class _CostateModel(_Model):
    """HDP's model wrapper (F, G = dF/du) plus dF/dx (module docstring), counting its calls."""

    def __init__(self, model: Any) -> None:
        super().__init__(model)
        self.calls_Fx = 0
        self._x_jac: Callable[[FloatArray, FloatArray], FloatArray] | None = None
        if self.system is not None:
            self.jacobian_method = "analytic (dynamics_jacobian)"
            return
        ident, W = getattr(model, "identifier", None), getattr(model, "W", None)
        custom = getattr(model, "x_jacobian", None)
        if callable(custom):
            self.jacobian_method = "model.x_jacobian"
            self._x_jac = custom
        elif ident is not None and isinstance(getattr(ident, "basis", None), Basis) \
                and W is not None:
            self.jacobian_method = "identifier basis (analytic)"
            n, Wm = self.n, np.asarray(W, dtype=float)

            def jac(x: FloatArray, u: FloatArray) -> FloatArray:
                J = ident.basis.jacobian(ident._z(x, u))[..., :n]  # (..., L, n)
                return np.asarray(np.einsum("li,...lj->...ij", Wm, J), dtype=float)

            self._x_jac = jac
        else:
            self.jacobian_method = "central differences of F"

    def Fx(self, x: FloatArray, u: FloatArray) -> FloatArray:
        """dF/dx (..., n, n) at (x, u)."""
        self.calls_Fx += 1
        if self.system is not None:
            return self.system.dynamics_jacobian(x, u)[0]
        if self._x_jac is not None:
            return np.asarray(self._x_jac(x, u), dtype=float)
        return numerical_jacobian(lambda xx: self._step(xx, u), x)


@dataclass(eq=False)
class _Problem:
    """Validated inputs shared by :func:`dhp` and :func:`gdhp`."""

    mdl: _CostateModel
    X: FloatArray
    x_e: FloatArray
    lo: FloatArray
    hi: FloatArray
    Sig: FloatArray
    dSig: FloatArray
    stats: dict[str, Any]


def _prepare(model: Any, cost: Any, critic_basis: Basis, actor_basis: Basis,
             training_states: ArrayLike, equilibrium: ArrayLike | None, opts: DHPOptions,
             critic_inputs: str) -> _Problem:
    """The input checks of :func:`adpkit.hdp` (:func:`~adpkit.solvers.hdp._check_hdp_inputs`;
    the cost also needs ``Q``), the box, the model-scale check and the actor features."""
    mdl = _CostateModel(model)
    X, x_e = _check_hdp_inputs(mdl, cost, ((critic_inputs, critic_basis),
                                           ("actor_basis", actor_basis)),
                               training_states, equilibrium, ("Q", *_COST_METHODS))
    m = mdl.m
    lo, hi = _u_box(opts.u_bounds, X, m, cost)
    stats: dict[str, Any] = {"critic_condition": float("nan"), "actor_condition": float("nan"),
                             "final_change": float("nan"), "actor_fit_residual": 0.0,
                             "newton_iterations": 0, "jacobian_method": mdl.jacobian_method}
    if mdl.system is None:
        _check_model_scale(mdl, X, lo, hi, opts, stats)
    return _Problem(mdl, X, x_e, lo, hi, actor_basis(X), actor_basis.jacobian(X), stats)


def _closed_loop_parts(pb: _Problem, W_A: FloatArray) -> tuple[FloatArray, FloatArray,
                                                                FloatArray, FloatArray]:
    """U = W_A^T sigma(X), du/dx (N, m, n), x' = F(X, U) and dF/dx + dF/du du/dx (N, n, n)."""
    U = pb.Sig @ W_A
    Xn = pb.mdl.F(pb.X, U)
    dU, M = _loop_jacobian(pb.mdl, pb.X, U, W_A, pb.dSig)
    return U, dU, Xn, M


def _loop_jacobian(mdl: _CostateModel, X: FloatArray, U: FloatArray, W_A: FloatArray,
                   dSig: FloatArray) -> tuple[FloatArray, FloatArray]:
    """du/dx = W_A^T dsigma/dx (N, m, n) and dF/dx + dF/du du/dx (N, n, n) at (X, U).

    W_A (L_A, m), or one per point (N, L_A, m) (a batch of learners, one state each)."""
    dU = np.einsum("lm,nli->nmi" if W_A.ndim == 2 else "nlm,nli->nmi", W_A, dSig)
    return dU, mdl.Fx(X, U) + np.einsum("nij,njk->nik", mdl.G(X, U), dU)


def _costate_target(X: FloatArray, cost: Any, U: FloatArray, dU: FloatArray, M: FloatArray,
                    lam_next: FloatArray) -> FloatArray:
    """(D1): 2 Q x + (du/dx)^T dW/du + (dF/dx + dF/du du/dx)^T lambda_j(x'), shape (N, n)."""
    return np.asarray(2.0 * X @ cost.Q
                      + np.einsum("nmi,nm->ni", dU, cost.input_cost_gradient(U))
                      + np.einsum("nji,nj->ni", M, lam_next), dtype=float)


class _LearnerStops:
    """The stopping rules of :func:`~adpkit.solvers.hdp._box_newton` per learner, for the
    points of B learners solved in one call (B contiguous blocks of T rows).

    ``_box_newton`` stops all its points together: on max size <= 1e-10 of its start, or when
    no point moves by more than ``move_tol (1 + max |u|)``. For a batch these maxima would
    couple the learners, so each learner's own rule is checked here at the start of every
    iteration (its size from ``size_rows``, its move since the last iteration), and a learner
    that has stopped is frozen: its residual is set to zero, so its Newton step is zero and
    its points stay. ``stop_size`` is 0 once every learner has stopped (then the shared loop
    ends). ``iterations`` (B,) counts each learner's Newton iterations.
    """

    def __init__(self, B: int, size_rows: Callable[[FloatArray, FloatArray], FloatArray],
                 move_tol: float = 1e-13) -> None:
        self.B, self.size_rows, self.move_tol = B, size_rows, move_tol
        self.iterations = np.zeros(B, dtype=int)
        self.frozen = np.zeros(B, dtype=bool)
        self.size0: FloatArray | None = None
        self.U_prev: FloatArray | None = None

    def wrap(self, linearize: Callable[[FloatArray, FloatArray, Any], tuple[FloatArray, Any]]
             ) -> Callable[[FloatArray, FloatArray, Any], tuple[FloatArray, Any]]:
        def wrapped(U: FloatArray, f: FloatArray, carry: Any) -> tuple[FloatArray, Any]:
            g, slack = linearize(U, f, carry)
            B = self.B
            size = np.max(self.size_rows(g, f).reshape(B, -1), axis=1)
            if self.size0 is None or self.U_prev is None:
                self.size0 = size
            else:
                Ub = U.reshape(B, -1)
                moved = np.max(np.abs(Ub - self.U_prev.reshape(B, -1)), axis=1)
                self.frozen |= moved <= self.move_tol * (1.0 + np.max(np.abs(Ub), axis=1))
                self.frozen |= size <= 1e-10 * self.size0
            self.U_prev = U.copy()
            self.iterations += ~self.frozen
            g = np.where(np.repeat(self.frozen, U.shape[0] // B)[:, None], 0.0, g)
            return g, slack
        return wrapped

    def stop_size(self, g: FloatArray, f: FloatArray) -> float:
        return 0.0 if self.frozen.all() else 1.0


def _stationarity_roots(pb: _Problem, cost: Any, lam: Callable[[FloatArray], FloatArray],
                        U0: FloatArray, opts: DHPOptions, stops: _LearnerStops | None = None
                        ) -> tuple[FloatArray, FloatArray, int]:
    """Batched roots of (D2) h(u) = dW/du + G(x, u)^T lambda(F(x, u)) in the box (docstring).

    HDP's pointwise Newton (:func:`adpkit.solvers.hdp._box_newton`) on the residual h from
    ``U0``, with the merit |h| (a step is accepted only where it does not increase |h|) and
    the stop at max |h| <= 1e-10 of its start. Returns (roots, |h| at them, Newton iterations).
    ``stops``: the points of a batch of learners, each stopped by its own rule
    (:class:`_LearnerStops`; its ``iterations`` then count per learner).
    """
    X, mdl, lo, hi = pb.X, pb.mdl, pb.lo, pb.hi

    def h(U: FloatArray) -> FloatArray:
        return np.asarray(cost.input_cost_gradient(U)
                          + np.einsum("nij,ni->nj", mdl.G(X, U), lam(mdl.F(X, U))), dtype=float)

    def merit(U: FloatArray) -> tuple[FloatArray, FloatArray]:  # (|h|, h): h reused by the step
        hU = h(U)
        return np.linalg.norm(hU, axis=1), hU

    def linearize(U: FloatArray, nrm: FloatArray, hU: FloatArray | None
                  ) -> tuple[FloatArray, None]:
        return (h(U) if hU is None else hU), None  # merit's h, when the Newton loop passes it

    U, nrm, _, done = _box_newton(
        U0, lo, hi, merit, h, linearize if stops is None else stops.wrap(linearize),
        R_min=float(np.linalg.eigvalsh(cost.R)[0]), newton_iter=opts.newton_iter,
        stop_size=(lambda g, nrm: float(np.max(nrm))) if stops is None else stops.stop_size)
    # at a box bound the root may lie outside: |h| is then the bound's, not a failure
    inside = np.all((U > lo) & (U < hi), axis=1)
    return U, np.where(inside, nrm, 0.0), done


def _check_weights(i: int, what: str, *weights: FloatArray, bound: float) -> None:
    big = max(float(np.max(np.abs(w))) if w.size else 0.0 for w in weights)
    if not all(np.all(np.isfinite(w)) for w in weights) or big > bound:
        raise DivergenceError(
            f"{what} diverged at iteration {i}: max |W| = {big:.3g} (bound {bound:g})")


def _closed_loop_radius(pb: _Problem, policy: Callable[[FloatArray], FloatArray],
                        actor: Basis, W_A: FloatArray) -> float:
    """Spectral radius of dF/dx + dF/du du/dx at (x_e, u(x_e)) (local stability)."""
    x = pb.x_e[None, :]
    _, M = _loop_jacobian(pb.mdl, x, policy(x), W_A, actor.jacobian(x))
    return spectral_radius(M[0])


def _record_step(i: int, what: str, W_new: FloatArray, W_old: FloatArray, W_A: FloatArray,
                 hist: list[FloatArray], hist_A: list[FloatArray], stats: dict[str, Any],
                 opts: DHPOptions) -> bool:
    """Check and record one iteration's weights; True when the relative stopping rule holds."""
    _check_weights(i, what, W_new, W_A, bound=opts.divergence_bound)
    change = float(np.max(np.abs(W_new - W_old)))
    stats["final_change"] = change
    hist.append(W_new.copy())
    hist_A.append(W_A.copy())
    return change <= opts.tol * max(1.0, float(np.max(np.abs(W_new))))


def _costate_P(critic: Basis, W_L: FloatArray) -> FloatArray | None:
    """P = (Lambda + Lambda^T) / 4 of a linear costate critic lambda = Lambda x, else None."""
    E_c = linear_map(critic)
    if E_c is None:
        return None
    Lam = W_L.T @ E_c
    return np.asarray(0.25 * (Lam + Lam.T), dtype=float)


def _dhp_solution(pb: _Problem, opts: DHPOptions, critic: Basis, actor: Basis,
                  hist_L: list[FloatArray], hist_A: list[FloatArray], status: Status,
                  message: str) -> DHPSolution:
    """The :class:`DHPSolution` of :func:`dhp` and :func:`dhp_online` from their histories."""
    _record_calls(pb.mdl, pb.stats)
    P, K = _lqr_parts(_costate_P(critic, hist_L[-1]), hist_A[-1], actor)
    return DHPSolution(
        W_L=hist_L[-1], W_A=hist_A[-1], W_L_history=np.array(hist_L),
        W_A_history=np.array(hist_A), critic_basis=critic, actor_basis=actor,
        equilibrium=pb.x_e, options=opts, P=P, K=K, status=status, message=message,
        n_iter=len(hist_L) - 1, stats=pb.stats)


def _costate_checks(pb: _Problem, cost: Any, critic: Basis, actor: Basis, W_L: FloatArray,
                    W_A: FloatArray) -> FloatArray:
    """The quantities :func:`_verdict` checks for DHP, into ``pb.stats``; returns V on pb.X.

    ``costate_residual`` of (D1) on pb.X, V (x^T P x in the LQR form, else the line integral
    of the costate from x_e) and its ``min_value``, and the ``spectral_radius`` at x_e.
    """
    stats = pb.stats
    U, dU, Xn, M = _closed_loop_parts(pb, W_A)
    target = _costate_target(pb.X, cost, U, dU, M, critic(Xn) @ W_L)
    stats["costate_residual"] = float(np.max(np.abs(critic(pb.X) @ W_L - target)))
    P = _costate_P(critic, W_L)
    d = pb.X - pb.x_e
    V = (np.einsum("ni,ij,nj->n", d, P, d) if P is not None
         else _line_integral(lambda z: critic(z) @ W_L, pb.X, pb.x_e))
    stats["min_value"] = float(np.min(V))
    stats["spectral_radius"] = _closed_loop_radius(
        pb, lambda z: actor(z) @ W_A, actor, W_A)
    return np.asarray(V, dtype=float)


def _verdict(what: str, n_iter: int, stats: dict[str, Any], V: FloatArray,
             residual_key: str) -> tuple[Status, str]:
    """The checks of a converged run (module docstring): residual, sign, closed loop."""
    done = (f"{what} converged after {n_iter} iterations (max |dW| = "
            f"{stats['final_change']:.3g}); closed loop linearized at x_e has spectral radius "
            f"{stats['spectral_radius']:.6g}")
    if not np.isfinite(stats[residual_key]):
        return Status.INACCURATE, (
            f"{done}, but the {residual_key.replace('_', ' ')} on the training states is not "
            "finite (the actor leaves the cost's input domain or the model returns NaN/inf)")
    v_max = float(np.max(V))
    if not stats["min_value"] >= -VALUE_SIGN_RTOL * max(1.0, v_max):
        return Status.INACCURATE, (
            f"{done}, but the value is negative on the training states (min V = "
            f"{stats['min_value']:.3g}, max V = {v_max:.3g}) although the running cost is "
            ">= 0; the critic basis cannot represent the costate/value on this region")
    if not stats["spectral_radius"] < 1.0:
        return Status.NOT_STABILIZING, (
            f"{done} (>= 1): the final policy does not stabilize the equilibrium")
    return Status.SUCCESS, done


def _record_calls(mdl: _CostateModel, stats: dict[str, Any]) -> None:
    stats["model_calls"] = mdl.calls_F
    stats["model_jacobian_calls"] = mdl.calls_G
    stats["model_x_jacobian_calls"] = mdl.calls_Fx
    stats["model_points"] = mdl.points


_HINT = "use more (or more spread) training states, or fewer basis functions"


def dhp(
    model: Any,
    cost: Any,
    critic_basis: Basis,
    actor_basis: Basis,
    training_states: ArrayLike,
    *,
    options: DHPOptions | None = None,
    W_L0: ArrayLike | None = None,
    W_A0: ArrayLike | None = None,
    equilibrium: ArrayLike | None = None,
    throw: bool = True,
    **option_keywords: Any,
) -> DHPSolution:
    """DHP: value iteration on the costate lambda = dV/dx with an actor (module, (D1)-(D2)).

    Parameters
    ----------
    model : a :class:`~adpkit.DiscreteTimeSystem` (known dynamics) or an identified model
        with ``n_states``, ``n_inputs``, ``x_next(x, u)`` (or ``predict``) and
        ``g_hat(x, u)``, e.g. :meth:`adpkit.learners.identifier.IdentifierFit.model`
        (dF/dx as the module docstring says).
    cost : running cost with ``Q``, ``state_cost``, ``input_cost``, ``input_cost_gradient``,
        ``greedy_control`` and ``R``: :class:`~adpkit.QuadraticCost` or
        :class:`~adpkit.TanhSaturatedCost`.
    critic_basis : sigma_c of the costate critic lambda(x) = W_L^T sigma_c(x), ``n_inputs ==
        n_states`` (the gradient of an even critic is odd: ``PolynomialBasis.odd(n, 5)``;
        ``PolynomialBasis(n, (1,))`` gives the LQR form).
    actor_basis : sigma of u(x) = W_A^T sigma(x), ``n_inputs == n_states``.
    training_states : (N, n) mesh or samples of the region; it must contain the equilibrium.
    options : a :class:`DHPOptions`; its fields may also be given as keywords.
    W_L0, W_A0 : initial weights (L_c, n) and (L_A, m); default zeros (lambda_0 = 0).
    equilibrium : x_e (default 0).
    throw : raise the error of a failed status and warn on MAX_ITER (True), or return it.

    Returns
    -------
    DHPSolution

    Raises
    ------
    ShapeError
        Basis sizes, initial weights or training states that do not match the model.
    InvalidParameterError
        An empty training set, a region without the equilibrium, a bad option or cost.
    InsufficientExcitationError
        (``throw=True``) A rank-deficient critic or actor regressor.
    DivergenceError
        (``throw=True``) Non-finite or exploding weights.
    NotStabilizingError
        (``throw=True``) Converged, but the closed loop at x_e is not stable.
    InaccurateSolutionError
        (``throw=True``) Converged, but the residual or the sign check failed.

    Examples
    --------
    LQR form on offline example 1 of the seeds: a linear costate critic and a linear actor
    give the DARE solution.

    >>> import numpy as np, adpkit
    >>> from adpkit.mesh import grid_mesh
    >>> system = adpkit.DiscreteLinearSystem([[0.3, -0.8], [0.8, 1.8]], [[0.0], [-1.0]])
    >>> cost = adpkit.QuadraticCost(np.eye(2), 1.0)
    >>> lin = adpkit.PolynomialBasis(2, (1,))
    >>> sol = dhp(system, cost, lin, lin, grid_mesh(-0.5, 0.5, 5, 2))
    >>> sol.status.name
    'SUCCESS'
    >>> P = adpkit.oracles.dare(system.A, system.B, cost.Q, cost.R).P
    >>> bool(np.allclose(sol.P, P, rtol=1e-8))
    True
    """
    opts = resolve_options(DHPOptions, options, option_keywords)
    pb = _prepare(model, cost, critic_basis, actor_basis, training_states, equilibrium, opts,
                  "critic_basis")
    n, m, X, stats = pb.mdl.n, pb.mdl.m, pb.X, pb.stats
    Lc, La = critic_basis.n_features, actor_basis.n_features
    W_L = _initial("W_L0", W_L0, (Lc, n), np.zeros((Lc, n)))
    W_A = _initial("W_A0", W_A0, (La, m), np.zeros((La, m)))
    C = critic_basis(X)
    hist_L, hist_A = [W_L.copy()], [W_A.copy()]

    def solution(status: Status, message: str) -> DHPSolution:
        return _dhp_solution(pb, opts, critic_basis, actor_basis, hist_L, hist_A, status,
                             message)

    status = Status.MAX_ITER
    try:
        C_pinv, stats["critic_condition"] = full_rank_pinv(
            C, what="dhp costate least squares (D1)", rtol=opts.rank_rtol, hint=_HINT)
        Sig_pinv, stats["actor_condition"] = full_rank_pinv(
            pb.Sig, what="dhp actor least squares", rtol=opts.rank_rtol, hint=_HINT)
        for i in progress(range(1, opts.max_iter + 1), total=opts.max_iter, desc="DHP"):
            def lam(x: FloatArray, W: FloatArray = W_L) -> FloatArray:
                return critic_basis(x) @ W

            U_star, h_abs, newton = _stationarity_roots(pb, cost, lam, pb.Sig @ W_A, opts)
            stats["newton_iterations"] += newton
            stats["actor_stationarity"] = float(np.max(h_abs))
            W_A = Sig_pinv @ U_star
            stats["actor_fit_residual"] = float(np.max(np.abs(pb.Sig @ W_A - U_star)))
            U, dU, Xn, M = _closed_loop_parts(pb, W_A)
            W_L_new = C_pinv @ _costate_target(X, cost, U, dU, M, lam(Xn))
            converged = _record_step(i, "DHP", W_L_new, W_L, W_A, hist_L, hist_A, stats, opts)
            W_L = W_L_new
            if converged:
                status = Status.SUCCESS
                break
    except (DivergenceError, InsufficientExcitationError) as exc:
        if throw:
            raise
        return solution(status_of(exc) or Status.DIVERGED, str(exc))
    V = _costate_checks(pb, cost, critic_basis, actor_basis, W_L, W_A)
    E_c = linear_map(critic_basis)
    if E_c is not None:
        Lam = W_L.T @ E_c
        stats["costate_asymmetry"] = float(
            np.linalg.norm(Lam - Lam.T) / max(float(np.linalg.norm(Lam)), 1e-300))
    n_iter = len(hist_L) - 1
    if status is Status.MAX_ITER:
        message = (f"dhp not converged after {opts.max_iter} iterations: max |dW_L| = "
                   f"{stats['final_change']:.3g} > tol {opts.tol:g} (relative)")
    else:
        status, message = _verdict("dhp", n_iter, stats, V, "costate_residual")
    return finish(solution(status, message), throw)


def gdhp(
    model: Any,
    cost: Any,
    critic_basis: Basis,
    actor_basis: Basis,
    training_states: ArrayLike,
    *,
    beta: float | None = None,
    options: GDHPOptions | None = None,
    W_V0: ArrayLike | None = None,
    W_A0: ArrayLike | None = None,
    equilibrium: ArrayLike | None = None,
    throw: bool = True,
    **option_keywords: Any,
) -> GDHPSolution:
    """GDHP: a value critic trained on value and costate targets, weighted by ``beta``.

    Parameters
    ----------
    model, cost, actor_basis, training_states, equilibrium, throw : as :func:`dhp`.
    critic_basis : phi of V(x) = W_V^T phi(x) (as :func:`adpkit.hdp`; ``QuadraticBasis`` gives
        the LQR form).
    beta : weight in [0, 1] of the value targets (1: HDP, 0: costate targets only); overrides
        ``options.beta`` (default 0.5). NaN or a value outside [0, 1] raises
        InvalidParameterError.
    options : a :class:`GDHPOptions`; its fields may also be given as keywords.
    W_V0, W_A0 : initial weights (L,) and (L_A, m); default zeros (V_0 = 0).

    Returns
    -------
    GDHPSolution

    Raises
    ------
    ShapeError, InvalidParameterError, InsufficientExcitationError, DivergenceError,
    NotStabilizingError, InaccurateSolutionError
        As :func:`dhp`.

    Examples
    --------
    >>> import numpy as np, adpkit
    >>> from adpkit.mesh import grid_mesh
    >>> system = adpkit.DiscreteLinearSystem([[0.3, -0.8], [0.8, 1.8]], [[0.0], [-1.0]])
    >>> cost = adpkit.QuadraticCost(np.eye(2), 1.0)
    >>> sol = gdhp(system, cost, adpkit.QuadraticBasis(2), adpkit.PolynomialBasis(2, (1,)),
    ...            grid_mesh(-0.5, 0.5, 5, 2), beta=0.3)
    >>> P = adpkit.oracles.dare(system.A, system.B, cost.Q, cost.R).P
    >>> sol.status.name, bool(np.allclose(sol.P, P, rtol=1e-8))
    ('SUCCESS', True)
    """
    if beta is not None:
        option_keywords = {**option_keywords, "beta": beta}
    opts = resolve_options(GDHPOptions, options, option_keywords)
    b = float(opts.beta)
    pb = _prepare(model, cost, critic_basis, actor_basis, training_states, equilibrium, opts,
                  "critic_basis")
    n, m, X, stats = pb.mdl.n, pb.mdl.m, pb.X, pb.stats
    N, L, La = X.shape[0], critic_basis.n_features, actor_basis.n_features
    W_V = _initial("W_V0", W_V0, (L,), np.zeros(L))
    W_A = _initial("W_A0", W_A0, (La, m), np.zeros((La, m)))
    Phi = critic_basis(X)
    dPhi = np.swapaxes(critic_basis.jacobian(X), 1, 2).reshape(N * n, L)  # rows (k, i)
    Qx = cost.state_cost(X)
    hopts = opts._hdp()
    hist_V, hist_A = [W_V.copy()], [W_A.copy()]
    blocks = ([np.sqrt(b) * Phi] if b > 0 else []) + ([np.sqrt(1 - b) * dPhi] if b < 1 else [])
    A_ls = np.vstack(blocks)

    def targets(W: FloatArray, W_A: FloatArray) -> tuple[FloatArray, FloatArray]:
        U, dU, Xn, M = _closed_loop_parts(pb, W_A)
        d_V = Qx + cost.input_cost(U) + critic_basis(Xn) @ W
        d_L = _costate_target(X, cost, U, dU, M, critic_basis.value_gradient(W, Xn))
        return d_V, d_L

    def rhs(d_V: FloatArray, d_L: FloatArray) -> FloatArray:
        parts = ([np.sqrt(b) * d_V] if b > 0 else []) + (
            [np.sqrt(1 - b) * d_L.reshape(-1)] if b < 1 else [])
        return np.concatenate(parts)

    def solution(status: Status, message: str) -> GDHPSolution:
        _record_calls(pb.mdl, stats)
        P, K = _lqr_parts(quadratic_P(critic_basis, hist_V[-1]), hist_A[-1], actor_basis)
        return GDHPSolution(
            W_V=hist_V[-1], W_A=hist_A[-1], W_V_history=np.array(hist_V),
            W_A_history=np.array(hist_A), critic_basis=critic_basis, actor_basis=actor_basis,
            beta=b, options=opts, P=P, K=K, status=status, message=message,
            n_iter=len(hist_V) - 1, stats=stats)

    status = Status.MAX_ITER
    try:
        A_pinv, stats["critic_condition"] = full_rank_pinv(
            A_ls, what=f"gdhp weighted critic least squares (beta = {b:g})",
            rtol=opts.rank_rtol,
            hint=_HINT + (" (beta = 0 cannot determine a constant feature)" if b == 0 else ""))
        Sig_pinv, stats["actor_condition"] = full_rank_pinv(
            pb.Sig, what="gdhp actor least squares", rtol=opts.rank_rtol, hint=_HINT)
        for i in progress(range(1, opts.max_iter + 1), total=opts.max_iter, desc="GDHP"):
            U0 = np.clip(pb.Sig @ W_A, pb.lo, pb.hi)
            U_star, newton = _bounded_argmin(pb.mdl, cost, critic_basis, W_V, X, Qx, U0,
                                             pb.lo, pb.hi, hopts)
            stats["newton_iterations"] += newton
            W_A = Sig_pinv @ U_star
            stats["actor_fit_residual"] = float(np.max(np.abs(pb.Sig @ W_A - U_star)))
            W_V_new = A_pinv @ rhs(*targets(W_V, W_A))
            converged = _record_step(i, "GDHP", W_V_new, W_V, W_A, hist_V, hist_A, stats, opts)
            W_V = W_V_new
            if converged:
                status = Status.SUCCESS
                break
    except (DivergenceError, InsufficientExcitationError) as exc:
        if throw:
            raise
        return solution(status_of(exc) or Status.DIVERGED, str(exc))
    d_V, d_L = targets(W_V, W_A)
    V = Phi @ W_V
    stats["value_residual"] = stats["bellman_residual"] = float(np.max(np.abs(V - d_V)))
    stats["costate_residual"] = float(np.max(np.abs((dPhi @ W_V).reshape(N, n) - d_L)))
    stats["min_value"] = float(np.min(V))
    stats["spectral_radius"] = _closed_loop_radius(
        pb, lambda x: actor_basis(x) @ W_A, actor_basis, W_A)
    n_iter = len(hist_V) - 1
    if status is Status.MAX_ITER:
        message = (f"gdhp not converged after {opts.max_iter} iterations: max |dW_V| = "
                   f"{stats['final_change']:.3g} > tol {opts.tol:g} (relative)")
    else:
        key = "value_residual" if b > 0 else "costate_residual"
        status, message = _verdict(f"gdhp (beta = {b:g})", n_iter, stats, V, key)
    return finish(solution(status, message), throw)


@dataclass(frozen=True)
class DHPOnlineOptions(DHPOptions):
    """Options of :func:`dhp_online`: those of :class:`DHPOptions` (``max_iter``: policy
    periods) and the data collection.

    Attributes
    ----------
    period : samples per period (default 4 L_c, L_c the costate critic's features; chosen).
    reset_every : steps between random state resets (default 10, as
        :func:`adpkit.actor_critic`; chosen), uniform in [-state_scale, state_scale]^n.
    state_scale : scale of the (re)set states (> 0).
    state_bound : a measured state beyond this (or NaN) ends the run with DIVERGED.
    critic_update : ``"rls"`` (default: the period's least squares by square-root information
        updates) or ``"gradient"`` (Prokhorov & Wunsch's per-sample gradient step on the
        costate error, (D3) of the module docstring); both with the targets (D1) of lambda_j.
    critic_lr : the normalized step eta in (0, 2) of ``"gradient"`` (default 1, chosen).
    """

    period: int | None = option(None, ge=1)
    reset_every: int = option(10, ge=1)
    state_scale: float = option(1.0, gt=0)
    state_bound: float = option(1e6, gt=0)
    critic_update: Literal["rls", "gradient"] = "rls"
    critic_lr: float = option(1.0, gt=0, lt=2)


@overload
def dhp_online(system: Any, cost: Any, critic_basis: Basis, actor_basis: Basis, *,
               rng: np.random.Generator | int, model: Any = ...,
               options: DHPOnlineOptions | None = ..., W_A0: ArrayLike | None = ...,
               x0: ArrayLike | None = ..., equilibrium: ArrayLike | None = ...,
               throw: bool = ..., **option_keywords: Any) -> DHPSolution: ...


@overload
def dhp_online(system: Any, cost: Any, critic_basis: Basis, actor_basis: Basis, *,
               rng: Sequence[np.random.Generator | int] | np.ndarray, model: Any = ...,
               options: DHPOnlineOptions | None = ..., W_A0: ArrayLike | None = ...,
               x0: ArrayLike | None = ..., equilibrium: ArrayLike | None = ...,
               throw: bool = ..., **option_keywords: Any) -> SolutionBatch: ...


def dhp_online(
    system: Any,
    cost: Any,
    critic_basis: Basis,
    actor_basis: Basis,
    *,
    rng: np.random.Generator | int | Sequence[np.random.Generator | int] | np.ndarray,
    model: Any = None,
    options: DHPOnlineOptions | None = None,
    W_A0: ArrayLike | None = None,
    x0: ArrayLike | None = None,
    equilibrium: ArrayLike | None = None,
    throw: bool = True,
    **option_keywords: Any,
) -> DHPSolution | SolutionBatch:
    """DHP on measured transitions, sample by sample: (D1) with the plant's x_{k+1}.

    The plant is stepped one sample at a time under the current actor, u_k = u_j(x_k) (no
    probing: the costate critic lambda(x) needs excitation in x only, which the random state
    resets give); each sample adds one row sigma_c(x_k) -> (D1)_k to a square-root information
    (QR) least-squares update (or, with ``critic_update="gradient"``, one normalized gradient
    step (D3)), (D1)_k using the *measured* x_{k+1} and the model's Jacobians dF/dx, dF/du at
    (x_k, u_k). After ``period`` samples the critic is lambda_{j+1}, and the
    actor is refitted to the roots of (D2) at the period's states (which evaluate the model's
    F). Value iteration from lambda_0 = 0 per period, so no admissible initial policy is needed.

    Parameters
    ----------
    system : the plant, a :class:`~adpkit.DiscreteTimeSystem` (only ``step`` is used for the
        data; it is also the model when ``model`` is None).
    cost, critic_basis, actor_basis, equilibrium, throw : as :func:`dhp`.
    rng : numpy Generator or int seed (the state resets); or a sequence of B of them (a list,
        a tuple or a 1-D array of seeds): B independent learners in one vectorized call,
        learner b the single call with ``rng[b]`` (module docstring, "Batches").
    model : the model of the Jacobians and of the actor's (D2): None (the plant's own), or an
        identified model as :func:`dhp` takes.
    options : a :class:`DHPOnlineOptions`; its fields may also be given as keywords.
    W_A0 : initial actor weights (L_A, m) (default 0); for a batch also one per learner,
        (B, L_A, m).
    x0 : the first state (n,) (default: drawn as the resets are); for a batch (n,) shared or
        (B, n), one per learner.

    Returns
    -------
    DHPSolution (``n_iter``: periods; ``stats["n_samples"]``: plant steps), or for a sequence
    ``rng`` a :class:`SolutionBatch` of B of them (its status: SUCCESS when all succeed).

    Raises
    ------
    InvalidParameterError
        A system that is not a DiscreteTimeSystem, a bad option or a missing ``rng``; an
        empty sequence ``rng`` or one Generator twice in it.
    ShapeError
        ``x0`` or ``W_A0`` of another shape (for a batch: another number of learners than
        ``rng`` has).
    InsufficientExcitationError, DivergenceError, NotStabilizingError, InaccurateSolutionError
        (``throw=True``) As :func:`dhp`; DIVERGED also for measured states beyond
        ``state_bound``. For a batch the error of its status (the first failed learner's);
        ``throw=False`` keeps every learner's result.
    """
    from adpkit._linalg import as_generator
    from adpkit.systems.base import DiscreteTimeSystem

    if not isinstance(system, DiscreteTimeSystem):
        raise InvalidParameterError(
            f"system must be a DiscreteTimeSystem (it is stepped), got {type(system).__name__}")
    gens = _generators(rng)
    if gens is not None:
        opts = resolve_options(DHPOnlineOptions, options, option_keywords)
        return finish(_dhp_online_batch(system, cost, critic_basis, actor_basis, gens, model,
                                        opts, W_A0, x0, equilibrium), throw)
    # one learner: the batch of one (the same arithmetic), unwrapped; the model work of the
    # batch is then this learner's
    gen = as_generator(rng)
    opts = resolve_options(DHPOnlineOptions, options, option_keywords)
    _initial_states(x0, None, system.n_states)  # the one-learner shape rules
    if W_A0 is not None:
        W_A0 = _initial("W_A0", W_A0, (actor_basis.n_features, system.n_inputs),
                        np.zeros(0))
    batch = _dhp_online_batch(system, cost, critic_basis, actor_basis, [gen], model, opts, W_A0,
                              x0, equilibrium)
    single = cast(DHPSolution, batch[0])
    work = {k: v for k, v in batch.stats.items() if k.startswith("model_")}
    return finish(dataclasses.replace(single, stats={**single.stats, **work}), throw)


# ------------------------------------------------------------------------------------------
# batches of independent online learners
# ------------------------------------------------------------------------------------------


@dataclass(frozen=True, eq=False)
class SolutionBatch(Solution):
    """B independent online learners run by one call (an :class:`adpkit.Solution`).

    Returned by :func:`dhp_online` and :func:`adpkit.adhdp` (``mode="online"``) when ``rng``
    is a sequence of B Generators or seeds. ``batch[b]`` is learner b's own solution (a
    :class:`DHPSolution` or :class:`~adpkit.solvers.adhdp.ADHDPSolution`, with its own status,
    message, histories and stats), equal to the single-learner call with ``rng[b]``; its
    ``policy`` goes into :func:`adpkit.simulate` as it is.

    Status: SUCCESS when every learner is SUCCESS; otherwise the status of the first learner
    (in index order) that failed, or MAX_ITER when no learner failed otherwise. ``message``
    counts the learners by status; ``n_iter`` is the largest learner's.

    ``policy`` and ``value`` apply learner b to x[..., b, :] (x (..., B, n) -> (..., B, m)),
    so ``simulate(system, batch.policy, x0 (B, n), T)`` runs every learner's closed loop from
    its own initial state.

    Attributes
    ----------
    learners : the B solutions, in the order of ``rng``
    stats : ``n_learners``, ``status_counts`` ({status name: count}), ``n_iter`` (B,) and the
        batch's model work (``model_calls``, ... : one call evaluates every active learner)
    """

    learners: tuple[Solution, ...]

    def __len__(self) -> int:
        return len(self.learners)

    def __iter__(self) -> Iterator[Solution]:
        return iter(self.learners)

    def __getitem__(self, index: int) -> Solution:
        return self.learners[index]

    @property
    def statuses(self) -> tuple[Status, ...]:
        """Each learner's status."""
        return tuple(s.status for s in self.learners)

    @property
    def succeeded(self) -> np.ndarray:
        """(B,) bool: which learners ended with SUCCESS."""
        return np.array([s.status is Status.SUCCESS for s in self.learners], dtype=bool)

    def _stack(self, name: str) -> FloatArray | None:
        parts = [getattr(s, name, None) for s in self.learners]
        if any(p is None for p in parts):
            return None
        return np.stack([np.asarray(p, dtype=float) for p in parts])

    @property
    def P(self) -> FloatArray | None:
        """(B, n, n) value matrices of an LQR form (V = x^T P_b x); None unless all have one."""
        return self._stack("P")

    @property
    def K(self) -> FloatArray | None:
        """(B, m, n) gains of an LQR form (u = -K_b x); None unless every learner has one."""
        return self._stack("K")

    @property
    def W_A(self) -> FloatArray:
        """(B, L_A, m) final actor weights."""
        stack = self._stack("W_A")
        if stack is None:
            raise InvalidParameterError("these learners have no actor weights")
        return stack

    def policy(self, x: ArrayLike, t: float | None = None) -> FloatArray:
        """u_b = W_A,b^T sigma(x[..., b, :]): x (..., B, n) -> (..., B, m); ``t`` ignored."""
        x = as_float_array("x", x, finite=False)
        self._check_batch_axis(x)
        basis = getattr(self.learners[0], "actor_basis")  # noqa: B009 (Solution has none)
        return np.asarray(np.einsum("...bl,blm->...bm", basis(x), self.W_A), dtype=float)

    def value(self, x: ArrayLike, t: float | None = None) -> FloatArray:
        """V_b(x[..., b, :]): x (..., B, n) -> (..., B)."""
        x = as_float_array("x", x, finite=False)
        self._check_batch_axis(x)
        return np.stack([s.value(x[..., b, :]) for b, s in enumerate(self.learners)], axis=-1)

    def _check_batch_axis(self, x: FloatArray) -> None:
        B = len(self.learners)
        if x.ndim < 2 or x.shape[-2] != B:
            raise ShapeError(f"x must have shape (..., {B}, n) (one state per learner of the "
                             f"batch), got {x.shape}; use batch[b].policy for one learner")


def _generators(rng: Any) -> list[np.random.Generator] | None:
    """The Generators of a batch when ``rng`` is a sequence (seeds or Generators), else None."""
    from adpkit._linalg import as_generator

    if isinstance(rng, str | bytes) or not isinstance(rng, Sequence | np.ndarray):
        return None
    if isinstance(rng, np.ndarray) and rng.ndim != 1:
        raise InvalidParameterError(f"rng as an array must be 1-D (B seeds), got {rng.shape}")
    gens = [as_generator(r, f"rng[{i}]") for i, r in enumerate(rng)]
    if not gens:
        raise InvalidParameterError("rng is an empty sequence: give one Generator or seed per "
                                    "learner of the batch")
    seen: dict[int, int] = {}
    for i, g in enumerate(gens):
        if id(g) in seen:
            raise InvalidParameterError(
                f"rng[{seen[id(g)]}] and rng[{i}] are the same Generator: the learners of a batch "
                "need independent streams (np.random.default_rng(seed) each, or spawn())")
        seen[id(g)] = i
    return gens


def _initial_states(x0: ArrayLike | None, batch: int | None, n: int) -> FloatArray | None:
    """x0 (n,) of one learner, or (B, n) / shared (n,) of a batch; None: drawn by the rng."""
    if x0 is None:
        return None
    x = as_float_array("x0", x0)
    if batch is None:
        if x.shape != (n,):
            raise ShapeError(f"x0 must have shape ({n},) for one learner, got {x.shape} (pass "
                             "one rng per learner for a batch)")
        return x.copy()
    if x.shape == (n,):
        return np.array(np.broadcast_to(x, (batch, n)))
    if x.shape != (batch, n):
        raise ShapeError(f"x0 must have shape ({n},) or ({batch}, {n}) (one state per rng: "
                         f"{batch} were given), got {x.shape}")
    return x.copy()


def _batch_weights(name: str, W: ArrayLike | None, B: int, shape: tuple[int, int]) -> FloatArray:
    """Initial weights of a batch (:func:`adpkit._validation.batched_weights`; (B, L) also
    from a (B, L, 1) target, as :func:`adpkit.solvers.hdp._initial` for one learner)."""
    if W is not None and shape[1] == 1:
        arr = as_float_array(name, W)
        if arr.shape in ((shape[0],), (B, shape[0])):
            W = arr[..., None]
    return batched_weights(name, W, (B,), shape)


def _per_learner(F: FloatArray, W: FloatArray) -> FloatArray:
    """F (..., B T, L) times learner b's W[b] (L, p) on its block of T rows -> (..., B T, p).

    A stacked matmul, (B, T, L) @ (B, L, p): learner b's product is the one its own call
    computes (F_b @ W_b)."""
    B = W.shape[0]
    lead, BT, L = F.shape[:-2], F.shape[-2], F.shape[-1]
    out = F.reshape(lead + (B, BT // B, L)) @ W
    return out.reshape(lead + (BT, W.shape[-1]))


def _learner_boxes(u_bounds: Any, states: FloatArray, m: int, cost: Any,
                   ) -> tuple[FloatArray, FloatArray]:
    """The actor's input box of each learner from its own states (A, T, n) (the one-learner
    rule, ``hdp._u_box``), repeated for its T points: lo, hi (A T, m)."""
    boxes = [_u_box(u_bounds, S, m, cost) for S in states]
    T = states.shape[1]
    return (np.repeat(np.stack([bx[0] for bx in boxes]), T, axis=0),
            np.repeat(np.stack([bx[1] for bx in boxes]), T, axis=0))


def _bounded(a: np.ndarray, big: FloatArray, bound: float,
             fail: Callable[[int, Status, str], None], what: str) -> np.ndarray:
    """The learners ``a`` whose largest |weight| ``big`` (A,) is not finite or above ``bound``
    fail with DIVERGED (message ``what.format(big)``); returns the mask of the others."""
    wild = ~(np.isfinite(big) & (big <= bound))
    for ix in np.flatnonzero(wild):
        fail(int(a[ix]), Status.DIVERGED, what.format(float(big[ix])))
    return ~wild


def _step_batch(system: Any, a: np.ndarray, xk: FloatArray, u: FloatArray, bound: float,
                fail: Callable[[int, Status, str], None], what: str,
                ) -> tuple[np.ndarray, FloatArray, FloatArray, FloatArray]:
    """One plant step of the active learners ``a`` (x_k (A, n), u_k (A, m), one call for all):
    a learner whose x_{k+1} leaves ``bound`` (or is not finite) fails with DIVERGED, message
    ``what.format(max |x_{k+1}|)``, and is dropped. Returns (a, x_k, u_k, x_{k+1}) of the others."""
    x_next = np.asarray(system.step(xk, u), dtype=float)
    big = np.max(np.abs(x_next), axis=1)
    bad = ~(np.isfinite(big) & (big <= bound))
    for i, b_ in zip(a[bad], big[bad], strict=True):
        fail(int(i), Status.DIVERGED, what.format(float(b_)))
    if bad.any():
        a, xk, u, x_next = a[~bad], xk[~bad], u[~bad], x_next[~bad]
    return a, xk, u, x_next


def _status_counts(learners: list[Solution]) -> dict[str, int]:
    counts: dict[str, int] = {}
    for s in learners:
        counts[s.status.name] = counts.get(s.status.name, 0) + 1
    return counts


def _batch_verdict(learners: list[Solution], what: str) -> tuple[Status, str]:
    """The status of a batch (:class:`SolutionBatch`) and its message."""
    counts = _status_counts(learners)
    summary = ", ".join(f"{c} {k}" for k, c in counts.items())
    failed = [(b, s) for b, s in enumerate(learners)
              if s.status not in (Status.SUCCESS, Status.MAX_ITER)]
    late = [(b, s) for b, s in enumerate(learners) if s.status is Status.MAX_ITER]
    head = f"{what}: {len(learners)} learners: {summary}"
    if failed:
        b, s = failed[0]
        return s.status, f"{head}; first failure, learner {b}: {s.message}"
    if late:
        b, s = late[0]
        return Status.MAX_ITER, f"{head}; learner {b}: {s.message}"
    return Status.SUCCESS, head


def _solution_batch(learners: list[Solution], what: str, stats: dict[str, Any]
                    ) -> SolutionBatch:
    status, message = _batch_verdict(learners, what)
    stats = {"n_learners": len(learners), "status_counts": _status_counts(learners),
             "n_iter": np.array([s.n_iter for s in learners]), **stats}
    return SolutionBatch(learners=tuple(learners), status=status, message=message,
                         n_iter=max(s.n_iter for s in learners), stats=stats)


def _dhp_online_batch(system: Any, cost: Any, critic_basis: Basis, actor_basis: Basis,
                      gens: list[np.random.Generator], model: Any, opts: DHPOnlineOptions,
                      W_A0: ArrayLike | None, x0: ArrayLike | None,
                      equilibrium: ArrayLike | None) -> SolutionBatch:
    """:func:`dhp_online` for B independent learners at once (module docstring, "Batches").

    Each learner is the single-learner iteration with its own Generator; the batch steps the
    plant, evaluates the bases, the Jacobians and the (D1) targets for every active learner in
    one call each, updates the B square-root information factors by one stacked QR, and
    solves the B critic and actor least squares by stacked factorizations. A learner leaves
    the batch when it converges or fails; the others go on.
    """
    B, n = len(gens), system.n_states
    s = float(opts.state_scale)
    x_e0 = _equilibrium(equilibrium, n)
    region = np.stack([x_e0 - s, x_e0 + s, x_e0])
    pb = _prepare(system if model is None else model, cost, critic_basis, actor_basis,
                  region, equilibrium, opts, "critic_basis")
    m, mdl, x_e = pb.mdl.m, pb.mdl, pb.x_e
    Lc, La = critic_basis.n_features, actor_basis.n_features
    x = _initial_states(x0, B, n)
    W_A = _batch_weights("W_A0", W_A0, B, (La, m))
    W_L = np.zeros((B, Lc, n))
    T = opts.period if opts.period is not None else 4 * Lc
    hist_L = [[W_L[b].copy()] for b in range(B)]  # per learner, from the initial weights
    hist_A = [[W_A[b].copy()] for b in range(B)]
    n_it = np.zeros(B, dtype=int)
    status, message = [Status.MAX_ITER] * B, [""] * B
    active, converged = np.ones(B, dtype=bool), np.zeros(B, dtype=bool)
    nan = np.full(B, np.nan)
    st: dict[str, FloatArray] = {"critic_condition": nan.copy(), "actor_condition": nan.copy(),
                                 "final_change": nan.copy(),
                                 "newton_iterations": np.zeros(B, dtype=int),
                                 "n_samples": np.zeros(B, dtype=int)}

    def fail(i: int, why: Status, text: str) -> None:
        status[i], message[i], active[i] = why, text, False

    if x is None:
        x = pb.x_e + np.stack([g.uniform(-s, s, n) for g in gens])
    X_last = np.zeros((B, T, n))
    step = 0
    gradient = opts.critic_update == "gradient"
    for j in range(1, opts.max_iter + 1):
        if not active.any():
            break
        Rz = np.zeros((B, Lc + 1, Lc + n))  # per learner: square-root information [R | R w]
        W_g = W_L.copy()  # "gradient": the critics adapted sample by sample, (D3)
        rows, targets, X = np.zeros((B, T, Lc)), np.zeros((B, T, n)), np.zeros((B, T, n))
        for k in range(T):
            a = np.flatnonzero(active)
            if not a.size:
                break
            xk = x[a]
            u = _per_learner(actor_basis(xk), W_A[a])
            a, xk, u, x_next = _step_batch(
                system, a, xk, u, opts.state_bound, fail,
                f"dhp_online: a measured state reached max |x| = {{:.3g}} > state_bound "
                f"{opts.state_bound:g} in period {j}")
            if not a.size:
                break
            dU, M = _loop_jacobian(mdl, xk, u, W_A[a], actor_basis.jacobian(xk))
            tgt = _costate_target(xk, cost, u, dU, M,
                                  _per_learner(critic_basis(x_next), W_L[a]))  # (D1)
            c = critic_basis(xk)
            X[a, k], rows[a, k], targets[a, k] = xk, c, tgt
            if gradient:  # (D3), per learner
                e = tgt - _per_learner(c, W_g[a])
                W_g[a] += (opts.critic_lr / (1.0 + np.einsum("bl,bl->b", c, c)))[:, None, None] \
                    * c[:, :, None] * e[:, None, :]
            else:
                Rz_a = Rz[a]
                sqrt_information_update(Rz_a, c, tgt)
                Rz[a] = Rz_a
            step += 1
            if step % opts.reset_every == 0:
                for i in a:
                    x[i] = pb.x_e + gens[i].uniform(-s, s, n)
            else:
                x[a] = x_next
        a = np.flatnonzero(active)
        if not a.size:
            break
        st["n_samples"][a] = step
        fit = full_rank_rows(rows[a], None, rtol=opts.rank_rtol, hint=_HINT,
                              what=f"dhp_online period {j}: the costate regressor (D1)")
        for idx, text in fit.errors.items():
            fail(int(a[idx]), Status.NOT_EXCITED, text)
        st["critic_condition"][a] = np.where(fit.ok, fit.condition, st["critic_condition"][a])
        a = a[fit.ok]
        if not a.size:
            continue
        W_L_new = W_g[a] if gradient else np.linalg.solve(Rz[a, :Lc, :Lc], Rz[a, :Lc, Lc:])
        # a learner whose critic already left the bound would only spoil the shared Newton
        # stop of the actor's roots: it ends here, as its _record_step would end it
        keep = _bounded(a, np.max(np.abs(W_L_new), axis=(1, 2)), opts.divergence_bound, fail,
                        f"dhp_online diverged at iteration {j}: max |W| = {{:.3g}} (bound "
                        f"{opts.divergence_bound:g})")
        a, W_L_new = a[keep], W_L_new[keep]
        if not a.size:
            continue
        # actor: least squares on the roots of (D2) under lambda_{j+1} at each period's states
        Xf = X[a].reshape(-1, n)
        lo, hi = _learner_boxes(opts.u_bounds, X[a], m, cost)
        Sig = actor_basis(Xf)
        pbj = _Problem(mdl, Xf, x_e, lo, hi, Sig, actor_basis.jacobian(Xf), {})

        def lam(z: FloatArray, W: FloatArray = W_L_new) -> FloatArray:
            return _per_learner(critic_basis(z), W)

        stops = _LearnerStops(a.size, lambda g, nrm: nrm)
        U_star, _, _ = _stationarity_roots(pbj, cost, lam, _per_learner(Sig, W_A[a]), opts,
                                           stops)
        st["newton_iterations"][a] += stops.iterations
        afit = full_rank_rows(Sig.reshape(a.size, T, La), U_star.reshape(a.size, T, m),
                               rtol=opts.rank_rtol, hint=_HINT,
                               what=f"dhp_online period {j}: the actor least squares")
        for idx, text in afit.errors.items():
            fail(int(a[idx]), Status.NOT_EXCITED, text)
        st["actor_condition"][a] = np.where(afit.ok, afit.condition, st["actor_condition"][a])
        a, W_L_new, W_A_new = a[afit.ok], W_L_new[afit.ok], afit.w[afit.ok]
        # _record_step per learner: the divergence check, the change, the stopping rule
        big = np.maximum(np.max(np.abs(W_L_new), axis=(1, 2)),
                         np.max(np.abs(W_A_new), axis=(1, 2)) if W_A_new.size else 0.0)
        keep = _bounded(a, big, opts.divergence_bound, fail,
                        f"dhp_online diverged at iteration {j}: max |W| = {{:.3g}} (bound "
                        f"{opts.divergence_bound:g})")
        a, W_L_new, W_A_new = a[keep], W_L_new[keep], W_A_new[keep]
        change = np.max(np.abs(W_L_new - W_L[a]), axis=(1, 2))
        st["final_change"][a] = change
        W_L[a], W_A[a], X_last[a] = W_L_new, W_A_new, X[a]
        n_it[a] = j
        for i in a:
            hist_L[i].append(W_L[i].copy())
            hist_A[i].append(W_A[i].copy())
        done = change <= opts.tol * np.maximum(1.0, np.max(np.abs(W_L_new), axis=(1, 2)))
        converged[a[done]] = True
        active[a[done]] = False
    return _dhp_batch_result(pb, opts, critic_basis, actor_basis, cost, T, W_L, W_A, X_last,
                             n_it, status, message, converged, st, hist_L, hist_A)


def _dhp_batch_result(pb: _Problem, opts: DHPOnlineOptions, critic: Basis, actor: Basis,
                      cost: Any, T: int, W_L: FloatArray, W_A: FloatArray, X_last: FloatArray,
                      n_it: np.ndarray, status: list[Status], message: list[str],
                      converged: np.ndarray, st: dict[str, FloatArray],
                      hist_L: list[list[FloatArray]], hist_A: list[list[FloatArray]]
                      ) -> SolutionBatch:
    """The checks of :func:`_costate_checks` for the converged (and MAX_ITER) learners of a
    batch, stacked, and the per-learner :class:`DHPSolution` objects."""
    B, n = W_L.shape[0], pb.x_e.shape[0]
    mdl, x_e = pb.mdl, pb.x_e
    C = np.flatnonzero(converged | np.array([s is Status.MAX_ITER for s in status]))
    checks: dict[int, tuple[float, float, float, FloatArray]] = {}
    if C.size:
        Xf = X_last[C].reshape(-1, n)
        U = _per_learner(actor(Xf), W_A[C])
        Xn = mdl.F(Xf, U)
        dU, M = _loop_jacobian(mdl, Xf, U, np.repeat(W_A[C], T, axis=0), actor.jacobian(Xf))
        target = _costate_target(Xf, cost, U, dU, M, _per_learner(critic(Xn), W_L[C]))
        res = np.max(np.abs(_per_learner(critic(Xf), W_L[C]) - target).reshape(C.size, -1),
                     axis=1)
        E_c = linear_map(critic)
        d = (Xf - x_e).reshape(C.size, T, n)
        if E_c is not None:
            Lam = np.swapaxes(W_L[C], 1, 2) @ E_c
            P = 0.25 * (Lam + np.swapaxes(Lam, 1, 2))
            V = np.einsum("bti,bij,btj->bt", d, P, d)
        else:
            V = _line_integral(lambda z: _per_learner(critic(z), W_L[C]), Xf,
                               x_e).reshape(C.size, T)
        xe = np.tile(x_e, (C.size, 1))
        _, Me = _loop_jacobian(mdl, xe, _per_learner(actor(xe), W_A[C]), W_A[C],
                               actor.jacobian(xe))
        rho = np.max(np.abs(np.linalg.eigvals(Me)), axis=-1)  # spectral radii
        for c, bc in enumerate(C):
            checks[int(bc)] = (float(res[c]), float(np.min(V[c])), float(rho[c]), V[c])
    base = {k: v for k, v in pb.stats.items() if not isinstance(v, np.ndarray)}
    learners: list[Solution] = []
    for b in range(B):
        stats = {**base, **{k: (v[b].item()) for k, v in st.items()}}
        stat, text = status[b], message[b]
        if b in checks:
            stats["costate_residual"], stats["min_value"], stats["spectral_radius"], V_b = \
                checks[b]
            if converged[b]:
                stat, text = _verdict("dhp_online", int(n_it[b]), stats, V_b, "costate_residual")
            else:
                text = (f"dhp_online not converged after {opts.max_iter} periods: max |dW_L| = "
                        f"{stats['final_change']:.3g} > tol {opts.tol:g} (relative)")
        k = int(n_it[b])
        W_Lb, W_Ab = W_L[b].copy(), W_A[b].copy()
        P_b, K_b = _lqr_parts(_costate_P(critic, W_Lb), W_Ab, actor)
        learners.append(DHPSolution(
            W_L=W_Lb, W_A=W_Ab, W_L_history=np.array(hist_L[b]),
            W_A_history=np.array(hist_A[b]), critic_basis=critic,
            actor_basis=actor, equilibrium=x_e, options=opts, P=P_b, K=K_b, status=stat,
            message=text, n_iter=k, stats=stats))
    batch_stats: dict[str, Any] = {}
    _record_calls(mdl, batch_stats)
    return _solution_batch(learners, "dhp_online", batch_stats)
