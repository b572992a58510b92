r"""Online near-optimal regulation without policy or value iterations (time-based policy update).

Reference: T. Dierks & S. Jagannathan, "Online optimal control of affine nonlinear discrete-time
systems with unknown internal dynamics by using time-based policy update," IEEE TNNLS 23(7):
1118-1129, 2012 (seed-spec S0-06, section III notes 1 and 2).

Problem: x_{k+1} = f(x_k) + g(x_k) u_k, cost J(x_k) = sum_{i>=k} r_i, r_k = Q(x_k) + u_k^T R u_k.
Optimal control (20): u*_k = -1/2 R^{-1} g^T(x_k) dJ(x_{k+1})/dx_{k+1}. Only g is needed (f is
never used by the learner; the plant is only sampled).

Critic, J^ = W_c^T phi(x) (21)-(22). TD residual (23):
    e_{c,k} = r_{k-1} + W_{c,k}^T (phi(x_k) - phi(x_{k-1})) = r_{k-1} + W_{c,k}^T dphi_{k-1}.
Auxiliary vector over the j most recent transitions (24):
    E_{c,k} = Y_{k-1} + W_{c,k}^T X_{k-1} in R^{1 x j},
    Y_{k-1} = [r_{k-1}, ..., r_{k-j}],  X_{k-1} = [dphi_{k-1}, ..., dphi_{k-j}] in R^{L x j}.
Update (26):  W_{c,k+1} = X_k (X_k^T X_k)^{-1} (alpha_c E_{c,k}^T - Y_k^T),
which makes (27) E_{c,k+1}^T = Y_k^T + X_k^T W_{c,k+1} = alpha_c E_{c,k}^T hold exactly.

Actor, u^ = W_A^T sigma(x) (28)-(29), updated causally at k+1 with x_k, x_{k+1} and W_{c,k+1}:
    (30) e_{a,k} = W_{A,k}^T sigma(x_k) + 1/2 R^{-1} g^T(x_k) grad phi^T(x_{k+1}) W_{c,k+1},
    (31) W_{A,k+1} = W_{A,k} - alpha_a sigma(x_k) e_{a,k}^T / (sigma^T(x_k) sigma(x_k) + 1).

Implementation choices (seed-spec III):

* j >= L is required (note 1). With j < L, X_k cannot span R^L and (26) discards every weight
  component outside span(X_k); the coupled critic-actor diverged in trials, so j < L is refused
  with :class:`InvalidParameterError`. With j = L (the default) X_k is square and (26) is
  ``X_k^{-T}(alpha_c E - Y)``; it is solved by a pseudo-inverse (``solver="lstsq"``, SVD with a
  relative cutoff ``rcond``) because X_k^T X_k is badly conditioned when the high-order terms of
  phi are tiny, or by a plain LU solve (``solver="solve"``). With j > L, (26) is read as the
  least-squares solution of X_k^T W = alpha_c E^T - Y^T and (27) holds only in that sense.
* ``solver="ridge"`` (optional, for throughput; not in the source) replaces the pseudo-inverse
  of (26) by the Tikhonov-regularized normal equations
      (X_k^T X_k + lambda I) z = alpha_c E_{c,k}^T - Y_k^T,   W_{c,k+1} = X_k z,
  i.e. the minimizer of |X_k^T W - (alpha_c E^T - Y^T)|^2 + lambda |W|^2, with
  lambda = ``ridge`` * trace(X_k^T X_k) (relative to |X_k|_F^2 >= s_max^2, so the filter
  s / (s^2 + lambda) damps singular values below about sqrt(ridge) * |X_k|_F where the SVD
  path cuts them at rcond * s_max). One (j x j) SPD solve per step (numpy: a stacked
  ``np.linalg.solve``; numba: a hand-written Cholesky, with X_k^T X_k updated by one new
  row per step as the buffer shifts) instead of an SVD. (27) then holds only approximately
  (the damped directions), and the accuracy on example 1 is measured, not assumed: see
  ``benchmarks/online_throughput.py``. "lstsq" stays the default (it is what meets B1/B2).
* The critic starts updating once the buffer holds j transitions; the actor starts once the
  critic has been updated (an actor update against W_c = 0 would drag the initial stabilizing
  actor to zero).
* Excitation is not specified in the source (note 2). ``excitation="reset"`` re-draws the state
  uniformly in a box every ``reset_every`` steps (an addition, not in the source; with the box
  [-1, 1]^2, 10 steps, j = L = 15, W_c(0) = 0, W_A(0) = u0 and 3000 steps it meets Tier B1/B2 on
  example 1); ``"noise"`` adds zero-mean Gaussian probing noise to the applied input (alone it
  diverged in trials); ``"both"`` does both; ``"none"`` neither. Transitions into a reset keep
  the true successor x_{k+1} = f(x_k) + g(x_k) u_k as data; only the next state is replaced.

The learner's g(x) is a pluggable callable (the known g by default, or an identifier's g_hat).
All arrays carry leading batch axes, so B independent learners run in one vectorized update.
"""

from __future__ import annotations

import dataclasses
import functools
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from typing import Any, Literal

import numpy as np

from adpkit._progress import progress
from adpkit._typing import ArrayLike, FloatArray
from adpkit._validation import as_float_array, check_last_axis, check_option, check_positive
from adpkit.bases.base import Basis
from adpkit.costs.quadratic import QuadraticCost
from adpkit.errors import DivergenceError, InvalidParameterError, ShapeError, missing_dependency
from adpkit.systems.base import DiscreteTimeSystem

GFunction = Callable[[FloatArray], FloatArray]
"""g(x): (..., n) -> (..., n, m), the input matrix the learner designs with."""

Excitation = Literal["reset", "noise", "both", "none"]
_EXCITATIONS = ("reset", "noise", "both", "none")
_SOLVERS = ("lstsq", "solve", "ridge")
Solver = Literal["lstsq", "solve", "ridge"]


@dataclass(frozen=True)
class OnlineRegulatorOptions:
    """Tuning of :class:`OnlineRegulator` (defaults: seed-spec S0-06, example 1).

    Attributes
    ----------
    alpha_c : critic rate of (26)-(27), 0 <= alpha_c < 1 (slide: 1e-6)
    alpha_a : actor rate of (31) (slide: 0.1)
    j : number of past transitions in (24); None means j = L (III note 1; UNKNOWN in the source)
    solver : "lstsq" (SVD pseudo-inverse, recommended), "solve" (LU; only for j = L) or
        "ridge" (optional, cheaper: Tikhonov-regularized normal equations of (26), see the
        module docstring; not the source's update, its accuracy cost is benchmarked)
    ridge : relative Tikhonov weight of solver "ridge": lambda = ridge * trace(X_k^T X_k)
        (default 1e-14, not in the source: on example 1, 3000 steps, seeds 0-29, 1e-15 met
        B1/B2 for 30, 1e-14 for 28, 1e-12 for 20; at 1e-16 the Cholesky of the squared
        conditioning breaks down and learners diverge; ignored by the other solvers)
    rcond : relative singular-value cutoff of the pseudo-inverse (default 1e-7, not in the
        source: on example 1, 1e-9 and below let the ill-conditioned X_k blow the high-order
        weights up, 1e-6 and above leave them noisier; 1e-7 met B1/B2 for 28 of 30 seeds)
    excitation : "reset", "noise", "both" or "none" (III note 2; UNKNOWN in the source)
    reset_every : steps between state resets (default 10, not in the source)
    reset_low, reset_high : box of the uniform resets (default [-1, 1] per axis, not in the source)
    noise_std : standard deviation of the probing noise added to u
    state_bound : a run stops with DivergenceError when max |x| exceeds it
    weight_bound : ... or when max |W_c|, |W_A| exceeds it
    backend : "numpy" (default; batched numpy, one vectorized update per step) or "numba"
        (optional extra ``fast``; :meth:`OnlineRegulator.run` only, for a
        :class:`~adpkit.DiscreteLinearSystem` with the default g, polynomial bases, a quadratic
        cost and solver "lstsq" or "ridge"): each learner's whole run in one compiled loop,
        learners in parallel threads; the same operations (ridge: a Cholesky instead of
        numpy's LU of the same SPD system), so the same numbers to rounding
    on_divergence : what a learner that crosses a bound (or goes non-finite) does: "raise"
        (default) stops the whole run with :class:`DivergenceError`; "freeze" stops updating
        that learner only (its state stays at the last good step), records the step and the
        diagnostic in the state and result, and lets the other learners of the batch go on
    """

    alpha_c: float = 1e-6
    alpha_a: float = 0.1
    j: int | None = None
    solver: Solver = "lstsq"
    rcond: float = 1e-7
    ridge: float = 1e-14
    excitation: Excitation = "reset"
    reset_every: int = 10
    reset_low: float = -1.0
    reset_high: float = 1.0
    noise_std: float = 0.1
    state_bound: float = 1e6
    weight_bound: float = 1e8
    on_divergence: Literal["raise", "freeze"] = "raise"
    backend: Literal["numpy", "numba"] = "numpy"

    def __post_init__(self) -> None:
        check_option("backend", self.backend, ("numpy", "numba"))
        check_option("excitation", self.excitation, _EXCITATIONS)
        check_option("on_divergence", self.on_divergence, ("raise", "freeze"))
        check_option("solver", self.solver, _SOLVERS)
        check_positive("alpha_a", self.alpha_a)
        a = float(self.alpha_c)
        if not np.isfinite(a) or not 0.0 <= a < 1.0:
            raise InvalidParameterError(f"alpha_c must lie in [0, 1), got {self.alpha_c!r}")
        check_positive("rcond", self.rcond)
        check_positive("ridge", self.ridge)
        check_positive("noise_std", self.noise_std, allow_zero=True)
        check_positive("state_bound", self.state_bound)
        check_positive("weight_bound", self.weight_bound)
        if int(self.reset_every) < 1:
            raise InvalidParameterError(f"reset_every must be >= 1, got {self.reset_every}")
        if not self.reset_low < self.reset_high:
            raise InvalidParameterError(
                f"need reset_low < reset_high, got {self.reset_low} and {self.reset_high}"
            )
        if self.j is not None and int(self.j) < 1:
            raise InvalidParameterError(f"j must be >= 1, got {self.j}")

    @property
    def resets(self) -> bool:
        return self.excitation in ("reset", "both")

    @property
    def noisy(self) -> bool:
        return self.excitation in ("noise", "both")


@dataclass(frozen=True)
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
    diverged : (...) bool, learners frozen by ``on_divergence="freeze"`` (None: all healthy)
    diverged_step : (...) int, the step k at which each learner diverged (-1: it did not)
    diagnostics : one message per diverged learner, in the order they diverged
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
    diverged: np.ndarray | None = None
    diverged_step: np.ndarray | None = None
    diagnostics: tuple[str, ...] = ()


@dataclass(frozen=True)
class StepInfo:
    """What one :meth:`OnlineRegulator.update` saw: u_k applied, r_k, x_{k+1} (before a reset)."""

    u: FloatArray
    r: FloatArray
    x_next: FloatArray
    e_a: FloatArray | None


@dataclass(frozen=True)
class OnlineRegulatorResult:
    """A run of :meth:`OnlineRegulator.run`.

    Attributes
    ----------
    W_c, W_A : final weights, (..., L) and (..., La, m)
    states : (T+1, ..., n) the state sequence actually visited (after resets), or None
    inputs : (T, ..., m) applied inputs, or None
    W_c_hist : (T+1, ..., L) critic weights, or None
    W_A_hist : (T+1, ..., La, m) actor weights, or None
    final_state : the learner state after the last step
    diverged : (...) bool, the learners frozen after a divergence (``on_divergence="freeze"``;
        all False otherwise). A frozen learner's weights and state stay at its last good step
        and its recorded inputs are NaN from its divergence step on (it applies none).
    diverged_step : (...) int, the step at which each learner diverged, -1 if it did not
    diagnostics : one message per diverged learner (index, step, what crossed which bound)
    """

    W_c: FloatArray
    W_A: FloatArray
    states: FloatArray | None
    inputs: FloatArray | None
    W_c_hist: FloatArray | None
    W_A_hist: FloatArray | None
    final_state: OnlineRegulatorState
    diverged: np.ndarray | None = None
    diverged_step: np.ndarray | None = None
    diagnostics: tuple[str, ...] = ()

    @property
    def n_diverged(self) -> int:
        """How many learners of the batch diverged (and were frozen)."""
        return 0 if self.diverged is None else int(np.count_nonzero(self.diverged))

    def require_history(self) -> tuple[FloatArray, FloatArray, FloatArray, FloatArray]:
        """(states, inputs, W_c_hist, W_A_hist); raises InvalidParameterError if not recorded."""
        if (self.states is None or self.inputs is None or self.W_c_hist is None
                or self.W_A_hist is None):
            raise InvalidParameterError(
                "this run recorded no histories: call OnlineRegulator.run with record=True"
            )
        return self.states, self.inputs, self.W_c_hist, self.W_A_hist


class OnlineRegulator:
    """Dierks-Jagannathan online regulator: critic (23)-(27) and actor (28)-(31).

    Parameters
    ----------
    system : the DT plant (only sampled: x_{k+1} = system.step(x_k, u_k))
    cost : quadratic running cost r = x^T Q x + u^T R u
    critic_basis : phi, L features (S0-06: PolynomialBasis.even(2, 6), L = 15)
    actor_basis : sigma, La features (S0-06: PolynomialBasis.odd(2, 5), La = 12)
    g : the input matrix the learner uses, callable (..., n) -> (..., n, m); default system.g
    options : :class:`OnlineRegulatorOptions`

    Examples
    --------
    >>> import numpy as np
    >>> from adpkit import PolynomialBasis, QuadraticCost
    >>> from adpkit.systems.jagannathan import online_example1
    >>> reg = OnlineRegulator(online_example1(), QuadraticCost(np.eye(2), 1.0),
    ...                       PolynomialBasis.even(2, 6), PolynomialBasis.odd(2, 5))
    >>> st = reg.init([0.5, -0.5], W_A0=np.r_[0.5, 1.4, np.zeros(10)][:, None])
    >>> st = reg.update(st)[0]
    >>> st.k
    1
    """

    def __init__(
        self,
        system: DiscreteTimeSystem,
        cost: QuadraticCost,
        critic_basis: Basis,
        actor_basis: Basis,
        *,
        g: GFunction | None = None,
        options: OnlineRegulatorOptions | None = None,
    ) -> None:
        if not isinstance(system, DiscreteTimeSystem):
            raise InvalidParameterError(
                f"system must be a DiscreteTimeSystem, got {type(system).__name__}"
            )
        n, m = system.n_states, system.n_inputs
        if cost.n_states != n or cost.n_inputs != m:
            raise ShapeError(
                f"cost must have Q ({n}, {n}) and R ({m}, {m}), got Q {cost.Q.shape} and "
                f"R {cost.R.shape}"
            )
        for name, basis in (("critic_basis", critic_basis), ("actor_basis", actor_basis)):
            if basis.n_inputs != n:
                raise ShapeError(f"{name} must take {n} inputs, got {basis.n_inputs}")
        self.system, self.cost = system, cost
        self.phi, self.sigma = critic_basis, actor_basis
        self.g = system.g if g is None else g
        self._default_g = g is None
        self.options = OnlineRegulatorOptions() if options is None else options
        L = critic_basis.n_features
        j = L if self.options.j is None else int(self.options.j)
        if j < L:
            raise InvalidParameterError(
                f"j = {j} past values < L = {L} critic features: X_k (L x j) cannot span R^L, "
                "so update (26) discards the weight components outside span(X_k) and the "
                "critic-actor pair diverges (seed-spec III note 1); use j >= L (j = L recommended)"
            )
        if j > L and self.options.solver == "solve":
            raise InvalidParameterError(
                f"solver='solve' needs j == L (square X_k), got j = {j} > L = {L}; use 'lstsq'"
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
        W_c = self._weights("W_c0", W_c0, batch, (self.L,))
        W_A = self._weights("W_A0", W_A0, batch, (self.La, self.m))
        gx = np.asarray(self.g(x))
        want = batch + (self.n, self.m)
        if gx.shape != want:
            raise ShapeError(f"g(x) must return shape {want} for x of shape {x.shape}, got "
                             f"{gx.shape}")
        if not np.all(np.isfinite(gx)):
            raise ShapeError("g(x0) contains NaN or inf")
        X = np.zeros(batch + (self.L, self.j))
        Y = np.zeros(batch + (self.j,))
        return OnlineRegulatorState(0, x.copy(), W_c, W_A, X, Y, Y.copy(), 0, 0,
                                    np.zeros(batch, dtype=bool), np.full(batch, -1), ())

    def _weights(self, name: str, W: ArrayLike | None, batch: tuple[int, ...],
                 shape: tuple[int, ...]) -> FloatArray:
        if W is None:
            return np.zeros(batch + shape)
        W = as_float_array(name, W)
        if W.shape == shape or W.shape == batch + shape:
            return np.array(np.broadcast_to(W, batch + shape))
        raise ShapeError(f"{name} must have shape {shape} or {batch + shape}, got {W.shape}")

    def control(self, state: OnlineRegulatorState) -> FloatArray:
        """The actor's output u^_k = W_{A,k}^T sigma(x_k) (29), shape (..., m)."""
        return np.einsum("...l,...lm->...m", self.sigma(state.x), state.W_A)

    # ----------------------------------------------------------------- update
    def update(
        self,
        state: OnlineRegulatorState,
        noise: ArrayLike | None = None,
        reset: ArrayLike | None = None,
    ) -> tuple[OnlineRegulatorState, StepInfo]:
        """One time step k -> k+1, a pure function of its arguments.

        Applies u_k = W_{A,k}^T sigma(x_k) (+ ``noise``, shape (..., m)), samples x_{k+1} from
        the plant, shifts the buffers (24), updates the critic by (26) and the actor by
        (30)-(31) at k+1. When ``reset`` (shape (..., n)) is given, the next state is replaced
        by it after the transition has been recorded.

        With ``on_divergence="freeze"`` a learner whose x_{k+1} or weights are not finite or
        exceed the bounds keeps its state of step k, is marked in ``diverged`` (with the step
        and a diagnostic) and is not updated again; its u, r, x_next in :class:`StepInfo` are
        NaN from then on. The other learners are unaffected (their numbers are the same as in
        a run without the diverging one).

        Raises
        ------
        DivergenceError
            (``on_divergence="raise"``) when x_{k+1} or a weight is not finite or exceeds the
            bounds of the options.
        """
        if self.options.on_divergence == "freeze":
            return self._update_freeze(state, noise, reset)
        x_new, W_c, W_A, X, Y, E_c, u, r, x_next, e_a, updated = self._advance(
            state.k, state.x, state.W_c, state.W_A, state.X, state.Y, state.E_c,
            state.n_filled, noise, reset, check=True)
        new = dataclasses.replace(
            state, k=state.k + 1, x=x_new, W_c=W_c, W_A=W_A, X=X, Y=Y, E_c=E_c,
            n_filled=min(state.n_filled + 1, self.j),
            critic_updates=state.critic_updates + int(updated))
        return new, StepInfo(u, r, x_next, e_a)

    def _advance(
        self, k: int, x: FloatArray, W_c: FloatArray, W_A: FloatArray, Xb: FloatArray,
        Yb: FloatArray, E_c: FloatArray, n_filled: int, noise: ArrayLike | None,
        reset: ArrayLike | None, *, check: bool,
    ) -> tuple[FloatArray, FloatArray, FloatArray, FloatArray, FloatArray, FloatArray,
               FloatArray, FloatArray, FloatArray, FloatArray | None, bool]:
        """(23)-(31) for the learners given; ``check`` raises on divergence, otherwise the
        caller inspects the outputs (rows with a bad x_{k+1} get dphi = 0 so the solve of the
        others stays finite)."""
        opt = self.options
        sig = self.sigma(x)  # sigma(x_k), (..., La)
        u = np.einsum("...l,...lm->...m", sig, W_A)
        if noise is not None:
            u = u + np.asarray(noise, dtype=float)
        x_next = self.system.step(x, u)
        r = self.cost.stage(x, u)  # r_k
        dphi = self.phi(x_next) - self.phi(x)  # dphi_k
        if check:
            self._check(k + 1, x_next, "state", opt.state_bound)
        else:
            bad_x = _bad_rows(x_next, x.ndim - 1, opt.state_bound)
            if bad_x.any():
                dphi = np.where(bad_x[..., None], 0.0, dphi)
        # (24): Y_k, X_k with the newest transition in column 0
        X = np.concatenate([dphi[..., :, None], Xb[..., :, :-1]], axis=-1)
        Y = np.concatenate([r[..., None], Yb[..., :-1]], axis=-1)
        e_a = None
        updated = min(n_filled + 1, self.j) == self.j
        if updated:
            W_c = critic_update(X, Y, E_c, opt.alpha_c, solver=opt.solver, rcond=opt.rcond,
                                ridge=opt.ridge)
            W_A, e_a = self.actor_update(W_A, x, x_next, W_c, sig=sig)
            if check:
                self._check(k + 1, W_c, "critic weights", opt.weight_bound)
                self._check(k + 1, W_A, "actor weights", opt.weight_bound)
        E_c = Y + np.einsum("...l,...lj->...j", W_c, X)  # E_{c,k+1} (25)
        x_new = x_next if reset is None else np.broadcast_to(
            np.asarray(reset, dtype=float), x_next.shape).copy()
        return x_new, W_c, W_A, X, Y, E_c, u, r, x_next, e_a, updated

    def _update_freeze(
        self, state: OnlineRegulatorState, noise: ArrayLike | None, reset: ArrayLike | None,
    ) -> tuple[OnlineRegulatorState, StepInfo]:
        """:meth:`update` with ``on_divergence="freeze"``: only the healthy learners step."""
        opt = self.options
        batch = state.x.shape[:-1]
        B = int(np.prod(batch)) if batch else 1
        div = (np.zeros(B, bool) if state.diverged is None
               else np.asarray(state.diverged, bool).reshape(B).copy())
        step = (np.full(B, -1) if state.diverged_step is None
                else np.asarray(state.diverged_step).reshape(B).copy())
        act = np.flatnonzero(~div)
        if act.size == 0:  # every learner is frozen: nothing moves
            nan = np.full(batch + (self.m,), np.nan)
            return dataclasses.replace(state, k=state.k + 1), StepInfo(
                nan, np.full(batch, np.nan), np.full(batch + (self.n,), np.nan), None)

        def flat(a: FloatArray) -> FloatArray:
            return np.asarray(a, dtype=float).reshape((B,) + a.shape[len(batch):])

        def ext(a: ArrayLike | None, dim: int) -> FloatArray | None:
            if a is None:
                return None
            return flat(np.broadcast_to(np.asarray(a, dtype=float), batch + (dim,)))[act]

        old = [flat(a) for a in (state.x, state.W_c, state.W_A, state.X, state.Y, state.E_c)]
        x_a, W_c_a, W_A_a, X_a, Y_a, E_c_a = (a[act] for a in old)
        with np.errstate(over="ignore", invalid="ignore"):
            x_new, W_c, W_A, X, Y, E_c, u, r, x_next, e_a, updated = self._advance(
                state.k, x_a, W_c_a, W_A_a, X_a, Y_a, E_c_a, state.n_filled, ext(noise, self.m),
                ext(reset, self.n), check=False)
            bad_x = _bad_rows(x_next, 1, opt.state_bound)
            bad_w = (_bad_rows(W_c, 1, opt.weight_bound) | _bad_rows(W_A, 1, opt.weight_bound)
                     if updated else np.zeros_like(bad_x))
        bad = bad_x | bad_w
        good = act[~bad]
        new = [a.copy() for a in old]
        for full, part in zip(new, (x_new, W_c, W_A, X, Y, E_c), strict=True):
            full[good] = part[~bad]
        diagnostics = list(state.diagnostics)
        for i in np.flatnonzero(bad):
            b = int(act[i])
            what, arr, bound = (("state", x_next, opt.state_bound) if bad_x[i] else
                                ("critic weights", W_c, opt.weight_bound)
                                if _bad_rows(W_c[i:i + 1], 1, opt.weight_bound)[0]
                                else ("actor weights", W_A, opt.weight_bound))
            with np.errstate(invalid="ignore"):
                big = float(np.max(np.abs(arr[i])))
            idx = np.unravel_index(b, batch) if batch else ()
            diagnostics.append(
                f"learner {tuple(int(v) for v in idx)} diverged at step {state.k + 1}: max "
                f"|{what}| = {big:.3g} exceeds {bound:g} (or is not finite); frozen at step "
                f"{state.k}")
            div[b], step[b] = True, state.k + 1
        info: list[FloatArray | None] = []
        for out_part, dim in ((u, (self.m,)), (r, ()), (x_next, (self.n,)),
                              (e_a, (self.m,))):
            if out_part is None:
                info.append(None)
                continue
            full = np.full((B,) + dim, np.nan)
            full[good] = out_part[~bad]
            info.append(full.reshape(batch + dim))
        shape = [a.shape for a in (state.x, state.W_c, state.W_A, state.X, state.Y, state.E_c)]
        xs, Wcs, WAs, Xs, Ys, Es = (a.reshape(s) for a, s in zip(new, shape, strict=True))
        out = dataclasses.replace(
            state, k=state.k + 1, x=xs, W_c=Wcs, W_A=WAs, X=Xs, Y=Ys, E_c=Es,
            n_filled=min(state.n_filled + 1, self.j),
            critic_updates=state.critic_updates + int(updated),
            diverged=div.reshape(batch), diverged_step=step.reshape(batch),
            diagnostics=tuple(diagnostics))
        return out, StepInfo(info[0], info[1], info[2], info[3])  # type: ignore[arg-type]

    def actor_error(
        self, W_A: FloatArray, x: FloatArray, x_next: FloatArray, W_c: FloatArray,
        sig: FloatArray | None = None,
    ) -> FloatArray:
        """Actor error (30), (..., m).

        e_{a,k} = W_A^T sigma(x_k) + 1/2 R^{-1} g^T(x_k) grad phi^T(x_{k+1}) W_c.
        """
        sig = self.sigma(x) if sig is None else sig
        dV = np.einsum("...ln,...l->...n", self.phi.jacobian(x_next), W_c)
        u_hat = np.einsum("...l,...lm->...m", sig, W_A)
        return u_hat - self.cost.greedy_control(self.g(x), dV)

    def actor_update(
        self, W_A: FloatArray, x: FloatArray, x_next: FloatArray, W_c: FloatArray,
        sig: FloatArray | None = None,
    ) -> tuple[FloatArray, FloatArray]:
        """(31): W_{A,k+1} = W_{A,k} - alpha_a sigma(x_k) e_{a,k}^T / (sigma^T sigma + 1).

        Returns the new actor weights and the error e_{a,k} of (30) before the update.
        """
        sig = self.sigma(x) if sig is None else sig
        e_a = self.actor_error(W_A, x, x_next, W_c, sig)
        norm = np.sum(sig * sig, axis=-1)[..., None, None] + 1.0
        return W_A - self.options.alpha_a * sig[..., :, None] * e_a[..., None, :] / norm, e_a

    @staticmethod
    def _check(k: int, arr: FloatArray, what: str, bound: float) -> None:
        big = float(np.max(np.abs(arr))) if arr.size else 0.0
        if not np.isfinite(big) or big > bound:
            raise DivergenceError(
                f"online regulator diverged at step {k}: max |{what}| = {big:.3g} exceeds "
                f"{bound:g} (or is not finite); check that the initial actor is stabilizing, "
                "j >= L and the excitation (seed-spec III notes 1-2), or lower alpha_a"
            )

    # -------------------------------------------------------------------- run
    def draw_excitation(
        self, n_steps: int, rng: np.random.Generator
    ) -> tuple[FloatArray | None, FloatArray | None]:
        """Probing noise (n_steps, m) and reset states (n_steps // reset_every, n) of ONE learner.

        Noise is drawn first, then the resets, so a learner's excitation depends only on its
        own generator (the batched run draws each learner's from its own ``rng``).
        """
        opt = self.options
        noise = rng.normal(0.0, opt.noise_std, size=(n_steps, self.m)) if opt.noisy else None
        resets = (
            rng.uniform(opt.reset_low, opt.reset_high, size=(n_steps // opt.reset_every, self.n))
            if opt.resets else None
        )
        return noise, resets

    def run(
        self,
        x0: ArrayLike,
        n_steps: int,
        rng: np.random.Generator | Sequence[np.random.Generator],
        *,
        W_c0: ArrayLike | None = None,
        W_A0: ArrayLike | None = None,
        record: bool = True,
    ) -> OnlineRegulatorResult:
        """Run ``n_steps`` online steps from ``x0`` ((n,) or (B, n) for B learners).

        ``rng`` is one generator, or one per learner (a sequence of B generators): learner b
        then sees exactly the excitation a single run with ``rng[b]`` sees. With a single
        generator and a batch, the learners' excitations are drawn from it one after another.
        Resets happen after steps k with (k + 1) % reset_every == 0.
        """
        T = int(n_steps)
        if T < 0:
            raise InvalidParameterError(f"n_steps must be >= 0, got {n_steps}")
        state = self.init(x0, W_c0, W_A0)
        batch = state.x.shape[:-1]
        noise, resets = self._batch_excitation(T, rng, batch)
        if self.options.backend == "numba":
            return self._run_numba(state, T, noise, resets, record)
        Xs = np.empty((T + 1,) + state.x.shape) if record else None
        Us = np.empty((T,) + batch + (self.m,)) if record else None
        Wc = np.empty((T + 1,) + state.W_c.shape) if record else None
        WA = np.empty((T + 1,) + state.W_A.shape) if record else None
        if record:
            Xs[0], Wc[0], WA[0] = state.x, state.W_c, state.W_A  # type: ignore[index]
        every = self.options.reset_every
        for k in progress(range(T), total=T, desc="online regulator"):
            rs = resets[(k + 1) // every - 1] if resets is not None and (k + 1) % every == 0 \
                else None
            state, info = self.update(state, None if noise is None else noise[k], rs)
            if record:
                Xs[k + 1], Us[k] = state.x, info.u  # type: ignore[index]
                Wc[k + 1], WA[k + 1] = state.W_c, state.W_A  # type: ignore[index]
        return OnlineRegulatorResult(state.W_c, state.W_A, Xs, Us, Wc, WA, state,
                                     state.diverged, state.diverged_step, state.diagnostics)

    def _run_numba(
        self, state: OnlineRegulatorState, T: int, noise: FloatArray | None,
        resets: FloatArray | None, record: bool,
    ) -> OnlineRegulatorResult:
        """:meth:`run` through the compiled per-learner loop (``backend="numba"``)."""
        from adpkit.bases.polynomial import PolynomialBasis
        from adpkit.systems.linear import DiscreteLinearSystem

        opt = self.options
        system, phi, sigma = self.system, self.phi, self.sigma
        if not (isinstance(system, DiscreteLinearSystem) and self._default_g
                and isinstance(phi, PolynomialBasis) and isinstance(sigma, PolynomialBasis)
                and type(self.cost) is QuadraticCost and opt.solver in ("lstsq", "ridge")):
            raise InvalidParameterError(
                "backend='numba' supports a DiscreteLinearSystem with the default g, "
                "PolynomialBasis critic and actor, a QuadraticCost and solver 'lstsq' or "
                "'ridge'; got "
                f"{type(self.system).__name__}, {type(self.phi).__name__}, "
                f"{type(self.sigma).__name__}, {type(self.cost).__name__}, solver="
                f"{opt.solver!r}, default g: {self._default_g}; use backend='numpy'")
        kernel = _numba_kernel()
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
        R = np.asarray(self.cost.R, float)
        kernel(np.asarray(system.A, float), np.asarray(system.B, float),
               np.asarray(self.cost.Q, float), R, np.linalg.inv(R),
               phi.exponents, sigma.exponents,
               state.x.reshape(B, n).copy(), state.W_c.reshape(B, L).copy(),
               state.W_A.reshape(B, La, m).copy(), nz, rs, int(opt.reset_every),
               float(opt.alpha_c), float(opt.alpha_a), float(opt.rcond),
               opt.solver == "ridge", float(opt.ridge), float(opt.state_bound),
               float(opt.weight_bound), j, T, record,
               Xs, Us, Wch, WAh, xf, Wcf, WAf, Xf, Yf, Ef, step, what, val, filled)
        names = {1: ("state", opt.state_bound), 2: ("critic weights", opt.weight_bound),
                 3: ("actor weights", opt.weight_bound)}
        bad = np.flatnonzero(step > 0)
        bad = bad[np.argsort(step[bad], kind="stable")]
        if bad.size and opt.on_divergence == "raise":
            b0 = int(bad[0])
            what_b, bound = names[int(what[b0])]
            raise DivergenceError(
                f"online regulator diverged at step {int(step[b0])}: max |{what_b}| = "
                f"{val[b0]:.3g} exceeds {bound:g} (or is not finite); check that the initial "
                "actor is stabilizing, j >= L and the excitation (seed-spec III notes 1-2), "
                "or lower alpha_a")
        diagnostics = []
        for b in bad:
            what_b, bound = names[int(what[b])]
            idx = tuple(int(v) for v in np.unravel_index(int(b), batch)) if batch else ()
            diagnostics.append(
                f"learner {idx} diverged at step {int(step[b])}: max |{what_b}| = "
                f"{val[b]:.3g} exceeds {bound:g} (or is not finite); frozen at step "
                f"{int(step[b]) - 1}")
        n_filled = min(T, j)
        final = OnlineRegulatorState(
            T, xf.reshape(state.x.shape), Wcf.reshape(state.W_c.shape),
            WAf.reshape(state.W_A.shape), Xf.reshape(state.X.shape), Yf.reshape(state.Y.shape),
            Ef.reshape(state.E_c.shape), n_filled, max(T - j + 1, 0),
            (step > 0).reshape(batch), step.reshape(batch), tuple(diagnostics))
        if not record:
            return OnlineRegulatorResult(final.W_c, final.W_A, None, None, None, None, final,
                                         final.diverged, final.diverged_step, final.diagnostics)
        return OnlineRegulatorResult(
            final.W_c, final.W_A, Xs.reshape((T + 1,) + state.x.shape),
            Us.reshape((T,) + batch + (m,)), Wch.reshape((T + 1,) + state.W_c.shape),
            WAh.reshape((T + 1,) + state.W_A.shape), final, final.diverged,
            final.diverged_step, final.diagnostics)

    def _batch_excitation(
        self, T: int, rng: np.random.Generator | Sequence[np.random.Generator],
        batch: tuple[int, ...],
    ) -> tuple[FloatArray | None, FloatArray | None]:
        """Excitation arrays with time first: noise (T, ..., m), resets (T // every, ..., n)."""
        if isinstance(rng, np.random.Generator):
            B = int(np.prod(batch)) if batch else 1
            rngs: Sequence[np.random.Generator] = [rng] * B
        else:
            rngs = list(rng)
            B = int(np.prod(batch)) if batch else 1
            if len(rngs) != B:
                raise ShapeError(f"rng must be one Generator or {B} of them, got {len(rngs)}")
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
        """A copy of this learner with some options replaced."""
        return OnlineRegulator(self.system, self.cost, self.phi, self.sigma, g=self.g,
                               options=dataclasses.replace(self.options, **changes))


def _bad_rows(a: FloatArray, n_batch: int, bound: float) -> np.ndarray:
    """Per learner (the first ``n_batch`` axes): max |a| not finite or above ``bound``."""
    n_per = int(np.prod(a.shape[n_batch:]))
    flat = np.abs(a).reshape(a.shape[:n_batch] + (n_per,))
    big = np.max(flat, axis=-1) if n_per else np.zeros(a.shape[:n_batch])
    return ~np.isfinite(big) | (big > bound)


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
    solver : "lstsq" (SVD pseudo-inverse with relative cutoff ``rcond``), "solve" (LU, j = L)
        or "ridge": W = X_k z with (X_k^T X_k + lambda I) z = alpha_c E^T - Y^T and
        lambda = ``ridge`` * trace(X_k^T X_k) (a Tikhonov-damped (26); any j >= 1)

    Returns
    -------
    (..., L) W_{c,k+1}; then E_{c,k+1} = Y_k + W_{c,k+1}^T X_k = alpha_c E_{c,k} (27).
    """
    XT = np.swapaxes(X, -1, -2)  # (..., j, L)
    rhs = alpha_c * E_c - Y
    if solver == "ridge":
        G = XT @ X  # (..., j, j)
        tr = np.trace(G, axis1=-2, axis2=-1)
        # an all-zero X_k (tr = 0) gets lambda = 1: any lambda > 0 then gives W = X z = 0
        lam = np.where(tr > 0.0, ridge * tr, 1.0)
        G = G + lam[..., None, None] * np.eye(G.shape[-1])
        z = np.linalg.solve(G, rhs[..., None])  # SPD system, one LAPACK gesv per learner
        return np.asarray((X @ z)[..., 0], dtype=float)
    if solver == "solve":
        try:
            return np.asarray(np.linalg.solve(XT, rhs[..., None])[..., 0], dtype=float)
        except np.linalg.LinAlgError as exc:
            raise DivergenceError(
                "X_k^T is singular in update (26); use solver='lstsq' or more excitation"
            ) from exc
    return np.einsum("...lj,...j->...l", np.linalg.pinv(XT, rtol=rcond), rhs)


def initial_actor_weights(gains: ArrayLike, n_features: int) -> FloatArray:
    """W_A(0) (La, 1) whose linear part is ``gains`` (u0 = gains . x) and higher terms 0."""
    k = as_float_array("gains", gains, ndim=1)
    W = np.zeros((int(n_features), 1))
    W[: k.size, 0] = k
    return W


# --------------------------------------------------------------------------- numba backend
@functools.lru_cache(maxsize=1)
def _numba_kernel() -> Callable[..., None]:
    """Compile the fused per-learner run of (23)-(31) (linear plant, polynomial bases).

    Every learner runs its whole trajectory in one compiled loop (learners in parallel with
    ``prange``), with the same operations as :meth:`OnlineRegulator.update`: the critic (26)
    is the same SVD pseudo-inverse (LAPACK gesdd, singular values <= rcond * s_max dropped),
    or with ``use_ridge`` the ridge solve by a hand-written Cholesky of X^T X + lambda I.
    """
    try:
        import numba
    except ImportError as exc:  # pragma: no cover - depends on the environment
        raise missing_dependency("numba", "fast") from exc

    @numba.njit(cache=False, fastmath=False)
    def monomials(x, E, pw, out):  # type: ignore[no-untyped-def]
        n = x.shape[0]
        for i in range(n):
            pw[i, 0] = 1.0
            for p in range(1, pw.shape[1]):
                pw[i, p] = pw[i, p - 1] * x[i]
        for l_ in range(E.shape[0]):
            v = 1.0
            for i in range(n):
                v *= pw[i, E[l_, i]]
            out[l_] = v

    @numba.njit(cache=False, parallel=True, fastmath=False)
    def kernel(A, Bm, Q, R, Rinv, Ephi, Esig, x0, Wc0, WA0, noise, resets, reset_every,
               alpha_c, alpha_a, rcond, use_ridge, ridge, state_bound, weight_bound, j, T,
               record,
               Xs, Us, Wch, WAh, xf, Wcf, WAf, Xf, Yf, Ef, div_step, div_what, div_val,
               n_filled_out):  # type: ignore[no-untyped-def]
        nb, n = x0.shape
        m = Bm.shape[1]
        L, La = Ephi.shape[0], Esig.shape[0]
        maxp = max(Ephi.max(), Esig.max()) + 1
        for b in numba.prange(nb):
            x = x0[b].copy()
            Wc = Wc0[b].copy()
            WA = WA0[b].copy()
            X = np.zeros((L, j))
            Y = np.zeros(j)
            Xp = np.zeros((L, j))
            Yp = np.zeros(j)
            Ec = np.zeros(j)
            pw = np.empty((n, maxp))
            s = np.empty(La)
            ph = np.empty(L)
            phn = np.empty(L)
            u = np.empty(m)
            xn = np.empty(n)
            dV = np.empty(n)
            rhs = np.empty(j)
            G = np.zeros((j, j))  # X^T X of the current buffer (ridge), kept in step with X
            Gs = np.empty((j, j))
            filled = 0
            if record:
                Xs[0, b] = x
                Wch[0, b] = Wc
                WAh[0, b] = WA
            for k in range(T):
                monomials(x, Esig, pw, s)
                for q in range(m):
                    acc = 0.0
                    for l_ in range(La):
                        acc += s[l_] * WA[l_, q]
                    if noise.shape[0] > 0:
                        acc += noise[k, b, q]
                    u[q] = acc
                big = 0.0
                for i in range(n):
                    acc = 0.0
                    for p in range(n):
                        acc += A[i, p] * x[p]
                    for q in range(m):
                        acc += Bm[i, q] * u[q]
                    xn[i] = acc
                    if abs(acc) > big or acc != acc:
                        big = abs(acc)
                if not (big <= state_bound):  # also catches NaN
                    div_step[b], div_what[b], div_val[b] = k + 1, 1, big
                    break
                r = 0.0
                for i in range(n):
                    for p in range(n):
                        r += x[i] * Q[i, p] * x[p]
                for q in range(m):
                    for p in range(m):
                        r += u[q] * R[q, p] * u[p]
                monomials(x, Ephi, pw, ph)
                monomials(xn, Ephi, pw, phn)
                for c in range(j):  # step-k buffers, restored if the weights diverge
                    Yp[c] = Y[c]
                    for l_ in range(L):
                        Xp[l_, c] = X[l_, c]
                # (24): shift the buffers, newest transition in column 0
                for c in range(j - 1, 0, -1):
                    Y[c] = Y[c - 1]
                    for l_ in range(L):
                        X[l_, c] = X[l_, c - 1]
                Y[0] = r
                for l_ in range(L):
                    X[l_, 0] = phn[l_] - ph[l_]
                if use_ridge:
                    # the shift moves G = X^T X down the diagonal; only row/column 0 is new
                    for c in range(j - 1, 0, -1):
                        for c2 in range(j - 1, 0, -1):
                            G[c, c2] = G[c - 1, c2 - 1]
                    for c in range(j):
                        acc = 0.0
                        for l_ in range(L):
                            acc += X[l_, 0] * X[l_, c]
                        G[0, c] = acc
                        G[c, 0] = acc
                filled = min(filled + 1, j)
                WAn = WA
                Wcn = Wc
                if filled == j:
                    if use_ridge:
                        # ridge (26): (G + lambda I) z = alpha_c E_c - Y by Cholesky, W = X z
                        for c in range(j):
                            rhs[c] = alpha_c * Ec[c] - Y[c]
                        tr = 0.0
                        for c in range(j):
                            tr += G[c, c]
                        lam = ridge * tr if tr > 0.0 else 1.0  # X = 0: W = 0
                        for c in range(j):  # lower Cholesky factor of G + lambda I into Gs
                            for c2 in range(c + 1):
                                acc = G[c, c2] + (lam if c == c2 else 0.0)
                                for t in range(c2):
                                    acc -= Gs[c, t] * Gs[c2, t]
                                if c == c2:
                                    Gs[c, c] = np.sqrt(acc) if acc > 0.0 else np.nan
                                else:
                                    Gs[c, c2] = acc / Gs[c2, c2]
                        for c in range(j):  # forward: Gs y = rhs
                            acc = rhs[c]
                            for t in range(c):
                                acc -= Gs[c, t] * rhs[t]
                            rhs[c] = acc / Gs[c, c]
                        for c in range(j - 1, -1, -1):  # backward: Gs^T z = y
                            acc = rhs[c]
                            for t in range(c + 1, j):
                                acc -= Gs[t, c] * rhs[t]
                            rhs[c] = acc / Gs[c, c]
                        Wcn = np.zeros(L)
                        for l_ in range(L):
                            acc = 0.0
                            for c in range(j):
                                acc += X[l_, c] * rhs[c]
                            Wcn[l_] = acc
                    else:
                        # (26): W = pinv(X^T) (alpha_c E_c - Y), SVD with relative cutoff rcond
                        for c in range(j):
                            rhs[c] = alpha_c * Ec[c] - Y[c]
                        U_, sv, Vh = np.linalg.svd(X.T.copy())
                        cut = rcond * sv[0]
                        Wcn = np.zeros(L)
                        for t in range(sv.shape[0]):
                            if sv[t] > cut:
                                coef = 0.0
                                for c in range(j):
                                    coef += U_[c, t] * rhs[c]
                                coef /= sv[t]
                                for l_ in range(L):
                                    Wcn[l_] += Vh[t, l_] * coef
                    # (30)-(31) at k+1 with x_k, x_{k+1}, W_{c,k+1}; g = B
                    for i in range(n):
                        dV[i] = 0.0
                    for l_ in range(L):  # grad phi(x_{k+1})^T W_c
                        for i in range(n):
                            e = Ephi[l_, i]
                            if e == 0:
                                continue
                            v = e * Wcn[l_]
                            for p in range(n):
                                v *= pw[p, Ephi[l_, p] - 1] if p == i else pw[p, Ephi[l_, p]]
                            dV[i] += v
                    ss = 1.0
                    for l_ in range(La):
                        ss += s[l_] * s[l_]
                    WAn = WA.copy()
                    for q in range(m):
                        gdv = 0.0
                        uh = 0.0
                        for l_ in range(La):
                            uh += s[l_] * WA[l_, q]
                        ea = uh
                        for p in range(m):
                            gdv = 0.0
                            for i in range(n):
                                gdv += Bm[i, p] * dV[i]
                            ea += 0.5 * Rinv[q, p] * gdv
                        for l_ in range(La):
                            WAn[l_, q] = WA[l_, q] - alpha_a * s[l_] * ea / ss
                    bc = 0.0
                    for l_ in range(L):
                        if abs(Wcn[l_]) > bc or Wcn[l_] != Wcn[l_]:
                            bc = abs(Wcn[l_])
                    if not (bc <= weight_bound):
                        div_step[b], div_what[b], div_val[b] = k + 1, 2, bc
                        X[:, :] = Xp
                        Y[:] = Yp
                        break
                    ba = 0.0
                    for l_ in range(La):
                        for q in range(m):
                            if abs(WAn[l_, q]) > ba or WAn[l_, q] != WAn[l_, q]:
                                ba = abs(WAn[l_, q])
                    if not (ba <= weight_bound):
                        div_step[b], div_what[b], div_val[b] = k + 1, 3, ba
                        X[:, :] = Xp
                        Y[:] = Yp
                        break
                Wc = Wcn
                WA = WAn
                for c in range(j):  # E_{c,k+1} (25)
                    acc = Y[c]
                    for l_ in range(L):
                        acc += Wc[l_] * X[l_, c]
                    Ec[c] = acc
                if resets.shape[0] > 0 and (k + 1) % reset_every == 0:
                    for i in range(n):
                        x[i] = resets[(k + 1) // reset_every - 1, b, i]
                else:
                    for i in range(n):
                        x[i] = xn[i]
                if record:
                    Xs[k + 1, b] = x
                    Us[k, b] = u
                    Wch[k + 1, b] = Wc
                    WAh[k + 1, b] = WA
            if record and div_step[b] > 0:  # frozen: hold the last good values, no input
                for kk in range(div_step[b], T + 1):
                    Xs[kk, b] = x
                    Wch[kk, b] = Wc
                    WAh[kk, b] = WA
                for kk in range(div_step[b] - 1, T):
                    Us[kk, b] = np.nan
            xf[b] = x
            Wcf[b] = Wc
            WAf[b] = WA
            Xf[b] = X
            Yf[b] = Y
            Ef[b] = Ec
            n_filled_out[b] = filled

    return kernel
