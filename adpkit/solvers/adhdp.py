r"""Action-dependent HDP (ADHDP): a critic Q(x, u) learned from transitions, no model.

Problem (as :mod:`adpkit.solvers.hdp`): minimize sum_k r(x_k, u_k), r = x^T Q x + W(u), for
x_{k+1} = F(x_k, u_k), where F is only *sampled* (``system.step``) or given as a batch of
measured transitions (x_k, u_k, x_{k+1}); neither f, g nor their Jacobians are read.

The Q-function (Werbos 1992, "action-dependent" critics; Prokhorov & Wunsch, "Adaptive critic
designs", IEEE TNN 8(5):997-1007, 1997, sec. IV; Si & Wang, "On-line learning control by
association and reinforcement", IEEE TNN 12(2):264-276, 2001; Lewis & Vrabie, IEEE CAS
Magazine 9(3):32-50, 2009, "Q learning"):

    Q(x, u) = r(x, u) + V(F(x, u)),    V(x) = min_u Q(x, u),    u(x) = argmin_u Q(x, u),

approximated as Q(x, u) = w^T phi(z), z = [x; u] (critic basis on n + m inputs), with the actor
u(x) = W_A^T sigma(x) improved from dQ/du = 0: its weights are the least-squares fit of the
pointwise minimizers of Q(x, .) (Newton on dQ/du, the Hessian d2Q/du2 by central differences
of the analytic dQ/du = dphi/du^T w, made positive definite, with backtracking that accepts only
decreases of Q and, for m = 1, a grid seed over the box ``u_bounds``; stopping once
max |dQ/du| <= 1e-10 of its value at the start; chosen, as HDP's actor). A critic quadratic in
u (monomials of z with u to the power <= 2) makes dQ/du = 0 a single root, found in one step.

Two forms:

- ``mode="batch"`` (offline, from one batch of data; Si & Wang's critic target, solved by batch
  least squares as the weighted-residual form of eq. (17) of HDP): value iteration from Q_0 = 0,

      w_{j+1} = argmin_w sum_k (w^T phi(z_k) - r(x_k, u_k) - w_j^T phi([x_{k+1}; u_j(x_{k+1})]))^2,

  with the actor u_j fitted to the minimizers of Q_j at the batch's states x_k and x_{k+1}
  (VI needs no admissible initial policy). The data must cover the region where the policy is
  wanted, and x_{k+1} should stay in it: the target evaluates Q at x_{k+1}, so a probing much
  larger than the control scale makes the fit extrapolate there (on offline example 2,
  probing std 0.5 diverged, 0.2 converged to 1e-5 of HDP's cost). The data are given (``data=``, a
  :class:`~adpkit.solvers.lqr.Transitions`), or collected with
  :func:`adpkit.solvers.lqr.collect_transitions` under the initial actor plus exploration
  (default: i.i.d. states uniform in [-1, 1]^n, Gaussian probing of std 1 on u, as
  :func:`adpkit.q_learning`).
- ``mode="online"`` (sample by sample): the plant is stepped one sample at a time under
  u_k = u_j(x_k) + e_k (probing e_k, states reset at random every ``reset_every`` steps, as
  :func:`adpkit.actor_critic`); each sample updates the critic's recursive least squares (a
  square-root information update, one QR per sample) of the Q-evaluation equation of u_j

      w^T (phi(z_k) - phi([x_{k+1}; u_j(x_{k+1})])) = r(x_k, u_k)

  (Bradtke, Ydstie & Barto 1994's adaptive policy iteration: exact for the off-policy probing);
  after ``period`` samples the actor is improved from dQ/du = 0 at the period's states. This is
  policy iteration, so the initial actor must stabilize the plant: the closed loop of the first
  period (the linear model [A B] fit to its data, and the actor's Jacobian at x_e) is checked
  first and a spectral radius >= 1 raises :class:`~adpkit.errors.NotStabilizingError`.
  Batches (chosen): with ``rng`` a sequence of B Generators or seeds, B independent online
  learners in one call (:class:`~adpkit.solvers.dhp.SolutionBatch`; learner b is the single
  call with ``rng[b]``, its probing and resets drawn in the same order): per sample one plant
  step on x (B, n), the bases with per-learner weights, and the B square-root information
  updates as one stacked QR; per period the B full-rank checks by one stacked SVD, the B
  triangular solves, the B actors' minimizations of Q in one pointwise Newton solve (each
  learner's box and grid seed, each stopped by its own rule) and their fits by one stacked
  SVD. Per learner, once: the initial actor's closed-loop check and the final closed-loop
  estimate. A learner that converges or fails leaves the batch with its own status. The
  one-learner online call is the batch of one.

LQR form (derived): for x' = A x + B u, a quadratic critic (``QuadraticBasis(n + m)``,
Q = z^T H z) and a linear actor (u = -K x), the batch form is the Q-function Riccati value
iteration H_{j+1} = blkdiag(Q, R) + [A B; -K_j A, -K_j B]^T H_j [A B; -K_j A, -K_j B],
K_j = H_uu^{-1} H_ux, and the online form is Q-learning policy iteration (Bradtke et al.): both
reach the DARE solution, P = [I; -K]^T H [I; -K]; the result carries ``H``, ``P`` and ``K``.

Status (:class:`~adpkit.Solution` contract): SUCCESS when the largest change of w is
<= tol * max(1, max |w|) (batch: between iterations; online: between policy periods) and the
checks pass: the Bellman residual on the data is finite; V(x) = Q(x, u(x)) >= -1e-8 max(1, max V)
on the data's states (else INACCURATE); and the closed loop, estimated model-free from the last
batch (the linear model [A B] fit to it by least squares, with the actor's Jacobian at x_e; exact
for a linear plant, the best linear model of the batch otherwise), has spectral radius < 1 (else
NOT_STABILIZING). A rank-deficient regressor (no probing: u a function of x) is NOT_EXCITED
(:class:`~adpkit.errors.InsufficientExcitationError` with ``throw=True``).

Shapes: transitions x (N, n), u (N, m); phi (N, L) on z (N, n + m); W_A (L_A, m).
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any, Literal, cast, overload

import numpy as np
import scipy.linalg as sla

from adpkit._linalg import (
    as_generator,
    full_rank_lstsq,
    full_rank_pinv,
    full_rank_rows,
    sqrt_information_update,
)
from adpkit._typing import ArrayLike, FloatArray
from adpkit._validation import check_option
from adpkit.bases.base import Basis
from adpkit.errors import (
    DivergenceError,
    InsufficientExcitationError,
    InvalidParameterError,
    NotStabilizingError,
    ShapeError,
)
from adpkit.options import option, resolve_options
from adpkit.oracles.riccati import spectral_radius
from adpkit.solution import Solution, Status, finish, status_of
from adpkit.solvers.dhp import (
    SolutionBatch,
    _batch_weights,
    _bounded,
    _generators,
    _initial_states,
    _learner_boxes,
    _LearnerStops,
    _per_learner,
    _solution_batch,
    _step_batch,
    linear_map,
    quadratic_P,
)
from adpkit.solvers.hdp import (
    VALUE_SIGN_RTOL,
    _ActorBoxOptions,
    _ActorPolicy,
    _box_newton,
    _equilibrium,
    _initial,
    _u_box,
)
from adpkit.solvers.lqr import Exploration, Transitions, closed_loop_estimate, collect_transitions
from adpkit.systems.base import DiscreteTimeSystem

__all__ = ["ADHDPOptions", "ADHDPSolution", "adhdp"]

Mode = Literal["batch", "online"]
_EXCITE = "the data are not persistently exciting (add probing noise to u or state resets)"


@dataclass(frozen=True)
class ADHDPOptions(_ActorBoxOptions):
    """Options of :func:`adhdp`.

    Attributes
    ----------
    max_iter : batch: value iterations; online: policy periods.
    tol : relative stopping rule on the critic weights.
    n_samples : batch form with data collection: transitions measured (default 4 L, L the
        critic's features; chosen).
    period : online: samples per policy period (default 4 L; chosen).
    exploration : how data are excited (an :class:`~adpkit.solvers.lqr.Exploration`); default
        batch: i.i.d. states in [-1, 1]^n with probing std 1; online: resets every 10 steps,
        probing std 1.
    u_bounds : (low, high) box of the actor's pointwise minimization (default +-4 max |x| of
        the states it is solved at, as HDP).
    n_grid : grid points of the m = 1 seed search of the minimization (0: none; 1 refused).
    newton_iter : Newton iterations of the minimization.
    divergence_bound : measured states beyond this (or NaN) end the run with DIVERGED.
    value_bound : critic or actor weights beyond this (or NaN) end the run with DIVERGED.
    rank_rtol : the full-rank rule's cut-off (:mod:`adpkit._linalg`; None: max(N, L) eps).
    rls_init : online: the square-root information prior of each period is I / sqrt(rls_init)
        around the previous weights (a weak pull; 1e12 default).
    """

    max_iter: int = option(1000, ge=1)
    tol: float = option(1e-11, gt=0)
    n_samples: int | None = option(None, ge=1)
    period: int | None = option(None, ge=1)
    exploration: Exploration | None = None
    newton_iter: int = option(30, ge=1)
    divergence_bound: float = option(1e6, gt=0)
    rank_rtol: float | None = option(None, gt=0, lt=1)
    rls_init: float = option(1e12, gt=0)
    value_bound: float = option(1e12, gt=0)


@dataclass(frozen=True, eq=False)
class ADHDPSolution(_ActorPolicy, Solution):
    """Outcome of :func:`adhdp` (an :class:`adpkit.Solution`).

    Attributes
    ----------
    W_Q : (L,) critic weights, Q(x, u) = W_Q^T phi([x; u])
    W_A : (L_A, m) actor weights, u(x) = W_A^T sigma(x)
    W_Q_history, W_A_history : (n_iter + 1, ...), from the initial weights
    critic_basis, actor_basis : the bases the weights belong to
    mode : ``"batch"`` or ``"online"``
    n_samples : transitions used (measured, or given)
    H, P, K : LQR form only (quadratic critic, linear actor): Q = z^T H z, V = x^T P x with
        P = [I; -K]^T H [I; -K], u = -K x; None otherwise
    options : the :class:`ADHDPOptions` used
    stats : ``bellman_residual`` (max abs residual of the last critic equation on its data),
        ``final_change``, ``min_value`` (min Q(x, u(x)) on the data's states),
        ``spectral_radius`` and ``spectral_radius_of``, ``critic_condition`` (per iteration
        or period), ``actor_condition``, ``actor_fit_residual``, ``newton_iterations``
    """

    W_Q: FloatArray
    W_A: FloatArray
    W_Q_history: FloatArray
    W_A_history: FloatArray
    critic_basis: Basis
    actor_basis: Basis
    mode: str
    n_samples: int
    options: ADHDPOptions
    H: FloatArray | None = None
    P: FloatArray | None = None
    K: FloatArray | None = None

    def q_value(self, x: ArrayLike, u: ArrayLike) -> FloatArray:
        """Q(x, u) = W_Q^T phi([x; u]), batched: (..., n), (..., m) -> (...)."""
        return _q(self.critic_basis, self.W_Q, np.asarray(x, float), np.asarray(u, float))

    def value(self, x: ArrayLike, t: float | None = None) -> FloatArray:
        """V(x) = Q(x, u(x)), batched: x (..., n) -> (...)."""
        x = np.asarray(x, dtype=float)
        return self.q_value(x, self.policy(x))


def _z(x: FloatArray, u: FloatArray) -> FloatArray:
    shape = np.broadcast_shapes(x.shape[:-1], u.shape[:-1])
    return np.concatenate([np.broadcast_to(x, shape + x.shape[-1:]),
                           np.broadcast_to(u, shape + u.shape[-1:])], axis=-1)


def _q(basis: Basis, w: FloatArray, x: FloatArray, u: FloatArray) -> FloatArray:
    return basis(_z(x, u)) @ w


def _argmin_q(basis: Basis, w: FloatArray, X: FloatArray, U0: FloatArray, lo: FloatArray,
              hi: FloatArray, opts: ADHDPOptions, R_min: float,
              stops: _LearnerStops | None = None) -> tuple[FloatArray, int]:
    """Batched argmin_{lo <= u <= hi} Q_w(x, u) (module docstring); (minimizers, Newton its).

    HDP's pointwise Newton (:func:`adpkit.solvers.hdp._box_newton`) on dQ/du with the merit
    Q (slack 1e-14 |Q|), the m = 1 grid seed, and the stop at max |dQ/du| <= 1e-10 of its
    start.

    A batch of learners passes one critic and one box per point: w (N, L), lo and hi (N, m);
    the m = 1 grid seed is then taken here, over each point's own box, with the rule of
    :func:`~adpkit.solvers.hdp._box_newton` (the best grid point where it beats U0), and
    ``stops`` stops each learner by its own rule (:class:`~adpkit.solvers.dhp._LearnerStops`).
    """
    n = X.shape[1]
    rows = w.ndim == 2

    def J(U: FloatArray) -> FloatArray:
        Phi = basis(_z(X, U))
        return np.einsum("nl,nl->n", Phi, w) if rows else Phi @ w

    def grad(U: FloatArray) -> FloatArray:  # dQ/du = dphi/du^T w
        return np.asarray(np.einsum("nlj,nl->nj" if rows else "nlj,l->nj",
                                    basis.jacobian(_z(X, U))[..., n:], w), dtype=float)

    def linearize(U: FloatArray, Ju: FloatArray, _: FloatArray | None
                  ) -> tuple[FloatArray, FloatArray]:
        return grad(U), 1e-14 * np.abs(Ju)

    n_grid = opts.n_grid
    if lo.ndim == 2:
        U0 = np.clip(U0, lo, hi)
        if U0.shape[1] == 1 and n_grid >= 2:
            grid = np.linspace(lo[:, 0], hi[:, 0], n_grid, axis=1)  # (N, n_grid)
            fg = np.einsum("ngl,nl->ng", basis(_z(X[:, None, :], grid[:, :, None])), w)
            best = np.argmin(fg, axis=1)
            pick = np.arange(X.shape[0])
            better = fg[pick, best] < J(U0)
            U0[better, 0] = grid[pick, best][better]
        n_grid = 0
    U, _, _, done = _box_newton(
        U0, lo, hi, lambda U: (J(U), None), grad,
        linearize if stops is None else stops.wrap(linearize), R_min=R_min,
        newton_iter=opts.newton_iter, n_grid=n_grid,
        grid_merit=lambda grid: basis(_z(X[:, None, :], grid[None, :, None])) @ w,
        stop_size=(lambda g, Ju: float(np.max(np.abs(g)))) if stops is None
        else stops.stop_size)
    return U, done


def _linear_gain(actor: Basis, W_A: FloatArray, x_e: FloatArray) -> FloatArray:
    """K = -du/dx at x_e (m, n): the actor's linearization (u ~ -K (x - x_e))."""
    return np.asarray(-np.einsum("lm,li->mi", W_A, actor.jacobian(x_e)), dtype=float)


@overload
def adhdp(system: DiscreteTimeSystem | None, cost: Any, critic_basis: Basis, actor_basis: Basis,
          *, mode: Mode = ..., rng: np.random.Generator | int | None = ...,
          data: Transitions | None = ..., W_A0: ArrayLike | None = ...,
          x0: ArrayLike | None = ..., equilibrium: ArrayLike | None = ...,
          options: ADHDPOptions | None = ..., throw: bool = ...,
          **option_keywords: Any) -> ADHDPSolution: ...


@overload
def adhdp(system: DiscreteTimeSystem | None, cost: Any, critic_basis: Basis, actor_basis: Basis,
          *, mode: Mode = ..., rng: Sequence[np.random.Generator | int] | np.ndarray,
          data: Transitions | None = ..., W_A0: ArrayLike | None = ...,
          x0: ArrayLike | None = ..., equilibrium: ArrayLike | None = ...,
          options: ADHDPOptions | None = ..., throw: bool = ...,
          **option_keywords: Any) -> SolutionBatch: ...


def adhdp(
    system: DiscreteTimeSystem | None,
    cost: Any,
    critic_basis: Basis,
    actor_basis: Basis,
    *,
    mode: Mode = "batch",
    rng: np.random.Generator | int | Sequence[np.random.Generator | int] | np.ndarray | None
    = None,
    data: Transitions | None = None,
    W_A0: ArrayLike | None = None,
    x0: ArrayLike | None = None,
    equilibrium: ArrayLike | None = None,
    options: ADHDPOptions | None = None,
    throw: bool = True,
    **option_keywords: Any,
) -> ADHDPSolution | SolutionBatch:
    """Action-dependent HDP: Q(x, u) from transitions, the actor from dQ/du = 0 (module doc).

    Parameters
    ----------
    system : the plant, only stepped (``system.step``); may be None in batch mode with
        ``data``.
    cost : running cost with ``stage``, ``n_states``, ``n_inputs`` and ``R``:
        :class:`~adpkit.QuadraticCost` or :class:`~adpkit.TanhSaturatedCost`.
    critic_basis : phi on z = [x; u], ``n_inputs == n + m`` (``QuadraticBasis(n + m)``: LQR
        form).
    actor_basis : sigma on x, ``n_inputs == n`` (``PolynomialBasis(n, (1,))``: linear actor).
    mode : ``"batch"`` (value iteration on one batch) or ``"online"`` (sample-by-sample
        critic, policy periods).
    rng : numpy Generator or int seed; required whenever data are collected. Online mode
        also takes a sequence of B of them (a list, a tuple or a 1-D array of seeds): B
        independent learners in one vectorized call, learner b the single call with
        ``rng[b]`` (module docstring, "Batches").
    data : batch mode: the transitions to learn from (then nothing is measured).
    W_A0 : initial actor weights (L_A, m) (default 0): the behaviour policy of the batch
        collection, and in online mode the initial policy, which must be stabilizing; for a
        batch also one per learner, (B, L_A, m).
    x0 : online mode: the first state (n,) (default: drawn as the resets are); for a batch
        (n,) shared or (B, n), one per learner.
    equilibrium : x_e (default 0), where the actor is linearized for the closed-loop check.
    options : an :class:`ADHDPOptions`; its fields may also be given as keywords.
    throw : raise the error of a failed status and warn on MAX_ITER (True), or return it.

    Returns
    -------
    ADHDPSolution, or for a sequence ``rng`` a :class:`~adpkit.solvers.dhp.SolutionBatch` of
    B of them (its status: SUCCESS when all succeed; ``throw=False`` keeps every learner's
    result when some fail).

    Raises
    ------
    ShapeError
        Bases, data or weights that do not match the cost's n and m.
    InvalidParameterError
        A bad option, mode, cost, a missing ``rng`` or system.
    InsufficientExcitationError
        (``throw=True``) Rank-deficient data (e.g. no probing noise).
    NotStabilizingError
        (``throw=True``) Online mode: a non-stabilizing initial actor; any mode: a final
        policy whose estimated closed loop is unstable.
    DivergenceError
        (``throw=True``) States or weights beyond ``divergence_bound``.

    Examples
    --------
    Offline example 1 of the seeds, model free, quadratic Q and linear actor: the DARE.

    >>> import numpy as np, adpkit
    >>> system = adpkit.DiscreteLinearSystem([[0.3, -0.8], [0.8, 1.8]], [[0.0], [-1.0]])
    >>> cost = adpkit.QuadraticCost(np.eye(2), 1.0)
    >>> sol = adhdp(system, cost, adpkit.QuadraticBasis(3), adpkit.PolynomialBasis(2, (1,)),
    ...             rng=0)
    >>> P = adpkit.oracles.dare(system.A, system.B, cost.Q, cost.R).P
    >>> sol.status.name, bool(np.allclose(sol.P, P, rtol=1e-8))
    ('SUCCESS', True)
    """
    check_option("mode", mode, ("batch", "online"))
    opts = resolve_options(ADHDPOptions, options, option_keywords)
    for attr in ("stage", "n_states", "n_inputs", "R"):
        if not hasattr(cost, attr):
            raise InvalidParameterError(
                f"cost must be a QuadraticCost or TanhSaturatedCost (with {attr}), got "
                f"{type(cost).__name__}")
    n, m = int(cost.n_states), int(cost.n_inputs)
    if system is not None:
        if not isinstance(system, DiscreteTimeSystem):
            raise InvalidParameterError(
                f"system must be a DiscreteTimeSystem (it is only stepped), got "
                f"{type(system).__name__}")
        if (system.n_states, system.n_inputs) != (n, m):
            raise ShapeError(f"cost is for (n, m) = ({n}, {m}) but the system has "
                             f"({system.n_states}, {system.n_inputs})")
    elif mode == "online" or data is None:
        raise InvalidParameterError(
            "system is None: give the plant to step (online mode, or batch data collection), "
            "or data= in batch mode")
    if data is not None:
        if mode == "online":
            raise InvalidParameterError("data= is for mode='batch'; online mode measures")
        if not isinstance(data, Transitions):
            raise InvalidParameterError(f"data must be Transitions, got {type(data).__name__}")
        if data.x.shape[1] != n or data.u.shape[1] != m:
            raise ShapeError(f"data have n = {data.x.shape[1]}, m = {data.u.shape[1]} but the "
                             f"cost has n = {n}, m = {m}")
    for name, basis, want in (("critic_basis", critic_basis, n + m),
                              ("actor_basis", actor_basis, n)):
        if not isinstance(basis, Basis):
            raise InvalidParameterError(f"{name} must be a Basis, got {type(basis).__name__}")
        if basis.n_inputs != want:
            raise ShapeError(f"{name} must take {want} inputs "
                             f"({'z = [x; u]' if want == n + m else 'x'}), got "
                             f"{basis.n_inputs}")
    x_e = _equilibrium(equilibrium, n)
    La = actor_basis.n_features
    if x0 is not None and mode != "online":
        raise InvalidParameterError("x0 is for mode='online'; batch mode draws i.i.d. states")
    gens = _generators(rng)
    if gens is not None:
        if mode != "online" or system is None:
            raise InvalidParameterError(
                "rng as a sequence (a batch of independent learners) is for mode='online'; "
                "batch mode learns from one data set: pass one Generator or seed")
        B = len(gens)
        W_Ab = _batch_weights("W_A0", W_A0, B, (La, m))
        return finish(_online_batch(system, cost, critic_basis, actor_basis, x_e, opts, W_Ab,
                                    gens, _initial_states(x0, B, n)), throw)
    x_first = _initial_states(x0, None, n)
    W_A = _initial("W_A0", W_A0, (La, m), np.zeros((La, m)))
    gen = None
    if data is None:
        if rng is None:
            raise InvalidParameterError(
                "rng is required when adhdp measures data (online mode, or batch without "
                "data=): pass a numpy Generator or an int seed; nothing is seeded silently")
        gen = as_generator(rng)
    if mode == "online" and system is not None and gen is not None:
        # one learner: the batch of one (the same arithmetic), unwrapped
        batch = _online_batch(system, cost, critic_basis, actor_basis, x_e, opts, W_A[None],
                              [gen], None if x_first is None else x_first[None])
        return finish(cast(ADHDPSolution, batch[0]), throw)
    run = _Run(system, cost, critic_basis, actor_basis, x_e, opts, W_A, mode, x_first)
    try:
        converged = run.batch(data, gen)
    except (DivergenceError, InsufficientExcitationError, NotStabilizingError) as exc:
        if throw:
            raise
        return run.solution(status_of(exc) or Status.DIVERGED, f"adhdp ({mode}): {exc}")
    return finish(run.verdict(converged), throw)


@dataclass(eq=False)
class _Run:
    """The state of one :func:`adhdp` run (weights, histories, last data, stats)."""

    system: DiscreteTimeSystem | None
    cost: Any
    critic: Basis
    actor: Basis
    x_e: FloatArray
    opts: ADHDPOptions
    W_A: FloatArray
    mode: str
    x0: FloatArray | None = None

    def __post_init__(self) -> None:
        self.n, self.m = int(self.cost.n_states), int(self.cost.n_inputs)
        self.w = np.zeros(self.critic.n_features)
        self.hist_Q = [self.w.copy()]
        self.hist_A = [self.W_A.copy()]
        self.n_samples = 0
        self.data: Transitions | None = None
        self.R_min = float(np.linalg.eigvalsh(np.atleast_2d(self.cost.R))[0])
        self.stats: dict[str, Any] = {"critic_condition": [], "actor_condition": float("nan"),
                                      "final_change": float("nan"), "newton_iterations": 0,
                                      "actor_fit_residual": float("nan")}

    # ------------------------------------------------------------------ pieces
    def improve(self, states: FloatArray) -> None:
        """Actor: least-squares fit of argmin_u Q_w(x, u) at ``states`` (dQ/du = 0)."""
        lo, hi = _u_box(self.opts.u_bounds, states, self.m, self.cost)
        Sig = self.actor(states)
        U_star, its = _argmin_q(self.critic, self.w, states, Sig @ self.W_A, lo, hi,
                                self.opts, self.R_min)
        self.stats["newton_iterations"] += its
        fit = full_rank_lstsq(Sig, U_star, what="adhdp actor least squares (dQ/du = 0)",
                              rtol=self.opts.rank_rtol,
                              hint="the states do not excite every actor feature")
        self.stats["actor_condition"] = fit.condition
        W = np.asarray(fit.w, dtype=float).reshape(self.W_A.shape)
        self.stats["actor_fit_residual"] = float(np.max(np.abs(Sig @ W - U_star)))
        self.W_A = W

    def next_features(self, data: Transitions) -> FloatArray:
        """phi([x_{k+1}; u(x_{k+1})]) under the current actor."""
        return self.critic(_z(data.x_next, self.actor(data.x_next) @ self.W_A))

    def record(self, w: FloatArray, i: int) -> bool:
        big = max(float(np.max(np.abs(w))), float(np.max(np.abs(self.W_A))))
        if not (np.all(np.isfinite(w)) and np.all(np.isfinite(self.W_A))) \
                or big > self.opts.value_bound:
            raise DivergenceError(
                f"the weights diverged at iteration {i}: max |w| = {big:.3g} (bound "
                f"{self.opts.value_bound:g})")
        change = float(np.max(np.abs(w - self.w)))
        self.stats["final_change"] = change
        self.w = w
        self.hist_Q.append(w.copy())
        self.hist_A.append(self.W_A.copy())
        return change <= self.opts.tol * max(1.0, float(np.max(np.abs(w))))

    # ------------------------------------------------------------------ forms
    def batch(self, data: Transitions | None, gen: np.random.Generator | None) -> bool:
        o = self.opts
        if data is None:
            if self.system is None or gen is None:  # adhdp() refuses this before
                raise InvalidParameterError("adhdp batch mode needs data= or a system and rng")
            N = o.n_samples if o.n_samples is not None else 4 * self.critic.n_features
            W0 = self.W_A.copy()
            data = collect_transitions(
                self.system, lambda x: self.actor(x) @ W0, N, gen,
                o.exploration or Exploration(probe_std=1.0),
                divergence_bound=o.divergence_bound)
        self.data, self.n_samples = data, data.n_samples
        Phi = self.critic(_z(data.x, data.u))
        Phi_pinv, cond = full_rank_pinv(Phi, what="adhdp critic least squares",
                                        rtol=o.rank_rtol, hint=_EXCITE)
        self.stats["critic_condition"] = cond
        r = self.cost.stage(data.x, data.u)
        states = np.concatenate([data.x, data.x_next])
        for i in range(1, o.max_iter + 1):
            if i > 1:  # Q_0 = 0 has no minimizer: the first target is r itself
                self.improve(states)
            if self.record(Phi_pinv @ (r + self.next_features(data) @ self.w), i):
                return True
        return False

    def value_on(self, x: FloatArray, w: FloatArray) -> FloatArray:
        return _q(self.critic, w, x, self.actor(x) @ self.W_A)

    def _check_initial(self, data: Transitions) -> None:
        """The initial actor's closed loop, model free (module docstring)."""
        K = _linear_gain(self.actor, self.W_A, self.x_e)
        M, _ = closed_loop_estimate(data, K, rank_rtol=self.opts.rank_rtol)
        rho = spectral_radius(M)
        if rho >= 1.0:
            raise NotStabilizingError(
                f"the initial actor W_A0 is not stabilizing: the closed loop estimated from the "
                f"first period's data ([A B] fit by least squares, the actor's gain at x_e) has "
                f"spectral radius {rho:.6g} (>= 1); online ADHDP is policy iteration and needs "
                "an admissible initial policy (or use mode='batch', value iteration)")

    # ------------------------------------------------------------------ result
    def solution(self, status: Status, message: str) -> ADHDPSolution:
        w, W_A = self.hist_Q[-1], self.hist_A[-1]
        H = quadratic_P(self.critic, w)
        E = linear_map(self.actor)
        P = K = None
        if H is not None and E is not None:
            K = -(W_A.T @ E)
            T = np.vstack([np.eye(self.n), -K])
            P = T.T @ H @ T
            P = 0.5 * (P + P.T)
        else:
            H = None
        stats = dict(self.stats)
        if isinstance(stats["critic_condition"], list):
            stats["critic_condition"] = np.array(stats["critic_condition"])
        return ADHDPSolution(
            W_Q=w, W_A=W_A, W_Q_history=np.array(self.hist_Q), W_A_history=np.array(self.hist_A),
            critic_basis=self.critic, actor_basis=self.actor, mode=self.mode,
            n_samples=self.n_samples, options=self.opts, H=H, P=P, K=K, status=status,
            message=message, n_iter=len(self.hist_Q) - 1, stats=stats)

    def verdict(self, converged: bool) -> ADHDPSolution:
        data = self.data
        if data is None:  # every form measures or is given a batch before it returns
            raise InvalidParameterError("adhdp ended without data")
        st = self.stats
        if self.mode == "batch":
            Phi = self.critic(_z(data.x, data.u))
            res = Phi @ self.w - self.cost.stage(data.x, data.u) - self.next_features(data) @ self.w
        else:
            Dphi = self.critic(_z(data.x, data.u)) - self.next_features(data)
            res = Dphi @ self.w - self.cost.stage(data.x, data.u)
        st["bellman_residual"] = float(np.max(np.abs(res)))
        V = self.value_on(np.concatenate([data.x, data.x_next]), self.w)
        st["min_value"] = float(np.min(V))
        self.closed_loop_stats(data)
        return self.decide(converged, V)

    def closed_loop_stats(self, data: Transitions) -> None:
        """``spectral_radius`` of the closed loop estimated model-free from ``data``."""
        st = self.stats
        K = _linear_gain(self.actor, self.W_A, self.x_e)
        try:
            M, cond = closed_loop_estimate(data, K, rank_rtol=self.opts.rank_rtol)
            st["spectral_radius"] = spectral_radius(M)
            st["condition_closed_loop"] = cond
        except InsufficientExcitationError:
            st["spectral_radius"] = float("nan")
        st["spectral_radius_of"] = ("A_hat - B_hat K, [A_hat B_hat] fit to the last batch, K the "
                                    "actor's gain at x_e")

    def decide(self, converged: bool, V: FloatArray) -> ADHDPSolution:
        """The status of a finished run from ``stats`` and V on the data's states."""
        what = f"adhdp ({self.mode})"
        st = self.stats
        n_iter = len(self.hist_Q) - 1
        if not converged:
            return self.solution(Status.MAX_ITER, (
                f"{what} not converged after {n_iter} iterations: max |dw| = "
                f"{st['final_change']:.3g} > tol {self.opts.tol:g} (relative)"))
        done = (f"{what} converged after {n_iter} iterations (max |dw| = "
                f"{st['final_change']:.3g}); estimated closed-loop spectral radius "
                f"{st['spectral_radius']:.6g}")
        if not np.isfinite(st["bellman_residual"]):
            return self.solution(Status.INACCURATE, f"{done}, but the Bellman residual is not "
                                 "finite")
        v_max = float(np.max(V))
        if not st["min_value"] >= -VALUE_SIGN_RTOL * max(1.0, v_max):
            return self.solution(Status.INACCURATE, (
                f"{done}, but V(x) = Q(x, u(x)) is negative on the data (min "
                f"{st['min_value']:.3g}, max {v_max:.3g}) although the cost is >= 0"))
        if not st["spectral_radius"] < 1.0:
            return self.solution(Status.NOT_STABILIZING, (
                f"{done} (not < 1, or not estimable): the final policy is not stabilizing"))
        return self.solution(Status.SUCCESS, done)


def _online_batch(system: DiscreteTimeSystem, cost: Any, critic: Basis, actor: Basis,
                  x_e: FloatArray, opts: ADHDPOptions, W_A: FloatArray,
                  gens: list[np.random.Generator], x0: FloatArray | None) -> SolutionBatch:
    """``mode="online"`` for B independent learners at once (module docstring, "Batches").

    The one-learner online call is this function with B = 1. Learner b draws its probing and
    resets from ``gens[b]`` in the order of a single learner; the plant step, the bases, the B
    square-root information updates (one stacked QR per sample), the full-rank checks, the
    triangular solves and the actor's minimization and least squares are each one call over the
    active learners. A learner leaves the batch when it converges or fails. Per learner (not
    per sample): the initial actor's closed-loop check and the final closed-loop estimate
    (:func:`~adpkit.solvers.lqr.closed_loop_estimate`).
    """
    B, n, m = len(gens), int(cost.n_states), int(cost.n_inputs)
    L, La = critic.n_features, actor.n_features
    runs = [_Run(system, cost, critic, actor, x_e, opts, W_A[b].copy(), "online")
            for b in range(B)]
    ex = opts.exploration or Exploration(reset_every=10, probe_std=1.0)
    T = opts.period if opts.period is not None else 4 * L
    s = float(ex.state_scale)
    R_min = runs[0].R_min

    def draw(g: np.random.Generator) -> FloatArray:
        if ex.state_distribution == "uniform":
            return g.uniform(-s, s, n)
        return s * g.standard_normal(n)

    w = np.zeros((B, L))
    active, converged = np.ones(B, dtype=bool), np.zeros(B, dtype=bool)
    failed: dict[int, tuple[Status, str]] = {}

    def fail(i: int, why: Status, text: str) -> None:
        failed[i] = (why, f"adhdp (online): {text}")
        active[i] = False

    x = np.stack([draw(g) for g in gens]) if x0 is None else x0.copy()
    step = 0
    for j in range(opts.max_iter):
        if not active.any():
            break
        # the prior of each period around the learner's weights (sqrt_information_prior)
        Rz = np.zeros((B, L + 1, L + 1))
        Rz[:, :L, :L] = np.eye(L) / np.sqrt(opts.rls_init)
        Rz[:, :L, L] = (Rz[:, :L, :L] @ w[..., None])[..., 0]
        X, U, Xn = np.zeros((B, T, n)), np.zeros((B, T, m)), np.zeros((B, T, n))
        for k in range(T):
            a = np.flatnonzero(active)
            if not a.size:
                break
            xk = x[a]
            probe = np.stack([gens[i].standard_normal(m) for i in a])
            u = _per_learner(actor(xk), W_A[a]) + ex.probe_std * probe
            a, xk, u, x_next = _step_batch(
                system, a, xk, u, opts.divergence_bound, fail,
                f"online data diverged in period {j}: max |x| = {{:.3g}} > divergence_bound "
                f"{opts.divergence_bound:g} (is the actor stabilizing?)")
            if not a.size:
                break
            X[a, k], U[a, k], Xn[a, k] = xk, u, x_next
            z_next = _z(x_next, _per_learner(actor(x_next), W_A[a]))
            Rz_a = Rz[a]
            sqrt_information_update(Rz_a, critic(_z(xk, u)) - critic(z_next),
                                    cost.stage(xk, u))
            Rz[a] = Rz_a
            step += 1
            if step % ex.reset_every == 0:
                for i in a:
                    x[i] = draw(gens[i])
            else:
                x[a] = x_next
        a = np.flatnonzero(active)
        if not a.size:
            break
        for i in a:
            runs[i].data = period = Transitions(X[i], U[i], Xn[i])
            runs[i].n_samples += T
            if j == 0:
                try:
                    runs[i]._check_initial(period)
                except (NotStabilizingError, InsufficientExcitationError) as exc:
                    fail(int(i), status_of(exc) or Status.NOT_STABILIZING, str(exc))
        a = np.flatnonzero(active)
        if not a.size:
            break
        Xa, Ua, Xna = X[a].reshape(-1, n), U[a].reshape(-1, m), Xn[a].reshape(-1, n)
        Dphi = critic(_z(Xa, Ua)) - critic(_z(Xna, _per_learner(actor(Xna), W_A[a])))
        fit = full_rank_rows(Dphi.reshape(a.size, T, L), None, rtol=opts.rank_rtol,
                              hint=_EXCITE,
                              what=f"adhdp online period {j}: the Q-evaluation regressor")
        for idx, text in fit.errors.items():
            fail(int(a[idx]), Status.NOT_EXCITED, text)
        for ix in np.flatnonzero(fit.ok):
            runs[a[ix]].stats["critic_condition"].append(float(fit.condition[ix]))
        keep = fit.ok
        a = a[keep]
        if not a.size:
            continue
        w_new = sla.solve_triangular(Rz[a, :L, :L], Rz[a, :L, L:])[..., 0]
        Xa = X[a].reshape(-1, n)
        Pv = np.einsum("nl,nl->n", critic(_z(Xa, _per_learner(actor(Xa), W_A[a]))),
                       np.repeat(w_new, T, axis=0)).reshape(a.size, T)
        neg = np.min(Pv, axis=1) < -VALUE_SIGN_RTOL * np.maximum(1.0, np.max(Pv, axis=1))
        for ix in np.flatnonzero(neg):
            fail(int(a[ix]), Status.NOT_STABILIZING, (
                f"adhdp online period {j}: the evaluated Q gives V(x) = Q(x, u(x)) < 0 "
                f"(min {np.min(Pv[ix]):.3g}) on the period's states, so the actor of this "
                "period is not stabilizing (policy iteration needs a stabilizing W_A0)"))
        a, w_new = a[~neg], w_new[~neg]
        # _Run.record per learner: the divergence check, the change, the stopping rule
        big = np.maximum(np.max(np.abs(w_new), axis=1), np.max(np.abs(W_A[a]), axis=(1, 2)))
        keep = _bounded(a, big, opts.value_bound, fail,
                        f"the weights diverged at iteration {j + 1}: max |w| = {{:.3g}} (bound "
                        f"{opts.value_bound:g})")
        a, w_new = a[keep], w_new[keep]
        if not a.size:
            continue
        change = np.max(np.abs(w_new - w[a]), axis=1)
        done = change <= opts.tol * np.maximum(1.0, np.max(np.abs(w_new), axis=1))
        w[a] = w_new
        for c, i in enumerate(a):
            r = runs[i]
            r.stats["final_change"] = float(change[c])
            r.w = w_new[c].copy()
            r.hist_Q.append(r.w.copy())
            r.hist_A.append(W_A[i].copy())
        # the actor from the new critics: dQ/du = 0 at the period's states (_Run.improve)
        states = np.concatenate([X[a], Xn[a]], axis=1)  # (A, 2T, n)
        lo, hi = _learner_boxes(opts.u_bounds, states, m, cost)
        Sf = states.reshape(-1, n)
        Sig = actor(Sf)
        stops = _LearnerStops(a.size, lambda g, Ju: np.max(np.abs(g), axis=1))
        U_star, _ = _argmin_q(critic, np.repeat(w_new, 2 * T, axis=0), Sf,
                              _per_learner(Sig, W_A[a]), lo, hi, opts, R_min, stops)
        afit = full_rank_rows(Sig.reshape(a.size, 2 * T, La),
                               U_star.reshape(a.size, 2 * T, m), rtol=opts.rank_rtol,
                               what="adhdp actor least squares (dQ/du = 0)",
                               hint="the states do not excite every actor feature")
        resid = np.max(np.abs(_per_learner(Sig, np.where(
            afit.ok[:, None, None], afit.w, 0.0)) - U_star).reshape(a.size, -1), axis=1)
        for c, i in enumerate(a):
            r = runs[i]
            r.stats["newton_iterations"] += int(stops.iterations[c])
            if not afit.ok[c]:
                fail(int(i), Status.NOT_EXCITED, afit.errors[c])
                continue
            r.stats["actor_condition"] = float(afit.condition[c])
            r.stats["actor_fit_residual"] = float(resid[c])
            W_A[i] = afit.w[c]
            r.W_A = W_A[i].copy()
            r.hist_A[-1] = r.W_A.copy()
            if done[c]:
                converged[i], active[i] = True, False
    return _batch_verdicts(runs, failed, converged, W_A, w, T)


def _batch_verdicts(runs: list[_Run], failed: dict[int, tuple[Status, str]],
                    converged: np.ndarray, W_A: FloatArray, w: FloatArray,
                    T: int) -> SolutionBatch:
    """:meth:`_Run.verdict` for the learners of a batch that did not fail: the Bellman
    residual and V on the last period's data stacked, the closed-loop estimate per learner."""
    C = [b for b in range(len(runs)) if b not in failed]
    learners: list[Solution] = []
    checks: dict[int, FloatArray] = {}
    if C:
        r0 = runs[0]
        n, m = r0.n, r0.m
        data = [d for b in C if (d := runs[b].data) is not None]
        if len(data) != len(C):  # every learner that did not fail measured a period
            raise InvalidParameterError("adhdp ended without data")
        Xa = np.stack([d.x for d in data]).reshape(-1, n)
        Ua = np.stack([d.u for d in data]).reshape(-1, m)
        Xna = np.stack([d.x_next for d in data]).reshape(-1, n)
        crit, act = r0.critic, r0.actor
        wr = np.repeat(w[C], T, axis=0)
        Dphi = crit(_z(Xa, Ua)) - crit(_z(Xna, _per_learner(act(Xna), W_A[C])))
        res = (np.einsum("nl,nl->n", Dphi, wr) - r0.cost.stage(Xa, Ua)).reshape(len(C), T)
        S = np.concatenate([Xa.reshape(len(C), T, n), Xna.reshape(len(C), T, n)], axis=1)
        Sf = S.reshape(-1, n)
        V = np.einsum("nl,nl->n", crit(_z(Sf, _per_learner(act(Sf), W_A[C]))),
                      np.repeat(w[C], 2 * T, axis=0)).reshape(len(C), 2 * T)
        for c, b in enumerate(C):
            runs[b].stats["bellman_residual"] = float(np.max(np.abs(res[c])))
            runs[b].stats["min_value"] = float(np.min(V[c]))
            checks[b] = V[c]
    for b, r in enumerate(runs):
        if b in failed:
            learners.append(r.solution(*failed[b]))
            continue
        if r.data is None:  # measured above
            raise InvalidParameterError("adhdp ended without data")
        r.closed_loop_stats(r.data)
        learners.append(r.decide(bool(converged[b]), checks[b]))
    return _solution_batch(learners, "adhdp (online)", {})
