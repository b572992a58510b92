r"""NN tracking controller for rigid robot arms (Lewis, Yesildirek & Liu, IEEE TNN 7(2), 1996;
seed-spec S1-01).

Plant M(q) qdd + V_m(q, qd) qd + G(q) + F(qd) = tau. With e = q_d - q and the filtered error
r = edot + Lambda e, the arm obeys M rdot = -V_m r - K_v r + f(x) - tau + K_v r, where

    f(x) = M (qdd_d + Lambda edot) + V_m (qd_d + Lambda e) + G + F.

Controller (slide 3):

    tau = f^(x) + K_v r - v(t),   f^ = W^T sigma(V^T x),
    x = [1, e^T, edot^T, q_d^T, qd_d^T, qdd_d^T]^T (1 + 5 n inputs),
    v(t) = -K_z (||Z^||_F + Z_B) r,   Z^ = diag(W^, V^)   (robust term),

tuning laws (from the TNN 1996 paper; UNVERIFIED in the spec):

    W^' = F sigma^ r^T - F sigma^' V^^T x r^T - kappa F ||r|| W^,
    V^' = G x (sigma^'^T W^ r)^T - kappa G ||r|| V^,

with sigma^' = diag(sigma (1 - sigma)) the Jacobian of the logistic layer at V^^T x. The plant and
the weights are integrated as one augmented ODE (scipy ``solve_ivp``). ``mode="pd"`` drops the NN
and the robust term: tau = K_v r, the PD loop alone on the same arm (the comparison of the
experiment).

Defaults: K_v = 20 I, Lambda = 5 I (a Lewis-group 3-link variant), F = G = 10 I, kappa = 0.1 and
10 hidden units (UNVERIFIED suggestions of the spec), K_z = 0.01 and Z_B = 10 (not in the
source; the robust term then adds less than 1 % to K_v), W^(0) = 0 and V^(0) uniform in
[-V_scale, V_scale] (not in the source).
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from typing import Any, Literal

import numpy as np
from scipy.integrate import solve_ivp

from adpkit._linalg import as_generator
from adpkit._typing import ArrayLike, FloatArray
from adpkit._validation import as_float_array, check_last_axis, check_option, check_positive
from adpkit.applications.robot_arm import TwoLinkArm
from adpkit.errors import InvalidParameterError
from adpkit.options import Options, option, resolve_options
from adpkit.solution import Solution, Status, finish

#: desired trajectory: t -> (q_d, qd_d, qdd_d), each of shape (n,)
Desired = Callable[[float], tuple[FloatArray, FloatArray, FloatArray]]


def sinusoidal_reference(t: ArrayLike) -> tuple[FloatArray, FloatArray, FloatArray]:
    """q_d = [sin t, cos t] (the Selmic-Lewis file), with its first two derivatives.

    ``t`` scalar gives three (2,) arrays; times of shape (...,) give (..., 2) arrays.
    """
    t = np.asarray(t, dtype=float)
    s, c = np.sin(t), np.cos(t)
    return np.stack([s, c], -1), np.stack([c, -s], -1), np.stack([-s, -c], -1)


@dataclass(frozen=True)
class NNRobotControllerOptions(Options):
    """Gains of :class:`NNRobotController` (scalars times the identity).

    Attributes
    ----------
    n_hidden : hidden sigmoid units (10, UNVERIFIED), >= 1
    Kv, Lambda : PD gains of tau = K_v r, r = edot + Lambda e (20, 5), > 0
    F, G : tuning gains of the output and input weights (10, 10; UNVERIFIED), >= 0
    kappa : e-modification damping (0.1; UNVERIFIED), >= 0
    Kz, ZB : robust term v = -K_z (||Z||_F + Z_B) r (0.01, 10; not in the source), >= 0
    V_scale : V^(0) uniform in [-V_scale, V_scale] (1; not in the source), >= 0
    state_bound : DivergenceError (status DIVERGED) when |q|, |qd| or a weight exceeds it (> 0)
    """

    n_hidden: int = option(10, ge=1)
    Kv: float = option(20.0, gt=0.0)
    Lambda: float = option(5.0, gt=0.0)
    F: float = option(10.0, ge=0.0)
    G: float = option(10.0, ge=0.0)
    kappa: float = option(0.1, ge=0.0)
    Kz: float = option(0.01, ge=0.0)
    ZB: float = option(10.0, ge=0.0)
    V_scale: float = option(1.0, ge=0.0)
    state_bound: float = option(1e4, gt=0.0)


def _logistic(a: FloatArray) -> FloatArray:
    """sigma(a) = 1 / (1 + e^{-a}), written overflow-free as (1 + tanh(a / 2)) / 2."""
    return 0.5 * (1.0 + np.tanh(0.5 * a))


def _forward(x: FloatArray, t: float, W: FloatArray, V: FloatArray, desired: Desired,
             options: NNRobotControllerOptions, mode: Literal["nn", "pd"]
             ) -> tuple[FloatArray, FloatArray, FloatArray, FloatArray, FloatArray]:
    """tau at the state(s) x (..., 2n) and time t, batched over the leading axes of x, and the
    pieces the tuning laws need: (tau, r, z, sigma, sigma') (module docstring).

    tau = W^T sigma(V^T z) + K_v r - v; ``mode="pd"``: tau = K_v r (z, sigma, sigma' empty).
    """
    n = x.shape[-1] // 2
    q_d, qd_d, qdd_d = (np.asarray(a, dtype=float) for a in desired(t))
    e, edot = q_d - x[..., :n], qd_d - x[..., n:]
    r = edot + options.Lambda * e
    if mode == "pd":
        return options.Kv * r, r, np.empty(0), np.empty(0), np.empty(0)
    ref = [np.broadcast_to(a, e.shape) for a in (q_d, qd_d, qdd_d)]
    z = np.concatenate([np.ones(e.shape[:-1] + (1,)), e, edot, *ref], axis=-1)
    s = _logistic(z @ V)
    Zf = np.sqrt(np.sum(W**2) + np.sum(V**2))
    v = -options.Kz * (Zf + options.ZB) * r  # robust term
    return s @ W + options.Kv * r - v, r, z, s, s * (1.0 - s)


@dataclass(frozen=True, eq=False)
class NNRobotResult(Solution):
    """A closed-loop run of :class:`NNRobotController` (a :class:`~adpkit.Solution`).

    Sampled at t (T,): states (T, 2n), q_d (T, n), e (T, n), r (T, n), tau (T, n), W_norm and
    V_norm (T,) (Frobenius), final W (L, n) and V (1 + 5n, L). ``desired`` is the tracked
    reference t -> (q_d, qd_d, qdd_d), ``options`` and ``mode`` those of the controller.

    :meth:`policy` is the final learned law tracking that same reference: the NN input
    x = [1, e, edot, q_d, qd_d, qdd_d] needs q_d(t), so the law is one of (state, time) for the
    stored ``desired`` only. ``save`` and pickling need ``desired`` to be a module-level
    function (as :func:`sinusoidal_reference`) or an object of a module-level class.
    ``n_iter`` is the number of right-hand-side evaluations of the integrator. With
    ``throw=False`` a divergence ends the run with status DIVERGED and the samples before it.
    """

    t: FloatArray
    states: FloatArray
    q_d: FloatArray
    e: FloatArray
    r: FloatArray
    tau: FloatArray
    W_norm: FloatArray
    V_norm: FloatArray
    W: FloatArray
    V: FloatArray
    desired: Desired
    options: NNRobotControllerOptions
    mode: Literal["nn", "pd"] = "nn"

    def rms_error(self, t_from: float = 0.0) -> float:
        """RMS of ||e(t)|| over the samples with t >= t_from."""
        sel = self.t >= t_from
        return float(np.sqrt(np.mean(np.sum(self.e[sel] ** 2, axis=-1))))

    def policy(self, x: ArrayLike, t: float | None = None) -> FloatArray:
        """tau(x, t) = W^T sigma(V^T z(x, t)) + K_v r - v with the final weights W, V frozen
        (``mode="pd"``: K_v r), for the stored reference; x (..., 2n) -> tau (..., n).

        ``t`` is required: it places the reference q_d(t). Frozen weights no longer adapt, so
        this is the controller the run ended with, not the adaptive loop itself.
        """
        if t is None:
            raise InvalidParameterError(
                "NNRobotResult.policy needs the time t: the law tracks q_d(t) of the stored "
                "reference")
        x = as_float_array("x", x)
        check_last_axis("x", x, 2 * self.W.shape[1])
        return _forward(x, float(t), self.W, self.V, self.desired, self.options, self.mode)[0]


class NNRobotController:
    """Lewis-Yesildirek-Liu two-layer NN controller on a :class:`TwoLinkArm`.

    Parameters
    ----------
    arm : the plant (any object with ``n_inputs``, ``inertia``, ``coriolis``, ``xdot``)
    options : :class:`NNRobotControllerOptions`, or its fields as keywords (``**kwargs``)
    mode : ``"nn"`` (the NN controller) or ``"pd"`` (tau = K_v r alone)
    """

    def __init__(self, arm: TwoLinkArm, options: NNRobotControllerOptions | None = None, *,
                 mode: Literal["nn", "pd"] = "nn", **kwargs: Any) -> None:
        check_option("mode", mode, ("nn", "pd"))
        self.arm, self.mode = arm, mode
        self.options = resolve_options(NNRobotControllerOptions, options, kwargs)
        self.n = arm.n_inputs
        self.n_in = 1 + 5 * self.n
        self.L = int(self.options.n_hidden)

    # -- pure pieces -------------------------------------------------------------------------
    def control(self, x: FloatArray, t: float, W: FloatArray, V: FloatArray, desired: Desired
                ) -> tuple[FloatArray, FloatArray, FloatArray, FloatArray, FloatArray]:
        """tau at (x, t) and the pieces the tuning laws need: (tau, r, z, sigma, sigma')."""
        return _forward(np.asarray(x, dtype=float), t, W, V, desired, self.options, self.mode)

    def weight_rates(self, W: FloatArray, V: FloatArray, r: FloatArray, z: FloatArray,
                     s: FloatArray, ds: FloatArray) -> tuple[FloatArray, FloatArray]:
        """(W^', V^') of the tuning laws (module docstring)."""
        o = self.options
        nr = np.linalg.norm(r)
        Vz = z @ V  # V^T x, (L,)
        Wdot = o.F * (np.outer(s, r) - np.outer(ds * Vz, r) - o.kappa * nr * W)
        Vdot = o.G * (np.outer(z, ds * (W @ r)) - o.kappa * nr * V)
        return Wdot, Vdot

    # -- closed loop -------------------------------------------------------------------------
    def run(self, x0: ArrayLike, t_final: float, rng: np.random.Generator | int, *,
            desired: Desired = sinusoidal_reference, n_samples: int = 1001,
            rtol: float = 1e-6, atol: float = 1e-8, throw: bool = True) -> NNRobotResult:
        """Integrate plant + weights from x0 = [q, qd] (2n,) over [0, t_final].

        ``rng`` (a Generator or an int seed) draws V^(0); the PD mode draws it too, so both
        modes consume ``rng`` alike. With ``throw=True`` an integration failure or a state or
        weight beyond ``state_bound`` raises :class:`DivergenceError`; with ``throw=False`` the
        result has status DIVERGED and holds the samples before it.
        """
        o, n, L, ni = self.options, self.n, self.L, self.n_in
        x0 = as_float_array("x0", x0, ndim=1)
        check_last_axis("x0", x0, 2 * n)
        t_final = check_positive("t_final", t_final)
        if isinstance(n_samples, bool) or int(n_samples) != n_samples or int(n_samples) < 2:
            raise InvalidParameterError(f"n_samples must be an integer >= 2, got {n_samples!r}")
        V0 = as_generator(rng).uniform(-o.V_scale, o.V_scale, size=(ni, L))
        W0 = np.zeros((L, n))
        nx, nW = 2 * n, L * n
        sv0 = np.concatenate([x0, W0.ravel(), V0.ravel()])
        if np.max(np.abs(sv0)) >= o.state_bound:  # the event below needs a sign change
            ts, Y, nfev, status = np.zeros(1), sv0[None, :], 0, Status.DIVERGED
            message = (f"NN robot closed loop: the initial state and weights exceed the state "
                       f"bound {o.state_bound:g} (max |.| = {np.max(np.abs(sv0)):.3g})")
        else:
            sol = solve_ivp(_AugmentedRHS(self, desired), (0.0, t_final), sv0,
                            t_eval=np.linspace(0.0, t_final, int(n_samples)), rtol=rtol,
                            atol=atol, events=_BlowUp(o.state_bound))
            nfev = int(sol.nfev)
            Y = sol.y.T
            keep = np.all(np.isfinite(Y), axis=1)
            keep = keep if keep.all() else np.arange(len(keep)) < np.argmin(keep)
            Y, ts = Y[keep], sol.t[keep]
            if sol.status == 0 and keep.all():
                status, message = Status.SUCCESS, f"integrated to t = {t_final:g}"
            else:
                status = Status.DIVERGED
                t_end = float(sol.t_events[0][0]) if len(sol.t_events[0]) else \
                    float(sol.t[-1]) if len(sol.t) else 0.0
                message = (f"NN robot closed loop failed at t = {t_end:.4g}: {sol.message} "
                           f"(state bound {o.state_bound:g})")
        xs = Y[:, :nx]
        Ws = Y[:, nx:nx + nW].reshape(-1, L, n)
        Vs = Y[:, nx + nW:].reshape(-1, ni, L)
        refs = [desired(float(t)) for t in ts]
        qd = np.array([ref[0] for ref in refs]).reshape(-1, n)
        e = qd - xs[:, :n]
        r = (np.array([ref[1] for ref in refs]).reshape(-1, n) - xs[:, n:]) + o.Lambda * e
        tau = np.array([self.control(xs[i], float(ts[i]), Ws[i], Vs[i], desired)[0]
                        for i in range(len(ts))]).reshape(-1, n)
        W_fin = Ws[-1] if len(ts) else W0
        V_fin = Vs[-1] if len(ts) else V0
        W_norm = np.linalg.norm(Ws.reshape(len(ts), -1), axis=1)
        V_norm = np.linalg.norm(Vs.reshape(len(ts), -1), axis=1)
        result = NNRobotResult(
            ts, xs, qd, e, r, tau, W_norm, V_norm, W_fin, V_fin, desired, o, self.mode,
            status=status, message=message, n_iter=nfev,
            stats={"n_rhs_evaluations": nfev,
                   "max_W_norm": float(W_norm.max()) if len(ts) else 0.0,
                   "max_V_norm": float(V_norm.max()) if len(ts) else 0.0})
        return finish(result, throw)


class _AugmentedRHS:
    """d/dt [x, vec W, vec V] of the closed loop (a module-level class, not a closure)."""

    def __init__(self, controller: NNRobotController, desired: Desired) -> None:
        self.c, self.desired = controller, desired
        n, L = controller.n, controller.L
        self.nx, self.nW, self.shape_W, self.shape_V = 2 * n, L * n, (L, n), (controller.n_in, L)

    def __call__(self, t: float, sv: FloatArray) -> FloatArray:
        c, nx, nW = self.c, self.nx, self.nW
        x = sv[:nx]
        W = sv[nx:nx + nW].reshape(self.shape_W)
        V = sv[nx + nW:].reshape(self.shape_V)
        tau, r, z, s, ds = c.control(x, t, W, V, self.desired)
        xdot = c.arm.xdot(x, tau)
        if c.mode == "pd":
            return np.concatenate([xdot, np.zeros(sv.size - nx)])
        Wdot, Vdot = c.weight_rates(W, V, r, z, s, ds)
        return np.concatenate([xdot, Wdot.ravel(), Vdot.ravel()])


class _BlowUp:
    """Terminal solve_ivp event: zero when max |state, weights| reaches the bound."""

    terminal = True

    def __init__(self, bound: float) -> None:
        self.bound = bound

    def __call__(self, t: float, sv: FloatArray) -> float:
        return self.bound - float(np.max(np.abs(sv)))
