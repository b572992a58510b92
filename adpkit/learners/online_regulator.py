r"""Online near-optimal regulation without policy or value iterations (time-based policy update).

Reference: T. Dierks & S. Jagannathan, "Online optimal control of affine nonlinear discrete-time
systems with unknown internal dynamics by using time-based policy update," IEEE TNNLS 23(7):
1118-1129, 2012 (seed-spec S0-06, section III notes 1 and 2).

Problem: x_{k+1} = f(x_k) + g(x_k) u_k, cost J(x_k) = sum_{i>=k} r_i, r_k = Q(x_k) + W(u_k)
(W(u) = u^T R u for :class:`~adpkit.QuadraticCost`, the tanh integral of
:class:`~adpkit.costs.TanhSaturatedCost` for bounded inputs). Optimal control (20):
u*_k = -1/2 R^{-1} g^T(x_k) dJ(x_{k+1})/dx_{k+1} (quadratic W; always computed by the cost's
``greedy_control``). Only g is needed (f is never used by the learner; the plant is only
sampled).

Critic, J^ = W_c^T phi(x) (21)-(22). TD residual (23):
    e_{c,k} = r_{k-1} + W_{c,k}^T (phi(x_k) - phi(x_{k-1})) = r_{k-1} + W_{c,k}^T dphi_{k-1}.
Auxiliary vector over the j most recent transitions (24):
    E_{c,k} = Y_{k-1} + W_{c,k}^T X_{k-1} in R^{1 x j},
    Y_{k-1} = [r_{k-1}, ..., r_{k-j}],  X_{k-1} = [dphi_{k-1}, ..., dphi_{k-j}] in R^{L x j}.
Update (26):  W_{c,k+1} = X_k (X_k^T X_k)^{-1} (alpha_c E_{c,k}^T - Y_k^T),
which makes (27) E_{c,k+1}^T = Y_k^T + X_k^T W_{c,k+1} = alpha_c E_{c,k}^T hold exactly.

Actor, u^ = W_A^T sigma(x) (28)-(29), updated causally at k+1 with x_k, x_{k+1} and W_{c,k+1}:
    (30) e_{a,k} = W_{A,k}^T sigma(x_k) - u*(x_k; grad phi^T(x_{k+1}) W_{c,k+1}),
    (31) W_{A,k+1} = W_{A,k} - alpha_a sigma(x_k) e_{a,k}^T / (sigma^T(x_k) sigma(x_k) + 1).

Implementation choices (seed-spec III):

* j >= L is required (note 1). With j < L, X_k cannot span R^L and (26) discards every weight
  component outside span(X_k); the coupled critic-actor diverged in trials, so j < L is refused
  with :class:`InvalidParameterError`. The default window is max(L, reset_every + 1) with
  state resets (:func:`default_window`: a window inside one reset segment holds a single
  trajectory and X_k can be nearly singular, cond(X_k) ~ 1e12 on a 3-state plant with
  j = L = 6; issue 9), L otherwise. The conditioning of (26) is monitored (option
  ``cond_warn``, :class:`~adpkit.errors.IllConditionedWarning`). With j = L X_k is square and
  (26) is ``X_k^{-T}(alpha_c E - Y)``; it is solved by a pseudo-inverse (``solver="lstsq"``,
  SVD with a relative cutoff ``rcond``) because X_k^T X_k is badly conditioned when the
  high-order terms of phi are tiny, or by a plain LU solve (``solver="solve"``). With j > L,
  (26) is read as the least-squares solution of X_k^T W = alpha_c E^T - Y^T and (27) holds
  only in that sense.
* Why (26) does not use :func:`adpkit._linalg.full_rank_lstsq`: that rule fits a weight vector
  that the data must determine, and refuses a rank-deficient regressor. Here X_k has condition
  numbers up to ~1e15 on example 1 at every step (the high-order differences of phi are tiny)
  and that is expected: the cutoff ``rcond`` is an intentional regularization (a truncated-SVD
  solve that drops the directions the buffer cannot resolve, as the paper's pseudo-inverse
  reading of (26)), not a full-rank check. :func:`critic_update` therefore keeps its own
  truncated SVD, written to give exactly numpy's ``pinv(rtol=rcond)`` plus the condition number
  for the run's ``stats``.
* ``solver="ridge"`` (optional, for throughput; not in the source) replaces the pseudo-inverse
  of (26) by the Tikhonov-regularized normal equations
      (X_k^T X_k + lambda I) z = alpha_c E_{c,k}^T - Y_k^T,   W_{c,k+1} = X_k z,
  i.e. the minimizer of |X_k^T W - (alpha_c E^T - Y^T)|^2 + lambda |W|^2, with
  lambda = ``ridge`` * trace(X_k^T X_k) (relative to |X_k|_F^2 >= s_max^2, so the filter
  s / (s^2 + lambda) damps singular values below about sqrt(ridge) * |X_k|_F where the SVD
  path cuts them at rcond * s_max). One (j x j) SPD solve per step (numpy: a stacked
  ``np.linalg.solve``; numba: the Cholesky from scratch of
  :mod:`adpkit.learners._sliding_ls`) instead of an SVD. (27) then holds only approximately
  (the damped directions), and the accuracy on example 1 is measured, not assumed: see
  ``benchmarks/online_throughput.py``.
* ``solver="window"`` (the default, issue 12; not in the source) solves the same damped
  system as "ridge" with a factor carried from step to step: the j-space Cholesky factor of
  X_k^T X_k + lambda I (j = L), or the L-space one of X_k X_k^T + lambda I with one
  corrected semi-normal-equations step (j > L, where the j-space matrix is singular), updated
  for the transition that enters the window and the one that leaves it in O(j^2 + jL) per
  step, with lambda fixed between re-factorizations (every ``refactor_every`` steps, on a
  breakdown of the update, or when ridge * trace drifts by a factor 4), and the exact
  "lstsq" pseudo-inverse where a fresh factor breaks down (:mod:`adpkit.learners._sliding_ls`,
  whose docstring gives the update equations). On a well-conditioned window it is the
  least-squares solution to O(ridge cond(X_k)^2); on example 1 (cond up to 1e15) it is a
  Tikhonov-damped (26) like "ridge", and met B1/B2 for 30 of 30 seeds where "lstsq" met 28.
* The critic starts updating once the buffer holds j transitions; the actor starts once the
  critic has been updated (an actor update against W_c = 0 would drag the initial stabilizing
  actor to zero).
* Excitation is not specified in the source (note 2). ``excitation="reset"`` re-draws the state
  uniformly in a box every ``reset_every`` steps (an addition, not in the source; with the box
  [-1, 1]^2, 10 steps, j = L = 15, W_c(0) = 0, W_A(0) = u0 and 3000 steps it meets Tier B1/B2 on
  example 1); ``"noise"`` adds zero-mean Gaussian probing noise to the applied input (alone it
  diverged in trials); ``"both"`` does both; ``"none"`` neither. Transitions into a reset keep
  the true successor x_{k+1} = f(x_k) + g(x_k) u_k as data; only the next state is replaced.

Learner protocol: :meth:`OnlineRegulator.init` gives the state at k = 0, the pure
:meth:`OnlineRegulator.update` (state, data) -> new state does one step, and
:meth:`OnlineRegulator.run` loops it and returns an :class:`OnlineRegulatorResult`
(an :class:`adpkit.Solution`). The learner's g(x) is a pluggable callable (the known g by
default, or an identifier's g_hat). All arrays carry leading batch axes, so B independent
learners run in one vectorized update.

Numba backend (``backend="numba"``, chosen by the default ``backend="auto"`` where it applies):
the compiled loop of (23)-(31) for linear plants with polynomial bases and a quadratic cost
(:mod:`adpkit.learners._online_regulator_numba`; learners in vectorized blocks of 32, blocks
in parallel threads). Its critic solves are the
functions of :mod:`adpkit.learners._sliding_ls` that the numpy path also calls (one source of
(26)); its equivalence tests with this numpy path run in ``make test``.
"""

from __future__ import annotations

import time
import typing
import warnings
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from typing import Any, Literal, NamedTuple

import numpy as np

from adpkit._linalg import as_generator
from adpkit._progress import progress
from adpkit._typing import ArrayLike, FloatArray
from adpkit._validation import as_float_array, batched_weights, check_last_axis
from adpkit.bases.base import Basis
from adpkit.costs.base import StateQuadraticCost
from adpkit.costs.quadratic import QuadraticCost
from adpkit.costs.saturated import TanhSaturatedCost
from adpkit.errors import (
    DivergenceError,
    IllConditionedWarning,
    InvalidParameterError,
    NotAvailableError,
    ShapeError,
)
from adpkit.options import Options, option, resolve_options
from adpkit.solution import Solution, Status, finish
from adpkit.systems.base import DiscreteTimeSystem

GFunction = Callable[[FloatArray], FloatArray]
"""g(x): (..., n) -> (..., n, m), the input matrix the learner designs with."""

Excitation = Literal["reset", "noise", "both", "none"]
Solver = Literal["window", "lstsq", "solve", "ridge"]
RNG = np.random.Generator | int
Cost = QuadraticCost | TanhSaturatedCost


@dataclass(frozen=True)
class OnlineRegulatorOptions(Options):
    """Tuning of :class:`OnlineRegulator` (defaults: seed-spec S0-06, example 1).

    Attributes
    ----------
    alpha_c : critic rate of (26)-(27), 0 <= alpha_c < 1 (slide: 1e-6)
    alpha_a : actor rate of (31), > 0 (slide: 0.1)
    j : number of past transitions in (24), >= 1 (UNKNOWN in the source). None (default) means
        the window of :func:`default_window`: j = max(L, reset_every + 1) with state resets,
        j = L otherwise and for solver "solve" (III note 1 asks j >= L). j < L is refused by
        :class:`OnlineRegulator` (it depends on the basis). The paper's reading j = L is kept
        explicitly by the reproductions (``j=15``).
    solver : "window" (default; the sliding-window least squares of
        :mod:`adpkit.learners._sliding_ls`: the Tikhonov-damped (26) of "ridge" with its
        factor carried from step to step by a rank-one update and a bordering, O(j^2 + jL)
        per step, re-built periodically and on breakdown, the exact "lstsq" solve where a
        fresh factor breaks down), "lstsq" (truncated SVD pseudo-inverse, one SVD per step;
        the reference), "solve" (LU; only for j = L) or "ridge" (the same damped system as
        "window", factored from scratch every step). See the module docstring; the accuracy
        of each on example 1 is in ``benchmarks/online_throughput.py``
    ridge : relative Tikhonov weight of solvers "window" and "ridge", > 0: lambda = ridge *
        trace(X_k^T X_k) (default 1e-15, not in the source: on example 1, 3000 steps, seeds
        0-29, "ridge" met B1/B2 for 30 at 1e-15, 28 at 1e-14, 20 at 1e-12, and "window" for 30
        at 1e-15 and 28 at 1e-14 ("lstsq": 28); at 1e-16 the Cholesky of the squared
        conditioning breaks down; ignored by the other solvers)
    refactor_every : solver "window": steps between re-factorizations from scratch, >= 1
        (default 30, not in the source: it bounds the rounding accumulated by the updates;
        the factor is also re-built when it breaks down or when ridge * trace(X_k^T X_k)
        drifts by more than a factor 4 from the lambda it was built with)
    rcond : relative singular-value cutoff of the pseudo-inverse, > 0 (default 1e-7, not in the
        source: on example 1, 1e-9 and below let the ill-conditioned X_k blow the high-order
        weights up, 1e-6 and above leave them noisier; 1e-7 met B1/B2 for 28 of 30 seeds).
        An intentional regularization of (26), not a rank check (see the module docstring).
    excitation : "reset", "noise", "both" or "none" (III note 2; UNKNOWN in the source)
    reset_every : steps between state resets, >= 1 (default 10, not in the source)
    reset_low, reset_high : box of the uniform resets, reset_low < reset_high (default [-1, 1]
        per axis, not in the source)
    noise_std : standard deviation of the probing noise added to u, >= 0
    state_bound : a learner diverges when max |x| exceeds it (> 0)
    weight_bound : ... or when max |W_c|, |W_A| exceeds it (> 0)
    cond_warn : bound on the condition number of X_k^T in (26), > 0 (inf: never warn). A run
        in which some learner solved (26) with cond(X_k^T) above it warns
        :class:`~adpkit.errors.IllConditionedWarning` (with ``throw=True``) and marks the
        learner in ``stats["ill_conditioned"]``; the numbers are not changed. Default 1e10:
        the forward error of the solve is up to cond * eps, 2e-6 relative at 1e10 at every
        step, and on the 3-state plant of ``tests/learners/test_online_regulator_trust.py``
        every learner with the default window stayed below 4e7 (all converged) while the two
        that diverged with the window j = L reached 2.9e13 and 2.8e18. Monitored for solvers
        "lstsq" and "solve" (one SVD of X_k^T per step); "window" and "ridge" bound their own
        conditioning by about (1 + ridge) / ridge and are not monitored ("window" counts its
        re-factorizations and exact fallbacks in ``stats``). Example 1 (S0-06) has cond up to
        1e15 by
        design (the truncation ``rcond`` handles it), so its reproductions set inf.
    on_divergence : what a learner that crosses a bound, goes non-finite, meets a singular
        X_k^T (solver "solve") or a failed SVD, or whose g(x_k) is not finite does: "raise"
        (default) stops the whole run (status DIVERGED: :class:`DivergenceError` with
        ``throw=True``); "freeze" stops updating that learner only (its state stays at the
        last good step), records the step and the diagnostic in the state and result, and lets
        the other learners of the batch go on (the run is DIVERGED only when every learner
        diverged). Each of these failures is detected per learner, so "freeze" covers all of
        them.
    backend : "auto" (default: "numba" where it applies, else "numpy"), "numpy" (batched
        numpy, one vectorized update per step; the critic solve of "window" is the compiled
        :func:`adpkit.learners._sliding_ls.critic_window_batch` on the stack) or "numba"
        (:meth:`OnlineRegulator.run` only, for a :class:`~adpkit.DiscreteLinearSystem` with the
        default g, polynomial bases, a :class:`~adpkit.QuadraticCost` and solver "window",
        "lstsq" or "ridge"): the whole run in one compiled loop, learners in vectorized
        blocks (lanes), blocks in parallel threads; the same operations and the same critic
        functions (ridge: a Cholesky instead of numpy's LU of the same SPD system), so the
        same numbers to rounding. The blocks pay off from about 8 learners (2-3e6
        learner-steps/s at 1024 on 2 cores); one learner alone runs at about 5 us per step.
        :meth:`OnlineRegulator.update` is always the numpy step
    """

    alpha_c: float = option(1e-6, ge=0.0, lt=1.0)
    alpha_a: float = option(0.1, gt=0.0)
    j: int | None = option(None, ge=1)
    solver: Solver = "window"
    rcond: float = option(1e-7, gt=0.0)
    ridge: float = option(1e-15, gt=0.0)
    refactor_every: int = option(30, ge=1)
    excitation: Excitation = "reset"
    reset_every: int = option(10, ge=1)
    reset_low: float = -1.0
    reset_high: float = 1.0
    noise_std: float = option(0.1, ge=0.0)
    state_bound: float = option(1e6, gt=0.0)
    weight_bound: float = option(1e8, gt=0.0)
    cond_warn: float = option(1e10, gt=0.0, allow_inf=True)
    on_divergence: Literal["raise", "freeze"] = "raise"
    backend: Literal["auto", "numpy", "numba"] = "auto"

    def _validate(self) -> None:
        if not self.reset_low < self.reset_high:
            raise InvalidParameterError(
                "OnlineRegulatorOptions.reset_low must be < reset_high, got reset_low = "
                f"{self.reset_low!r} and reset_high = {self.reset_high!r}"
            )
        if self.backend == "numba" and self.solver == "solve":
            raise InvalidParameterError(
                "OnlineRegulatorOptions.backend='numba' supports solver 'window', 'lstsq' or "
                "'ridge', "
                "got solver='solve'; use backend='numpy' for the LU solve"
            )

    @property
    def resets(self) -> bool:
        return self.excitation in ("reset", "both")

    @property
    def noisy(self) -> bool:
        return self.excitation in ("noise", "both")


@dataclass(frozen=True, eq=False)
class OnlineRegulatorData:
    """The exogenous inputs of one step, given to :meth:`OnlineRegulator.update`.

    Attributes
    ----------
    noise : (..., m) probing noise added to u_k, or None
    reset : (..., n) state that replaces x_{k+1} after the transition is recorded, or None
    """

    noise: ArrayLike | None = None
    reset: ArrayLike | None = None


@dataclass(frozen=True, eq=False)
class StepInfo:
    """What one :meth:`OnlineRegulator.update` saw (NaN for frozen learners).

    u : (..., m) u_k applied;  r : (...) r_k;  x_next : (..., n) x_{k+1} (before a reset);
    e_a : (..., m) actor error (30) before the update, None when the actor was not updated;
    critic_cond : (...) condition number of X_k^T (solver "lstsq"; None otherwise or when the
    critic was not updated)
    """

    u: FloatArray
    r: FloatArray
    x_next: FloatArray
    e_a: FloatArray | None
    critic_cond: FloatArray | None = None


@dataclass(frozen=True, eq=False)
class OnlineRegulatorState:
    """The learner state at time k (leading batch axes ``...`` are independent learners).

    Attributes
    ----------
    k : time index (shared by the batch)
    x : (..., n) current state x_k
    W_c : (..., L) critic weights W_{c,k}
    W_A : (..., La, m) actor weights W_{A,k}
    X : (..., L, j) X_{k-1} = [dphi_{k-1}, ..., dphi_{k-j}] (zero columns while filling)
    Y : (..., j) Y_{k-1} = [r_{k-1}, ..., r_{k-j}]
    E_c : (..., j) auxiliary error E_{c,k} = Y_{k-1} + W_{c,k}^T X_{k-1} (24)
    n_filled : number of valid columns of X (<= j)
    critic_updates : number of critic updates (26) done so far
    diverged : (...) bool, learners frozen by ``on_divergence="freeze"``
    diverged_step : (...) int, the step k at which each learner diverged (-1: it did not)
    diagnostics : one message per diverged learner, in the order they diverged
    last : what the step that produced this state saw (None at k = 0)
    factor : (..., f, f) the sliding-window factor of solver "window" (f = j for j = L, else
        L; :mod:`adpkit.learners._sliding_ls`), None for the other solvers
    factor_meta : (..., 6) its lam, running trace, age, validity and the counts of
        re-factorizations and exact fallbacks (None for the other solvers)
    """

    k: int
    x: FloatArray
    W_c: FloatArray
    W_A: FloatArray
    X: FloatArray
    Y: FloatArray
    E_c: FloatArray
    n_filled: int
    critic_updates: int
    diverged: np.ndarray
    diverged_step: np.ndarray
    diagnostics: tuple[str, ...] = ()
    last: StepInfo | None = None
    factor: FloatArray | None = None
    factor_meta: FloatArray | None = None


@dataclass(frozen=True, eq=False)
class OnlineRegulatorResult(Solution):
    """A run of :meth:`OnlineRegulator.run` (an :class:`adpkit.Solution`).

    ``n_iter`` is the number of steps done. ``status`` is SUCCESS, or DIVERGED when the run
    stopped on a divergence (``on_divergence="raise"``) or every learner of the batch diverged
    (``"freeze"``); a batch in which only some learners were frozen is SUCCESS, its message
    says how many.

    Batches: ``policy`` and ``value`` apply each learner's weights with numpy broadcasting
    between the leading axes of ``x`` and the batch axes of the weights: for B learners,
    ``x`` (B, n) gives learner b's control at x[b] (so ``simulate(system, result.policy,
    x0_batch, ...)`` runs every learner's closed loop from its own initial state), a single
    ``x`` (n,) gives every learner's control at x, (B, m). :meth:`learner` extracts one learner
    as a result of its own (``to_casadi`` needs one).

    Attributes
    ----------
    W_c, W_A : final weights, (..., L) and (..., La, m)
    critic_basis, actor_basis : phi and sigma
    final_state : the learner state after the last step
    states : (T+1, ..., n) the state sequence actually visited (after resets), or None
    inputs : (T, ..., m) applied inputs, or None
    W_c_hist : (T+1, ..., L) critic weights, or None
    W_A_hist : (T+1, ..., La, m) actor weights, or None
    diverged : (...) bool, the learners that diverged. With "freeze" a frozen learner's
        weights and state stay at its last good step and its recorded inputs are NaN from its
        divergence step on (it applies none); with "raise" the whole batch stops at the step
        before.
    diverged_step : (...) int, the step at which each learner diverged, -1 if it did not
    diagnostics : one message per diverged learner (index, step, what crossed which bound)
    options : the options of the run

    ``stats``: ``frozen`` (bool mask, as ``diverged``), ``diverged_step``, ``n_learners``,
    ``n_frozen``, ``n_steps`` (asked for), ``critic_updates``, ``final_weight_change`` (per
    learner, max |W(T) - W(T-1)| over W_c and W_A; 0 for a frozen learner),
    ``critic_cond_min`` / ``critic_cond_max`` (per learner, extreme condition numbers of X_k^T
    over the critic updates; solvers "lstsq" and "solve", NaN before the first update),
    ``critic_refactors`` / ``critic_fallbacks`` (solver "window", per learner: factorizations
    from scratch and exact pseudo-inverse solves) and ``wall_time_s``.
    """

    W_c: FloatArray
    W_A: FloatArray
    critic_basis: Basis
    actor_basis: Basis
    final_state: OnlineRegulatorState
    states: FloatArray | None = None
    inputs: FloatArray | None = None
    W_c_hist: FloatArray | None = None
    W_A_hist: FloatArray | None = None
    diverged: np.ndarray = field(default_factory=lambda: np.zeros((), bool))
    diverged_step: np.ndarray = field(default_factory=lambda: np.full((), -1))
    diagnostics: tuple[str, ...] = ()
    options: OnlineRegulatorOptions = field(default_factory=OnlineRegulatorOptions)

    @property
    def batch_shape(self) -> tuple[int, ...]:
        """The learners' batch axes (``()`` for a single learner)."""
        return tuple(self.W_c.shape[:-1])

    @property
    def n_diverged(self) -> int:
        """How many learners of the batch diverged."""
        return int(np.count_nonzero(self.diverged))

    def policy(self, x: ArrayLike, t: float | None = None) -> FloatArray:
        """u = W_A^T sigma(x) (29) with the final actor weights; x (..., n) -> (..., m).

        ``t`` is ignored (time-invariant). For a batch see the class docstring (broadcasting).
        """
        return np.einsum("...l,...lm->...m", self.actor_basis(x), self.W_A)

    def value(self, x: ArrayLike, t: float | None = None) -> FloatArray:
        """J^(x) = W_c^T phi(x) (21) with the final critic weights; x (..., n) -> (...)."""
        return np.einsum("...l,...l->...", self.critic_basis(x), self.W_c)

    def learner(self, index: int | np.integer | tuple[int, ...]) -> OnlineRegulatorResult:
        """Learner ``index`` of the batch as a result of its own.

        Its status is DIVERGED with its diagnostic when it diverged, the batch's when the batch
        stopped early for another learner (``on_divergence="raise"``), SUCCESS otherwise.
        """
        batch = self.batch_shape
        idx = (int(index),) if isinstance(index, int | np.integer) else tuple(
            int(i) for i in index)
        if len(idx) != len(batch) or not all(-s <= i < s for i, s in zip(idx, batch,
                                                                        strict=True)):
            raise InvalidParameterError(
                f"index must address one learner of the batch of shape {batch}, got {index!r}")
        idx = tuple(i % s for i, s in zip(idx, batch, strict=True))

        def take(a: Any, lead: int = 0) -> Any:
            return None if a is None else np.array(a[(slice(None),) * lead + idx])

        fs = self.final_state
        last = fs.last
        if last is not None:
            last = StepInfo(take(last.u), take(last.r), take(last.x_next), take(last.e_a),
                            take(last.critic_cond))
        diverged = bool(self.diverged[idx])
        name = f"learner {idx}"
        diagnostics = tuple(d for d in self.diagnostics if d.startswith(name + " "))
        state = OnlineRegulatorState(
            fs.k, take(fs.x), take(fs.W_c), take(fs.W_A), take(fs.X), take(fs.Y), take(fs.E_c),
            fs.n_filled, fs.critic_updates, take(fs.diverged), take(fs.diverged_step),
            diagnostics, last, take(fs.factor), take(fs.factor_meta))
        stats = {k: (take(v) if isinstance(v, np.ndarray) and v.shape[:len(batch)] == batch
                     and v.ndim >= len(batch) else v) for k, v in self.stats.items()}
        stats["n_learners"], stats["n_frozen"] = 1, int(diverged)
        if diverged:
            status, message = Status.DIVERGED, "; ".join(diagnostics) or self.message
        elif self.status is Status.SUCCESS:
            status, message = Status.SUCCESS, (
                f"{name} of the batch: {self.n_iter} online steps, did not diverge")
        else:
            status, message = self.status, f"{name} of the batch: {self.message}"
        return OnlineRegulatorResult(
            status=status, message=message, n_iter=self.n_iter, stats=stats,
            W_c=take(self.W_c), W_A=take(self.W_A), critic_basis=self.critic_basis,
            actor_basis=self.actor_basis, final_state=state, states=take(self.states, 1),
            inputs=take(self.inputs, 1), W_c_hist=take(self.W_c_hist, 1),
            W_A_hist=take(self.W_A_hist, 1), diverged=take(self.diverged),
            diverged_step=take(self.diverged_step), diagnostics=diagnostics,
            options=self.options)

    def require_history(self) -> tuple[FloatArray, FloatArray, FloatArray, FloatArray]:
        """(states, inputs, W_c_hist, W_A_hist); raises InvalidParameterError if not recorded."""
        if (self.states is None or self.inputs is None or self.W_c_hist is None
                or self.W_A_hist is None):
            raise InvalidParameterError(
                "this run recorded no histories: call OnlineRegulator.run with record=True"
            )
        return self.states, self.inputs, self.W_c_hist, self.W_A_hist

    def _casadi_n_states(self) -> int:
        if self.batch_shape:
            raise NotAvailableError(
                f"this result holds a batch of learners {self.batch_shape}; export one with "
                "result.learner(index).to_casadi()")
        return int(self.actor_basis.n_inputs)

    def _casadi_policy(self, x: Any, t: Any) -> Any:
        from adpkit._casadi import require_casadi

        ca = require_casadi()
        return ca.DM(self.W_A).T @ self.actor_basis.casadi(x)


class _Step(NamedTuple):
    """Internal: the outputs of (23)-(31) for the learners given to ``_advance``."""

    x_new: FloatArray
    W_c: FloatArray
    W_A: FloatArray
    X: FloatArray
    Y: FloatArray
    E_c: FloatArray
    info: StepInfo
    updated: bool
    failed: np.ndarray  # critic solve failed (singular or non-finite X_k^T), per learner
    bad_g: np.ndarray  # g(x_k) of the actor update (30) not finite, per learner
    factor: FloatArray | None = None  # solver "window": the new factor and its meta
    factor_meta: FloatArray | None = None


class _LearnerDivergence(DivergenceError):
    """Internal: a DivergenceError of :meth:`OnlineRegulator.update` ("raise") that also
    carries the per-learner mask of the learners that diverged."""

    def __init__(self, message: str, bad: np.ndarray) -> None:
        super().__init__(message)
        self.bad = bad


class OnlineRegulator:
    """Dierks-Jagannathan online regulator: critic (23)-(27) and actor (28)-(31).

    Parameters
    ----------
    system : the DT plant (only sampled: x_{k+1} = system.step(x_k, u_k))
    cost : running cost r = x^T Q x + W(u): a :class:`~adpkit.QuadraticCost` or a
        :class:`~adpkit.costs.TanhSaturatedCost` (numpy backend); its ``greedy_control`` gives
        the actor's target (30)
    critic_basis : phi, L features (S0-06: PolynomialBasis.even(2, 6), L = 15)
    actor_basis : sigma, La features (S0-06: PolynomialBasis.odd(2, 5), La = 12)
    g : the input matrix the learner uses, callable (..., n) -> (..., n, m); default system.g
    options : :class:`OnlineRegulatorOptions`; or its fields as keywords (``**option_keywords``,
        applied on top of ``options``)

    Examples
    --------
    >>> import numpy as np
    >>> from adpkit import PolynomialBasis, QuadraticCost
    >>> from adpkit.systems.jagannathan import online_example1
    >>> reg = OnlineRegulator(online_example1(), QuadraticCost(np.eye(2), 1.0),
    ...                       PolynomialBasis.even(2, 6), PolynomialBasis.odd(2, 5))
    >>> st = reg.init([0.5, -0.5], W_A0=np.r_[0.5, 1.4, np.zeros(10)][:, None])
    >>> reg.update(st).k
    1
    """

    def __init__(
        self,
        system: DiscreteTimeSystem,
        cost: Cost,
        critic_basis: Basis,
        actor_basis: Basis,
        *,
        g: GFunction | None = None,
        options: OnlineRegulatorOptions | None = None,
        **option_keywords: Any,
    ) -> None:
        if not isinstance(system, DiscreteTimeSystem):
            raise InvalidParameterError(
                f"system must be a DiscreteTimeSystem, got {type(system).__name__}"
            )
        if not (isinstance(cost, StateQuadraticCost)
                and callable(getattr(cost, "greedy_control", None))):
            raise InvalidParameterError(
                "cost must be a QuadraticCost or TanhSaturatedCost (a StateQuadraticCost with "
                f"greedy_control), got {type(cost).__name__}"
            )
        n, m = system.n_states, system.n_inputs
        if cost.n_states != n or cost.n_inputs != m:
            raise ShapeError(
                f"cost must have Q ({n}, {n}) and R ({m}, {m}), got Q {cost.Q.shape} and "
                f"R {cost.R.shape}"
            )
        for name, basis in (("critic_basis", critic_basis), ("actor_basis", actor_basis)):
            if not isinstance(basis, Basis):
                raise InvalidParameterError(
                    f"{name} must be an adpkit Basis, got {type(basis).__name__}")
            if basis.n_inputs != n:
                raise ShapeError(f"{name} must take {n} inputs, got {basis.n_inputs}")
        if g is not None and not callable(g):
            raise InvalidParameterError(f"g must be a callable x -> g(x), got {type(g).__name__}")
        self.system, self.cost = system, cost
        self.phi, self.sigma = critic_basis, actor_basis
        self.g = system.g if g is None else g
        self._default_g = g is None
        self.options = resolve_options(OnlineRegulatorOptions, options, option_keywords)
        L = critic_basis.n_features
        j = default_window(L, self.options) if self.options.j is None else int(self.options.j)
        if j < L:
            raise InvalidParameterError(
                f"options.j = {j} past values < L = {L} critic features: X_k (L x j) cannot "
                "span R^L, so update (26) discards the weight components outside span(X_k) and "
                "the critic-actor pair diverges (seed-spec III note 1); use j >= L (or j = None, "
                "the default window)"
            )
        if j > L and self.options.solver == "solve":
            raise InvalidParameterError(
                f"options.solver='solve' needs j == L (square X_k), got j = {j} > L = {L}; "
                "use 'lstsq'"
            )
        self.j, self.L = j, L
        self.n, self.m, self.La = n, m, actor_basis.n_features

    # ------------------------------------------------------------------ state
    def init(
        self,
        x0: ArrayLike,
        W_c0: ArrayLike | None = None,
        W_A0: ArrayLike | None = None,
    ) -> OnlineRegulatorState:
        """Initial learner state at k = 0.

        ``x0`` is (n,) for one learner or (B, n) for B learners; ``W_c0`` (L,) or (B, L)
        (default 0); ``W_A0`` (La, m) or (B, La, m) (default 0; S0-06 starts at u0).
        """
        x = as_float_array("x0", x0)
        check_last_axis("x0", x, self.n)
        batch = x.shape[:-1]
        W_c = batched_weights("W_c0", W_c0, batch, (self.L,))
        W_A = batched_weights("W_A0", W_A0, batch, (self.La, self.m))
        gx = np.asarray(self.g(x))
        want = batch + (self.n, self.m)
        if gx.shape != want:
            raise ShapeError(f"g(x) must return shape {want} for x of shape {x.shape}, got "
                             f"{gx.shape}")
        if not np.all(np.isfinite(gx)):
            raise ShapeError("g(x0) contains NaN or inf")
        X = np.zeros(batch + (self.L, self.j))
        Y = np.zeros(batch + (self.j,))
        F = meta = None
        if self.options.solver == "window":
            from adpkit.learners import _sliding_ls as sliding

            F, meta = sliding.empty_factor(batch, self.L, self.j)
        return OnlineRegulatorState(0, x.copy(), W_c, W_A, X, Y, Y.copy(), 0, 0,
                                    np.zeros(batch, dtype=bool), np.full(batch, -1), (),
                                    None, F, meta)

    def control(self, state: OnlineRegulatorState) -> FloatArray:
        """The actor's output u^_k = W_{A,k}^T sigma(x_k) (29), shape (..., m)."""
        return np.einsum("...l,...lm->...m", self.sigma(state.x), state.W_A)

    # ----------------------------------------------------------------- update
    def update(
        self, state: OnlineRegulatorState, data: OnlineRegulatorData | None = None
    ) -> OnlineRegulatorState:
        """One time step k -> k+1, a pure function of its arguments (``state`` is not modified).

        Applies u_k = W_{A,k}^T sigma(x_k) (+ ``data.noise``, shape (..., m)), samples x_{k+1}
        from the plant, shifts the buffers (24), updates the critic by (26) and the actor by
        (30)-(31) at k+1. When ``data.reset`` (shape (..., n)) is given, the next state is
        replaced by it after the transition has been recorded. What the step saw (u_k, r_k,
        x_{k+1}, e_a) is in the new state's ``last``.

        With ``on_divergence="freeze"`` a learner whose x_{k+1} or weights are not finite or
        exceed the bounds, or whose X_k^T is singular (solver "solve"), keeps its state of step
        k, is marked in ``diverged`` (with the step and a diagnostic) and is not updated again;
        its entries of ``last`` are NaN from then on. The other learners are unaffected (their
        numbers are the same as in a run without the diverging one).

        Raises
        ------
        DivergenceError
            (``on_divergence="raise"``) when x_{k+1} or a weight of some learner is not finite
            or exceeds the bounds of the options, or X_k^T is singular (solver "solve").
        """
        data = OnlineRegulatorData() if data is None else data
        if not isinstance(data, OnlineRegulatorData):
            raise InvalidParameterError(
                f"data must be an OnlineRegulatorData or None, got {type(data).__name__}")
        if self.options.on_divergence == "freeze":
            return self._update_freeze(state, data.noise, data.reset)
        s = self._advance(state.k, state.x, state.W_c, state.W_A, state.X, state.Y, state.E_c,
                          state.n_filled, data.noise, data.reset, check=True,
                          factor=state.factor, factor_meta=state.factor_meta)
        return OnlineRegulatorState(
            state.k + 1, s.x_new, s.W_c, s.W_A, s.X, s.Y, s.E_c,
            min(state.n_filled + 1, self.j), state.critic_updates + int(s.updated),
            state.diverged, state.diverged_step, state.diagnostics, s.info,
            s.factor, s.factor_meta)

    def _advance(
        self, k: int, x: FloatArray, W_c: FloatArray, W_A: FloatArray, Xb: FloatArray,
        Yb: FloatArray, E_c: FloatArray, n_filled: int, noise: ArrayLike | None,
        reset: ArrayLike | None, *, check: bool, factor: FloatArray | None = None,
        factor_meta: FloatArray | None = None,
    ) -> _Step:
        """(23)-(31) for the learners given; ``check`` raises on divergence, otherwise the
        caller inspects the outputs (rows with a bad x_{k+1} get dphi = 0 so the solve of the
        others stays finite)."""
        opt = self.options
        nb = x.ndim - 1
        sig = self.sigma(x)  # sigma(x_k), (..., La)
        u = np.einsum("...l,...lm->...m", sig, W_A)
        if noise is not None:
            u = u + np.asarray(noise, dtype=float)
        x_next = self.system.step(x, u)
        r = self.cost.stage(x, u)  # r_k
        dphi = self.phi(x_next) - self.phi(x)  # dphi_k
        x_actor = x_next  # x_{k+1} of the actor update (30)
        if check:
            self._check(k + 1, x_next, nb, "state", opt.state_bound)
        else:
            bad_x = _bad_rows(x_next, nb, opt.state_bound)
            if bad_x.any():  # these learners are frozen by the caller; keep the others' solve
                # and actor update finite (the cost's Cholesky solve refuses NaN)
                dphi = np.where(bad_x[..., None], 0.0, dphi)
                x_actor = np.where(bad_x[..., None], x, x_next)
        # (24): Y_k, X_k with the newest transition in column 0
        X = np.concatenate([dphi[..., :, None], Xb[..., :, :-1]], axis=-1)
        Y = np.concatenate([r[..., None], Yb[..., :-1]], axis=-1)
        e_a = cond = None
        failed = np.zeros(x.shape[:-1], dtype=bool)
        bad_g = np.zeros(x.shape[:-1], dtype=bool)
        updated = min(n_filled + 1, self.j) == self.j
        if updated and opt.solver == "window":
            W_c, factor, factor_meta = self._window_critic(
                X, Y, E_c, Xb[..., :, -1], factor, factor_meta)
        elif updated:
            W_c, failed, cond = _critic_solve(X, Y, E_c, opt.alpha_c, opt.solver, opt.rcond,
                                              opt.ridge)
        if updated:
            if check and failed.any():
                raise _LearnerDivergence(
                    f"online regulator diverged at step {k + 1}: X_k^T is singular or not "
                    f"finite in update (26) for learner(s) {_indices(failed)} (solver="
                    f"{opt.solver!r}; or its SVD failed); use solver='lstsq', a longer window "
                    "j, more excitation or on_divergence='freeze'", failed)
            W_c_actor = W_c
            if check:  # before the actor: the cost's Cholesky solve refuses NaN
                self._check(k + 1, W_c, nb, "critic weights", opt.weight_bound)
            else:  # a learner with non-finite critic weights is frozen below; its actor
                # update must not stop the batch
                bad_c = ~np.all(np.isfinite(W_c), axis=-1)
                if bad_c.any():
                    W_c_actor = np.where(bad_c[..., None], 0.0, W_c)
            gx = np.asarray(self.g(x), dtype=float)  # g(x_k) of (30)
            bad_g = ~np.all(np.isfinite(gx), axis=(-2, -1))
            if bad_g.any():
                if check:
                    raise _LearnerDivergence(
                        f"online regulator diverged at step {k + 1}: {_G_REASON} for "
                        f"learner(s) {_indices(bad_g)}; the learner's g must be finite on the "
                        "states visited (an identifier's g_hat may not be)", bad_g)
                gx = np.where(bad_g[..., None, None], 0.0, gx)  # frozen by the caller
            W_A, e_a = self._actor_update(W_A, sig, gx, x_actor, W_c_actor)
            if check:
                self._check(k + 1, W_A, nb, "actor weights", opt.weight_bound)
        E_c = Y + np.einsum("...l,...lj->...j", W_c, X)  # E_{c,k+1} (25)
        x_new = x_next if reset is None else np.broadcast_to(
            np.asarray(reset, dtype=float), x_next.shape).copy()
        return _Step(x_new, W_c, W_A, X, Y, E_c, StepInfo(u, r, x_next, e_a, cond), updated,
                     failed, bad_g, factor, factor_meta)

    def _window_critic(
        self, X: FloatArray, Y: FloatArray, E_c: FloatArray, d_old: FloatArray,
        factor: FloatArray | None, meta: FloatArray | None,
    ) -> tuple[FloatArray, FloatArray, FloatArray]:
        """(26) by the sliding-window solver (:func:`adpkit.learners._sliding_ls.window_step`,
        the functions the numba kernel calls): (W_{c,k+1}, new factor, new meta); ``d_old`` is
        the column of X_{k-1} that left the window. The factor arrays are copied (pure)."""
        from adpkit.learners import _sliding_ls as sliding

        opt = self.options
        rhs = opt.alpha_c * np.asarray(E_c, float) - np.asarray(Y, float)
        return sliding.window_step(factor, meta, X, rhs, d_old, opt.ridge, opt.refactor_every,
                                   opt.rcond, True)

    def _update_freeze(
        self, state: OnlineRegulatorState, noise: ArrayLike | None, reset: ArrayLike | None,
    ) -> OnlineRegulatorState:
        """:meth:`update` with ``on_divergence="freeze"``: only the healthy learners step."""
        opt = self.options
        batch = state.x.shape[:-1]
        B = int(np.prod(batch)) if batch else 1
        div = np.asarray(state.diverged, bool).reshape(B).copy()
        step = np.asarray(state.diverged_step).reshape(B).copy()
        act = np.flatnonzero(~div)
        n_filled = min(state.n_filled + 1, self.j)
        if act.size == 0:  # every learner is frozen: nothing moves
            nan = np.full(batch + (self.m,), np.nan)
            return OnlineRegulatorState(
                state.k + 1, state.x, state.W_c, state.W_A, state.X, state.Y, state.E_c,
                n_filled, state.critic_updates, state.diverged, state.diverged_step,
                state.diagnostics,
                StepInfo(nan, np.full(batch, np.nan), np.full(batch + (self.n,), np.nan), None),
                state.factor, state.factor_meta)

        def flat(a: FloatArray) -> FloatArray:
            return np.asarray(a, dtype=float).reshape((B,) + a.shape[len(batch):])

        def ext(a: ArrayLike | None, dim: int) -> FloatArray | None:
            if a is None:
                return None
            return flat(np.broadcast_to(np.asarray(a, dtype=float), batch + (dim,)))[act]

        arrays = [state.x, state.W_c, state.W_A, state.X, state.Y, state.E_c]
        windowed = state.factor is not None and state.factor_meta is not None
        if windowed:
            arrays += [state.factor, state.factor_meta]  # type: ignore[list-item]
        old = [flat(a) for a in arrays]
        x_a, W_c_a, W_A_a, X_a, Y_a, E_c_a = (a[act] for a in old[:6])
        F_a, M_a = (old[6][act], old[7][act]) if windowed else (None, None)
        with np.errstate(over="ignore", invalid="ignore"):
            s = self._advance(state.k, x_a, W_c_a, W_A_a, X_a, Y_a, E_c_a, state.n_filled,
                              ext(noise, self.m), ext(reset, self.n), check=False,
                              factor=F_a, factor_meta=M_a)
            bad_x = _bad_rows(s.info.x_next, 1, opt.state_bound)
            bad_c = _bad_rows(s.W_c, 1, opt.weight_bound) if s.updated else np.zeros_like(bad_x)
            bad_a = _bad_rows(s.W_A, 1, opt.weight_bound) if s.updated else np.zeros_like(bad_x)
        bad = bad_x | bad_c | bad_a | s.failed | s.bad_g
        good = act[~bad]
        new = [a.copy() for a in old]
        parts = [s.x_new, s.W_c, s.W_A, s.X, s.Y, s.E_c]
        if windowed:
            parts += [s.factor, s.factor_meta]  # type: ignore[list-item]
        for full, part in zip(new, parts, strict=True):
            if part is not None:
                full[good] = part[~bad]
        diagnostics = list(state.diagnostics)
        for i in np.flatnonzero(bad):
            b = int(act[i])
            idx = tuple(int(v) for v in np.unravel_index(b, batch)) if batch else ()
            if bad_x[i]:
                what, arr, bound = "state", s.info.x_next, opt.state_bound
            elif s.failed[i] or s.bad_g[i]:
                what, arr, bound = "", None, 0.0
            elif bad_c[i]:
                what, arr, bound = "critic weights", s.W_c, opt.weight_bound
            else:
                what, arr, bound = "actor weights", s.W_A, opt.weight_bound
            if arr is None and s.failed[i]:
                reason = (f"X_k^T is singular or not finite in update (26) (or its SVD "
                          f"failed; solver={opt.solver!r})")
            elif arr is None:
                reason = _G_REASON
            else:
                with np.errstate(invalid="ignore"):
                    big = float(np.max(np.abs(arr[i])))
                reason = _bound_reason(what, big, bound)
            diagnostics.append(_frozen_diagnostic(idx, state.k + 1, reason))
            div[b], step[b] = True, state.k + 1
        info: list[FloatArray | None] = []
        out_parts = (s.info.u, s.info.r, s.info.x_next, s.info.e_a, s.info.critic_cond)
        for out_part, dim in zip(out_parts, ((self.m,), (), (self.n,), (self.m,), ()),
                                 strict=True):
            if out_part is None:
                info.append(None)
                continue
            full = np.full((B,) + dim, np.nan)
            full[good] = out_part[~bad]
            info.append(full.reshape(batch + dim))
        shape = [np.shape(a) for a in arrays]
        out = [a.reshape(sh) for a, sh in zip(new, shape, strict=True)]
        xs, Wcs, WAs, Xs, Ys, Es = out[:6]
        return OnlineRegulatorState(
            state.k + 1, xs, Wcs, WAs, Xs, Ys, Es, n_filled,
            state.critic_updates + int(s.updated), div.reshape(batch), step.reshape(batch),
            tuple(diagnostics),
            StepInfo(info[0], info[1], info[2], info[3], info[4]),  # type: ignore[arg-type]
            out[6] if windowed else None, out[7] if windowed else None)

    def actor_error(
        self, W_A: FloatArray, x: FloatArray, x_next: FloatArray, W_c: FloatArray,
        sig: FloatArray | None = None,
    ) -> FloatArray:
        """Actor error (30), (..., m): e_{a,k} = W_A^T sigma(x_k) - u*, u* the cost's greedy
        control with g(x_k) and dJ/dx = grad phi^T(x_{k+1}) W_c (for a quadratic cost,
        u* = -1/2 R^{-1} g^T(x_k) grad phi^T(x_{k+1}) W_c)."""
        sig = self.sigma(x) if sig is None else sig
        return self._actor_error(W_A, sig, self.g(x), x_next, W_c)

    def _actor_error(self, W_A: FloatArray, sig: FloatArray, gx: FloatArray,
                     x_next: FloatArray, W_c: FloatArray) -> FloatArray:
        """(30) from sigma(x_k) and g(x_k) already evaluated."""
        dV = np.einsum("...ln,...l->...n", self.phi.jacobian(x_next), W_c)
        u_hat = np.einsum("...l,...lm->...m", sig, W_A)
        return u_hat - self.cost.greedy_control(gx, dV)

    def actor_update(
        self, W_A: FloatArray, x: FloatArray, x_next: FloatArray, W_c: FloatArray,
        sig: FloatArray | None = None,
    ) -> tuple[FloatArray, FloatArray]:
        """(31): W_{A,k+1} = W_{A,k} - alpha_a sigma(x_k) e_{a,k}^T / (sigma^T sigma + 1).

        Returns the new actor weights and the error e_{a,k} of (30) before the update.
        """
        sig = self.sigma(x) if sig is None else sig
        return self._actor_update(W_A, sig, self.g(x), x_next, W_c)

    def _actor_update(self, W_A: FloatArray, sig: FloatArray, gx: FloatArray,
                      x_next: FloatArray, W_c: FloatArray) -> tuple[FloatArray, FloatArray]:
        """(31) from sigma(x_k) and g(x_k) already evaluated."""
        e_a = self._actor_error(W_A, sig, gx, x_next, W_c)
        norm = np.sum(sig * sig, axis=-1)[..., None, None] + 1.0
        return W_A - self.options.alpha_a * sig[..., :, None] * e_a[..., None, :] / norm, e_a

    @staticmethod
    def _check(k: int, arr: FloatArray, n_batch: int, what: str, bound: float) -> None:
        bad = _bad_rows(arr, n_batch, bound)
        if bad.any():
            with np.errstate(invalid="ignore"):
                big = float(np.max(np.abs(arr))) if arr.size else 0.0
            who = f" (learner(s) {_indices(bad)})" if n_batch else ""
            raise _LearnerDivergence(_raise_message(k, _bound_reason(what, big, bound) + who),
                                     bad)

    # -------------------------------------------------------------------- run
    def draw_excitation(
        self, n_steps: int, rng: RNG
    ) -> tuple[FloatArray | None, FloatArray | None]:
        """Probing noise (n_steps, m) and reset states (n_steps // reset_every, n) of ONE learner.

        Noise is drawn first, then the resets, so a learner's excitation depends only on its
        own generator (the batched run draws each learner's from its own ``rng``). ``rng`` is
        a Generator or an int seed.
        """
        opt = self.options
        gen = as_generator(rng)
        noise = gen.normal(0.0, opt.noise_std, size=(n_steps, self.m)) if opt.noisy else None
        resets = (
            gen.uniform(opt.reset_low, opt.reset_high, size=(n_steps // opt.reset_every, self.n))
            if opt.resets else None
        )
        return noise, resets

    def run(
        self,
        x0: ArrayLike,
        n_steps: int,
        rng: RNG | Sequence[RNG],
        *,
        W_c0: ArrayLike | None = None,
        W_A0: ArrayLike | None = None,
        record: bool = True,
        throw: bool = True,
    ) -> OnlineRegulatorResult:
        """Run ``n_steps`` online steps from ``x0`` ((n,) or (B, n) for B learners).

        ``rng`` (a Generator or an int seed) draws the excitation; or one per learner (a
        sequence of B of them): learner b then sees exactly the excitation a single run with
        ``rng[b]`` sees. With a single generator and a batch, the learners' excitations are
        drawn from it one after another. Resets happen after steps k with
        (k + 1) % reset_every == 0. ``record`` keeps the state, input and weight histories.

        Returns an :class:`OnlineRegulatorResult`. A divergence (``on_divergence="raise"``,
        or every learner with ``"freeze"``) gives status DIVERGED: with ``throw=True`` (the
        default) :class:`DivergenceError` is raised, with ``throw=False`` the result is
        returned (numpy backend with "raise": the batch as it was at the step before the
        divergence; the compiled loop (backend "numba", which "auto" picks for a linear plant
        with polynomial bases and a quadratic cost): every learner frozen at its own last good
        step, since the compiled loop does not stop the batch).
        """
        if isinstance(n_steps, bool) or not isinstance(n_steps, int | np.integer) \
                or int(n_steps) < 0:
            raise InvalidParameterError(f"n_steps must be an integer >= 0, got {n_steps!r}")
        T = int(n_steps)
        state = self.init(x0, W_c0, W_A0)
        batch = state.x.shape[:-1]
        noise, resets = self._batch_excitation(T, rng, batch)
        t0 = time.perf_counter()
        if self._use_numba():
            return self._finish(self._run_numba(state, T, noise, resets, record, t0), throw)
        Xs = np.empty((T + 1,) + state.x.shape) if record else None
        Us = np.empty((T,) + batch + (self.m,)) if record else None
        Wc = np.empty((T + 1,) + state.W_c.shape) if record else None
        WA = np.empty((T + 1,) + state.W_A.shape) if record else None
        if record:
            Xs[0], Wc[0], WA[0] = state.x, state.W_c, state.W_A  # type: ignore[index]
        every = self.options.reset_every
        cmin = cmax = np.full(batch, np.nan)
        prev, failure, done = state, None, 0
        for k in progress(range(T), total=T, desc="online regulator"):
            rs = resets[(k + 1) // every - 1] if resets is not None and (k + 1) % every == 0 \
                else None
            try:
                new = self.update(state, OnlineRegulatorData(
                    None if noise is None else noise[k], rs))
            except _LearnerDivergence as exc:
                failure = exc
                break
            prev, state, done = state, new, k + 1
            info = state.last
            if info is not None and info.critic_cond is not None:
                cmin, cmax = np.fmin(cmin, info.critic_cond), np.fmax(cmax, info.critic_cond)
            if record:
                Xs[k + 1], Us[k] = state.x, info.u  # type: ignore[index,union-attr]
                Wc[k + 1], WA[k + 1] = state.W_c, state.W_A  # type: ignore[index]
        dw = np.maximum(_max_abs_rows(state.W_c - prev.W_c, len(batch)),
                        _max_abs_rows(state.W_A - prev.W_A, len(batch)))
        diverged, diverged_step, diagnostics = state.diverged, state.diverged_step, \
            state.diagnostics
        message = None
        if failure is not None:
            diverged = np.asarray(failure.bad, bool).reshape(batch)
            diverged_step = np.where(diverged, done + 1, -1)
            message = str(failure)
            diagnostics = tuple(
                f"learner {idx} diverged at step {done + 1} (on_divergence='raise': the run "
                f"stopped at step {done}): {message}" for idx in _index_list(diverged))
            if record:
                Xs, Us = Xs[:done + 1], Us[:done]  # type: ignore[index]
                Wc, WA = Wc[:done + 1], WA[:done + 1]  # type: ignore[index]
        final = OnlineRegulatorState(
            state.k, state.x, state.W_c, state.W_A, state.X, state.Y, state.E_c,
            state.n_filled, state.critic_updates, diverged, diverged_step, diagnostics,
            state.last, state.factor, state.factor_meta)
        cond = (cmin, cmax) if self.options.solver in ("lstsq", "solve") else None
        return self._finish(self._result(final, T, done, (Xs, Us, Wc, WA), dw, cond, message,
                                         time.perf_counter() - t0), throw)

    def _result(
        self, final: OnlineRegulatorState, T: int, done: int,
        hist: tuple[FloatArray | None, ...], dw: FloatArray,
        cond: tuple[FloatArray, FloatArray] | None, failure: str | None, wall: float,
    ) -> OnlineRegulatorResult:
        """The result of a run: status, message and stats from the final state."""
        batch = final.x.shape[:-1]
        B = int(np.prod(batch)) if batch else 1
        n_bad = int(np.count_nonzero(final.diverged))
        if failure is not None:
            status, message = Status.DIVERGED, failure
        elif n_bad == B:
            status = Status.DIVERGED
            message = (f"every learner of the batch ({B}) diverged (on_divergence='freeze'): "
                       + "; ".join(final.diagnostics))
        else:
            status = Status.SUCCESS
            message = f"{done} online steps (eqs. 23-31) of {B} learner(s); " + (
                "none diverged" if n_bad == 0 else
                f"{n_bad} diverged and were frozen (on_divergence='freeze'; stats['frozen'], "
                f"diagnostics): {final.diagnostics[0]}")
        stats: dict[str, Any] = {
            "frozen": np.asarray(final.diverged, bool).copy(),
            "diverged_step": np.asarray(final.diverged_step).copy(),
            "n_learners": B, "n_frozen": n_bad, "n_steps": T,
            "critic_updates": final.critic_updates,
            "final_weight_change": np.where(final.diverged, 0.0, dw),
            "wall_time_s": float(wall),
        }
        if final.factor_meta is not None:  # solver "window": per learner
            from adpkit.learners import _sliding_ls as sliding

            stats.update(sliding.factor_counts(final.factor_meta))
        if cond is not None:
            stats["critic_cond_min"] = np.asarray(cond[0], dtype=float)
            stats["critic_cond_max"] = np.asarray(cond[1], dtype=float)
            # NaN (no update) compares False: only learners that solved above the bound
            ill = np.asarray(stats["critic_cond_max"] > self.options.cond_warn)
            stats["ill_conditioned"] = ill
            if ill.any():
                message += (f"; {int(np.count_nonzero(ill))} learner(s) solved (26) with "
                            f"cond(X_k^T) > cond_warn = {self.options.cond_warn:g} "
                            "(stats['ill_conditioned'], stats['critic_cond_max'])")
        Xs, Us, Wc, WA = hist
        return OnlineRegulatorResult(
            status=status, message=message, n_iter=done, stats=stats, W_c=final.W_c,
            W_A=final.W_A, critic_basis=self.phi, actor_basis=self.sigma, final_state=final,
            states=Xs, inputs=Us, W_c_hist=Wc, W_A_hist=WA, diverged=final.diverged,
            diverged_step=final.diverged_step, diagnostics=final.diagnostics,
            options=self.options)

    def _finish(self, result: OnlineRegulatorResult, throw: bool) -> OnlineRegulatorResult:
        """:func:`adpkit.solution.finish`, after the conditioning warning (``throw=True``)."""
        ill = result.stats.get("ill_conditioned")
        if throw and ill is not None and np.any(ill):
            who = f"learner(s) {_indices(ill)}" if np.ndim(ill) else "the learner"
            warnings.warn(IllConditionedWarning(
                f"online regulator: {who} solved the critic update (26) with "
                f"cond(X_k^T) up to {float(np.nanmax(result.stats['critic_cond_max'])):.3g}, "
                f"above cond_warn = {self.options.cond_warn:g}: its weights may carry large "
                "rounding or truncation errors (a window j of past transitions inside one "
                "reset segment holds a single trajectory; the default is max(L, reset_every + "
                "1)); use a longer window, more excitation, or cond_warn=inf where this is "
                "expected"),
                stacklevel=3)
        return finish(result, throw)

    def _numba_supported(self) -> bool:
        """Whether the compiled kernel covers this learner: a DiscreteLinearSystem with the
        default g, polynomial critic and actor bases, a QuadraticCost and solver "window",
        "lstsq" or "ridge"."""
        from adpkit.bases.polynomial import PolynomialBasis
        from adpkit.systems.linear import DiscreteLinearSystem

        return (isinstance(self.system, DiscreteLinearSystem) and self._default_g
                and isinstance(self.phi, PolynomialBasis)
                and isinstance(self.sigma, PolynomialBasis)
                and type(self.cost) is QuadraticCost and self.options.solver != "solve")

    def _use_numba(self) -> bool:
        """backend "numba", or "auto" where the kernel covers the learner and numba imports."""
        backend = self.options.backend
        if backend != "auto":
            return backend == "numba"
        if not self._numba_supported():
            return False
        from adpkit.learners import _online_regulator_numba as compiled

        return compiled.kernel is not None

    def _run_numba(
        self, state: OnlineRegulatorState, T: int, noise: FloatArray | None,
        resets: FloatArray | None, record: bool, t0: float,
    ) -> OnlineRegulatorResult:
        """:meth:`run` through the compiled per-learner loop (``backend="numba"``)."""
        from adpkit._numba import require_numba
        from adpkit.bases.polynomial import PolynomialBasis
        from adpkit.learners import _online_regulator_numba as compiled
        from adpkit.learners import _sliding_ls as sliding
        from adpkit.systems.linear import DiscreteLinearSystem

        opt = self.options
        system, phi, sigma = self.system, self.phi, self.sigma
        if not (self._numba_supported() and isinstance(system, DiscreteLinearSystem)
                and isinstance(phi, PolynomialBasis) and isinstance(sigma, PolynomialBasis)):
            raise InvalidParameterError(
                "backend='numba' supports a DiscreteLinearSystem with the default g, "
                "PolynomialBasis critic and actor and a QuadraticCost (the tanh-saturated "
                "cost needs backend='numpy'); got "
                f"{type(self.system).__name__}, {type(self.phi).__name__}, "
                f"{type(self.sigma).__name__}, {type(self.cost).__name__}, default g: "
                f"{self._default_g}; use backend='numpy'")
        require_numba()  # (the kernel is None exactly without numba)
        batch = state.x.shape[:-1]
        B = int(np.prod(batch)) if batch else 1
        n, m, L, La, j = self.n, self.m, self.L, self.La, self.j
        nz = np.zeros((0, B, m)) if noise is None else np.ascontiguousarray(
            noise.reshape(T, B, m))
        rs = np.zeros((0, B, n)) if resets is None else np.ascontiguousarray(
            resets.reshape(resets.shape[0], B, n))
        Tr = T if record else 0
        Xs = np.empty((Tr + 1, B, n))
        Us = np.empty((Tr, B, m))
        Wch = np.empty((Tr + 1, B, L))
        WAh = np.empty((Tr + 1, B, La, m))
        xf, Wcf, WAf = np.empty((B, n)), np.empty((B, L)), np.empty((B, La, m))
        Xf, Yf, Ef = np.empty((B, L, j)), np.empty((B, j)), np.empty((B, j))
        step, what, val = np.full(B, -1), np.zeros(B, np.int64), np.zeros(B)
        filled = np.zeros(B, np.int64)
        cmin, cmax, dw = np.empty(B), np.empty(B), np.empty(B)
        Fac, meta = sliding.empty_factor((B,), L, j)
        Bmat = np.asarray(system.B, float)
        # the greedy control u* = M dJ/dx of the cost itself (g = B is constant; for the
        # quadratic cost u* is linear in dJ/dx): M's columns are greedy_control(B, e_i)
        M = np.ascontiguousarray(
            self.cost.greedy_control(np.broadcast_to(Bmat, (n, n, m)), np.eye(n)).T)
        compiled.kernel(
            np.asarray(system.A, float), Bmat, np.asarray(self.cost.Q, float),
            np.asarray(self.cost.R, float), M, phi.exponents, sigma.exponents,
            state.x.reshape(B, n).copy(), state.W_c.reshape(B, L).copy(),
            state.W_A.reshape(B, La, m).copy(), nz, rs, int(opt.reset_every),
            float(opt.alpha_c), float(opt.alpha_a), float(opt.rcond),
            {"lstsq": 0, "ridge": 1, "window": 2}[opt.solver], float(opt.ridge),
            int(opt.refactor_every), float(opt.state_bound),
            float(opt.weight_bound), j, T, record, Fac, meta,
            Xs, Us, Wch, WAh, xf, Wcf, WAf, Xf, Yf, Ef, step, what, val, filled, cmin, cmax, dw)
        names = {1: ("state", opt.state_bound), 2: ("critic weights", opt.weight_bound),
                 3: ("actor weights", opt.weight_bound)}
        bad = np.flatnonzero(step > 0)
        bad = bad[np.argsort(step[bad], kind="stable")]
        failure: str | None = None
        diagnostics = []
        for b in bad:
            what_b, bound = names[int(what[b])]
            reason = _bound_reason(what_b, float(val[b]), bound)
            idx = tuple(int(v) for v in np.unravel_index(int(b), batch)) if batch else ()
            if failure is None and opt.on_divergence == "raise":  # the first to diverge
                who = f" (learner(s) {idx})" if batch else ""
                failure = _raise_message(int(step[b]), reason + who)
            diagnostics.append(_frozen_diagnostic(idx, int(step[b]), reason))
        final = OnlineRegulatorState(
            T, xf.reshape(state.x.shape), Wcf.reshape(state.W_c.shape),
            WAf.reshape(state.W_A.shape), Xf.reshape(state.X.shape), Yf.reshape(state.Y.shape),
            Ef.reshape(state.E_c.shape), min(T, j), max(T - j + 1, 0),
            (step > 0).reshape(batch), step.reshape(batch), tuple(diagnostics), None,
            Fac.reshape(batch + Fac.shape[1:]) if opt.solver == "window" else None,
            meta.reshape(batch + (sliding.META_SIZE,)) if opt.solver == "window" else None)
        hist: tuple[FloatArray | None, ...] = (None, None, None, None)
        if record:
            hist = (Xs.reshape((T + 1,) + state.x.shape), Us.reshape((T,) + batch + (m,)),
                    Wch.reshape((T + 1,) + state.W_c.shape),
                    WAh.reshape((T + 1,) + state.W_A.shape))
        cond = (cmin.reshape(batch), cmax.reshape(batch)) if opt.solver == "lstsq" else None
        return self._result(final, T, T, hist, dw.reshape(batch), cond, failure,
                            time.perf_counter() - t0)

    def _batch_excitation(
        self, T: int, rng: RNG | Sequence[RNG], batch: tuple[int, ...],
    ) -> tuple[FloatArray | None, FloatArray | None]:
        """Excitation arrays with time first: noise (T, ..., m), resets (T // every, ..., n)."""
        B = int(np.prod(batch)) if batch else 1
        if isinstance(rng, Sequence) and not isinstance(rng, str | bytes):
            rngs = [as_generator(r, "rng[i]") for r in rng]
            if len(rngs) != B:
                raise ShapeError(f"rng must be one Generator (or seed) or {B} of them, got "
                                 f"{len(rngs)}")
        else:
            rngs = [as_generator(rng)] * B
        draws = [self.draw_excitation(T, r) for r in rngs]
        out: list[FloatArray | None] = []
        for i in range(2):
            # every learner draws the same kinds of excitation (the same options)
            parts = [p for d in draws if (p := d[i]) is not None]
            if not parts:
                out.append(None)
                continue
            a = np.stack(parts, axis=1)  # (time, B, dim)
            out.append(a.reshape(a.shape[:1] + batch + a.shape[2:]))
        return out[0], out[1]

    def with_options(self, **changes: Any) -> OnlineRegulator:
        """A copy of this learner with some options replaced (validated again)."""
        return OnlineRegulator(self.system, self.cost, self.phi, self.sigma,
                               g=None if self._default_g else self.g,
                               options=self.options.replace(**changes))


def default_window(L: int, options: OnlineRegulatorOptions) -> int:
    """The default window j of (24) for L critic features: max(L, reset_every + 1) when the
    state is reset (``excitation`` "reset" or "both") and the solver is not "solve", else L.

    Why: a window that lies inside one reset segment holds a single closed-loop trajectory
    x_{k+1} = A_c x_k. For a linear plant and quadratic features, phi(x_k) along it is a sum of
    geometric sequences in the products lambda_i lambda_j of A_c's eigenvalues, so X_k is a
    Vandermonde-like matrix in those products; they cluster near 1 for a slowly decaying loop
    and cond(X_k) reaches 1e12 or more (the 3-state plant of issue 9, j = L = 6, resets every
    10 steps: up to 2.8e18; 2 of 8 learners diverged, none converged). A window of
    reset_every + 1 transitions always holds the end of one segment and the start of the
    next, from an independent initial state (measured: 4e7 at most, every learner converged).
    Example 1 (L = 15 > 11) keeps j = L; a longer window there (j = 20 or 30, the least-squares
    reading of (26)) met B1/B2 for 0 of 10 seeds, which is why the rule is not j = 2L.
    "solve" is the LU solve of a square X_k, so j = L there.
    """
    if options.solver == "solve" or not options.resets:
        return int(L)
    return max(int(L), int(options.reset_every) + 1)


_G_REASON = "g(x_k) of the actor update (30) is not finite"


def _bound_reason(what: str, big: float, bound: float) -> str:
    return f"max |{what}| = {big:.3g} exceeds {bound:g} (or is not finite)"


def _raise_message(step: int, reason: str) -> str:
    """The DivergenceError message of ``on_divergence="raise"``."""
    return (f"online regulator diverged at step {step}: {reason}; check that the initial actor "
            "is stabilizing, j >= L and the excitation (seed-spec III notes 1-2), or lower "
            "alpha_a")


def _frozen_diagnostic(idx: tuple[int, ...], step: int, reason: str) -> str:
    """The diagnostic of a learner frozen by ``on_divergence="freeze"``."""
    return f"learner {idx} diverged at step {step}: {reason}; frozen at step {step - 1}"


def _bad_rows(a: FloatArray, n_batch: int, bound: float) -> np.ndarray:
    """Per learner (the first ``n_batch`` axes): max |a| not finite or above ``bound``."""
    big = _max_abs_rows(a, n_batch)
    return ~np.isfinite(big) | (big > bound)


def _max_abs_rows(a: FloatArray, n_batch: int) -> FloatArray:
    """max |a| over all but the first ``n_batch`` axes (NaN propagates)."""
    n_per = int(np.prod(a.shape[n_batch:]))
    flat = np.abs(a).reshape(a.shape[:n_batch] + (n_per,))
    return np.max(flat, axis=-1) if n_per else np.zeros(a.shape[:n_batch])


def _index_list(mask: np.ndarray) -> list[tuple[int, ...]]:
    mask = np.asarray(mask, bool)
    return [tuple(int(v) for v in i) for i in zip(*np.nonzero(mask), strict=True)] \
        if mask.ndim else ([()] if bool(mask) else [])


def _indices(mask: np.ndarray) -> str:
    return ", ".join(map(str, _index_list(mask)))


def _truncated_pinv(A: FloatArray, rcond: float) -> tuple[FloatArray, FloatArray]:
    """(A^+, cond A) per matrix of the stack A (..., p, q): the SVD pseudo-inverse with the
    singular values <= rcond * s_max dropped, computed as numpy's ``pinv(A, rtol=rcond)`` does
    (the same operations, so the same numbers), plus s_max / s_min from the same SVD."""
    u, s, vt = np.linalg.svd(A, full_matrices=False)
    cond = _singular_value_ratio(s)
    large = s > rcond * np.amax(s, axis=-1, keepdims=True)
    s_inv = np.divide(1, s, where=large, out=s.copy())
    s_inv[~large] = 0
    return np.matmul(np.swapaxes(vt, -1, -2),
                     np.multiply(s_inv[..., np.newaxis], np.swapaxes(u, -1, -2))), cond


def _critic_solve(
    X: FloatArray, Y: FloatArray, E_c: FloatArray, alpha_c: float, solver: Solver, rcond: float,
    ridge: float,
) -> tuple[FloatArray, np.ndarray, FloatArray | None]:
    """(26) per learner: (W_{c,k+1}, failed, cond). ``failed`` marks the learners whose X_k^T is
    singular ("solve"), not finite or whose SVD did not converge (their W is NaN, the others are
    computed as usual); cond is the condition number of X_k^T for "lstsq" and "solve" (None
    for "ridge")."""
    batch = X.shape[:-2]
    failed = np.asarray(~np.all(np.isfinite(X), axis=(-2, -1)))
    if failed.any():
        X = np.where(failed[..., None, None], 0.0, X)
    XT = np.swapaxes(X, -1, -2)  # (..., j, L)
    rhs = alpha_c * E_c - Y
    cond = None
    if solver == "ridge":
        G = XT @ X  # (..., j, j)
        tr = np.trace(G, axis1=-2, axis2=-1)
        # an all-zero X_k (tr = 0) gets lambda = 1: any lambda > 0 then gives W = X z = 0
        lam = np.where(tr > 0.0, ridge * tr, 1.0)
        G = G + lam[..., None, None] * np.eye(G.shape[-1])
        z = _solve_each(G, rhs, failed)  # SPD system, one LAPACK gesv per learner
        W = np.asarray((X @ z[..., None])[..., 0], dtype=float)
    elif solver == "solve":
        W = _solve_each(XT, rhs, failed)
        cond = _each(lambda A: _singular_value_ratio(np.linalg.svd(A, compute_uv=False)), XT,
                     (), failed)
    else:
        P, cond = _each(lambda A: _truncated_pinv(A, rcond), XT,
                        (XT.shape[-1], XT.shape[-2]), failed)
        W = np.einsum("...lj,...j->...l", P, rhs)
    if failed.any():
        W = np.where(failed[..., None], np.nan, W)
        if cond is not None:
            cond = np.where(failed, np.nan, cond)
    return W, failed.reshape(batch), cond


def _each(fun: Callable[[FloatArray], Any], A: FloatArray, shape: tuple[int, ...],
          failed: np.ndarray) -> Any:
    """``fun`` on the stack A (..., p, q) at once; if LAPACK fails (an SVD that does not
    converge), on each matrix alone, marking the failing ones in ``failed`` (in place; NaN
    there). ``shape`` is the per-matrix shape of ``fun``'s output, () for a scalar; a pair
    of outputs (``_truncated_pinv``) comes back as a pair."""
    try:
        return fun(A)
    except np.linalg.LinAlgError:
        batch = A.shape[:-2]
        if shape == ():
            out = np.full(batch, np.nan)
            for i in np.ndindex(batch):
                try:
                    out[i] = fun(A[i])
                except np.linalg.LinAlgError:
                    failed[i] = True
            return out
        P, c = np.full(batch + shape, np.nan), np.full(batch, np.nan)
        for i in np.ndindex(batch):
            try:
                P[i], c[i] = fun(A[i])
            except np.linalg.LinAlgError:
                failed[i] = True
        return P, c


def _singular_value_ratio(s: np.ndarray) -> FloatArray:
    """s_max / s_min per row of the singular values s (..., r) (inf for a singular matrix)."""
    with np.errstate(divide="ignore", invalid="ignore"):
        return np.asarray(s[..., 0] / s[..., -1], dtype=float)


def _solve_each(A: FloatArray, b: FloatArray, failed: np.ndarray) -> FloatArray:
    """A z = b for the stack (..., p, p); a singular matrix marks its learner in ``failed``
    (in place) and gives NaN there instead of stopping the batch."""
    try:
        return np.asarray(np.linalg.solve(A, b[..., None])[..., 0], dtype=float)
    except np.linalg.LinAlgError:
        out = np.full(b.shape, np.nan)
        for i in np.ndindex(A.shape[:-2]):
            try:
                out[i] = np.linalg.solve(A[i], b[i])
            except np.linalg.LinAlgError:
                failed[i] = True
        return out


def critic_update(
    X: FloatArray,
    Y: FloatArray,
    E_c: FloatArray,
    alpha_c: float,
    *,
    solver: Solver = "lstsq",
    rcond: float = 1e-7,
    ridge: float = 1e-14,
) -> FloatArray:
    """Critic update (26): W_{c,k+1} = X_k (X_k^T X_k)^{-1} (alpha_c E_{c,k}^T - Y_k^T).

    Computed as the (pseudo-inverse) solution of X_k^T W = alpha_c E_{c,k}^T - Y_k^T, which is
    the same for full-rank X_k with j <= L and the least-squares reading for j > L.

    Parameters
    ----------
    X : (..., L, j) X_k;  Y : (..., j) Y_k;  E_c : (..., j) E_{c,k};  alpha_c : rate of (27)
    solver : "lstsq" (truncated SVD pseudo-inverse, singular values <= ``rcond`` s_max
        dropped: an intentional regularization, see the module docstring), "solve" (LU, j = L)
        or "ridge": W = X_k z with (X_k^T X_k + lambda I) z = alpha_c E^T - Y^T and
        lambda = ``ridge`` * trace(X_k^T X_k) (a Tikhonov-damped (26); any j >= 1)

    Returns
    -------
    (..., L) W_{c,k+1}; then E_{c,k+1} = Y_k + W_{c,k+1}^T X_k = alpha_c E_{c,k} (27).

    Raises
    ------
    DivergenceError
        when X_k^T is singular (solver "solve"), not finite or its SVD fails for some learner
        of the stack
        (:class:`OnlineRegulator` instead freezes only that learner with
        ``on_divergence="freeze"``).
    """
    if solver not in typing.get_args(Solver):
        raise InvalidParameterError(
            f"solver must be one of {', '.join(map(repr, typing.get_args(Solver)))}, got "
            f"{solver!r}")
    W, failed, _ = _critic_solve(np.asarray(X, float), np.asarray(Y, float),
                                 np.asarray(E_c, float), alpha_c, solver, rcond, ridge)
    if failed.any():
        raise DivergenceError(
            f"X_k^T is singular or not finite in update (26) for learner(s) {_indices(failed)}"
            " (or its SVD failed); use solver='lstsq' or more excitation"
        )
    return W


def initial_actor_weights(gains: ArrayLike, n_features: int) -> FloatArray:
    """W_A(0) (La, 1) whose linear part is ``gains`` (u0 = gains . x) and higher terms 0."""
    k = as_float_array("gains", gains, ndim=1)
    W = np.zeros((int(n_features), 1))
    W[: k.size, 0] = k
    return W
