"""Discrete-time LQR by ADP: policy iteration, value iteration, actor-critic TD, Q-learning.

Problem (S0-01, S0-02): x_{k+1} = A x_k + B u_k, r(x, u) = x^T Q x + u^T R u, u = -K x,
V(x) = x^T P x = p^T xbar(x), xbar = QuadraticBasis (n(n+1)/2 terms; p = [P11, 2P12, P22], n = 2).

Policy iteration (slides, eqs. 17-18), from an admissible K_0:
    evaluation   p_{j+1}^T (xbar(x_k) - xbar(x_{k+1})) = x_k^T (Q + K_j^T R K_j) x_k          (17)
    improvement  K_{j+1} = (R + B^T P_{j+1} B)^{-1} B^T P_{j+1} A                             (18)
Value iteration (eqs. 19-20), from P_0 = 0, any K_0:
    value update p_{j+1}^T xbar(x_k) = x_k^T (Q + K_j^T R K_j) x_k + p_j^T xbar(x_{k+1})      (19)
    improvement  K_{j+1} = (R + B^T P_{j+1} B)^{-1} B^T P_{j+1} A                             (20)
From data (``method="data"``) (17) and (19) are solved by batch least squares over measured
(x_k, u_k = -K_j x_k, x_{k+1}) and (18)/(20) use B only, with A x_k = x_{k+1} - B u_k taken from
the samples: K_{j+1} is the least-squares fit of K x_k = (R + B^T P B)^{-1} B^T P (x_{k+1} - B u_k).
Model based (``method="model"``): (17) is the Lyapunov equation P = (A-BK)^T P (A-BK) + Q + K^T R K
(Hewer 1971), (19) the Riccati difference equation (Lancaster & Rodman; HDP).

Actor-critic TD (slides 15-16, Fig. 1): the critic p is learned online by recursive least squares
on the TD residual e_k = r_k + p^T xbar(x_{k+1}) - p^T xbar(x_k) along trajectories; after each
policy period the actor u = -K x is refitted to the critic's greedy control with B only (as above).

Q-learning (Bradtke, Ydstie & Barto 1994; Lewis & Vrabie 2009): Q_K(x, u) = z^T H z, z = [x; u],
    evaluation   h^T (zbar(z_k) - zbar(z_{k+1})) = r(x_k, u_k),  z_{k+1} = [x_{k+1}; -K_j x_{k+1}]
    improvement  K_{j+1} = H_uu^{-1} H_ux,
with probing noise in u_k; it reads neither A nor B. Its regressor must have full rank
(n+m)(n+m+1)/2 (persistent excitation), else :class:`InsufficientExcitationError`.

Every solver converges to the DARE solution A^T P A - P + Q - A^T P B (R + B^T P B)^{-1} B^T P A = 0
(:func:`adpkit.oracles.dare`). Iteration stops when |P_{j+1} - P_j|_F <= tol |P_{j+1}|_F.

Histories: ``K_history[j]`` is the gain used in the j-th value step, ``P_history[j]`` the value it
produced (PI: the cost of K_j; VI: P_{j+1}); ``K_history`` has one entry more (the final K).
"""

from __future__ import annotations

import dataclasses
import warnings
from collections.abc import Callable, Mapping
from dataclasses import dataclass, field
from typing import Any, Literal

import numpy as np
import scipy.linalg as sla

from adpkit._typing import ArrayLike, FloatArray
from adpkit._validation import as_float_array, as_matrix, check_option, check_positive
from adpkit.bases import QuadraticBasis
from adpkit.costs import QuadraticCost
from adpkit.errors import (
    ConvergenceWarning,
    DivergenceError,
    InsufficientExcitationError,
    InvalidParameterError,
    NotStabilizingError,
    ShapeError,
    UnknownOptionError,
)
from adpkit.oracles.riccati import spectral_radius
from adpkit.systems.base import DiscreteTimeSystem
from adpkit.systems.linear import as_linear_dt

__all__ = [
    "Exploration",
    "LQROptions",
    "LQRResult",
    "Transitions",
    "actor_critic",
    "collect_transitions",
    "evaluate_policy_lstsq",
    "improve_policy_lstsq",
    "minimal_samples",
    "policy_iteration",
    "q_evaluate_lstsq",
    "q_learning",
    "relative_error",
    "value_iteration",
    "value_update_lstsq",
]

Method = Literal["model", "data"]
Policy = Callable[[FloatArray], FloatArray]


# ---------------------------------------------------------------------------------------------
# options, data, results
# ---------------------------------------------------------------------------------------------


@dataclass(frozen=True)
class Exploration:
    """How :func:`collect_transitions` excites a system.

    Parameters
    ----------
    reset_every : int
        1 (default for PI/VI/Q-learning): every sample starts from a fresh random state, so the
        data are i.i.d. one-step transitions (x_k, u_k, x_{k+1}); this excites every quadratic
        feature and never lets an unstable policy run away. ``R > 1``: trajectories of R steps,
        restarted from a fresh random state every R steps (S0-06 uses R = 10 for the online
        learners; the reset is an addition of the reconstruction, not in the source).
    state_scale : float
        Scale s of the random (re)set states: uniform in [-s, s]^n or normal with std s.
    state_distribution : {"uniform", "normal"}
    probe_std : float
        Standard deviation of the Gaussian probing noise added to u_k = policy(x_k). Zero for
        PI/VI/actor-critic (their evaluation equations (17), (19) are on-policy and would be
        biased by probing); Q-learning needs it (default 1.0 there) to excite the u-directions.
    """

    reset_every: int = 1
    state_scale: float = 1.0
    state_distribution: Literal["uniform", "normal"] = "uniform"
    probe_std: float = 0.0

    def __post_init__(self) -> None:
        if int(self.reset_every) < 1:
            raise InvalidParameterError(f"reset_every must be >= 1, got {self.reset_every}")
        check_positive("state_scale", self.state_scale)
        check_positive("probe_std", self.probe_std, allow_zero=True)
        check_option("state_distribution", self.state_distribution, ("uniform", "normal"))


@dataclass(frozen=True)
class LQROptions:
    """Options of every solver of this module.

    Parameters
    ----------
    max_iter : int
        Maximum number of policy/value iterations (actor-critic: policy periods).
    tol : float
        Stop when |P_{j+1} - P_j|_F <= tol |P_{j+1}|_F.
    samples_per_iter : int or None
        Samples collected per iteration for the data-driven solvers. None: twice the number of
        unknowns of the least-squares problem, 2 n(n+1)/2 (Q-learning 2 (n+m)(n+m+1)/2). The spec
        (S0-02) quotes 20 per iteration for example 1; it is not in the source's numbers.
    exploration : Exploration or None
        None: the solver's default (see :class:`Exploration`).
    rank_rtol : float
        A singular value of a least-squares regressor below ``rank_rtol`` times the largest counts
        as zero (persistent-excitation check).
    divergence_bound : float
        A collected state with max |x_i| beyond this stops the run with DivergenceError.
    value_bound : float
        A value matrix with max |P_ij| beyond this (or non-finite) stops the run with
        DivergenceError (e.g. VI on a non-stabilizable pair).
    rls_init : float
        Actor-critic only: initial RLS covariance sigma0 I at the start of each policy period.
    max_period_chunks : int
        Actor-critic only: a policy period is extended by further chunks of
        ``samples_per_iter`` samples until its TD regressor has full rank, at most this many
        chunks; then InsufficientExcitationError.
    """

    max_iter: int = 500
    tol: float = 1e-11
    samples_per_iter: int | None = None
    exploration: Exploration | None = None
    rank_rtol: float = 1e-8
    divergence_bound: float = 1e6
    value_bound: float = 1e12
    rls_init: float = 1e12
    max_period_chunks: int = 10

    def __post_init__(self) -> None:
        if int(self.max_iter) < 1:
            raise InvalidParameterError(f"max_iter must be >= 1, got {self.max_iter}")
        check_positive("tol", self.tol)
        if self.samples_per_iter is not None and int(self.samples_per_iter) < 1:
            raise InvalidParameterError(
                f"samples_per_iter must be >= 1 or None, got {self.samples_per_iter}"
            )
        if self.exploration is not None and not isinstance(self.exploration, Exploration):
            raise InvalidParameterError(
                f"exploration must be an Exploration or None, got {type(self.exploration).__name__}"
            )
        check_positive("rank_rtol", self.rank_rtol)
        check_positive("divergence_bound", self.divergence_bound)
        check_positive("value_bound", self.value_bound)
        check_positive("rls_init", self.rls_init)
        if int(self.max_period_chunks) < 1:
            raise InvalidParameterError(
                f"max_period_chunks must be >= 1, got {self.max_period_chunks}"
            )


@dataclass(frozen=True, eq=False)
class Transitions:
    """A batch of measured transitions (x_k, u_k, x_{k+1}), each of shape (N, n) / (N, m).

    Construction validates shapes and finiteness (NaN/inf -> :class:`NonFiniteError`).
    """

    x: FloatArray
    u: FloatArray
    x_next: FloatArray

    def __post_init__(self) -> None:
        x = as_float_array("x", self.x, ndim=2)
        u = as_float_array("u", self.u, ndim=2)
        xn = as_float_array("x_next", self.x_next, ndim=2)
        if u.shape[0] != x.shape[0] or xn.shape != x.shape:
            raise ShapeError(
                f"transitions must have x (N, n), u (N, m), x_next (N, n); got x {x.shape}, "
                f"u {u.shape}, x_next {xn.shape}"
            )
        object.__setattr__(self, "x", x)
        object.__setattr__(self, "u", u)
        object.__setattr__(self, "x_next", xn)

    @property
    def n_samples(self) -> int:
        return int(self.x.shape[0])


@dataclass(frozen=True, eq=False)
class LQRResult:
    """Outcome of a DT LQR solver (u = -K x, V(x) = x^T P x).

    Attributes
    ----------
    P : (n, n) final value matrix
    K : (m, n) final gain
    converged : whether |P_{j+1} - P_j|_F <= tol |P_{j+1}|_F was met
    n_iter : number of value steps (evaluations / updates) performed
    n_samples : number of system steps measured (0 for model-based)
    P_history : (n_iter, n, n), the value produced by each step
    K_history : (n_iter + 1, m, n), K_0 and every improved gain
    message : what happened
    algorithm : "policy_iteration", "value_iteration", "actor_critic" or "q_learning"
    method : "model" or "data"
    H : ((n+m), (n+m)) final Q-function matrix (Q-learning only)
    options : the options used
    """

    P: FloatArray
    K: FloatArray
    converged: bool
    n_iter: int
    n_samples: int
    P_history: FloatArray
    K_history: FloatArray
    message: str
    algorithm: str
    method: str
    H: FloatArray | None = None
    options: LQROptions = field(default_factory=LQROptions)


def _options(options: LQROptions | Mapping[str, Any] | None) -> LQROptions:
    if options is None:
        return LQROptions()
    if isinstance(options, LQROptions):
        return options
    if isinstance(options, Mapping):
        valid = [f.name for f in dataclasses.fields(LQROptions)]
        unknown = [k for k in options if k not in valid]
        if unknown:
            raise UnknownOptionError(
                f"unknown option(s) {', '.join(map(repr, unknown))}; valid options are: "
                f"{', '.join(valid)}"
            )
        return LQROptions(**options)
    raise InvalidParameterError(
        f"options must be an LQROptions, a mapping or None, got {type(options).__name__}"
    )


def minimal_samples(n: int, m: int = 0) -> int:
    """Unknowns of the least-squares step: n(n+1)/2 (V), or (n+m)(n+m+1)/2 with m > 0 (Q)."""
    d = int(n) + int(m)
    return d * (d + 1) // 2


def relative_error(P: ArrayLike, P_ref: ArrayLike) -> float:
    """|P - P_ref|_F / |P_ref|_F."""
    P_ref = np.asarray(P_ref, dtype=float)
    return float(np.linalg.norm(np.asarray(P, dtype=float) - P_ref) / np.linalg.norm(P_ref))


# ---------------------------------------------------------------------------------------------
# data collection and the least-squares steps (17)-(20)
# ---------------------------------------------------------------------------------------------


def _as_policy(policy_or_K: Policy | ArrayLike, n: int, m: int) -> Policy:
    if callable(policy_or_K):
        return policy_or_K  # type: ignore[return-value]
    K = as_matrix("K", policy_or_K, (m, n))
    return lambda x: -(x @ K.T)


def collect_transitions(
    system: DiscreteTimeSystem,
    policy_or_K: Policy | ArrayLike,
    n_samples: int,
    rng: np.random.Generator,
    exploration: Exploration | None = None,
    *,
    divergence_bound: float = 1e6,
) -> Transitions:
    """Measure ``n_samples`` transitions by stepping ``system`` under a policy plus exploration.

    u_k = policy(x_k) + e_k, e_k ~ N(0, probe_std^2 I), x_{k+1} = system.step(x_k, u_k). States
    are (re)set at random every ``exploration.reset_every`` steps (see :class:`Exploration`);
    all trajectories run as one batch. Only ``system.step`` is called.

    Parameters
    ----------
    system : a DiscreteTimeSystem (stepped only)
    policy_or_K : (m, n) gain K (u = -K x) or a batched callable x (B, n) -> u (B, m)
    n_samples : number N of transitions
    rng : numpy Generator (all randomness)
    exploration : Exploration or None (default: i.i.d. uniform states in [-1, 1]^n, no probing)
    divergence_bound : a state beyond max |x_i| > bound (or NaN) raises DivergenceError

    Returns
    -------
    Transitions with x (N, n), u (N, m), x_next (N, n); samples of one trajectory are
    consecutive.
    """
    if not isinstance(system, DiscreteTimeSystem):
        raise InvalidParameterError(
            f"system must be a DiscreteTimeSystem, got {type(system).__name__}"
        )
    if not isinstance(rng, np.random.Generator):
        raise InvalidParameterError(
            f"rng must be a numpy.random.Generator, got {type(rng).__name__}"
        )
    N = int(n_samples)
    if N < 1:
        raise InvalidParameterError(f"n_samples must be >= 1, got {n_samples}")
    ex = Exploration() if exploration is None else exploration
    if not isinstance(ex, Exploration):
        raise InvalidParameterError(
            f"exploration must be an Exploration, got {type(exploration).__name__}"
        )
    n, m = system.n_states, system.n_inputs
    policy = _as_policy(policy_or_K, n, m)
    T = int(ex.reset_every)
    n_traj = -(-N // T)
    s = float(ex.state_scale)
    if ex.state_distribution == "uniform":
        x = rng.uniform(-s, s, size=(n_traj, n))
    else:
        x = s * rng.standard_normal((n_traj, n))
    E = float(ex.probe_std) * rng.standard_normal((T, n_traj, m))
    X = np.empty((T, n_traj, n))
    U = np.empty((T, n_traj, m))
    Xn = np.empty((T, n_traj, n))
    for t in range(T):
        u = np.asarray(policy(x), dtype=float).reshape(n_traj, m) + E[t]
        x_next = np.asarray(system.step(x, u), dtype=float)
        big = np.max(np.abs(x_next)) if x_next.size else 0.0
        if not np.isfinite(big) or big > divergence_bound:
            raise DivergenceError(
                f"data collection diverged: max |x| = {big:.3g} exceeds divergence_bound "
                f"{divergence_bound:.3g} at step {t + 1} of {T} (is the policy stabilizing? "
                "use reset_every=1 for one-step data)"
            )
        X[t], U[t], Xn[t] = x, u, x_next
        x = x_next

    def order(a: FloatArray) -> FloatArray:  # trajectory-major: samples of a run consecutive
        return np.swapaxes(a, 0, 1).reshape(T * n_traj, -1)[:N]

    return Transitions(order(X), order(U), order(Xn))


def _lstsq(Phi: FloatArray, y: FloatArray, what: str, rank_rtol: float) -> FloatArray:
    """Least squares Phi w = y via one SVD, refusing a rank-deficient regressor."""
    N, L = Phi.shape
    if N < L:
        raise InsufficientExcitationError(
            f"{what}: {N} samples for {L} unknowns; need at least {L} exciting samples"
        )
    # equilibrate the columns first: features of very different scale (large gains, large
    # states) must not pass for a rank deficiency; w = D^{-1} w'
    D = np.linalg.norm(Phi, axis=0)
    D = np.where(D > 0, D, 1.0)
    U, s, Vt = np.linalg.svd(Phi / D, full_matrices=False)
    rank = int(np.sum(s > rank_rtol * s[0])) if s.size and s[0] > 0 else 0
    if rank < L:
        raise InsufficientExcitationError(
            f"{what}: the regressor has rank {rank} but there are {L} unknowns ({N} samples); "
            "the data are not persistently exciting (add state resets or probing noise)"
        )
    w = Vt.T @ ((U.T @ y) / s[:, None] if y.ndim == 2 else (U.T @ y) / s)
    return w / D[:, None] if w.ndim == 2 else w / D


def _check_data(data: Transitions, cost: QuadraticCost) -> None:
    if not isinstance(data, Transitions):
        raise InvalidParameterError(f"data must be Transitions, got {type(data).__name__}")
    if data.x.shape[1] != cost.n_states or data.u.shape[1] != cost.n_inputs:
        raise ShapeError(
            f"data have n = {data.x.shape[1]}, m = {data.u.shape[1]} but the cost has "
            f"n = {cost.n_states}, m = {cost.n_inputs}"
        )


def evaluate_policy_lstsq(
    data: Transitions,
    cost: QuadraticCost,
    K: ArrayLike,
    *,
    rank_rtol: float = 1e-8,
) -> FloatArray:
    """PI evaluation (17) by least squares: returns P_{j+1} (n, n).

    p^T (xbar(x_k) - xbar(x_{k+1})) = x_k^T (Q + K^T R K) x_k over on-policy data u_k = -K x_k
    (equivalently r(x_k, u_k) on the right, which is what is used, so it also holds for
    a callable policy as long as u_k is the policy's action).
    """
    _check_data(data, cost)
    as_matrix("K", K, (cost.n_inputs, cost.n_states))
    basis = QuadraticBasis(cost.n_states)
    Phi = basis(data.x) - basis(data.x_next)
    r = cost.stage(data.x, data.u)
    p = _lstsq(Phi, r, "policy evaluation (17)", rank_rtol)
    return basis.P_from_weights(p)


def value_update_lstsq(
    data: Transitions,
    cost: QuadraticCost,
    P_prev: ArrayLike,
    *,
    rank_rtol: float = 1e-8,
) -> FloatArray:
    """VI value update (19) by least squares: p^T xbar(x_k) = r(x_k, u_k) + p_j^T xbar(x_{k+1})."""
    _check_data(data, cost)
    n = cost.n_states
    P_prev = as_matrix("P_prev", P_prev, (n, n))
    basis = QuadraticBasis(n)
    y = cost.stage(data.x, data.u) + np.einsum("ki,ij,kj->k", data.x_next, P_prev, data.x_next)
    p = _lstsq(basis(data.x), y, "value update (19)", rank_rtol)
    return basis.P_from_weights(p)


def improve_policy_lstsq(
    data: Transitions,
    cost: QuadraticCost,
    B: ArrayLike,
    P: ArrayLike,
    *,
    rank_rtol: float = 1e-8,
) -> FloatArray:
    """Improvement (18)/(20) with B only: K_{j+1} (m, n).

    A x_k is taken from the data as x_{k+1} - B u_k, and K is the least-squares fit of
    K x_k = (R + B^T P B)^{-1} B^T P (x_{k+1} - B u_k) over the samples (exact for noise-free data).
    """
    _check_data(data, cost)
    n, m = cost.n_states, cost.n_inputs
    B = as_matrix("B", B, (n, m))
    P = as_matrix("P", P, (n, n))
    Ax = data.x_next - data.u @ B.T  # (N, n): A x_k from the samples
    S = cost.R + B.T @ P @ B
    target = np.asarray(np.linalg.solve(S, B.T @ P @ Ax.T), dtype=float).T  # (N, m): K_{j+1} x_k
    KT = _lstsq(data.x, target, "policy improvement (18)", rank_rtol)
    return KT.T


def _q_basis(n: int, m: int) -> QuadraticBasis:
    return QuadraticBasis(n + m)


def q_evaluate_lstsq(
    data: Transitions,
    cost: QuadraticCost,
    K: ArrayLike,
    *,
    rank_rtol: float = 1e-8,
) -> FloatArray:
    """Q-function evaluation of u = -K x by least squares: returns H ((n+m), (n+m)).

    h^T (zbar(z_k) - zbar(z_{k+1})) = r(x_k, u_k) with z_k = [x_k; u_k] (u_k with probing) and
    z_{k+1} = [x_{k+1}; -K x_{k+1}]; the regressor must have rank (n+m)(n+m+1)/2.
    """
    _check_data(data, cost)
    n, m = cost.n_states, cost.n_inputs
    K = as_matrix("K", K, (m, n))
    basis = _q_basis(n, m)
    z = np.concatenate([data.x, data.u], axis=1)
    z_next = np.concatenate([data.x_next, -data.x_next @ K.T], axis=1)
    h = _lstsq(
        basis(z) - basis(z_next), cost.stage(data.x, data.u), "Q-function evaluation", rank_rtol
    )
    return basis.P_from_weights(h)


# ---------------------------------------------------------------------------------------------
# shared helpers
# ---------------------------------------------------------------------------------------------


def _check_problem(system: Any, cost: Any) -> None:
    if not isinstance(system, DiscreteTimeSystem):
        raise InvalidParameterError(
            f"system must be a DiscreteTimeSystem, got {type(system).__name__}"
        )
    if not isinstance(cost, QuadraticCost):
        raise InvalidParameterError(f"cost must be a QuadraticCost, got {type(cost).__name__}")
    if cost.n_states != system.n_states or cost.n_inputs != system.n_inputs:
        raise ShapeError(
            f"cost is for n = {cost.n_states}, m = {cost.n_inputs} but the system has "
            f"n = {system.n_states}, m = {system.n_inputs}"
        )


def _rng(rng: np.random.Generator | None, needed: bool) -> np.random.Generator:
    if rng is None:
        if needed:
            raise InvalidParameterError(
                "rng is required for data-driven solvers: pass np.random.default_rng(seed)"
            )
        return np.random.default_rng(0)
    if not isinstance(rng, np.random.Generator):
        raise InvalidParameterError(
            f"rng must be a numpy.random.Generator, got {type(rng).__name__}"
        )
    return rng


def _input_matrix(system: DiscreteTimeSystem) -> FloatArray:
    """B = g(0) (constant for an LQR plant); the drift is never read."""
    return np.array(system.g(np.zeros(system.n_states)), dtype=float)


def _greedy(cost: QuadraticCost, B: FloatArray, P: FloatArray, A: FloatArray) -> FloatArray:
    """(18): K = (R + B^T P B)^{-1} B^T P A."""
    return np.asarray(np.linalg.solve(cost.R + B.T @ P @ B, B.T @ P @ A), dtype=float)


def _check_value(P: FloatArray, opts: LQROptions, j: int, what: str) -> None:
    big = float(np.max(np.abs(P)))
    if not np.isfinite(big) or big > opts.value_bound:
        raise DivergenceError(
            f"{what} diverged at iteration {j}: max |P_ij| = {big:.3g} exceeds value_bound "
            f"{opts.value_bound:.3g} (is (A, B) stabilizable?)"
        )


def _check_evaluated(P: FloatArray, j: int, what: str) -> None:
    """The cost of a stabilizing policy is PSD (Q + K^T R K >= 0); a non-PSD P means K_j is not."""
    lo = float(np.linalg.eigvalsh(0.5 * (P + P.T)).min())
    if lo < -1e-8 * max(1.0, float(np.max(np.abs(P)))):
        raise NotStabilizingError(
            f"{what}: the evaluated cost of K_{j} has a negative eigenvalue {lo:.4g}, so K_{j} "
            "is not stabilizing (PI needs an admissible K0)"
        )


def _rel_change(P_new: FloatArray, P_old: FloatArray | None) -> float:
    if P_old is None:
        return np.inf
    return float(np.linalg.norm(P_new - P_old) / max(float(np.linalg.norm(P_new)), 1e-300))


def _finish(
    algorithm: str,
    method: str,
    Ps: list[FloatArray],
    Ks: list[FloatArray],
    converged: bool,
    n_samples: int,
    opts: LQROptions,
    change: float,
    H: FloatArray | None = None,
) -> LQRResult:
    n_iter = len(Ps)
    if converged:
        msg = (
            f"converged in {n_iter} iterations (relative change in P {change:.2e} "
            f"<= tol {opts.tol:g})"
        )
    else:
        msg = (
            f"not converged after {n_iter} iterations (max_iter): relative change in P "
            f"{change:.2e} > tol {opts.tol:g}"
        )
        warnings.warn(f"{algorithm} ({method}): {msg}", ConvergenceWarning, stacklevel=3)
    return LQRResult(
        P=Ps[-1],
        K=Ks[-1],
        converged=converged,
        n_iter=n_iter,
        n_samples=n_samples,
        P_history=np.array(Ps),
        K_history=np.array(Ks),
        message=msg,
        algorithm=algorithm,
        method=method,
        H=H,
        options=opts,
    )


def _n_per_iter(opts: LQROptions, unknowns: int) -> int:
    return int(opts.samples_per_iter) if opts.samples_per_iter is not None else 2 * unknowns


# ---------------------------------------------------------------------------------------------
# solvers
# ---------------------------------------------------------------------------------------------


def _value_policy_loop(
    name: Literal["policy_iteration", "value_iteration"],
    system: DiscreteTimeSystem,
    cost: QuadraticCost,
    K: FloatArray,
    method: Method,
    rng: np.random.Generator | None,
    opts: LQROptions,
    model_value: Callable[[FloatArray, FloatArray, FloatArray, FloatArray], FloatArray],
    data_value: Callable[[Transitions, FloatArray, FloatArray], FloatArray],
) -> LQRResult:
    """The loop shared by PI and VI: value step (17)/(19), then greedy improvement (18)/(20).

    The value step gets the gain K_j and the previous value P_j (0 before the first step);
    ``method="model"`` uses A and B, ``method="data"`` least squares on fresh samples of the
    policy K_j and B only.
    """
    what = name.replace("_", " ")
    n = system.n_states
    Ks, Ps = [K], []
    P_old = np.zeros((n, n))
    change, n_samples = np.inf, 0
    if method == "model":
        lin = as_linear_dt(system)
        A, B = lin.A, lin.B
    else:
        gen = _rng(rng, needed=True)
        B = _input_matrix(system)
        ex = opts.exploration or Exploration()
        N = _n_per_iter(opts, minimal_samples(n))
    converged = False
    for j in range(opts.max_iter):
        if method == "model":
            P = model_value(A, B, K, P_old)
            P = 0.5 * (P + P.T)
            _check_value(P, opts, j, what)
            K = _greedy(cost, B, P, A)  # (18) / (20)
        else:
            data = collect_transitions(
                system, K, N, gen, ex, divergence_bound=opts.divergence_bound
            )
            n_samples += N
            P = data_value(data, K, P_old)
            _check_value(P, opts, j, what)
            if name == "policy_iteration":
                _check_evaluated(P, j, "policy iteration (data)")
            K = improve_policy_lstsq(data, cost, B, P, rank_rtol=opts.rank_rtol)  # (18) / (20)
        Ps.append(P)
        Ks.append(K)
        change = _rel_change(P, P_old if j > 0 else None)
        P_old = P
        if change <= opts.tol:
            converged = True
            break
    return _finish(name, method, Ps, Ks, converged, n_samples, opts, change)


def policy_iteration(
    system: DiscreteTimeSystem,
    cost: QuadraticCost,
    K0: ArrayLike,
    *,
    method: Method = "model",
    rng: np.random.Generator | None = None,
    options: LQROptions | Mapping[str, Any] | None = None,
) -> LQRResult:
    """Policy iteration (Hewer) for DT LQR, eqs. (17)-(18), from an admissible K0 (u = -K0 x).

    Parameters
    ----------
    system : DiscreteLinearSystem for ``method="model"``; any DiscreteTimeSystem with constant
        g(x) = B for ``method="data"`` (only ``step`` and ``g(0)`` are used, never A)
    cost : QuadraticCost(Q, R)
    K0 : (m, n) stabilizing gain; ``method="model"`` refuses a non-stabilizing one with
        NotStabilizingError naming the spectral radius of A - B K0 (from data a non-PSD
        evaluated cost raises the same error)
    method : "model" (Lyapunov equation) or "data" (least squares (17) on samples)
    rng : numpy Generator, required for ``method="data"``
    options : LQROptions or a mapping of its fields

    Returns
    -------
    LQRResult; P_j decreases monotonically (P_{j+1} <= P_j) and converges quadratically.
    """
    check_option("method", method, ("model", "data"))
    _check_problem(system, cost)
    opts = _options(options)
    n, m = system.n_states, system.n_inputs
    K = as_matrix("K0", K0, (m, n))
    if method == "model":
        lin = as_linear_dt(system)
        rho = spectral_radius(lin.A - lin.B @ K)
        if rho >= 1.0:
            raise NotStabilizingError(
                f"K0 is not stabilizing: spectral radius of A - B K0 is {rho:.6g} (must be < 1); "
                "policy iteration needs an admissible initial policy"
            )

    def model_value(A: FloatArray, B: FloatArray, K: FloatArray, P_old: FloatArray) -> FloatArray:
        # (17) model based: P = Acl^T P Acl + Q + K^T R K (discrete Lyapunov)
        Acl = A - B @ K
        return sla.solve_discrete_lyapunov(Acl.T, cost.Q + K.T @ cost.R @ K)

    def data_value(data: Transitions, K: FloatArray, P_old: FloatArray) -> FloatArray:
        return evaluate_policy_lstsq(data, cost, K, rank_rtol=opts.rank_rtol)  # (17)

    return _value_policy_loop(
        "policy_iteration", system, cost, K, method, rng, opts, model_value, data_value
    )


def value_iteration(
    system: DiscreteTimeSystem,
    cost: QuadraticCost,
    *,
    method: Method = "model",
    rng: np.random.Generator | None = None,
    K0: ArrayLike | None = None,
    options: LQROptions | Mapping[str, Any] | None = None,
) -> LQRResult:
    """Value iteration (Lancaster / HDP) for DT LQR, eqs. (19)-(20), from P_0 = 0.

    Parameters
    ----------
    system : DiscreteLinearSystem for ``method="model"``; any DiscreteTimeSystem with constant
        g(x) = B for ``method="data"`` (only ``step`` and ``g(0)``, never A)
    cost : QuadraticCost(Q, R)
    method : "model" (Riccati difference equation) or "data" (least squares (19) on samples)
    rng : numpy Generator, required for ``method="data"``
    K0 : optional (m, n) first gain (any, no admissibility needed); default the greedy gain of
        P_0 = 0, i.e. K_0 = 0, with which the iterates increase monotonically from 0 to P*
    options : LQROptions or a mapping of its fields
    """
    check_option("method", method, ("model", "data"))
    _check_problem(system, cost)
    opts = _options(options)
    n, m = system.n_states, system.n_inputs
    K = np.zeros((m, n)) if K0 is None else as_matrix("K0", K0, (m, n))

    def model_value(A: FloatArray, B: FloatArray, K: FloatArray, P_old: FloatArray) -> FloatArray:
        Acl = A - B @ K
        return cost.Q + K.T @ cost.R @ K + Acl.T @ P_old @ Acl  # (19) model based

    def data_value(data: Transitions, K: FloatArray, P_old: FloatArray) -> FloatArray:
        return value_update_lstsq(data, cost, P_old, rank_rtol=opts.rank_rtol)  # (19)

    return _value_policy_loop(
        "value_iteration", system, cost, K, method, rng, opts, model_value, data_value
    )


def actor_critic(
    system: DiscreteTimeSystem,
    cost: QuadraticCost,
    K0: ArrayLike,
    *,
    rng: np.random.Generator | None = None,
    options: LQROptions | Mapping[str, Any] | None = None,
) -> LQRResult:
    """Actor-critic TD learning (slides 15-16) for DT LQR from an admissible actor K0.

    Online along trajectories (default: restarted every 10 steps from a uniform random state in
    [-1, 1]^n, as the S0-06 reconstruction does; the reset is not in the source). For each
    sample the critic p takes one recursive-least-squares step on the TD residual
    e_k = r_k + p^T xbar(x_{k+1}) - p^T xbar(x_k) (covariance reset to ``rls_init`` I, p warm
    started, at the start of each policy period of ``samples_per_iter`` steps, extended by
    further such chunks while the period's TD regressor is rank deficient). At the end of
    the period the actor u = -K x is refitted to the critic's greedy control with B only:
    K x_k = (R + B^T P B)^{-1} B^T P (x_{k+1} - B u_k) (eq. 21 with sigma(x) = x). Never reads A.

    A diverging actor (states beyond ``divergence_bound``) raises DivergenceError.
    """
    _check_problem(system, cost)
    opts = _options(options)
    gen = _rng(rng, needed=True)
    n, m = system.n_states, system.n_inputs
    K = as_matrix("K0", K0, (m, n))
    B = _input_matrix(system)
    basis = QuadraticBasis(n)
    L = basis.n_features
    ex = opts.exploration or Exploration(reset_every=10)
    N = _n_per_iter(opts, L)
    p = np.zeros(L)
    Ks, Ps = [K], []
    change, P_old, n_samples = np.inf, None, 0
    converged = False
    for j in range(opts.max_iter):
        # the period lasts until the TD data excite every critic weight: chunks of N samples,
        # at most ``max_period_chunks`` of them, are measured before the actor is updated
        chunks: list[Transitions] = []
        while True:
            chunks.append(
                collect_transitions(system, K, N, gen, ex, divergence_bound=opts.divergence_bound)
            )
            n_samples += N
            data = Transitions(
                np.concatenate([c.x for c in chunks]),
                np.concatenate([c.u for c in chunks]),
                np.concatenate([c.x_next for c in chunks]),
            )
            # TD regressor (N, L) and targets; each row is divided by |x_k|^2 (both sides are
            # quadratic in x), so late, small states of a trajectory weigh as much as early ones
            scale = 1.0 / np.maximum(np.einsum("ki,ki->k", data.x, data.x), 1e-300)
            dphi = (basis(data.x) - basis(data.x_next)) * scale[:, None]
            r = cost.stage(data.x, data.u) * scale
            sv = np.linalg.svd(dphi, compute_uv=False)
            rank = int(np.sum(sv > opts.rank_rtol * sv[0])) if sv[0] > 0 else 0
            if rank == L:
                break
            if len(chunks) >= opts.max_period_chunks:
                raise InsufficientExcitationError(
                    f"actor-critic period {j}: the TD regressor has rank {rank} but there are "
                    f"{L} critic weights ({data.n_samples} samples); add excitation (more "
                    "frequent state resets, larger max_period_chunks)"
                )
        # critic: recursive least squares on the TD residual, one update per transition, in
        # square-root information form (QR update of [R_f z]; S = (R_f^T R_f)^{-1} is the RLS
        # covariance), started from the prior S_0 = rls_init I around the previous critic
        Rz = np.zeros((L + 1, L + 1))
        Rz[:L, :L] = np.eye(L) / np.sqrt(opts.rls_init)
        Rz[:L, L] = Rz[:L, :L] @ p
        for k in range(data.n_samples):
            Rz[L, :L], Rz[L, L] = dphi[k], r[k]
            Rz[:L] = np.linalg.qr(Rz, mode="r")[:L]
            Rz[L] = 0.0
        p = sla.solve_triangular(Rz[:L, :L], Rz[:L, L])
        P = basis.P_from_weights(p)
        _check_value(P, opts, j, "actor-critic")
        _check_evaluated(P, j, "actor-critic")
        K = improve_policy_lstsq(data, cost, B, P, rank_rtol=opts.rank_rtol)  # actor update
        Ps.append(P)
        Ks.append(K)
        change = _rel_change(P, P_old)
        P_old = P
        if change <= opts.tol:
            converged = True
            break
    return _finish("actor_critic", "data", Ps, Ks, converged, n_samples, opts, change)


def q_learning(
    system: DiscreteTimeSystem,
    cost: QuadraticCost,
    K0: ArrayLike,
    *,
    rng: np.random.Generator | None = None,
    options: LQROptions | Mapping[str, Any] | None = None,
) -> LQRResult:
    """Q-learning policy iteration for DT LQR (Bradtke, Ydstie & Barto 1994), model free.

    Q_K(x, u) = z^T H z, z = [x; u]; evaluation h^T (zbar(z_k) - zbar(z_{k+1})) = r(x_k, u_k)
    with z_{k+1} = [x_{k+1}; -K_j x_{k+1}], improvement K_{j+1} = H_uu^{-1} H_ux. Reads neither A
    nor B (only ``system.step``). Default exploration: i.i.d. uniform states in [-1, 1]^n and
    Gaussian probing with std 1 on u. A regressor of rank below (n+m)(n+m+1)/2 (e.g.
    ``probe_std=0``) raises InsufficientExcitationError with the rank and the number of unknowns.

    ``P`` is the cost of the evaluated policy, [I; -K_j]^T H [I; -K_j]; ``H`` the final Q matrix.
    """
    _check_problem(system, cost)
    opts = _options(options)
    gen = _rng(rng, needed=True)
    n, m = system.n_states, system.n_inputs
    K = as_matrix("K0", K0, (m, n))
    ex = opts.exploration or Exploration(probe_std=1.0)
    N = _n_per_iter(opts, minimal_samples(n, m))
    Ks, Ps = [K], []
    change, P_old, n_samples, H = np.inf, None, 0, None
    converged = False
    for j in range(opts.max_iter):
        data = collect_transitions(system, K, N, gen, ex, divergence_bound=opts.divergence_bound)
        n_samples += N
        H = q_evaluate_lstsq(data, cost, K, rank_rtol=opts.rank_rtol)
        T = np.vstack([np.eye(n), -K])
        P = T.T @ H @ T
        P = 0.5 * (P + P.T)
        _check_value(P, opts, j, "Q-learning")
        _check_evaluated(P, j, "Q-learning")
        Huu, Hux = H[n:, n:], H[n:, :n]
        K = np.asarray(np.linalg.solve(Huu, Hux), dtype=float)  # K_{j+1} = H_uu^{-1} H_ux
        Ps.append(P)
        Ks.append(K)
        change = _rel_change(P, P_old)
        P_old = P
        if change <= opts.tol:
            converged = True
            break
    return _finish("q_learning", "data", Ps, Ks, converged, n_samples, opts, change, H=H)
