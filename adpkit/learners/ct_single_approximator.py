r"""Continuous-time single online approximator (Dierks & Jagannathan, ACC 2010; seed-spec S0-11).

Problem: xdot = f(x) + g(x) u, V(x(t)) = int_t^inf Q(x) + u^T R u dtau. HJB:
    0 = min_u [ dV/dx^T (f + g u) + Q(x) + u^T R u ],  u* = -1/2 R^{-1} g^T dV*/dx.

One critic NN V^(x) = W^T phi(x) (phi: L features, dphi/dx (L, n)); no actor, the control is
taken from the critic, u^ = -1/2 R^{-1} g^T dphi^T W. The source slide carries no equations
(S0-11: RECONSTRUCTED, UNVERIFIED), so the tuning law below is DERIVED here, following the
Vamvoudakis-Lewis (Automatica 2010) and Dierks-Jagannathan normalized-gradient construction:

1. HJB residual with the current weights, evaluated along the trajectory (f, g known or
   identified):
       e = W^T dphi (f + g u^) + Q(x) + u^^T R u^ =: W^T s + Q(x) + u^^T R u^,
       s = dphi(x) (f(x) + g(x) u^) in R^L.
2. Normalized gradient descent on E = e^2 / 2, holding the regressor s fixed (the usual
   "frozen-policy" gradient that makes the law linear in the weight error):
       Wdot_1 = -alpha s / (s^T s + 1)^2 e.
   With the ideal weights W* (e(W*) = -eps_HJB) and W~ = W* - W this gives
   d/dt W~ = -alpha s s^T / (s^T s + 1)^2 W~ + O(eps): W~ -> 0 exponentially if
   s / (s^T s + 1) is persistently exciting (hence the probing signal below).
3. Stabilizing term (no initial stabilizing control): take a Lyapunov candidate J_s(x) for the
   optimal closed loop (default J_s = x^T x / 2, grad J_s = x). Along u^,
       dJ_s/dt = grad J_s^T (f - 1/2 g R^{-1} g^T dphi^T W),
       d(dJ_s/dt)/dW = -1/2 dphi g R^{-1} g^T grad J_s,
   so a gradient step that decreases dJ_s/dt is
       Wdot_2 = (alpha_s / 2) dphi(x) g R^{-1} g^T grad J_s(x),
   applied only while the closed loop does not decrease J_s (dJ_s/dt > 0, indicator Pi(x)).
4. Tuning law:  Wdot = -alpha s e / (s^T s + 1)^2 + Pi(x) (alpha_s / 2) dphi g R^{-1} g^T grad J_s.

Excitation: a probing signal n(t) is added to the applied input for t < t_probe (default the
sum of sinusoids of Vamvoudakis & Lewis 2010, literature, unverified); the residual e and the
stabilizing term always use u^ (the policy), so the probing only moves the state.

Tracker form: for a desired trajectory x_d(t) with xdot_d known and square invertible g, the
control is u = u_d + u^_e with the feedforward u_d = g(x)^{-1} (xdot_d - f(x_d)) (as eq. (37) of
S0-07), which gives the error system e_x = x - x_d, edot = f(x) - f(x_d) + g(x) u_e; the same
single-approximator law runs on e_x with drift f_e = f(x) - f(x_d) and Q(e_x).

Checked (tests) on the converse-HJB system (V* = 0.5 x1^2 + x2^2 -> weights [0.5, 0, 1] in
[x1^2, x1x2, x2^2]) and on an open-loop-unstable CT linear system against the CARE.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from adpkit._typing import ArrayLike, FloatArray
from adpkit._validation import as_float_array, check_last_axis, check_positive
from adpkit.bases.base import Basis
from adpkit.costs.quadratic import QuadraticCost
from adpkit.errors import DivergenceError, InvalidParameterError, ShapeError
from adpkit.systems.base import ContinuousTimeSystem

Signal = Callable[[float], FloatArray]


def vamvoudakis_probing(t: float, m: int = 1) -> FloatArray:
    """sin^2(w)cos(w) + sin^2(2w)cos(0.1w) + sin^2(-1.2w)cos(0.5w) + sin^5(w), per input (m,).

    The probing signal of Vamvoudakis & Lewis 2010 (literature, unverified), unit amplitude,
    with w = t for input 1 and w = (1 + 0.37 i) t + i for input i + 1 (an addition, so that
    several inputs are excited in independent directions).
    """
    i = np.arange(m)
    w = (1.0 + 0.37 * i) * t + i
    return (np.sin(w) ** 2 * np.cos(w) + np.sin(2 * w) ** 2 * np.cos(0.1 * w)
            + np.sin(-1.2 * w) ** 2 * np.cos(0.5 * w) + np.sin(w) ** 5)


@dataclass(frozen=True)
class SingleApproximatorOptions:
    """Tuning of :class:`CTSingleApproximator` (none of these are in the source: S0-11).

    Attributes
    ----------
    alpha : rate of the normalized HJB-residual gradient (default 50)
    alpha_s : rate of the stabilizing term (default 1)
    probe_amplitude : amplitude of the probing signal added to u (default 1)
    t_probe : probing is switched off at this time (default 0.8 t_final when None)
    state_bound : a run stops with DivergenceError when max |(x, W)| exceeds it
    dt : step of the fixed-step classical Runge-Kutta (RK4) integration of (x, W). A fixed step
        is used because the switched stabilizing term can slide on dJ_s/dt = 0, where an
        adaptive integrator (RK45) stalls on ever smaller steps.
    """

    alpha: float = 50.0
    alpha_s: float = 1.0
    probe_amplitude: float = 1.0
    t_probe: float | None = None
    state_bound: float = 1e4
    dt: float = 0.005

    def __post_init__(self) -> None:
        check_positive("alpha", self.alpha)
        check_positive("alpha_s", self.alpha_s, allow_zero=True)
        check_positive("probe_amplitude", self.probe_amplitude, allow_zero=True)
        check_positive("state_bound", self.state_bound)
        check_positive("dt", self.dt)
        if self.t_probe is not None:
            check_positive("t_probe", self.t_probe, allow_zero=True)


@dataclass(frozen=True)
class SingleApproximatorResult:
    """A run: sample times (T,), states (T, n) (tracker: x, not e), weights (T, L), inputs
    (T, m), final weights W and the HJB residual e at the samples (T,)."""

    t: FloatArray
    states: FloatArray
    weights: FloatArray
    inputs: FloatArray
    W: FloatArray
    residual: FloatArray


class CTSingleApproximator:
    """One critic NN tuned online by the derived law of the module docstring.

    Parameters
    ----------
    system : CT control-affine plant (f is used in the HJB residual)
    cost : quadratic cost Q, R
    basis : critic features phi with analytic Jacobian
    lyapunov_gradient : grad J_s(x), (..., n) -> (..., n); default x (J_s = x^T x / 2)
    probing : n(t) -> (m,) unit probing signal; default :func:`vamvoudakis_probing`
    options : :class:`SingleApproximatorOptions`
    """

    def __init__(
        self,
        system: ContinuousTimeSystem,
        cost: QuadraticCost,
        basis: Basis,
        *,
        lyapunov_gradient: Callable[[FloatArray], FloatArray] | None = None,
        probing: Signal | None = None,
        options: SingleApproximatorOptions | None = None,
    ) -> None:
        if not isinstance(system, ContinuousTimeSystem):
            raise InvalidParameterError(
                f"system must be a ContinuousTimeSystem, got {type(system).__name__}"
            )
        n, m = system.n_states, system.n_inputs
        if cost.n_states != n or cost.n_inputs != m:
            raise ShapeError(f"cost must have Q ({n}, {n}) and R ({m}, {m})")
        if basis.n_inputs != n:
            raise ShapeError(f"basis must take {n} inputs, got {basis.n_inputs}")
        self.system, self.cost, self.phi = system, cost, basis
        self.n, self.m, self.L = n, m, basis.n_features
        self.grad_Js = (lambda x: x) if lyapunov_gradient is None else lyapunov_gradient
        self.probing = (lambda t: vamvoudakis_probing(t, m)) if probing is None else probing
        self.options = SingleApproximatorOptions() if options is None else options

    # ------------------------------------------------------------- pure parts
    def control(self, W: FloatArray, x: FloatArray) -> FloatArray:
        """u^ = -1/2 R^{-1} g^T dphi^T W, (..., m)."""
        dV = np.einsum("...ln,...l->...n", self.phi.jacobian(x), W)
        return self.cost.greedy_control(self.system.g(x), dV)

    def hjb_residual(self, W: FloatArray, x: FloatArray,
                     drift: FloatArray | None = None) -> FloatArray:
        """e = W^T dphi (f + g u^) + Q(x) + u^^T R u^, shape (...). ``drift`` overrides f(x)."""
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
        e = np.einsum("...l,...l->...", W, s) + self.cost.state_cost(x) + self.cost.input_cost(u)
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
            gJ = np.asarray(self.grad_Js(x), dtype=float)
            Jsdot = np.einsum("...n,...n->...", gJ, xdot)
            RgJ = self.cost.solve_R(np.einsum("...ij,...i->...j", g, gJ))  # R^{-1} g^T gradJs
            stab = 0.5 * opt.alpha_s * np.einsum("...ln,...nj,...j->...l", J, g, RgJ)
            Wdot = Wdot + np.where((Jsdot > 0)[..., None], stab, 0.0)
        return Wdot, u

    # -------------------------------------------------------------------- run
    def run(
        self,
        x0: ArrayLike,
        t_final: float,
        *,
        W0: ArrayLike | None = None,
        n_samples: int = 401,
        reference: tuple[Signal, Signal] | None = None,
    ) -> SingleApproximatorResult:
        """Integrate the plant and the weights together from x0 (n,) over [0, t_final].

        ``reference = (x_d, xdot_d)`` selects the tracker form (g must be square invertible).
        No initial stabilizing control is needed: W0 defaults to 0.
        """
        opt = self.options
        x0 = as_float_array("x0", x0, ndim=1)
        check_last_axis("x0", x0, self.n)
        T = check_positive("t_final", t_final)
        W0 = np.zeros(self.L) if W0 is None else as_float_array("W0", W0, ndim=1)
        if W0.shape != (self.L,):
            raise ShapeError(f"W0 must have shape ({self.L},), got {W0.shape}")
        if reference is not None and self.n != self.m:
            raise ShapeError(
                f"the tracker form needs a square invertible g(x) (n = m), got n = {self.n}, "
                f"m = {self.m}"
            )
        t_probe = 0.8 * T if opt.t_probe is None else opt.t_probe
        n = self.n

        def parts(t: float, z: FloatArray) -> tuple[FloatArray, FloatArray, FloatArray]:
            x, W = z[:n], z[n:]
            probe = opt.probe_amplitude * np.asarray(self.probing(t)) if t < t_probe else 0.0
            if reference is None:
                dW, u_hat = self._rate(W, x, None, None)
                u = u_hat + probe
                return self.system.xdot(x, u), dW, u
            xd, xd_dot = np.asarray(reference[0](t), float), np.asarray(reference[1](t), float)
            ex = x - xd
            gx = self.system.g(x)
            u_d = np.linalg.solve(gx, xd_dot - self.system.f(xd))  # feedforward (37)
            drift = self.system.f(x) - self.system.f(xd)  # f_e of the error system
            dW, u_e = self._rate(W, ex, drift, gx)
            u = u_d + u_e + probe
            return self.system.xdot(x, u), dW, u

        def rhs(t: float, z: FloatArray) -> FloatArray:
            dx, dW, _ = parts(t, z)
            return np.concatenate([dx, dW])

        n_steps = max(int(np.ceil(T / opt.dt)), 1)
        h = T / n_steps
        n_samples = int(n_samples)
        if n_samples < 2:
            raise InvalidParameterError(f"n_samples must be >= 2, got {n_samples}")
        sample_at = np.round(np.linspace(0, n_steps, n_samples)).astype(int)
        t_eval = sample_at * h
        Z = np.empty((n_samples, n + self.L))
        z = np.concatenate([x0, W0])
        Z[0] = z
        i_next = 1
        for k in range(n_steps):  # classical RK4 on (x, W)
            t = k * h
            k1 = rhs(t, z)
            k2 = rhs(t + h / 2, z + h / 2 * k1)
            k3 = rhs(t + h / 2, z + h / 2 * k2)
            k4 = rhs(t + h, z + h * k3)
            z = z + h / 6 * (k1 + 2 * k2 + 2 * k3 + k4)
            big = float(np.max(np.abs(z)))
            if not np.isfinite(big) or big > opt.state_bound:
                raise DivergenceError(
                    f"single online approximator diverged at t = {(k + 1) * h:.6g} of {T}: "
                    f"max |(x, W)| = {big:.3g} exceeds {opt.state_bound:g} (or is not finite); "
                    "lower alpha or dt, raise alpha_s, or check the basis"
                )
            while i_next < n_samples and sample_at[i_next] == k + 1:
                Z[i_next] = z
                i_next += 1
        sol_y = Z.T
        X, Ws = sol_y[:n].T, sol_y[n:].T
        U = np.stack([parts(float(t), z)[2] for t, z in zip(t_eval, sol_y.T, strict=True)])
        if reference is None:
            res = self.hjb_residual(Ws, X)
        else:
            xd = np.stack([np.asarray(reference[0](float(t)), float) for t in t_eval])
            drift = self.system.f(X) - self.system.f(xd)
            res = self.hjb_residual(Ws, X - xd, drift)
        return SingleApproximatorResult(t_eval, X, Ws, np.atleast_2d(U.reshape(len(t_eval), -1)),
                                        Ws[-1].copy(), res)
