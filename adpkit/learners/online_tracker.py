r"""Online near-optimal tracking (Dierks & Jagannathan, CDC 2009, pp. 6750-6755; seed-spec S0-07).

Plant x_{k+1} = f(x_k) + g(x_k) u_k (+ probing noise w_k), desired x_{d,k}. Error system (33):
    e_k = x_k - x_{d,k},  e_{k+1} = f_{e,k} + g(x_k) u_{e,k},  f_{e,k} = f(x_k) - f(x_{d,k}),
    u_{e,k} = u_k - u_{d,k};  cost (34) J_e = sum r_e, r_{e,k} = e_k^T Q_e e_k + u_e^T R_e u_e.
Control (36)-(40): u_k = u^_{d,k} + u^_{e,k}, with
    feedforward (38): u^_{d,k} = g^{-1}(x_k) theta_k^T psi(x_{d,k})     (25 Gaussian RBFs psi),
    update (39):      theta_{k+1} = theta_k - alpha_d psi(x_{d,k}) (e_{k+1} - g(x_k) u^_{e,k})^T,
                      since e_{k+1} - g u^_e = f_e + (theta_k - theta)^T psi: a gradient step;
    feedback (41):    u^_{e,k} = K_0 e_k + W_ea^T sigma(e_k)  (actor, 10 sigmoid units),
                      critic J^_e = W_ec^T phi(e) (10 sigmoid units + a bias unit, L = 11),
    with the critic updated by (24)-(26) over j = 11 past error transitions and the actor by
    (30)-(31), exactly as the regulator of :mod:`adpkit.learners.online_regulator` with e in
    place of x (its :func:`~adpkit.learners.online_regulator.critic_update` is used). K_0 =
    diag(0.1, 0.1) is the initial stabilizing feedback of the slide (signs lost, R2); it stays
    in the loop and the actor learns the correction, so that "all tunable parameters start at
    zero" holds. The actor's target is the cost's greedy control at e_{k+1}
    (``cost.greedy_control``: the quadratic one, or the tanh-saturated one).

Notes. A bias unit has dphi = 0, so X_k has a zero row and (26) is solved with the
pseudo-inverse (the bias weight stays at its minimum-norm value 0): this is a deliberately
truncated pseudo-inverse (cutoff ``rcond``), not a full-rank least-squares fit. Probing noise
(variance 0.04) is added to the dynamics (S0-07), which also keeps e persistently exciting. The
critic and actor input weights are fixed at random (not in the source), the RBF centres lie on
a 5 x 5 grid over [-1.2, 1.2]^2 (not in the source).

Solvers of (26) (``OnlineTrackerOptions.solver``, issue 12; not in the source). "lstsq" (the
default) is the truncated SVD above, one SVD per learner-step. "window" solves the
Tikhonov-damped (26), W = (X_k X_k^T + lam I)^{-1} X_k (alpha_ec E^T - Y^T), lam = ``ridge`` *
trace(X_k^T X_k), with its Cholesky factor carried from step to step (a rank-one update and a
downdate per step, the L-space form of :mod:`adpkit.learners._sliding_ls`): the filter s^2 /
(s^2 + lam) of the singular values replaces the cut at ``rcond`` s_max, and the default ridge
1e-2 puts its knee at about 0.1 s_max. On S0-07 (seeds 0-9) both pass the tracker's tests and
the reproduction's checks on 10 of 10 seeds (ridge 3e-3: 9 of 10), with RMS errors within 2%;
"window" is several times faster for large batches (``benchmarks/online_throughput.py``).
"lstsq" stays the default: it is the regularization the reproductions were tuned and recorded
with, and with one learner the step's Python overhead, not the SVD, dominates.

Learner protocol (issue 8): :meth:`OnlineTracker.init` gives the state at k = 0 of one learner
(x0 (n,)) or of B independent learners (x0 (B, n)); :meth:`OnlineTracker.update` is a pure
step k -> k+1 of all of them on a :class:`TrackerData` (x_{d,k}, x_{d,k+1}, w_k);
:meth:`OnlineTracker.run` loops it over a desired trajectory and returns an
:class:`OnlineTrackerResult` (a :class:`~adpkit.Solution`). Its policy is the learned
controller *with the reference it was run with*: ``policy(x, k)`` = u^_d + u^_e at time index k.
"""

from __future__ import annotations

import types
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass
from typing import Any, Literal

import numpy as np

from adpkit._linalg import as_generator
from adpkit._progress import progress
from adpkit._typing import ArrayLike, FloatArray
from adpkit._validation import as_float_array, batched_weights, check_last_axis
from adpkit.bases.base import Basis
from adpkit.costs.quadratic import QuadraticCost
from adpkit.costs.saturated import TanhSaturatedCost
from adpkit.errors import DivergenceError, InvalidParameterError, ShapeError
from adpkit.learners.online_regulator import critic_update
from adpkit.options import Options, option, resolve_options
from adpkit.solution import Solution, Status, finish, status_of
from adpkit.systems.base import DiscreteTimeSystem

__all__ = [
    "OnlineTracker",
    "OnlineTrackerOptions",
    "OnlineTrackerResult",
    "OnlineTrackerState",
    "TrackerData",
    "rotating_reference",
]


def rotating_reference(n_steps: int, omega: float = 0.25) -> FloatArray:
    """x_{d,k} = [sin(omega k), cos(omega k)], k = 0..n_steps, shape (n_steps + 1, 2) (S0-07)."""
    k = np.arange(int(n_steps) + 1)
    return np.stack([np.sin(omega * k), np.cos(omega * k)], axis=-1)


Solver = Literal["lstsq", "window"]

#: default ``ridge`` of solver "window" (see :class:`OnlineTrackerOptions`)
RIDGE_DEFAULT = 1e-2


@dataclass(frozen=True)
class OnlineTrackerOptions(Options):
    """Tuning of :class:`OnlineTracker` (defaults: S0-07 where given).

    Attributes
    ----------
    alpha_ec : critic rate of (27), in [0, 1) (slide: 0.1; a stray "10" near it is unresolved)
    alpha_ea, alpha_d : actor (31) and feedforward (39) rates (slide: 0.1, 0.05)
    j : past values in (24) (slide: 11); must be >= L, the critic's features
    K0 : diagonal of the fixed initial stabilizing feedback u_e0 = K0 e (slide 0.1, signs lost;
        any sign: a formation robot uses K0 = -k0 / T)
    noise_variance : variance of the zero-mean Gaussian probing noise added to x_{k+1} (0.04)
    rcond : relative pseudo-inverse cutoff of (26) (default 0.1, not in the source): the noisy
        error transitions make the exact j = L interpolation of (26) amplify the noise along
        the nearly collinear sigmoid features; cutoffs of 1e-2 and below diverged in trials.
        Solver "window": the cutoff of its exact fallback only
    solver : how (26) is solved (not in the source): "lstsq" (default; the truncated-SVD
        pseudo-inverse with cutoff ``rcond``, one SVD per learner-step, the reference) or
        "window" (for throughput, issue 12: the Tikhonov-damped (26) W = (X X^T + lam I)^{-1}
        X b, lam = ``ridge`` * trace(X^T X), with its Cholesky factor carried from step to step
        by a rank-one update and downdate, the L-space form of
        :mod:`adpkit.learners._sliding_ls`). See the
        module docstring for how the two compare
    ridge : solver "window": relative Tikhonov weight, in (0, 1). The filter s^2 / (s^2 + lam)
        halves a singular value s = sqrt(lam); with trace(X^T X) = |s|^2 between 1.0 and 1.9
        s_max^2 on S0-07's windows (median 1.2), ridge = RIDGE_DEFAULT = 1e-2 puts that knee
        at 0.10-0.14 s_max, about the 0.1 s_max cutoff of "lstsq"
    refactor_every : solver "window": steps between re-factorizations from scratch, >= 1 (the
        factor is also re-built when an update breaks down or ridge * trace(X^T X) drifts by
        more than a factor 4 from the lam it was built with; lam is fixed in between)
    state_bound, weight_bound : a learner whose x_{k+1} or weights exceed these (or are not
        finite) has diverged
    on_divergence : "raise": the run stops at the first diverged learner (status DIVERGED);
        "freeze": that learner keeps its last good state and stops learning, the others go on
    """

    alpha_ec: float = option(0.1, ge=0.0, lt=1.0)
    alpha_ea: float = option(0.1, ge=0.0)
    alpha_d: float = option(0.05, ge=0.0)
    j: int = option(11, ge=1)
    K0: float = 0.1
    noise_variance: float = option(0.04, ge=0.0)
    rcond: float = option(0.1, ge=0.0, lt=1.0)
    solver: Solver = "lstsq"
    ridge: float = option(RIDGE_DEFAULT, gt=0.0, lt=1.0)
    refactor_every: int = option(30, ge=1)
    state_bound: float = option(1e4, gt=0.0)
    weight_bound: float = option(1e6, gt=0.0)
    on_divergence: Literal["raise", "freeze"] = "raise"


@dataclass(frozen=True)
class TrackerData:
    """What one step k -> k+1 of :meth:`OnlineTracker.update` takes from outside.

    desired : x_{d,k}, (m,) shared by the batch or (B, m);  desired_next : x_{d,k+1}, same
    noise : w_k added to x_{k+1}, (n,) or (B, n); None: no noise
    """

    desired: FloatArray
    desired_next: FloatArray
    noise: FloatArray | None = None


@dataclass(frozen=True)
class OnlineTrackerState:
    """The learner state at time k; arrays have a leading axis B for a batch, none for one.

    Attributes
    ----------
    k : time index (shared by the batch)
    x : (B, n) x_k;  theta : (B, Ld, m) feedforward weights (39)
    W_ec : (B, L) critic weights;  W_ea : (B, La, m) actor weights
    X : (B, L, j), Y : (B, j), E : (B, j) the buffers and auxiliary error of (24)-(25)
    n_filled : valid columns of X (<= j)
    u : (B, m) the input applied at the last step k-1 -> k (NaN at k = 0 and for frozen
        learners)
    diverged : (B,) bool, learners frozen by ``on_divergence="freeze"``
    diverged_step : (B,) int, the step at which each learner diverged (-1: it did not)
    diagnostics : one message per diverged learner, in the order they diverged
    factor, factor_meta : solver "window": (B, L, L) the Cholesky factor R^T R = X X^T +
        lam I of the window and (B, 7) its lam, running trace, age, validity, form and the
        counts of re-factorizations and exact fallbacks (:mod:`adpkit.learners._sliding_ls`);
        None for solver "lstsq"
    """

    k: int
    x: FloatArray
    theta: FloatArray
    W_ec: FloatArray
    W_ea: FloatArray
    X: FloatArray
    Y: FloatArray
    E: FloatArray
    n_filled: int
    u: FloatArray
    diverged: np.ndarray
    diverged_step: np.ndarray
    diagnostics: tuple[str, ...] = ()
    factor: FloatArray | None = None
    factor_meta: FloatArray | None = None


#: the per-learner arrays of the state that a step advances (``u`` aside)
_LEARNER_FIELDS = ("x", "theta", "W_ec", "W_ea", "X", "Y", "E")
_FACTOR_FIELDS = ("factor", "factor_meta")


class _Method:
    """A bound method kept as (owner, name), so that a result holding it can be saved."""

    def __init__(self, method: types.MethodType) -> None:
        self.owner = method.__self__
        self.name = method.__func__.__name__

    def __call__(self, x: FloatArray) -> FloatArray:
        return getattr(self.owner, self.name)(x)  # type: ignore[no-any-return]


def _savable(fn: Callable[[FloatArray], FloatArray] | None) -> Any:
    return _Method(fn) if isinstance(fn, types.MethodType) else fn


@dataclass(frozen=True, eq=False)
class OnlineTrackerResult(Solution):
    """A tracking run of :meth:`OnlineTracker.run` (time first; ``[B,]``: batch runs only).

    Attributes
    ----------
    states : (T+1, [B,] n) x_k;  desired : (T+1, [B,] m) x_{d,k} as given
    errors : (T+1, [B,] m) e_k = h(x_k) - x_{d,k};  inputs : (T, [B,] m) u_k applied
    theta_hist : (T+1, [B,] Ld, m);  W_ec_hist : (T+1, [B,] L);  W_ea_hist : (T+1, [B,] La, m)
    theta, W_ec, W_ea : the final weights
    diverged, diverged_step : ([B]) which learners diverged, and at which step (-1: none)
    learner : the :class:`OnlineTracker` that ran (its plant, cost, bases, g and output map)

    A run stopped by a divergence with ``on_divergence="raise"`` holds the steps up to the last
    good one (T = ``n_iter``); ``desired`` stays whole.
    """

    states: FloatArray
    desired: FloatArray
    errors: FloatArray
    inputs: FloatArray
    theta_hist: FloatArray
    W_ec_hist: FloatArray
    W_ea_hist: FloatArray
    theta: FloatArray
    W_ec: FloatArray
    W_ea: FloatArray
    diverged: np.ndarray
    diverged_step: np.ndarray
    learner: OnlineTracker

    def rms_error(self, fraction: float = 0.25) -> Any:
        """RMS of ||e_k|| over the last ``fraction`` of the run (a float, or (B,) for a batch)."""
        T = self.errors.shape[0]
        tail = self.errors[T - max(int(round(fraction * T)), 1):]
        rms = np.sqrt(np.mean(np.sum(tail**2, axis=-1), axis=0))
        return float(rms) if np.ndim(rms) == 0 else rms

    def policy(self, x: ArrayLike, t: float | None = None) -> FloatArray:
        """u_k = g(x)^{-1} theta^T psi(x_{d,k}) + K0 e + W_ea^T sigma(e), e = h(x) - x_{d,k}.

        The learned tracker (final weights) on the reference the run was given: ``t`` is the
        time index k (an integer in [0, T], as :func:`adpkit.simulate` passes it). x is
        (..., n) for a single run, (..., B, n) for a batch (learner b at x[..., b, :]).
        """
        x, xd = self._at(x, t)
        return self.learner.control(x, xd, self.theta, self.W_ea)

    def value(self, x: ArrayLike, t: float | None = None) -> FloatArray:
        """The error critic J^_e = W_ec^T phi(e), e = h(x) - x_{d,k}, at time index k = t."""
        x, xd = self._at(x, t)
        lr = self.learner
        return np.einsum("...l,...l->...", lr.phi(lr.h(x) - xd), self.W_ec)

    def _at(self, x: ArrayLike, t: float | None) -> tuple[FloatArray, FloatArray]:
        """(x, x_{d,k}) for the time index k = t of the reference."""
        if t is None:
            raise InvalidParameterError(
                "the tracker's policy and value need the time index k of its reference: "
                "policy(x, k)")
        k = float(t)
        T = self.desired.shape[0] - 1
        if not k.is_integer() or not 0 <= k <= T:
            raise InvalidParameterError(
                f"t must be an integer time index in [0, {T}] of the reference, got {t!r}")
        x = as_float_array("x", x)
        check_last_axis("x", x, self.learner.n)
        return x, self.desired[int(k)]


class OnlineTracker:
    """Dierks-Jagannathan online tracker: RBF feedforward (38)-(39) + critic/actor feedback (41).

    Parameters
    ----------
    system : DT plant with square invertible g(x) (n = m)
    cost : Q_e, R_e of r_e (34): a QuadraticCost or a TanhSaturatedCost
    critic_basis, actor_basis, feedforward_basis : phi(e), sigma(e), psi(x_d)
    g : the input matrix used by the controller (default system.g); with ``output`` it is the
        (m, m) input matrix of the tracked output, y_{k+1} = ... + g(x_k) u_k
    learn : False freezes every weight (the initial controller alone: u = K0 e, no feedforward)
    output : optional map y = h(x) (..., n) -> (..., m) of the tracked output when n != m (for
        instance a robot's look-ahead point); then e = h(x) - x_d, ``desired`` is (T+1, m), the
        bases take m inputs and ``g`` must be given. Default: y = x (n = m)
    options : :class:`OnlineTrackerOptions`, or its fields as keywords

    ``g`` and ``output`` are kept in the result (its policy needs them): module-level
    functions or methods of a plant object keep it savable; with a lambda, ``save`` raises
    :class:`~adpkit.errors.SerializationError`.
    """

    def __init__(
        self,
        system: DiscreteTimeSystem,
        cost: QuadraticCost | TanhSaturatedCost,
        critic_basis: Basis,
        actor_basis: Basis,
        feedforward_basis: Basis,
        *,
        g: Callable[[FloatArray], FloatArray] | None = None,
        learn: bool = True,
        output: Callable[[FloatArray], FloatArray] | None = None,
        options: OnlineTrackerOptions | None = None,
        **option_keywords: Any,
    ) -> None:
        self.options = resolve_options(OnlineTrackerOptions, options, option_keywords)
        if not isinstance(system, DiscreteTimeSystem):
            raise InvalidParameterError(
                f"system must be a DiscreteTimeSystem, got {type(system).__name__}")
        n, m = system.n_states, system.n_inputs
        if output is None and n != m:
            raise ShapeError(
                f"the tracker needs a square invertible g(x) (eq. 37): n = {n}, m = {m}"
            )
        if output is not None and g is None:
            raise InvalidParameterError("with output=h, give g: the (m, m) input matrix of h")
        if not hasattr(cost, "greedy_control") or cost.n_states != m or cost.n_inputs != m:
            raise ShapeError(
                f"cost must be a running cost with Q_e ({m}, {m}) and R_e ({m}, {m}) and a "
                f"greedy control (QuadraticCost or TanhSaturatedCost), got {cost!r}")
        for name, b in (("critic_basis", critic_basis), ("actor_basis", actor_basis),
                        ("feedforward_basis", feedforward_basis)):
            if b.n_inputs != m:
                raise ShapeError(f"{name} must take {m} inputs, got {b.n_inputs}")
        if self.options.j < critic_basis.n_features:
            raise InvalidParameterError(
                f"j = {self.options.j} < L = {critic_basis.n_features}: (26) needs j >= L "
                "(seed-spec III note 1)"
            )
        self.system, self.cost = system, cost
        self.phi, self.sigma, self.psi = critic_basis, actor_basis, feedforward_basis
        self.g_fun = _savable(g)
        self.output = _savable(output)
        self.learn = bool(learn)
        self.n, self.m = n, m
        self.L, self.La, self.Ld = (critic_basis.n_features, actor_basis.n_features,
                                    feedforward_basis.n_features)

    # ------------------------------------------------------------------ pieces
    def g(self, x: FloatArray) -> FloatArray:
        """The controller's input matrix at x, (..., m, m)."""
        return np.asarray(self.system.g(x) if self.g_fun is None else self.g_fun(x))

    def h(self, x: FloatArray) -> FloatArray:
        """The tracked output y = h(x), (..., m) (x itself without an output map)."""
        return x if self.output is None else np.asarray(self.output(x))

    def control(self, x: FloatArray, desired: FloatArray, theta: FloatArray,
                W_ea: FloatArray) -> FloatArray:
        """u = g(x)^{-1} theta^T psi(x_d) (38) + K0 e + W_ea^T sigma(e) (41), e = h(x) - x_d."""
        e = self.h(x) - desired
        return self._control(x, e, self.psi(desired), self.sigma(e), theta, W_ea)[0]

    def _control(self, x: FloatArray, e: FloatArray, psi: FloatArray, sig: FloatArray,
                 theta: FloatArray, W_ea: FloatArray
                 ) -> tuple[FloatArray, FloatArray, FloatArray]:
        """(u, u_e, g(x))."""
        gx = self.g(x)
        u_e = self.options.K0 * e + np.einsum("...l,...lm->...m", sig, W_ea)  # (41)
        ff = np.einsum("...l,...lm->...m", psi, theta)
        gb, ffb = np.broadcast_arrays(gx, ff[..., None])
        u_d = np.linalg.solve(gb, ffb)[..., 0]  # feedforward (38)
        return u_d + u_e, u_e, gx

    # ------------------------------------------------------------------ state
    def init(
        self,
        x0: ArrayLike,
        theta0: ArrayLike | None = None,
        W_ec0: ArrayLike | None = None,
        W_ea0: ArrayLike | None = None,
    ) -> OnlineTrackerState:
        """The state at k = 0 of one learner (x0 (n,)) or of B learners (x0 (B, n)).

        The weights default to zero (S0-07: "all tunable parameters start at zero"); each may
        be given for one learner, (Ld, m), (L,), (La, m), or per learner with a leading B.
        """
        x = as_float_array("x0", x0)
        if x.ndim not in (1, 2):
            raise ShapeError(f"x0 must have shape (n,) or (B, n), got {x.shape}")
        check_last_axis("x0", x, self.n)
        batch = x.shape[:-1]
        gx = self.g(x)
        if gx.shape[-2:] != (self.m, self.m) or gx.shape[:-2] not in ((), batch):
            raise ShapeError(f"g(x) must return shape {batch + (self.m, self.m)}, got "
                             f"{gx.shape}")
        j = self.options.j
        zeros = np.zeros(batch + (j,))
        factor = self._empty_factor(batch) if self.options.solver == "window" else {}
        return OnlineTrackerState(
            0, x.copy(), batched_weights("theta0", theta0, batch, (self.Ld, self.m)),
            batched_weights("W_ec0", W_ec0, batch, (self.L,)),
            batched_weights("W_ea0", W_ea0, batch, (self.La, self.m)),
            np.zeros(batch + (self.L, j)), zeros, zeros.copy(), 0,
            np.full(batch + (self.m,), np.nan), np.zeros(batch, dtype=bool),
            np.full(batch, -1), (), **factor)

    def _empty_factor(self, batch: tuple[int, ...]) -> dict[str, FloatArray]:
        """Solver "window": a factor to be built at the first critic update (validity 0)."""
        from adpkit.learners._sliding_ls import empty_factor

        F, meta = empty_factor(batch, self.L, self.options.j)
        return {"factor": F, "factor_meta": meta}

    # ----------------------------------------------------------------- update
    def update(self, state: OnlineTrackerState, data: TrackerData) -> OnlineTrackerState:
        """One step k -> k+1 of every learner, a pure function of ``state`` and ``data``.

        Applies u_k = u^_{d,k} + u^_{e,k}, samples x_{k+1} = system.step(x_k, u_k) + w_k and,
        when learning, updates theta by (39), the critic by (24)-(26) and the actor by
        (30)-(31).

        Raises
        ------
        DivergenceError
            (``on_divergence="raise"``) when x_{k+1} or a weight of some learner is not finite
            or exceeds the bounds of the options. With ``"freeze"`` that learner is frozen
            instead (marked in ``diverged``, its ``u`` NaN), and the others are unaffected.
        """
        one = state.x.ndim == 1
        B = 1 if one else state.x.shape[0]
        xd = _per_learner("desired", data.desired, B, self.m)
        xd1 = _per_learner("desired_next", data.desired_next, B, self.m)
        w = None if data.noise is None else _per_learner("noise", data.noise, B, self.n)
        with np.errstate(over="ignore", invalid="ignore"):
            return self._update(state, xd, xd1, w)

    def _update(self, state: OnlineTrackerState, xd: FloatArray, xd1: FloatArray,
                w: FloatArray | None) -> OnlineTrackerState:
        """:meth:`update` on validated data: xd, xd1 (B, m), w (B, n) or None."""
        one = state.x.ndim == 1
        window = self.options.solver == "window"
        names = _LEARNER_FIELDS + (_FACTOR_FIELDS if window else ())
        old = {f: getattr(state, f) for f in _LEARNER_FIELDS}
        if window:
            if state.factor is None or state.factor_meta is None:  # a state of solver "lstsq"
                old.update(self._empty_factor(state.x.shape[:-1]))
            else:
                old.update(factor=state.factor, factor_meta=state.factor_meta)
        old["u"] = state.u
        if one:
            old = {f: a[None] for f, a in old.items()}
        freeze = self.options.on_divergence == "freeze"
        filled = min(state.n_filled + 1, self.options.j) if self.learn else state.n_filled
        div, step, diagnostics = state.diverged, state.diverged_step, state.diagnostics
        if not freeze:  # all learners step (a divergence raises)
            new = self._advance(state.k, old, xd, xd1, w, filled, check=True)[0]
        else:
            div = np.atleast_1d(div).copy()
            step = np.atleast_1d(step).copy()
            act = np.flatnonzero(~div)
            new = {f: a.copy() for f, a in old.items()}
            new["u"][:] = np.nan
            if act.size:
                sub = {f: old[f][act] for f in names}
                out, bad, what = self._advance(state.k, sub, xd[act], xd1[act],
                                               None if w is None else w[act], filled,
                                               check=False)
                good = act[~bad]
                for f, part in out.items():
                    new[f][good] = part[~bad]
                if bad.any():
                    msgs = list(diagnostics)
                    for i in np.flatnonzero(bad):
                        b = int(act[i])
                        msgs.append(f"learner {b} diverged at step {state.k + 1}: "
                                    f"{what[int(i)]}; frozen at step {state.k}")
                        div[b], step[b] = True, state.k + 1
                    diagnostics = tuple(msgs)
            if one:
                div, step = div[0], step[0]
        if one:
            new = {f: a[0] for f, a in new.items()}
        return OnlineTrackerState(
            state.k + 1, new["x"], new["theta"], new["W_ec"], new["W_ea"], new["X"], new["Y"],
            new["E"], filled, new["u"], div, step, diagnostics, new.get("factor"),
            new.get("factor_meta"))

    def _advance(
        self, k: int, s: Mapping[str, FloatArray], xd: FloatArray, xd1: FloatArray,
        w: FloatArray | None, filled: int, *, check: bool,
    ) -> tuple[dict[str, FloatArray], np.ndarray, dict[int, str]]:
        """(36)-(41) for the learners given (leading axis); returns the new arrays, the rows
        that diverged and what crossed which bound (``check`` raises at the first instead)."""
        opt = self.options
        x, theta, W_ec, W_ea, X, Y, E = (s[f] for f in _LEARNER_FIELDS)
        factor = {f: s[f] for f in _FACTOR_FIELDS if f in s}
        e = self.h(x) - xd
        psi = self.psi(xd)
        sig = self.sigma(e)
        u, u_e, gx = self._control(x, e, psi, sig, theta, W_ea)
        gx = np.broadcast_to(gx, x.shape[:-1] + (self.m, self.m))
        x_next = self.system.step(x, u)
        if w is not None:
            x_next = x_next + w
        xbig = _row_max(x_next)
        bad_x = ~np.isfinite(xbig) | (xbig > opt.state_bound)
        if check and bad_x.any():
            big = float(np.max(np.abs(x_next[bad_x])))
            raise DivergenceError(f"online tracker diverged at step {k + 1}: max |x| = "
                                  f"{big:.3g} exceeds {opt.state_bound:g}")
        bad_w = np.zeros_like(bad_x)
        wbig = np.zeros(x.shape[0])
        if self.learn:
            e_next = self.h(x_next) - xd1
            # (39): feedforward gradient step on e_{k+1} - g u^_e = f_e + theta~^T psi
            step = e_next - np.einsum("...ij,...j->...i", gx, u_e)
            theta = theta - opt.alpha_d * (psi[..., :, None] * step[..., None, :])
            # critic (24)-(26) on the error transitions
            r = self.cost.stage(e, u_e)
            dphi = self.phi(e_next) - self.phi(e)
            if bad_x.any():  # keep the others' solve finite; those rows are discarded
                dphi = np.where(bad_x[:, None], 0.0, dphi)
            X_old = X
            X = np.concatenate([dphi[..., :, None], X[..., :, :-1]], axis=-1)
            Y = np.concatenate([r[..., None], Y[..., :-1]], axis=-1)
            if filled == opt.j:
                if factor:  # solver "window"; the column leaving the window is X_old's last
                    W_ec, factor = self._window_critic(X, Y, E, X_old[..., :, -1], factor)
                else:
                    W_ec = critic_update(X, Y, E, opt.alpha_ec, rcond=opt.rcond)
                # actor (30)-(31) at k+1
                dJ = np.einsum("...ln,...l->...n", self.phi.jacobian(e_next), W_ec)
                e_a = u_e - self.cost.greedy_control(gx, dJ)
                norm = np.einsum("...l,...l->...", sig, sig) + 1.0
                W_ea = W_ea - opt.alpha_ea * (sig[..., :, None] * e_a[..., None, :]) / norm[
                    ..., None, None]
            E = Y + np.einsum("...l,...lj->...j", W_ec, X)
            wbig = np.maximum.reduce([_row_max(theta), _row_max(W_ec), _row_max(W_ea)])
            bad_w = ~np.isfinite(wbig) | (wbig > opt.weight_bound)
            if check and bad_w.any():
                raise DivergenceError(f"online tracker weights diverged at step {k + 1}: "
                                      f"max |weight| = {float(np.max(wbig[bad_w])):.3g}")
        bad = bad_x | bad_w
        what = {
            int(i): f"max |x| = {xbig[i]:.3g} exceeds {opt.state_bound:g} (or is not finite)"
            if bad_x[i] else
            f"max |weight| = {wbig[i]:.3g} exceeds {opt.weight_bound:g} (or is not finite)"
            for i in np.flatnonzero(bad)} if bad.any() else {}
        out = {"x": x_next, "theta": theta, "W_ec": W_ec, "W_ea": W_ea, "X": X, "Y": Y, "E": E,
               "u": u, **factor}
        return out, bad, what

    def _window_critic(
        self, X: FloatArray, Y: FloatArray, E: FloatArray, d_old: FloatArray,
        factor: Mapping[str, FloatArray],
    ) -> tuple[FloatArray, dict[str, FloatArray]]:
        """(26) by solver "window" for the stack (B, L, j): (W_ec, the new factor); ``d_old``
        (B, L) is the column that left the window. The factor arrays are copied (pure)."""
        from adpkit.learners._sliding_ls import window_step

        opt = self.options
        # the L-space form always (dual_ok=False: the bias unit's row of X is 0)
        W, R, M = window_step(factor["factor"], factor["factor_meta"], X, opt.alpha_ec * E - Y,
                              d_old, opt.ridge, opt.refactor_every, opt.rcond, False)
        return W, {"factor": R, "factor_meta": M}

    # -------------------------------------------------------------------- run
    def run(
        self,
        x0: ArrayLike,
        desired: ArrayLike,
        rng: np.random.Generator | int | Sequence[np.random.Generator | int],
        *,
        theta0: ArrayLike | None = None,
        W_ec0: ArrayLike | None = None,
        W_ea0: ArrayLike | None = None,
        throw: bool = True,
    ) -> OnlineTrackerResult:
        """Track ``desired`` from x0: (n,) for one learner, (B, n) for B learners.

        ``desired`` is (T+1, m), or (T+1, B, m) for one reference per learner. The probing
        noise (T, n) of each learner is drawn up front from ``rng`` (a Generator or an int
        seed); for a batch, ``rng`` may be one per learner (learner b then sees exactly the
        noise of a single run with ``rng[b]``), otherwise the learners' noises are drawn from
        the one generator one after another.

        ``throw=True`` raises :class:`~adpkit.errors.DivergenceError` when a learner diverged;
        ``throw=False`` returns the result with status DIVERGED and the message instead.
        """
        state = self.init(x0, theta0, W_ec0, W_ea0)
        one = state.x.ndim == 1
        B = 1 if one else state.x.shape[0]
        xd = as_float_array("desired", desired)
        shapes = [(self.m,)] if one else [(self.m,), (B, self.m)]
        if xd.ndim < 2 or xd.shape[0] < 1 or xd.shape[1:] not in shapes:
            raise ShapeError("desired must have shape " + " or ".join(
                str(("T+1",) + s).replace("'", "") for s in shapes) + f", got {xd.shape}")
        T = xd.shape[0] - 1
        w = self._noise(T, rng, B, one)
        # the per-step data of update, validated once: (T+1, B, m) and (T, B, n)
        xdb = np.broadcast_to(xd if xd.ndim == 3 else xd[:, None], (T + 1, B, self.m))
        wb = w.reshape(T, B, self.n)
        hist: dict[str, list[FloatArray]] = {f: [getattr(state, f)] for f in
                                             ("x", "theta", "W_ec", "W_ea")}
        us: list[FloatArray] = []
        status, message = Status.SUCCESS, ""
        with np.errstate(over="ignore", invalid="ignore"):
            for k in progress(range(T), total=T, desc="online tracker"):
                try:
                    state = self._update(state, xdb[k], xdb[k + 1], wb[k])
                except DivergenceError as exc:
                    status, message = status_of(exc) or Status.DIVERGED, str(exc)
                    break
                us.append(state.u)
                hist["x"].append(state.x)
                hist["theta"].append(state.theta)
                hist["W_ec"].append(state.W_ec)
                hist["W_ea"].append(state.W_ea)
        n_div = int(np.count_nonzero(state.diverged))
        if status is Status.SUCCESS and n_div:
            status = Status.DIVERGED
            message = (f"{n_div} of {B} learners diverged and were frozen: "
                       + "; ".join(state.diagnostics))
        if status is Status.SUCCESS:
            message = (f"tracked {T} steps" + ("" if one else f" with {B} learners")
                       + ("" if self.learn else " (learning off: initial controller alone)"))
        xs = np.stack(hist["x"])
        inputs = np.stack(us) if us else np.empty((0,) + state.x.shape[:-1] + (self.m,))
        n_done = xs.shape[0]
        xd_run = xd[:n_done] if one or xd.ndim == 3 else xd[:n_done, None]
        stats: dict[str, Any] = {"n_diverged": n_div, "critic_updates": max(
            n_done - self.options.j, 0) if self.learn else 0}
        if state.factor_meta is not None:  # solver "window": per learner
            from adpkit.learners._sliding_ls import factor_counts

            stats.update({key: int(c) if one else c
                          for key, c in factor_counts(state.factor_meta).items()})
        res = OnlineTrackerResult(
            status=status, message=message, n_iter=n_done - 1, stats=stats,
            states=xs, desired=xd, errors=self.h(xs) - xd_run, inputs=inputs,
            theta_hist=np.stack(hist["theta"]), W_ec_hist=np.stack(hist["W_ec"]),
            W_ea_hist=np.stack(hist["W_ea"]), theta=state.theta, W_ec=state.W_ec,
            W_ea=state.W_ea, diverged=np.asarray(state.diverged),
            diverged_step=np.asarray(state.diverged_step), learner=self)
        return finish(res, throw)

    def _noise(self, T: int, rng: Any, B: int, one: bool) -> FloatArray:
        """Probing noise (T, n) or (T, B, n), each learner's drawn from its own generator."""
        std = np.sqrt(self.options.noise_variance)
        if isinstance(rng, Sequence) and not isinstance(rng, str):
            gens = [as_generator(r, f"rng[{i}]") for i, r in enumerate(rng)]
            if len(gens) != B:
                raise ShapeError(f"rng must be one Generator (or seed) or {B} of them, got "
                                 f"{len(gens)}")
        else:
            gens = [as_generator(rng)] * B
        w = np.stack([gen.normal(0.0, std, size=(T, self.n)) for gen in gens], axis=1)
        return w[:, 0] if one else w

    def with_options(self, **changes: Any) -> OnlineTracker:
        """A copy of this tracker with some options replaced."""
        return OnlineTracker(self.system, self.cost, self.phi, self.sigma, self.psi,
                             g=self.g_fun, learn=self.learn, output=self.output,
                             options=self.options.replace(**changes))


def _per_learner(name: str, a: ArrayLike, B: int, dim: int) -> FloatArray:
    a = as_float_array(name, a)
    if a.shape not in ((dim,), (B, dim)):
        raise ShapeError(f"{name} must have shape ({dim},) or ({B}, {dim}), got {a.shape}")
    return np.broadcast_to(a, (B, dim))


def _row_max(a: FloatArray) -> FloatArray:
    """max |a| per learner (the leading axis)."""
    return np.max(np.abs(a).reshape(a.shape[0], -1), axis=-1)
