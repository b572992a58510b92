r"""Continuous-time single online approximator (Dierks & Jagannathan, ACC 2010; seed-spec S0-11).

Problem: xdot = f(x) + g(x) u, V(x(t)) = int_t^inf Q(x) + u^T R u dtau. HJB:
    0 = min_u [ dV/dx^T (f + g u) + Q(x) + u^T R u ],  u* = -1/2 R^{-1} g^T dV*/dx.

One critic NN V^(x) = W^T phi(x) (phi: L features, dphi/dx (L, n)); no actor, the control is
taken from the critic, u^ = -1/2 R^{-1} g^T dphi^T W. The source slide carries no equations
(S0-11: RECONSTRUCTED, UNVERIFIED), so the tuning law below is DERIVED here, following the
Vamvoudakis-Lewis (Automatica 2010) and Dierks-Jagannathan normalized-gradient construction:

1. HJB residual with the current weights, evaluated along the trajectory (f, g known or
   identified): the Hamiltonian (:func:`adpkit.hamiltonian.hamiltonian`) at u^,
       e = H(x, dphi^T W, u^) = W^T dphi (f + g u^) + Q(x) + W(u^) =: W^T s + Q(x) + W(u^),
       s = dphi(x) (f(x) + g(x) u^) in R^L,
   where u^ is the cost's greedy control (``cost.greedy_control``) and W(u) = u^T R u (or the
   tanh-saturated cost's nonquadratic W(u), whose greedy control is u^ = -A tanh(R^{-1} g^T
   dphi^T W / (2A))).
2. Normalized gradient descent on E = e^2 / 2, holding the regressor s fixed (the usual
   "frozen-policy" gradient that makes the law linear in the weight error):
       Wdot_1 = -alpha s / (s^T s + 1)^2 e.
   With the ideal weights W* (e(W*) = -eps_HJB) and W~ = W* - W this gives
   d/dt W~ = -alpha s s^T / (s^T s + 1)^2 W~ + O(eps): W~ -> 0 exponentially if
   s / (s^T s + 1) is persistently exciting (hence the probing signal below).
3. Stabilizing term (no initial stabilizing control): take a Lyapunov candidate J_s(x) for the
   optimal closed loop (default J_s = x^T x / 2, grad J_s = x). Along u^,
       dJ_s/dt = grad J_s^T (f + g u^(W)),   d(dJ_s/dt)/dW = -1/2 dphi g D R^{-1} g^T grad J_s,
   so a gradient step that decreases dJ_s/dt is
       Wdot_2 = (alpha_s / 2) dphi(x) g D R^{-1} g^T grad J_s(x),
   with D = I for the quadratic cost and D = diag(1 - (u^_i / A_i)^2) (the derivative of tanh)
   for the saturated one, whose R is diagonal, so that Wdot_2 is the exact descent direction
   in both cases; it is applied only while the closed loop does not decrease J_s
   (dJ_s/dt > 0, indicator Pi(x)).
4. Tuning law:
       Wdot = -alpha s e / (s^T s + 1)^2 + Pi(x) (alpha_s / 2) dphi g D R^{-1} g^T grad J_s.

Excitation: a probing signal n(t) is added to the applied input for t < t_probe (default the
sum of sinusoids of Vamvoudakis & Lewis 2010, literature, unverified); the residual e and the
stabilizing term always use u^ (the policy), so the probing only moves the state.

Tracker form: for a desired trajectory x_d(t) with xdot_d known and square invertible g, the
control is u = u_d + u^_e with the feedforward u_d = g(x)^{-1} (xdot_d - f(x_d)) (as eq. (37) of
S0-07), which gives the error system e_x = x - x_d, edot = f(x) - f(x_d) + g(x) u_e; the same
single-approximator law runs on e_x with drift f_e = f(x) - f(x_d) and Q(e_x).

Learner protocol (issue 8): :meth:`CTSingleApproximator.init` gives the state of one learner
(x0 (n,)) or of B independent learners (x0 (B, n), W0 (B, L)); :meth:`CTSingleApproximator.update`
is a pure fixed RK4 step of all of them over [t, t + h] (:class:`CTStepData`);
:meth:`CTSingleApproximator.run` integrates over [0, t_final] and returns a
:class:`CTSingleApproximatorResult` (a :class:`~adpkit.Solution`) whose policy is the greedy
control of the final critic, u = policy(x) (tracker form: u_d(t) + u^_e(x - x_d(t))).

Checked (tests) on the converse-HJB system (V* = 0.5 x1^2 + x2^2 -> weights [0.5, 0, 1] in
[x1^2, x1x2, x2^2]) and on an open-loop-unstable CT linear system against the CARE.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any, Literal

import numpy as np

from adpkit._casadi import require_casadi, trace
from adpkit._typing import ArrayLike, FloatArray
from adpkit._validation import (
    as_float_array,
    as_int,
    check_instance,
    check_last_axis,
    check_positive,
)
from adpkit.bases.base import Basis
from adpkit.costs.quadratic import QuadraticCost
from adpkit.costs.saturated import TanhSaturatedCost
from adpkit.errors import DivergenceError, InvalidParameterError, NotAvailableError, ShapeError
from adpkit.hamiltonian import hamiltonian
from adpkit.options import Options, option, resolve_options
from adpkit.solution import Solution, Status, finish, status_of
from adpkit.systems.base import ContinuousTimeSystem

__all__ = [
    "CTSingleApproximator",
    "CTSingleApproximatorOptions",
    "CTSingleApproximatorResult",
    "CTSingleApproximatorState",
    "CTStepData",
    "vamvoudakis_probing",
]

Signal = Callable[[float], FloatArray]
Reference = tuple[Signal, Signal]


def vamvoudakis_probing(t: float, m: int = 1) -> FloatArray:
    """sin^2(w)cos(w) + sin^2(2w)cos(0.1w) + sin^2(-1.2w)cos(0.5w) + sin^5(w), per input (m,).

    The probing signal of Vamvoudakis & Lewis 2010 (literature, unverified), unit amplitude,
    with w = t for input 1 and w = (1 + 0.37 i) t + i for input i + 1 (an addition, so that
    several inputs are excited in independent directions). A deterministic signal of t.
    """
    i = np.arange(m)
    w = (1.0 + 0.37 * i) * t + i
    return (np.sin(w) ** 2 * np.cos(w) + np.sin(2 * w) ** 2 * np.cos(0.1 * w)
            + np.sin(-1.2 * w) ** 2 * np.cos(0.5 * w) + np.sin(w) ** 5)


@dataclass(frozen=True)
class CTSingleApproximatorOptions(Options):
    """Tuning of :class:`CTSingleApproximator` (none of these are in the source: S0-11).

    Attributes
    ----------
    alpha : rate of the normalized HJB-residual gradient (default 50)
    alpha_s : rate of the stabilizing term (default 1; 0 switches it off)
    probe_amplitude : amplitude of the probing signal added to u (default 1)
    t_probe : probing is switched off at this time (default 0.8 t_final when None)
    state_bound : a learner whose max |(x, W)| exceeds it (or is not finite) has diverged
    dt : step of the fixed-step classical Runge-Kutta (RK4) integration of (x, W). A fixed step
        is used because the switched stabilizing term can slide on dJ_s/dt = 0, where an
        adaptive integrator (RK45) stalls on ever smaller steps.
    on_divergence : "raise": the run stops at the first diverged learner (status DIVERGED);
        "freeze": that learner keeps its last good (x, W), the others go on
    """

    alpha: float = option(50.0, gt=0.0)
    alpha_s: float = option(1.0, ge=0.0)
    probe_amplitude: float = option(1.0, ge=0.0)
    t_probe: float | None = option(None, ge=0.0)
    state_bound: float = option(1e4, gt=0.0)
    dt: float = option(0.005, gt=0.0)
    on_divergence: Literal["raise", "freeze"] = "raise"


@dataclass(frozen=True)
class CTStepData:
    """One RK4 step of :meth:`CTSingleApproximator.update`: from time ``t`` over ``h``.

    t_probe : the probing signal is on at the stage times < t_probe
    reference : (x_d, xdot_d), functions of t -> (n,), for the tracker form; None: regulation
    """

    t: float
    h: float
    t_probe: float
    reference: Reference | None = None


@dataclass(frozen=True)
class CTSingleApproximatorState:
    """The state after ``k`` RK4 steps; arrays have a leading axis B for a batch, none for one.

    x : (B, n) plant states;  W : (B, L) critic weights
    diverged : (B,) learners frozen by ``on_divergence="freeze"``
    diverged_step : (B,) the step at which each diverged (-1: it did not)
    diagnostics : one message per diverged learner
    """

    k: int
    x: FloatArray
    W: FloatArray
    diverged: np.ndarray
    diverged_step: np.ndarray
    diagnostics: tuple[str, ...] = ()


@dataclass(frozen=True, eq=False)
class CTSingleApproximatorResult(Solution):
    """A run of :meth:`CTSingleApproximator.run` (time first; ``[B,]``: batch runs only).

    Attributes
    ----------
    t : (S,) sample times;  states : (S, [B,] n) (tracker form: x, not e)
    weights : (S, [B,] L);  inputs : (S, [B,] m) the applied inputs (probing included)
    W : ([B,] L) final weights;  residual : (S, [B]) HJB residual e at the samples
    diverged, diverged_step : ([B]) which learners diverged, and at which RK4 step (-1: none)
    learner : the :class:`CTSingleApproximator` that ran
    reference : (x_d, xdot_d) of the tracker form, or None

    A run stopped by a divergence with ``on_divergence="raise"`` holds the samples before it.
    """

    t: FloatArray
    states: FloatArray
    weights: FloatArray
    inputs: FloatArray
    W: FloatArray
    residual: FloatArray
    diverged: np.ndarray
    diverged_step: np.ndarray
    learner: CTSingleApproximator
    reference: Reference | None = None

    def _error(self, x: ArrayLike, t: float | None) -> tuple[FloatArray, FloatArray | None]:
        """(e_x, x_d): the critic's argument, x itself in the regulation form."""
        x = as_float_array("x", x)
        check_last_axis("x", x, self.learner.n)
        if self.reference is None:
            return x, None
        if t is None:
            raise InvalidParameterError(
                "this approximator was run in the tracker form: policy(x, t) and value(x, t) "
                "need the time t of the reference")
        xd = np.asarray(self.reference[0](float(t)), dtype=float)
        return x - xd, xd

    def policy(self, x: ArrayLike, t: float | None = None) -> FloatArray:
        """u = greedy control of the final critic (regulation form); with a reference,
        u = g(x)^{-1} (xdot_d(t) - f(x_d(t))) + u^_e(x - x_d(t)).

        x (..., n) for a single run, (..., B, n) for a batch (learner b at x[..., b, :]).
        The probing signal is not part of the policy.
        """
        lr = self.learner
        e, _ = self._error(x, t)
        if self.reference is None or t is None:  # (_error refuses t = None with a reference)
            return lr.control(self.W, e)
        x = np.asarray(x, dtype=float)
        gx = lr.system.g(x)
        return lr._feedforward(x, gx, float(t), self.reference) + lr._greedy(self.W, e, gx)

    def value(self, x: ArrayLike, t: float | None = None) -> FloatArray:
        """V^ = W^T phi(x) (tracker form: the error critic W^T phi(x - x_d(t)))."""
        e, _ = self._error(x, t)
        return np.einsum("...l,...l->...", self.learner.phi(e), self.W)

    def _casadi_n_states(self) -> int:
        self._casadi_check()
        return self.learner.n

    def _casadi_check(self) -> None:
        if self.reference is not None:
            raise NotAvailableError("the tracker form's policy depends on the reference "
                                    "signals of t; to_casadi covers the regulation form only")
        if self.W.ndim != 1:
            raise NotAvailableError(f"to_casadi needs a single learner, this run has "
                                    f"{self.W.shape[0]}")

    def _casadi_policy(self, x: Any, t: Any) -> Any:
        """u = cost.casadi_greedy_control(g(x), dphi(x)^T W), phi and g traced into CasADi."""
        self._casadi_check()
        ca = require_casadi()
        lr = self.learner
        phi = lr.phi.casadi(x)
        dV = ca.jacobian(phi, x).T @ ca.DM(self.W)
        g = trace(lr.system.g, x, what=f"{type(lr.system).__name__}.g")
        return lr.cost.casadi_greedy_control(g, dV)


class CTSingleApproximator:
    """One critic NN tuned online by the derived law of the module docstring.

    Parameters
    ----------
    system : CT control-affine plant (f is used in the HJB residual)
    cost : the running cost Q(x) + W(u): a QuadraticCost or a TanhSaturatedCost
    basis : critic features phi with analytic Jacobian
    lyapunov_gradient : grad J_s(x), (..., n) -> (..., n); default x (J_s = x^T x / 2)
    probing : n(t) -> (m,) unit probing signal; default :func:`vamvoudakis_probing`
    options : :class:`CTSingleApproximatorOptions`, or its fields as keywords
    """

    def __init__(
        self,
        system: ContinuousTimeSystem,
        cost: QuadraticCost | TanhSaturatedCost,
        basis: Basis,
        *,
        lyapunov_gradient: Callable[[FloatArray], FloatArray] | None = None,
        probing: Signal | None = None,
        options: CTSingleApproximatorOptions | None = None,
        **option_keywords: Any,
    ) -> None:
        self.options = resolve_options(CTSingleApproximatorOptions, options, option_keywords)
        check_instance("system", system, ContinuousTimeSystem)
        check_instance("basis", basis, Basis)
        n, m = system.n_states, system.n_inputs
        if not hasattr(cost, "greedy_control"):
            raise InvalidParameterError(
                f"cost must have a greedy control (QuadraticCost or TanhSaturatedCost), got "
                f"{type(cost).__name__}")
        if cost.n_states != n or cost.n_inputs != m:
            raise ShapeError(f"cost must have Q ({n}, {n}) and R ({m}, {m})")
        if basis.n_inputs != n:
            raise ShapeError(f"basis must take {n} inputs, got {basis.n_inputs}")
        self.system, self.cost, self.phi = system, cost, basis
        self.n, self.m, self.L = n, m, basis.n_features
        self.lyapunov_gradient = lyapunov_gradient
        self.probing = probing

    # ------------------------------------------------------------- pure parts
    def _grad_Js(self, x: FloatArray) -> FloatArray:
        return x if self.lyapunov_gradient is None else np.asarray(
            self.lyapunov_gradient(x), dtype=float)

    def _probe(self, t: float) -> FloatArray:
        return (vamvoudakis_probing(t, self.m) if self.probing is None
                else np.asarray(self.probing(t)))

    def _greedy(self, W: FloatArray, x: FloatArray, gx: FloatArray) -> FloatArray:
        dV = np.einsum("...ln,...l->...n", self.phi.jacobian(x), W)
        return self.cost.greedy_control(gx, dV)

    def _feedforward(self, x: FloatArray, gx: FloatArray, t: float,
                     reference: Reference) -> FloatArray:
        """u_d = g(x)^{-1} (xdot_d - f(x_d)) (as eq. (37) of S0-07), (..., m)."""
        xd, xd_dot = (np.asarray(reference[0](t), float), np.asarray(reference[1](t), float))
        rhs = xd_dot - self.system.f(xd)
        if gx.ndim == 2:
            return np.asarray(np.linalg.solve(gx, rhs), dtype=float)
        gb, rb = np.broadcast_arrays(gx, rhs[..., None])
        return np.asarray(np.linalg.solve(gb, rb)[..., 0], dtype=float)

    def control(self, W: FloatArray, x: FloatArray) -> FloatArray:
        """u^ = the cost's greedy control at dV/dx = dphi^T W (quadratic: -1/2 R^{-1} g^T dV),
        (..., m)."""
        return self._greedy(W, x, self.system.g(x))

    def hjb_residual(self, W: FloatArray, x: FloatArray,
                     drift: FloatArray | None = None) -> FloatArray:
        """e = H(x, dphi^T W, u^) = W^T dphi (f + g u^) + Q(x) + W(u^), shape (...).

        ``drift`` overrides f(x)."""
        return self._residual(W, x, drift)[0]

    def _residual(
        self, W: FloatArray, x: FloatArray, drift: FloatArray | None,
        gx: FloatArray | None = None, J: FloatArray | None = None,
    ) -> tuple[FloatArray, FloatArray, FloatArray, FloatArray]:
        """e, s, u^ and f + g u^ (the closed-loop drift)."""
        J = self.phi.jacobian(x) if J is None else J  # (..., L, n)
        g = self.system.g(x) if gx is None else gx
        dV = np.einsum("...ln,...l->...n", J, W)
        u = self.cost.greedy_control(g, dV)
        fx = self.system.f(x) if drift is None else drift
        xdot = fx + np.einsum("...ij,...j->...i", g, u)
        s = np.einsum("...ln,...n->...l", J, xdot)
        e = hamiltonian(self.cost, x, dV, fx, g, u)
        return e, s, u, xdot

    def weight_rate(self, W: FloatArray, x: FloatArray, drift: FloatArray | None = None,
                    gx: FloatArray | None = None) -> FloatArray:
        """The tuning law Wdot(W, x) (step 4 of the module docstring), (..., L).

        ``drift`` replaces f(x) (the tracker's f_e) and ``gx`` the input matrix at x.
        """
        return self._rate(W, x, drift, gx)[0]

    def _rate(self, W: FloatArray, x: FloatArray, drift: FloatArray | None,
              gx: FloatArray | None) -> tuple[FloatArray, FloatArray]:
        opt = self.options
        J = self.phi.jacobian(x)
        g = self.system.g(x) if gx is None else gx
        e, s, u, xdot = self._residual(W, x, drift, g, J)
        norm = (np.sum(s * s, axis=-1) + 1.0) ** 2
        Wdot = -opt.alpha * s * (e / norm)[..., None]  # normalized gradient (step 2)
        if opt.alpha_s > 0:  # stabilizing term while dJ_s/dt > 0 (step 3)
            gJ = self._grad_Js(x)
            Jsdot = np.einsum("...n,...n->...", gJ, xdot)
            RgJ = self.cost.solve_R(np.einsum("...ij,...i->...j", g, gJ))  # R^{-1} g^T gradJs
            if isinstance(self.cost, TanhSaturatedCost):  # D = diag(1 - (u / A)^2)
                RgJ = RgJ * (1.0 - (u / self.cost.bounds) ** 2)
            stab = 0.5 * opt.alpha_s * np.einsum("...ln,...nj,...j->...l", J, g, RgJ)
            Wdot = Wdot + np.where((Jsdot > 0)[..., None], stab, 0.0)
        return Wdot, u

    def _parts(self, t: float, z: FloatArray, data: CTStepData
               ) -> tuple[FloatArray, FloatArray, FloatArray]:
        """(xdot, Wdot, u applied) at time t for z = [x, W] (..., n + L)."""
        opt, n = self.options, self.n
        x, W = z[..., :n], z[..., n:]
        probe = opt.probe_amplitude * self._probe(t) if t < data.t_probe else 0.0
        if data.reference is None:
            dW, u_hat = self._rate(W, x, None, None)
            u = u_hat + probe
            return self.system.xdot(x, u), dW, u
        xd = np.asarray(data.reference[0](t), float)
        gx = self.system.g(x)
        u_d = self._feedforward(x, gx, t, data.reference)
        drift = self.system.f(x) - self.system.f(xd)  # f_e of the error system
        dW, u_e = self._rate(W, x - xd, drift, gx)
        u = u_d + u_e + probe
        return self.system.xdot(x, u), dW, u

    def _rhs(self, t: float, z: FloatArray, data: CTStepData) -> FloatArray:
        dx, dW, _ = self._parts(t, z, data)
        return np.concatenate([dx, dW], axis=-1)

    # ------------------------------------------------------------------ state
    def init(self, x0: ArrayLike, W0: ArrayLike | None = None) -> CTSingleApproximatorState:
        """The state at t = 0 of one learner (x0 (n,)) or of B learners (x0 (B, n)).

        ``W0`` (L,) or (B, L); default 0: no initial stabilizing control is needed.
        """
        x = as_float_array("x0", x0)
        if x.ndim not in (1, 2):
            raise ShapeError(f"x0 must have shape (n,) or (B, n), got {x.shape}")
        check_last_axis("x0", x, self.n)
        batch = x.shape[:-1]
        if W0 is None:
            W = np.zeros(batch + (self.L,))
        else:
            W = as_float_array("W0", W0)
            if W.shape not in ((self.L,), batch + (self.L,)):
                raise ShapeError(f"W0 must have shape ({self.L},) or {batch + (self.L,)}, got "
                                 f"{W.shape}")
            W = np.array(np.broadcast_to(W, batch + (self.L,)))
        return CTSingleApproximatorState(0, x.copy(), W, np.zeros(batch, dtype=bool),
                                         np.full(batch, -1), ())

    # ----------------------------------------------------------------- update
    def update(self, state: CTSingleApproximatorState, data: CTStepData
               ) -> CTSingleApproximatorState:
        """One classical RK4 step of (x, W) over [data.t, data.t + data.h], pure.

        Raises
        ------
        DivergenceError
            (``on_divergence="raise"``) when a learner's max |(x, W)| exceeds ``state_bound``
            or is not finite. With ``"freeze"`` that learner keeps its (x, W) instead, is
            marked in ``diverged``, and the others are unaffected.
        """
        opt = self.options
        one = state.x.ndim == 1
        z0 = np.concatenate([state.x, state.W], axis=-1)
        z0 = z0[None] if one else z0
        div = np.atleast_1d(state.diverged).copy()
        step = np.atleast_1d(state.diverged_step).copy()
        freeze = opt.on_divergence == "freeze"
        act = np.flatnonzero(~div) if freeze else np.arange(z0.shape[0])
        z_new = z0.copy()
        diagnostics = list(state.diagnostics)
        t, h = float(data.t), float(data.h)
        if act.size:
            z = z0[act]
            with np.errstate(over="ignore", invalid="ignore"):
                k1 = self._rhs(t, z, data)
                k2 = self._rhs(t + h / 2, z + h / 2 * k1, data)
                k3 = self._rhs(t + h / 2, z + h / 2 * k2, data)
                k4 = self._rhs(t + h, z + h * k3, data)
                z = z + h / 6 * (k1 + 2 * k2 + 2 * k3 + k4)
            big = np.max(np.abs(z), axis=-1)
            bad = ~np.isfinite(big) | (big > opt.state_bound)
            for i in np.flatnonzero(bad):
                msg = (f"single online approximator diverged at t = {t + h:.6g}: max |(x, W)| "
                       f"= {big[i]:.3g} exceeds {opt.state_bound:g} (or is not finite); lower "
                       "alpha or dt, raise alpha_s, or check the basis")
                if not freeze:
                    raise DivergenceError(msg)
                b = int(act[i])
                diagnostics.append(f"learner {b}: {msg}; frozen at t = {t:.6g}")
                div[b], step[b] = True, state.k + 1
            z_new[act[~bad]] = z[~bad]
        if one:
            z_new, div, step = z_new[0], div[0], step[0]
        return dataclasses.replace(state, k=state.k + 1, x=z_new[..., :self.n],
                                   W=z_new[..., self.n:], diverged=div, diverged_step=step,
                                   diagnostics=tuple(diagnostics))

    # -------------------------------------------------------------------- run
    def run(
        self,
        x0: ArrayLike,
        t_final: float,
        *,
        W0: ArrayLike | None = None,
        n_samples: int = 401,
        reference: Reference | None = None,
        throw: bool = True,
    ) -> CTSingleApproximatorResult:
        """Integrate the plant and the weights together from x0 ((n,) or (B, n)) over
        [0, t_final] by fixed RK4 steps of about ``options.dt``, sampled at ``n_samples``.

        ``reference = (x_d, xdot_d)`` selects the tracker form (g must be square invertible);
        the result keeps it for its policy, so module-level functions (not lambdas) keep the
        result savable. No initial stabilizing control is needed: W0 defaults to 0.
        ``throw=True`` raises
        :class:`~adpkit.errors.DivergenceError` when a learner diverged; ``throw=False``
        returns the result with status DIVERGED and the message instead.
        """
        opt = self.options
        T = check_positive("t_final", t_final)
        state = self.init(x0, W0)
        if reference is not None and self.n != self.m:
            raise ShapeError(
                f"the tracker form needs a square invertible g(x) (n = m), got n = {self.n}, "
                f"m = {self.m}"
            )
        n_samples = as_int("n_samples", n_samples, minimum=2)
        t_probe = 0.8 * T if opt.t_probe is None else opt.t_probe
        n_steps = max(int(np.ceil(T / opt.dt)), 1)
        h = T / n_steps
        sample_at = np.round(np.linspace(0, n_steps, n_samples)).astype(int)
        Z = [np.concatenate([state.x, state.W], axis=-1)]
        i_next = 1
        status, message = Status.SUCCESS, ""
        for k in range(n_steps):
            data = CTStepData(k * h, h, t_probe, reference)
            try:
                state = self.update(state, data)
            except DivergenceError as exc:
                status, message = status_of(exc) or Status.DIVERGED, f"{exc} (of {T})"
                break
            while i_next < n_samples and sample_at[i_next] == k + 1:
                Z.append(np.concatenate([state.x, state.W], axis=-1))
                i_next += 1
        Zs = np.stack(Z)
        t_eval = sample_at[:len(Z)] * h
        X, Ws = Zs[..., :self.n], Zs[..., self.n:]
        data = CTStepData(0.0, h, t_probe, reference)
        with np.errstate(over="ignore", invalid="ignore"):
            U = np.stack([self._parts(float(t), z, data)[2] for t, z in zip(t_eval, Zs,
                                                                            strict=True)])
            if reference is None:
                res = self.hjb_residual(Ws, X)
            else:
                xd = np.stack([np.asarray(reference[0](float(t)), float) for t in t_eval])
                if X.ndim == 3:
                    xd = xd[:, None]
                drift = self.system.f(X) - self.system.f(xd)
                res = self.hjb_residual(Ws, X - xd, drift)
        n_div = int(np.count_nonzero(state.diverged))
        if status is Status.SUCCESS and n_div:
            status = Status.DIVERGED
            message = (f"{n_div} of {X.shape[1]} learners diverged and were frozen: "
                       + "; ".join(state.diagnostics))
        if status is Status.SUCCESS:
            message = f"integrated {n_steps} RK4 steps of h = {h:.6g} to t = {T:g}"
        result = CTSingleApproximatorResult(
            status=status, message=message, n_iter=state.k,
            stats={"final_residual": float(np.max(np.abs(res[-1]))), "h": h,
                   "n_diverged": n_div},
            t=t_eval, states=X, weights=Ws,
            inputs=U.reshape(X.shape[:-1] + (self.m,)), W=Ws[-1].copy(), residual=res,
            diverged=np.asarray(state.diverged), diverged_step=np.asarray(state.diverged_step),
            learner=self, reference=reference)
        return finish(result, throw)
