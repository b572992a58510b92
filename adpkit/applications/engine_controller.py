r"""Adaptive-critic NN output-feedback controller, lean SI engine (seed-spec S0-08, slide 58).

Structure after S. Jagannathan & P. He (IEEE TNN 19(12), 2008) and Vance et al. (IEEE TCST 16(2),
2008): an NN observer estimates x1, x2 from the heat release y, action NN1 gives the virtual
input x^_2d, action NN2 gives the fuel input u, and a critic NN with inputs (x^, y, u) tunes the
action NNs. The spec gives the block diagram only: the EXACT LAWS ARE NOT IN THE SPEC. The laws
below are DERIVED for the Daw map (:mod:`adpkit.applications.engine`), written with y(k) = x2 CE::

    x1(k+1) = AF + F x1(k) - R F y(k) + d1,   x2(k+1) = MF + u(k) + F (x2(k) - y(k)) + d2,

whose structure (AF, MF, R, F) the controller knows, while CE(.) is unknown (learned by the NNs).
All NNs are one hidden tanh layer with fixed random input weights (normalized inputs) and a
bias unit; their output weights start at zero. Each k, after y(k) is measured:

Observer (NN output model y^ = W_o^T s_o(x^)):
    y~ = y - y^,  x^1(k+1) = AF + F x^1 - R F y^ - l1 y~,  x^2(k+1) = MF + u + F (x^2 - y^) - l2 y~
    W_o <- W_o + alpha_o s_o y~ / (1 + |s_o|^2)          (normalized gradient of y~^2 / 2)
  With the default gains l1 = R F, l2 = F the observer uses y itself and its error obeys
  e(k+1) = F e(k) + d(k) (|F| < 1: it decays geometrically); smaller gains rely on y^.

Outer loop (air x1 -> x1d): x1(k+2) = AF + F x1(k+1) - R F y(k+1), so the heat release that
puts e1(k+2) = l5 e1(k+1) is
    y_d(k+1) = (AF + F x^1(k+1) - x1d - l5 (x^1(k+1) - x1d)) / (R F).
Action NN1 (virtual input): x^_2d(k+1) = x2d (x^1(k+1) / x1d + W_1^T s_1(z1)), z1 = (x^1(k+1),
  y_d(k+1)); the first term keeps the operating equivalence ratio phi_d = R x2d / x1d. With
  e_y(k) = (y(k) - y_d(k)) / y_d0 and dy/dx2 > 0 (sign known),
    W_1 <- W_1 - alpha_1 s_1(z1(k)) (e_y(k) + beta dQ^/de_y(k)) / (1 + |s_1|^2).
Action NN2 (fuel): u(k) = x^_2d(k+1) - MF - F (x^2(k) - y(k)) + x2d W_2^T s_2(z2),
  z2 = (x^(k), y(k)),
  the inverse of the known x2 map plus a learned correction, tuned on the inner error
  e2(k) = (x^2(k) - x^_2d(k)) / x2d and the critic,
    W_2 <- W_2 - alpha_2 s_2(z2(k-1)) (e2(k) + beta dQ^/du(k-1)) / (1 + |s_2|^2).
Critic (action-dependent, inputs x^, y, u): Q^(k) = W_3^T p(c(k)), c = (e1/x1d, e_y, u/MF), p
  the monomials of degree <= 2 of c; utility r(k) = c1^2 + c2^2 + rho c3^2; temporal difference
    delta(k) = r(k) + gamma Q^(k) - Q^(k-1),   W_3 <- W_3 + alpha_3 delta p(k-1) / (1 + |p|^2).

Every weight is bounded by ``weight_bound``; a non-finite or larger weight or estimate raises
:class:`DivergenceError` from :meth:`EngineController.step` (:func:`run_closed_loop` turns it
into status DIVERGED with ``throw=False``). The learner state is explicit
(:class:`EngineControllerState`) and :meth:`EngineController.step` is a pure function of
(state, y).
"""

from __future__ import annotations

from dataclasses import dataclass, replace
from typing import Any

import numpy as np

from adpkit._linalg import as_generator
from adpkit._typing import ArrayLike, FloatArray
from adpkit._validation import as_float_array, check_positive
from adpkit.applications.engine import DawEngine
from adpkit.errors import DivergenceError, InvalidParameterError
from adpkit.options import Options, option, resolve_options
from adpkit.solution import Solution, Status, finish


@dataclass(frozen=True)
class EngineControllerOptions(Options):
    """Gains of :class:`EngineController` (none is in the source: defaults chosen in trials).

    Attributes
    ----------
    alpha_o, alpha_1, alpha_2, alpha_3 : observer, action NN1, action NN2 and critic rates, in
        [0, 2) (the normalized laws alpha s e / (1 + |s|^2) contract for alpha < 2)
    l1, l2 : observer output-injection gains (None: R F and F, i.e. y used directly)
    l5 : outer-loop gain, e1(k+2) = l5 e1(k+1) (|l5| < 1)
    beta : weight of the critic signal in the action-NN errors (>= 0)
    gamma : critic discount, in [0, 1)
    rho : input weight of the utility (>= 0)
    n_hidden : hidden units of each NN (plus a bias unit), >= 1
    weight_bound : DivergenceError beyond this weight norm (> 0)
    """

    alpha_o: float = option(0.2, ge=0.0, lt=2.0)
    alpha_1: float = option(0.05, ge=0.0, lt=2.0)
    alpha_2: float = option(0.05, ge=0.0, lt=2.0)
    alpha_3: float = option(0.05, ge=0.0, lt=2.0)
    l1: float | None = None
    l2: float | None = None
    l5: float = option(0.0, gt=-1.0, lt=1.0)
    beta: float = option(0.05, ge=0.0)
    gamma: float = option(0.5, ge=0.0, lt=1.0)
    rho: float = option(0.01, ge=0.0)
    n_hidden: int = option(10, ge=1)
    weight_bound: float = option(1e3, gt=0.0)


@dataclass(frozen=True)
class EngineControllerState:
    """Explicit learner state after cycle k (all quantities of cycle k+1 predicted).

    x_hat : observer estimate x^(k+1) (2,); W_o, W_1, W_2 (L,), W_3 (10,) weights;
    x2d, y_d : the virtual input x^_2d(k+1) and the heat-release target y_d(k+1);
    s1, s2, p : features of the last NN1, NN2 and critic evaluations (for the delayed laws);
    Q_prev : Q^(k); u_prev : u(k); active : whether u was applied; k : cycles seen
    """

    x_hat: FloatArray
    W_o: FloatArray
    W_1: FloatArray
    W_2: FloatArray
    W_3: FloatArray
    x2d: float
    y_d: float
    s1: FloatArray
    s2: FloatArray
    p: FloatArray
    Q_prev: float
    u_prev: float
    k: int


def _quadratic_features(c: FloatArray) -> tuple[FloatArray, FloatArray]:
    """p(c) = [1, c1, c2, c3, c1^2, c1c2, c1c3, c2^2, c2c3, c3^2] and dp/dc (10, 3)."""
    c1, c2, c3 = c
    p = np.array([1.0, c1, c2, c3, c1 * c1, c1 * c2, c1 * c3, c2 * c2, c2 * c3, c3 * c3])
    dp = np.array([[0, 0, 0], [1, 0, 0], [0, 1, 0], [0, 0, 1], [2 * c1, 0, 0], [c2, c1, 0],
                   [c3, 0, c1], [0, 2 * c2, 0], [0, c3, c2], [0, 0, 2 * c3]], dtype=float)
    return p, dp


class EngineController:
    """Adaptive-critic NN output-feedback fuel controller (module docstring for the laws).

    Parameters
    ----------
    engine : the :class:`DawEngine` whose structure (AF, MF, R, F) the controller uses; its CE
        parameters are NOT used (CE is learned)
    x1d, x2d : operating targets of air and fuel mass (e.g. the deterministic fixed point)
    rng : draws the fixed random hidden-layer input weights (a Generator or an int seed)
    options : :class:`EngineControllerOptions`, or its fields as keywords (``**kwargs``)
    """

    def __init__(self, engine: DawEngine, x1d: float, x2d: float,
                 rng: np.random.Generator | int,
                 options: EngineControllerOptions | None = None, **kwargs: Any) -> None:
        self.engine = engine
        self.x1d = check_positive("x1d", x1d)
        self.x2d = check_positive("x2d", x2d)
        self.options = resolve_options(EngineControllerOptions, options, kwargs)
        rng = as_generator(rng)
        o, e = self.options, engine
        self.l1 = e.R * e.F if o.l1 is None else float(o.l1)
        self.l2 = e.F if o.l2 is None else float(o.l2)
        #: nominal heat release at the targets: y_d0 = (AF - (1 - F) x1d) / (R F)
        self.y_d0 = (e.AF - (1.0 - e.F) * self.x1d) / (e.R * e.F)
        if self.y_d0 <= 0:
            raise InvalidParameterError(f"x1d = {x1d!r} asks for a non-positive heat release "
                                        f"(need x1d < AF / (1 - F) = {e.AF / (1 - e.F):.4g})")
        L = int(o.n_hidden)
        # fixed random input layers of the three action/observer NNs (inputs normalized to ~1)
        self.V_o = rng.uniform(-1.0, 1.0, size=(L, 3))
        self.V_1 = rng.uniform(-1.0, 1.0, size=(L, 3))
        self.V_2 = rng.uniform(-1.0, 1.0, size=(L, 4))

    # ---- features -----------------------------------------------------------------------
    @staticmethod
    def _layer(V: FloatArray, z: FloatArray) -> FloatArray:
        """[tanh(V [z, 1]), 1]: a fixed hidden layer with biases, plus a bias unit."""
        return np.append(np.tanh(V @ np.append(z, 1.0)), 1.0)

    def _s_o(self, x_hat: FloatArray) -> FloatArray:
        return self._layer(self.V_o, np.array([x_hat[0] / self.x1d - 1.0,
                                               x_hat[1] / self.x2d - 1.0]) * 10.0)

    def _s_1(self, x1_next: float, y_d: float) -> FloatArray:
        return self._layer(self.V_1, np.array([x1_next / self.x1d - 1.0,
                                               y_d / self.y_d0 - 1.0]) * 10.0)

    def _s_2(self, x_hat: FloatArray, y: float) -> FloatArray:
        return self._layer(self.V_2, np.array([x_hat[0] / self.x1d - 1.0,
                                               x_hat[1] / self.x2d - 1.0,
                                               y / self.y_d0 - 1.0]) * 10.0)

    def output_estimate(self, state: EngineControllerState) -> float:
        """Observer output y^(k) = W_o^T s_o(x^(k)) before y(k) is measured."""
        return float(state.W_o @ self._s_o(state.x_hat))

    # ---- learner protocol ---------------------------------------------------------------
    def init(self, x_hat0: ArrayLike | None = None) -> EngineControllerState:
        """Initial state: observer at ``x_hat0`` (default the targets), all weights zero."""
        x_hat = (np.array([self.x1d, self.x2d]) if x_hat0 is None
                 else as_float_array("x_hat0", x_hat0, ndim=1))
        if x_hat.shape != (2,):
            raise InvalidParameterError(f"x_hat0 must have shape (2,), got {x_hat.shape}")
        L = int(self.options.n_hidden) + 1
        zero = np.zeros(L)
        return EngineControllerState(
            x_hat=x_hat, W_o=zero, W_1=zero, W_2=zero, W_3=np.zeros(10), x2d=self.x2d,
            y_d=self.y_d0, s1=np.zeros(L), s2=np.zeros(L), p=np.zeros(10), Q_prev=0.0,
            u_prev=0.0, k=0)

    def step(self, state: EngineControllerState, y: float,
             active: bool = True) -> tuple[EngineControllerState, float]:
        """One cycle: measured heat release y(k) -> (state after k, fuel input u(k)).

        ``active=False`` runs the observer and the critic only and returns u = 0 (the engine
        uncontrolled, e.g. before the switch-on); the action NNs learn only when active.
        """
        o, e = self.options, self.engine
        y = float(y)
        if not np.isfinite(y):
            raise DivergenceError(f"heat release y({state.k}) is not finite")
        x_hat = state.x_hat
        # observer output error and output-NN law
        s_o = self._s_o(x_hat)
        y_hat = float(state.W_o @ s_o)
        y_t = y - y_hat
        W_o = state.W_o + o.alpha_o * s_o * y_t / (1.0 + s_o @ s_o)
        # errors of cycle k (normalized)
        e1 = (x_hat[0] - self.x1d) / self.x1d
        e_y = (y - state.y_d) / self.y_d0
        e2 = (x_hat[1] - state.x2d) / self.x2d
        c = np.array([e1, e_y, state.u_prev / e.MF])
        p, dp = _quadratic_features(c)
        # critic: temporal difference on Q^(k-1) = r(k) + gamma Q^(k)
        Q = float(state.W_3 @ p)
        r = e1 * e1 + e_y * e_y + o.rho * c[2] ** 2
        W_3 = state.W_3
        if state.k > 0:
            delta = r + o.gamma * Q - state.Q_prev
            W_3 = W_3 + o.alpha_3 * delta * state.p / (1.0 + state.p @ state.p)
        dQ = state.W_3 @ dp  # dQ^/dc at cycle k, (3,)
        W_1, W_2 = state.W_1, state.W_2
        if active and state.k > 0:
            W_1 = W_1 - o.alpha_1 * state.s1 * (e_y + o.beta * dQ[1]) / (1.0 + state.s1 @ state.s1)
            W_2 = W_2 - o.alpha_2 * state.s2 * (e2 + o.beta * dQ[2]) / (1.0 + state.s2 @ state.s2)
        # observer prediction x^(k+1) (uses u(k) below; x1 part does not depend on u)
        x1_next = e.AF + e.F * x_hat[0] - e.R * e.F * y_hat - self.l1 * y_t
        # outer loop target and virtual input (action NN1)
        y_d = (e.AF + e.F * x1_next - self.x1d - o.l5 * (x1_next - self.x1d)) / (e.R * e.F)
        s1 = self._s_1(x1_next, y_d)
        x2d = self.x2d * (x1_next / self.x1d + float(W_1 @ s1))
        # action NN2: inverse of the known x2 map plus a learned correction
        s2 = self._s_2(x_hat, y)
        u = x2d - e.MF - e.F * (x_hat[1] - y) + self.x2d * float(W_2 @ s2) if active else 0.0
        x2_next = e.MF + u + e.F * (x_hat[1] - y_hat) - self.l2 * y_t
        x_next = np.array([x1_next, x2_next])
        for name, w in (("W_o", W_o), ("W_1", W_1), ("W_2", W_2), ("W_3", W_3),
                        ("x_hat", x_next)):
            if not np.all(np.isfinite(w)) or np.linalg.norm(w) > o.weight_bound:
                raise DivergenceError(f"engine controller: {name} diverged at cycle {state.k} "
                                      f"(norm {np.linalg.norm(w):.3g} > {o.weight_bound:g} or "
                                      "non-finite)")
        new = replace(state, x_hat=x_next, W_o=W_o, W_1=W_1, W_2=W_2, W_3=W_3, x2d=x2d, y_d=y_d,
                      s1=s1, s2=s2, p=p, Q_prev=float(W_3 @ p), u_prev=u, k=state.k + 1)
        return new, float(u)


@dataclass(frozen=True, eq=False)
class ClosedLoopRun(Solution):
    """A closed-loop engine run (a :class:`~adpkit.Solution`).

    Attributes
    ----------
    states : (T+1, 2) true masses x(k)
    estimates : (T+1, 2) observer estimates x^(k)
    heat_release : (T,) y(k)
    inputs : (T,) u(k)
    weight_norms : (T+1, 4) norms of W_o, W_1, W_2, W_3
    switch_on : the cycle at which u was first applied
    output_estimates : (T,) the observer's y^(k), before y(k) is measured
    final_state : the learner state after the last cycle (:class:`EngineControllerState`), from
        which :meth:`EngineController.step` continues the run

    ``n_iter`` is the number of cycles T run. ``status`` is SUCCESS, or DIVERGED when the
    controller or the plant left its bounds at cycle ``n_iter + 1`` (``throw=False``); the arrays
    then hold the cycles before it.

    There is no standalone ``policy(x, t)``: the controller is a dynamic output feedback. Its
    u(k) depends on the observer's estimate x^(k), its output y^(k), the measured y(k) and the
    targets carried from cycle k-1 (``final_state``), not on the plant state x alone; a static
    law u(x) would be a different controller. ``policy`` raises NotAvailableError (the base
    rule); continue the learned controller with ``controller.step(run.final_state, y)``.
    """

    states: FloatArray
    estimates: FloatArray
    heat_release: FloatArray
    inputs: FloatArray
    weight_norms: FloatArray
    switch_on: int
    output_estimates: FloatArray
    final_state: EngineControllerState


def run_closed_loop(engine: DawEngine, controller: EngineController, x0: ArrayLike,
                    noise: ArrayLike, switch_on: int = 0,
                    x_hat0: ArrayLike | None = None, *, throw: bool = True) -> ClosedLoopRun:
    """Simulate the engine with ``controller`` in the loop on the given disturbances.

    Parameters
    ----------
    engine : the plant (may differ from ``controller.engine``: model mismatch)
    x0 : (2,) true initial masses
    noise : (T, 2) disturbances d(k) (:meth:`DawEngine.sample_noise`), so that runs with and
        without control can share the same noise
    switch_on : cycle at which u is applied (before it the observer and critic run, u = 0)
    x_hat0 : the observer's initial estimate (default the controller's targets)
    throw : with True a divergence (a weight beyond ``weight_bound``, a non-finite y, or the
        plant leaving x1 > 0, x2 >= 0) raises :class:`DivergenceError`; with False the run
        returns with status DIVERGED and the cycles before the divergence
    """
    d = as_float_array("noise", noise, ndim=2)
    T = d.shape[0]
    if not 0 <= int(switch_on) <= T:
        raise InvalidParameterError(f"switch_on must lie in [0, {T}], got {switch_on!r}")
    x = engine._check_x(x0)
    if x.shape != (2,):
        raise InvalidParameterError(f"x0 must have shape (2,), got {x.shape}")
    state = controller.init(x_hat0)
    X = np.empty((T + 1, 2))
    Xh = np.empty((T + 1, 2))
    y = np.empty(T)
    u = np.empty(T)
    y_hat = np.empty(T)
    norms = np.empty((T + 1, 4))
    X[0], Xh[0] = x, state.x_hat
    norms[0] = 0.0
    status, message, done = Status.SUCCESS, f"ran {T} cycles", T
    for k in range(T):
        try:
            y[k] = float(engine.heat_release(X[k]))
            y_hat[k] = controller.output_estimate(state)
            state_next, u[k] = controller.step(state, y[k], active=k >= switch_on)
            nxt = engine.f(X[k]) + np.array([0.0, u[k]]) + d[k]
            if np.any(nxt[0] <= 0) or nxt[1] < 0 or not np.all(np.isfinite(nxt)):
                raise DivergenceError(f"closed loop left the physical region at cycle {k + 1}: "
                                      f"x = {nxt}")
        except DivergenceError as exc:
            status, message, done = Status.DIVERGED, str(exc), k
            break
        state = state_next
        X[k + 1], Xh[k + 1] = nxt, state.x_hat
        norms[k + 1] = [np.linalg.norm(w) for w in (state.W_o, state.W_1, state.W_2, state.W_3)]
    run = ClosedLoopRun(
        X[:done + 1], Xh[:done + 1], y[:done], u[:done], norms[:done + 1], int(switch_on),
        y_hat[:done], state, status=status, message=message, n_iter=done,
        stats={"max_weight_norm": float(norms[:done + 1].max())})
    return finish(run, throw)
