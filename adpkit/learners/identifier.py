r"""Online NN identifier with a robust term, and the estimate g_hat of g(x) (S0-03, S0-04).

Dierks, Thumati & Jagannathan, "Optimal control of unknown affine nonlinear discrete-time systems
using offline-trained neural networks with proof of convergence", Neural Networks 22 (2009)
851-860, eqs. (4)-(12).

Model (4):        x_{k+1} = w_s^T sigma(v_s^T z_k) + eps_s,   z_k = [x_k; u_k]
Identifier (5):   x_hat_{k+1} = w_hat_k^T sigma(z_k) + v_k
Robust term (6):  v_k = lambda_k x_tilde_k / (x_tilde_k^T x_tilde_k + C_s),
                  x_tilde_k = x_k - x_hat_k
Tuning (8):       w_hat_{k+1} = w_hat_k + alpha_s sigma(z_k) x_tilde_{k+1}^T
Tuning (9):       lambda_{k+1} = lambda_k
                                 + beta_s x_tilde_{k+1}^T x_tilde_k / (x_tilde_k^T x_tilde_k + C_s)
Lyapunov (10):    L_k = x_tilde_k^T x_tilde_k + tr(w_tilde_k^T w_tilde_k) / alpha_s
                        + lambda_tilde_k^2 / beta_s
g estimate (11):  g_hat(x_k) = w_hat^T sigma'(z_k) v_s^T dz/du = d x_hat_{k+1} / d u_k   (..., n, m)

The "+" in (9) is reconstructed (gradient descent on ||x_tilde_{k+1}||^2). In the ideal case
(eps_s = 0, ideal lambda* = 0, w_tilde = w_s - w_hat) the cross terms of the weight and lambda
parts of (10) cancel and

    L_{k+1} - L_k = -||x_tilde_k||^2 - (1 - alpha_s ||sigma_k||^2) ||x_tilde_{k+1}||^2
                    + beta_s (x_tilde_{k+1}^T x_tilde_k)^2 / (x_tilde_k^T x_tilde_k + C_s)^2
                 <= -||x_tilde_k||^2
                    - (1 - alpha_s ||sigma_k||^2 - beta_s / (4 C_s)) ||x_tilde_{k+1}||^2,

so L_k is non-increasing whenever alpha_s ||sigma(z_k)||^2 + beta_s / (4 C_s) <= 1 (for tanh
features with a bias unit, ||sigma||^2 <= n_hidden + 1: 10 hidden units with alpha_s = 0.09).

Values: alpha_s = 0.09, beta_s = 0.0027 (example 1, decoded with rule R1). UNKNOWN in the spec and
exposed as parameters with defaults that are not in the source: C_s = 1, sigma = tanh, 10 hidden
units plus a bias unit, v_s (and hidden biases) uniform in [-1, 1].

Conditioning (why an LMS-trained identifier is biased, and the lever). With constant alpha_s,
after N updates the rule (8) has converged only along eigen-directions of the feature Gram
matrix E[sigma sigma^T] with eigenvalue >~ 1 / (alpha_s N): it returns a *truncated*
least-squares fit. For tanh features tanh(v_s^T z + b), a linear combination is linear only up to
curvature terms of relative size ~ (scale |z|)^2; cancelling them needs the cubic directions,
whose eigenvalues are ~ scale^6 and never converge. So the LMS model of a linear plant keeps a
slope (Jacobian) bias ~ scale^2 (measured on offline example 1, 30 units, 100 passes: Jacobian
error 0.028 at scale 0.3, 0.006 at 0.1, 0.0014 at 0.05, with the batch least squares of the same
features within 3e-4 in every case; the robust term and C_s have no measurable effect). A small
scale makes the linear directions slow (eigenvalues ~ n_hidden scale^2), which more hidden units
compensate: the experiments use 100 units at scale 0.03 (alpha_s ||sigma||^2 <= 0.13, so the
Lyapunov condition below holds). ``fit(..., method="lstsq")`` gives the untruncated fit for users
with a recorded batch; it is not the paper's method. Untruncated, nearly collinear features are
fitted by huge cancelling weights (30 units at scale 0.1 on example 2: ||w|| ~ 3e4), which a
``ridge`` term (IdentifierOptions) prevents; every fit records ``weight_norm`` and
``weight_amplification`` in its stats and warns :class:`~adpkit.errors.ModelScaleWarning`
when the amplification exceeds ``max_weight_amplification``.

The hidden layer is any :class:`~adpkit.bases.Basis` on n + m inputs (normally
:class:`~adpkit.bases.SigmoidLayerBasis`), so sigma(z) and d sigma / d z come from the basis.

Learner protocol (issue 8): :meth:`NNIdentifier.init` -> :class:`IdentifierState`, the pure
:meth:`NNIdentifier.update` (state, (x_k, u_k, x_{k+1})) -> state, and
:meth:`NNIdentifier.fit` (also named ``run``) over a recorded batch -> :class:`IdentifierFit`,
an :class:`adpkit.Solution` with status SUCCESS, DIVERGED (an error beyond
``divergence_bound`` or non-finite weights) or NOT_EXCITED (``method="lstsq"`` on a
rank-deficient regressor). The identifier has no controller and no critic: ``policy`` and
``value`` of its fit raise NotAvailableError. One identifier is one learner (its fixed random
hidden layer is its own), so the laws are not batched over several identifiers.
"""

from __future__ import annotations

import warnings
from collections.abc import Sequence
from dataclasses import dataclass, replace
from typing import Any, Literal

import numpy as np

from adpkit._linalg import as_generator, full_rank_lstsq
from adpkit._typing import ArrayLike, FloatArray
from adpkit._validation import as_float_array, check_last_axis, check_option
from adpkit.bases.base import Basis
from adpkit.bases.neural import SigmoidLayerBasis
from adpkit.errors import (
    DivergenceError,
    InsufficientExcitationError,
    InvalidParameterError,
    ModelScaleWarning,
    ShapeError,
)
from adpkit.options import Options, option, resolve_options
from adpkit.solution import Solution, Status, finish, status_of

__all__ = ["IdentifiedModel", "IdentifierFit", "IdentifierOptions", "IdentifierState",
           "NNIdentifier"]


@dataclass(frozen=True)
class IdentifierOptions(Options):
    """Options of :class:`NNIdentifier` (the tuning laws (5)-(9)).

    Attributes
    ----------
    alpha_s : weight tuning rate of (8) (0.09, S0-03 example 1)
    beta_s : lambda tuning rate of (9) (0.0027, S0-03 example 1; 0 freezes lambda)
    C_s : robust-term constant C_s > 0 (UNKNOWN; default 1, not in the source)
    lambda0 : initial lambda_0 (UNKNOWN; default 0, not in the source)
    divergence_bound : ||x_tilde|| beyond this (or non-finite weights) is a divergence
    on_divergence : ``"raise"`` (:meth:`NNIdentifier.update` raises DivergenceError) or
        ``"freeze"`` (the state keeps its last good weights, is marked ``diverged`` and is not
        updated again); :meth:`NNIdentifier.fit` ends with status DIVERGED either way
    rank_rtol : relative singular-value cut-off of the ``method="lstsq"`` regressor (the rule
        of :mod:`adpkit._linalg`; None: max(T, L) eps)
    ridge : ``method="lstsq"`` only: Tikhonov term rho >= 0 of
        min_w (1/T) sum_k ||x_{k+1} - w^T sigma(z_k)||^2 + rho ||w||_F^2 (0: plain least
        squares). A small rho (e.g. 1e-8) keeps the weights of nearly collinear features (many
        small-scale units) from cancelling at sizes of 1e4-1e6; rho > 0 with ``method="lms"``
        is refused.
    max_weight_amplification : a fit whose weight amplification (``stats``:
        ||w||_2 max_k ||sigma(z_k)||_2 / max_k ||x_{k+1}||, about 1-10 for a fit that does not
        cancel) exceeds this warns :class:`~adpkit.errors.ModelScaleWarning`
    backend : the sample loop of ``fit(method="lms")``: "auto" (default: "numba" when numba
        imports, else "numpy"), "numba" (the loop compiled, :mod:`adpkit.learners._lms_numba`;
        about 10x faster in ``benchmarks/online_throughput.py``) or "numpy" (the loop in
        Python). Both call the same step function
        :func:`lms_step` of (5)-(9) (the compiled one is the same source compiled), so they
        agree to rounding (BLAS summation order, ~1e-15 relative)
    """

    alpha_s: float = option(0.09, gt=0)
    beta_s: float = option(0.0027, ge=0)
    C_s: float = option(1.0, gt=0)
    lambda0: float = 0.0
    divergence_bound: float = option(1e6, gt=0)
    on_divergence: Literal["raise", "freeze"] = "raise"
    rank_rtol: float | None = option(None, gt=0, lt=1)
    ridge: float = option(0.0, ge=0)
    max_weight_amplification: float = option(1e3, gt=0)
    backend: Literal["auto", "numpy", "numba"] = "auto"


@dataclass(frozen=True)
class IdentifierState:
    """State of the identifier at time k (immutable; :meth:`NNIdentifier.update` returns a new one).

    Attributes
    ----------
    W : (L, n) output weights w_hat_k
    lam : robust-term gain lambda_k
    x_tilde : (n,) identification error x_tilde_k = x_k - x_hat_k
    x_expected : (n,) the last measured next state; an update whose x_k differs from it starts a
        new episode (x_hat_k := x_k, so x_tilde_k = 0)
    k : number of updates performed
    diverged : frozen after a divergence (``on_divergence="freeze"``): updates return it as is
    """

    W: FloatArray
    lam: float
    x_tilde: FloatArray
    x_expected: FloatArray | None
    k: int
    diverged: bool = False


@dataclass(frozen=True, eq=False)
class IdentifierFit(Solution):
    """Outcome of :meth:`NNIdentifier.fit` over a recorded run (an :class:`adpkit.Solution`).

    Attributes
    ----------
    identifier : the :class:`NNIdentifier` that was trained (``model()`` needs it)
    state : final :class:`IdentifierState` (the last good one after a divergence)
    x_tilde : (K, n) x_tilde_{k+1} after each of the K updates performed (E*T for E epochs
        over T samples when nothing diverged)
    error_norm : (K,) ||x_tilde_{k+1}||
    lam : (K + 1,) lambda_k
    lyapunov : (K + 1,) L_k of eq. (10) with the given ideal weights (lambda* = 0), or None
    status, message, n_iter (K), stats (``error_first``: mean ||x_tilde|| of the first
        min(100, K) updates, ``error_last_pass``: mean over the last pass, ``lambda_final``,
        ``weight_norm`` ||w_hat||_F and ``weight_amplification`` (:class:`IdentifierOptions`);
        for ``method="lstsq"`` also ``condition``, the regressor's condition number)
    """

    identifier: NNIdentifier
    state: IdentifierState
    x_tilde: FloatArray
    error_norm: FloatArray
    lam: FloatArray
    lyapunov: FloatArray | None

    def model(self) -> IdentifiedModel:
        """The trained identifier as a model for :func:`adpkit.hdp` (x_next and g_hat)."""
        return self.identifier.model(self.state)


@dataclass(frozen=True, eq=False)
class IdentifiedModel:
    """x_hat_{k+1} = w_hat^T sigma([x; u]) and g_hat as a model for :func:`adpkit.solvers.hdp.hdp`.

    The robust term is left out (eq. 12: once it has decayed, x_{k+1} ~ w_hat^T sigma(z_k)).
    Plain data (the identifier and W), so it pickles and saves like a Solution's fields.
    """

    identifier: NNIdentifier
    W: FloatArray

    @property
    def n_states(self) -> int:
        return self.identifier.n_states

    @property
    def n_inputs(self) -> int:
        return self.identifier.n_inputs

    def x_next(self, x: ArrayLike, u: ArrayLike) -> FloatArray:
        """Predicted next state, batched: (..., n), (..., m) -> (..., n)."""
        return self.identifier.predict(self.W, x, u)

    def g_hat(self, x: ArrayLike, u: ArrayLike) -> FloatArray:
        """Estimate of g(x) (eq. 11), shape (..., n, m)."""
        return self.identifier.g_hat(self.W, x, u)

    def amplification(self, x: ArrayLike, u: ArrayLike) -> float:
        """Cancellation factor of the predictions at (x, u): max |w|^T |sigma(z)| / max |x_hat|.

        The largest sum of the absolute terms of x_hat_i = sum_l w_li sigma_l(z) over the points,
        relative to the largest prediction: about 1 when the terms do not cancel; c means the
        rounding error of a prediction is ~ c eps |x_hat| (eps = 2.2e-16), so a model with
        c ~ 1e4-1e6 is rough at the scale a Newton line search resolves (:func:`adpkit.hdp`
        checks it before iterating).
        """
        S = self.identifier.basis(self.identifier._z(x, u))
        terms = float(np.max(np.abs(S) @ np.abs(self.W)))
        return terms / max(float(np.max(np.abs(S @ self.W))), 1e-300)


class NNIdentifier:
    """The identifier (5)-(9) for x_{k+1} = f(x_k) + g(x_k) u_k.

    Parameters
    ----------
    basis : hidden layer sigma(z) on z = [x; u], ``n_inputs == n_states + n_inputs``
    n_states, n_inputs : n and m
    options : an :class:`IdentifierOptions`; its fields may also be given as keywords
        (``alpha_s=0.05``), which override ``options``
    """

    def __init__(
        self,
        basis: Basis,
        n_states: int,
        n_inputs: int,
        *,
        options: IdentifierOptions | None = None,
        **option_keywords: Any,
    ) -> None:
        if not isinstance(basis, Basis):
            raise InvalidParameterError(f"basis must be a Basis, got {type(basis).__name__}")
        n, m = int(n_states), int(n_inputs)
        if n < 1 or m < 1:
            raise InvalidParameterError(f"need n_states >= 1 and n_inputs >= 1, got {n}, {m}")
        if basis.n_inputs != n + m:
            raise ShapeError(
                f"the identifier basis takes z = [x; u] with n + m = {n + m} inputs, "
                f"but basis.n_inputs = {basis.n_inputs}"
            )
        self.basis, self.n_states, self.n_inputs = basis, n, m
        self.options = resolve_options(IdentifierOptions, options, option_keywords)

    @classmethod
    def random(
        cls,
        n_states: int,
        n_inputs: int,
        rng: np.random.Generator | int,
        *,
        n_hidden: int = 10,
        scale: float = 1.0,
        activation: Literal["tanh", "sigmoid"] = "tanh",
        bias_unit: bool = True,
        options: IdentifierOptions | None = None,
        **option_keywords: Any,
    ) -> NNIdentifier:
        """Identifier with fixed random input weights v_s ~ U[-scale, scale] (S0-03 defaults).

        ``rng`` (a Generator or an int seed) draws the hidden layer; nothing is seeded
        silently.
        """
        basis = SigmoidLayerBasis.random(
            int(n_states) + int(n_inputs), int(n_hidden), as_generator(rng), scale=scale,
            activation=activation, bias_unit=bias_unit,
        )
        return cls(basis, n_states, n_inputs, options=options, **option_keywords)

    # ----------------------------------------------------------------- model evaluation
    def _z(self, x: ArrayLike, u: ArrayLike) -> FloatArray:
        x = np.asarray(x, dtype=float)
        u = np.asarray(u, dtype=float)
        check_last_axis("x", x, self.n_states)
        check_last_axis("u", u, self.n_inputs)
        shape = np.broadcast_shapes(x.shape[:-1], u.shape[:-1])
        return np.concatenate(
            [np.broadcast_to(x, shape + x.shape[-1:]), np.broadcast_to(u, shape + u.shape[-1:])],
            axis=-1,
        )

    def _W(self, W: ArrayLike | IdentifierState) -> FloatArray:
        W = W.W if isinstance(W, IdentifierState) else np.asarray(W, dtype=float)
        if W.shape != (self.basis.n_features, self.n_states):
            raise ShapeError(
                f"W must have shape ({self.basis.n_features}, {self.n_states}), got {W.shape}"
            )
        return W

    def predict(self, W: ArrayLike | IdentifierState, x: ArrayLike, u: ArrayLike) -> FloatArray:
        """w_hat^T sigma([x; u]) (eq. 5 without the robust term), shape (..., n)."""
        return self.basis(self._z(x, u)) @ self._W(W)

    def g_hat(self, W: ArrayLike | IdentifierState, x: ArrayLike, u: ArrayLike) -> FloatArray:
        """g_hat = w_hat^T sigma'(z) v_s^T dz/du = d x_hat_{k+1}/du (eq. 11), shape (..., n, m)."""
        J = self.basis.jacobian(self._z(x, u))[..., self.n_states:]  # (..., L, m)
        return np.einsum("li,...lj->...ij", self._W(W), J)

    def model(self, W: ArrayLike | IdentifierState) -> IdentifiedModel:
        """The trained identifier as a model for HDP (x_next and g_hat)."""
        return IdentifiedModel(self, self._W(W).copy())

    # ----------------------------------------------------------------- learning laws
    def init(self, W0: ArrayLike | None = None, lambda0: float | None = None) -> IdentifierState:
        """Initial state: w_hat_0 = W0 (default 0), lambda_0 (default the option), x_tilde_0 = 0."""
        L, n = self.basis.n_features, self.n_states
        W = np.zeros((L, n)) if W0 is None else as_float_array("W0", W0).copy()
        self._W(W)
        lam = self.options.lambda0 if lambda0 is None else float(
            as_float_array("lambda0", lambda0, ndim=0))
        return IdentifierState(W, lam, np.zeros(n), None, 0)

    def update(
        self, state: IdentifierState, data: Sequence[ArrayLike]
    ) -> IdentifierState:
        """One step of (5), (6), (8), (9) on ``data = (x_k, u_k, x_{k+1})``; the new state.

        Pure: ``state`` is not modified. x_k, x_{k+1}: (n,), u_k: (m,). A divergence raises
        DivergenceError (``on_divergence="raise"``) or returns ``state`` marked ``diverged``
        (``"freeze"``); a diverged state is returned unchanged.
        """
        if len(data) != 3:
            raise InvalidParameterError(
                f"data must be the transition (x_k, u_k, x_next), got {len(data)} items"
            )
        x_k = as_float_array("x_k", data[0], ndim=1)
        u_k = as_float_array("u_k", data[1], ndim=1)
        x_next = as_float_array("x_next", data[2], ndim=1)
        check_last_axis("x_k", x_k, self.n_states)
        check_last_axis("u_k", u_k, self.n_inputs)
        check_last_axis("x_next", x_next, self.n_states)
        if state.diverged:
            return state
        same = state.x_expected is not None and np.array_equal(x_k, state.x_expected)
        xt = state.x_tilde if same else np.zeros(self.n_states)
        s = self.basis(np.concatenate([x_k, u_k]))
        try:
            W, lam, xt_next = self._step(state.W, state.lam, xt, s, x_next, state.k)
        except DivergenceError:
            if self.options.on_divergence == "raise":
                raise
            return replace(state, diverged=True)
        return IdentifierState(W, lam, xt_next, x_next.copy(), state.k + 1)

    def _step(
        self, W: FloatArray, lam: float, xt: FloatArray, s: FloatArray, x_next: FloatArray, k: int
    ) -> tuple[FloatArray, float, FloatArray]:
        o = self.options
        W, lam, xt_next, err = lms_step(W, lam, xt, s, x_next, o.alpha_s, o.beta_s, o.C_s)
        if not (np.isfinite(err) and err <= o.divergence_bound and np.isfinite(lam)):
            raise self._divergence(k, err)
        return W, lam, xt_next

    def _divergence(self, k: int, err: float) -> DivergenceError:
        o = self.options
        return DivergenceError(
            f"identifier diverged at step {k + 1}: ||x_tilde|| = {err:.3g} exceeds "
            f"{o.divergence_bound:g} (or is not finite); lower alpha_s (now "
            f"{o.alpha_s:g}; needs alpha_s ||sigma||^2 < 2) or scale the data"
        )

    def lyapunov(self, state: IdentifierState, W_ideal: ArrayLike, lam_ideal: float = 0.0) -> float:
        """L_k of eq. (10) for ideal weights ``W_ideal`` (L, n) and ideal lambda (default 0)."""
        o = self.options
        return lyapunov_value(state.W, state.lam, state.x_tilde, self._W(W_ideal),
                              float(lam_ideal), o.alpha_s, o.beta_s)

    def fit(
        self,
        X: ArrayLike,
        U: ArrayLike,
        X_next: ArrayLike,
        state: IdentifierState | None = None,
        *,
        n_epochs: int = 1,
        W_ideal: ArrayLike | None = None,
        method: Literal["lms", "lstsq"] = "lms",
        throw: bool = True,
    ) -> IdentifierFit:
        """Run the tuning laws over a recorded batch (T samples), ``n_epochs`` passes.

        ``method="lms"`` (default, the paper's rule): the same equations as :meth:`update`,
        sample by sample in order; a sample whose x_k is not the previous sample's x_{k+1}
        starts a new episode (x_tilde_k = 0). With ``W_ideal``, the Lyapunov quantity (10) is
        recorded (ideal lambda = 0). A divergence ends the run with status DIVERGED, keeping
        the last good state (raised as DivergenceError when ``throw``).

        ``method="lstsq"`` (NOT the paper's method; an option for a recorded batch): w_hat =
        argmin sum_k ||x_{k+1} - w^T sigma(z_k)||^2 by one batch least squares, the limit the
        LMS rule (8) approaches along well-excited directions. There is no robust term: lambda
        stays at its initial value, ``x_tilde`` holds the one-step residuals (T rows), the
        initial ``state`` only supplies lambda and k, ``n_epochs`` must be 1 and ``lyapunov``
        is None. The regressor must have full column rank (the rule of :mod:`adpkit._linalg`,
        option ``rank_rtol``): nearly collinear features (many small-scale units) give status
        NOT_EXCITED (InsufficientExcitationError when ``throw``), unless the option ``ridge``
        regularizes the fit.

        Either method: a fit whose weights are far beyond the data's scale (weight
        amplification above ``max_weight_amplification``) warns ModelScaleWarning; the norm and
        the amplification are in ``stats``.
        """
        X = as_float_array("X", X, ndim=2)
        U = as_float_array("U", U, ndim=2)
        Xn = as_float_array("X_next", X_next, ndim=2)
        T = X.shape[0]
        if X.shape[1] != self.n_states or Xn.shape != X.shape or U.shape != (T, self.n_inputs):
            raise ShapeError(
                f"need X and X_next of shape (T, {self.n_states}) and U of shape "
                f"(T, {self.n_inputs}); got {X.shape}, {Xn.shape}, {U.shape}"
            )
        if T == 0:
            raise InvalidParameterError("X is empty: fit needs at least one sample (T >= 1)")
        if isinstance(n_epochs, bool) or int(n_epochs) != n_epochs or int(n_epochs) < 1:
            raise InvalidParameterError(f"n_epochs must be an integer >= 1, got {n_epochs!r}")
        check_option("method", method, ("lms", "lstsq"))
        if method == "lms" and self.options.ridge > 0:
            raise InvalidParameterError(
                f"IdentifierOptions.ridge = {self.options.ridge:g} applies to method='lstsq' "
                "only; the LMS rule (8) has no ridge term"
            )
        st = self.init() if state is None else state
        S = self.basis(np.concatenate([X, U], axis=1))  # sigma(z_k) for all k, batched
        if method == "lstsq":
            fit = self._fit_lstsq(S, Xn, st, int(n_epochs), throw)
        else:
            fit = self._fit_lms(X, Xn, S, st, int(n_epochs), W_ideal, throw)
        if fit.status is not Status.NOT_EXCITED:
            fit = replace(fit, stats={**fit.stats, **self._check_scale(fit.state.W, S, Xn)})
        return finish(fit, throw)

    def _check_scale(self, W: FloatArray, S: FloatArray, Xn: FloatArray) -> dict[str, float]:
        """``weight_norm`` ||w||_F and ``weight_amplification``; warn when beyond the bound.

        amplification = ||w||_2 max_k ||sigma(z_k)||_2 / max_k ||x_{k+1}||: the largest
        prediction the weights could give on the data's features, relative to the largest
        state. A fit without cancellation has it near 1 (at most sqrt(L) for spread weights);
        1e4-1e6 means huge weights of opposite signs cancelling on the data, so the model
        amplifies every feature error off the data (and HDP on it needs many more model calls).
        """
        amp = (float(np.linalg.norm(W, 2)) * float(np.max(np.linalg.norm(S, axis=1)))
               / max(float(np.max(np.linalg.norm(Xn, axis=1))), 1e-300))
        norm = float(np.linalg.norm(W))
        bound = self.options.max_weight_amplification
        if np.isfinite(amp) and amp > bound:
            warnings.warn(
                f"identifier fit: the weights are far beyond the data's scale: ||w||_F = "
                f"{norm:.3g}, amplification ||w||_2 max||sigma|| / "
                f"max||x_next|| = {amp:.3g} > max_weight_amplification {bound:g} (nearly "
                "collinear features fitted by cancelling weights; the model amplifies errors "
                "off the data and HDP on it is slow): use IdentifierOptions(ridge=1e-8) with "
                "method='lstsq', fewer hidden units or a larger input scale",
                ModelScaleWarning, stacklevel=3,
            )
        return {"weight_norm": norm, "weight_amplification": amp}

    #: the learner protocol's name for :meth:`fit`
    run = fit

    def _fit_lms(
        self, X: FloatArray, Xn: FloatArray, S: FloatArray, st: IdentifierState, E: int,
        W_ideal: ArrayLike | None, throw: bool,
    ) -> IdentifierFit:
        T = X.shape[0]
        W, lam, xt, k = st.W.copy(), st.lam, st.x_tilde.copy(), st.k
        # keep[t]: sample t continues the episode of sample t-1 (else x_tilde_t = 0); keep[0]
        # refers to the initial state in the first pass, and to the last sample in later ones
        keep = np.zeros(T, dtype=bool)
        keep[1:] = np.all(X[1:] == Xn[:-1], axis=1)
        keep[0] = st.x_expected is not None and np.array_equal(X[0], st.x_expected)
        keep_wrap = bool(np.array_equal(X[0], Xn[-1]))
        xts = np.empty((E * T, self.n_states))
        lams = np.empty(E * T + 1)
        lams[0] = lam
        Wid = None if W_ideal is None else self._W(W_ideal)
        lyap = None if Wid is None else np.empty(E * T + 1)
        if lyap is not None and Wid is not None:
            lyap[0] = self.lyapunov(IdentifierState(W, lam, xt if keep[0] else 0 * xt,
                                                    None, k), Wid)
        done, x_exp = 0, st.x_expected
        status, message = Status.SUCCESS, ""
        if st.diverged:
            status, message = Status.DIVERGED, "the initial state is frozen after a divergence"
        elif self._use_numba():
            from adpkit.learners import _lms_numba as compiled

            o = self.options
            done, W, lam, xt, err = compiled.lms_fit(
                np.ascontiguousarray(S, dtype=float), np.ascontiguousarray(Xn, dtype=float),
                W, float(lam), xt, keep, keep_wrap, E, float(o.alpha_s), float(o.beta_s),
                float(o.C_s), float(o.divergence_bound),
                np.zeros((0, 0)) if Wid is None else np.ascontiguousarray(Wid, dtype=float),
                xts, lams, np.zeros(0) if lyap is None else lyap)
            lam = float(lam)
            k += done
            if done:
                x_exp = Xn[(done - 1) % T]
            if done < E * T:
                exc = self._divergence(k, float(err))
                if throw and o.on_divergence == "raise":
                    raise exc
                status, message = Status.DIVERGED, str(exc)
        else:
            try:
                for e in range(E):
                    for t in range(T):
                        if not (keep[t] if e == 0 or t > 0 else keep_wrap):
                            xt = np.zeros(self.n_states)
                        W, lam, xt = self._step(W, lam, xt, S[t], Xn[t], k)
                        k += 1
                        i = e * T + t
                        xts[i], lams[i + 1] = xt, lam
                        done, x_exp = i + 1, Xn[t]
                        if lyap is not None and Wid is not None:
                            lyap[i + 1] = self.lyapunov(IdentifierState(W, lam, xt, None, k),
                                                        Wid)
            except DivergenceError as exc:
                if throw and self.options.on_divergence == "raise":
                    raise
                status, message = Status.DIVERGED, str(exc)
        diverged = status is Status.DIVERGED
        final = IdentifierState(W, lam, xt, None if x_exp is None else np.array(x_exp), k,
                                diverged=diverged)
        errs = np.linalg.norm(xts[:done], axis=1)
        last = errs[-min(T, done):] if done else errs
        stats = {
            "error_first": float(errs[:100].mean()) if done else float("nan"),
            "error_last_pass": float(last.mean()) if done else float("nan"),
            "lambda_final": float(lam),
        }
        if not diverged:
            message = (f"{done} updates of the laws (8)-(9) ({E} pass(es) over {T} samples); "
                       f"mean ||x_tilde|| {stats['error_first']:.3g} over the first "
                       f"{min(100, done)}, {stats['error_last_pass']:.3g} over the last pass")
        return IdentifierFit(
            identifier=self, state=final, x_tilde=xts[:done], error_norm=errs,
            lam=lams[: done + 1], lyapunov=None if lyap is None else lyap[: done + 1],
            status=status, message=message, n_iter=done, stats=stats,
        )

    def _use_numba(self) -> bool:
        """backend "numba" (numba must import), or "auto" where numba imports."""
        backend = self.options.backend
        if backend == "numpy":
            return False
        from adpkit._numba import numba, require_numba

        if backend == "numba":
            require_numba()
        return numba is not None

    def _fit_lstsq(
        self, S: FloatArray, Xn: FloatArray, st: IdentifierState, n_epochs: int, throw: bool
    ) -> IdentifierFit:
        T, L = S.shape
        if n_epochs != 1:
            raise InvalidParameterError(
                f"method='lstsq' is one batch solve; n_epochs must be 1, got {n_epochs}"
            )
        hint = ("record more (or more varied) data, use fewer hidden units, a ridge term "
                "(IdentifierOptions.ridge), or method='lms'")
        rho = self.options.ridge
        A, b = S, Xn
        if rho > 0:  # (1/T) ||S w - X||^2 + rho ||w||^2 = (1/T) ||[S; sqrt(T rho) I] w - [X; 0]||^2
            A = np.vstack([S, np.sqrt(T * rho) * np.eye(L)])
            b = np.vstack([Xn, np.zeros((L, self.n_states))])
        try:
            ls = full_rank_lstsq(A, b, what="identifier method='lstsq'",
                                 rtol=self.options.rank_rtol, hint=hint)
        except InsufficientExcitationError as exc:
            if throw:
                raise
            return IdentifierFit(
                identifier=self, state=st, x_tilde=np.zeros((0, self.n_states)),
                error_norm=np.zeros(0), lam=np.full(1, st.lam), lyapunov=None,
                status=status_of(exc) or Status.NOT_EXCITED, message=str(exc), n_iter=0,
                stats={"lambda_final": float(st.lam)},
            )
        xts = Xn - S @ ls.w
        final = IdentifierState(ls.w, st.lam, np.zeros(self.n_states), None, st.k + T)
        errs = np.linalg.norm(xts, axis=1)
        stats = {"error_first": float(errs[:100].mean()), "error_last_pass": float(errs.mean()),
                 "lambda_final": float(st.lam), "condition": ls.condition}
        return IdentifierFit(
            identifier=self, state=final, x_tilde=xts, error_norm=errs,
            lam=np.full(T + 1, st.lam), lyapunov=None, status=Status.SUCCESS,
            message=(f"batch least squares over {T} samples"
                     + (f" with ridge {rho:g}" if rho > 0 else "")
                     + f" (condition {ls.condition:.3g}); max one-step residual "
                     f"{float(errs.max()):.3g}"),
            n_iter=T, stats=stats,
        )

    def reset_error(self, state: IdentifierState) -> IdentifierState:
        """The same weights with x_tilde = 0 (a new episode)."""
        return replace(state, x_tilde=np.zeros(self.n_states), x_expected=None)

    def __repr__(self) -> str:
        o = self.options
        return (
            f"NNIdentifier(n_states={self.n_states}, n_inputs={self.n_inputs}, "
            f"basis={self.basis!r}, "
            f"alpha_s={o.alpha_s:g}, beta_s={o.beta_s:g}, C_s={o.C_s:g})"
        )


def lms_step(
    W: FloatArray, lam: float, xt: FloatArray, s: FloatArray, x_next: FloatArray,
    alpha_s: float, beta_s: float, C_s: float,
) -> tuple[FloatArray, float, FloatArray, float]:
    """One step of (5), (6), (8), (9): (w_hat_{k+1}, lambda_{k+1}, x_tilde_{k+1}, its norm).

    W (L, n) w_hat_k, xt (n,) x_tilde_k, s (L,) sigma(z_k), x_next (n,) x_{k+1}. Written in the
    subset of numpy that numba compiles: :mod:`adpkit.learners._lms_numba` compiles this very
    function for the sample loop of ``fit`` (one source of the laws).
    """
    D = float(xt @ xt) + C_s
    x_hat_next = s @ W + lam * xt / D  # eqs. (5), (6)
    xt_next = x_next - x_hat_next
    W = W + alpha_s * np.outer(s, xt_next)  # eq. (8)
    lam = lam + beta_s * float(xt_next @ xt) / D  # eq. (9)
    return W, lam, xt_next, float(np.sqrt(xt_next @ xt_next))


def lyapunov_value(
    W: FloatArray, lam: float, xt: FloatArray, W_ideal: FloatArray, lam_ideal: float,
    alpha_s: float, beta_s: float,
) -> float:
    """L of eq. (10): |x_tilde|^2 + |W_ideal - W|_F^2 / alpha_s + (lam - lam_ideal)^2 / beta_s
    (the last term only for beta_s > 0). In numba's subset of numpy, as :func:`lms_step`:
    :mod:`adpkit.learners._lms_numba` compiles it for the records of ``fit``."""
    Wt = W_ideal - W
    v = float(xt @ xt) + float(np.sum(Wt * Wt)) / alpha_s
    if beta_s > 0:
        v += (lam - lam_ideal) ** 2 / beta_s
    return v
