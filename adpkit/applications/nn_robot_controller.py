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
from typing import Literal

import numpy as np
from scipy.integrate import solve_ivp

from adpkit._typing import ArrayLike, FloatArray
from adpkit._validation import as_float_array, check_last_axis, check_option, check_positive
from adpkit.applications.robot_arm import TwoLinkArm
from adpkit.errors import DivergenceError, InvalidParameterError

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
class NNRobotControllerOptions:
    """Gains of :class:`NNRobotController` (scalars times the identity).

    Attributes
    ----------
    n_hidden : hidden sigmoid units (10, UNVERIFIED)
    Kv, Lambda : PD gains of tau = K_v r, r = edot + Lambda e (20, 5)
    F, G : tuning gains of the output and input weights (10, 10; UNVERIFIED)
    kappa : e-modification damping (0.1; UNVERIFIED)
    Kz, ZB : robust term v = -K_z (||Z||_F + Z_B) r (0.01, 10; not in the source)
    V_scale : V^(0) uniform in [-V_scale, V_scale] (1; not in the source)
    state_bound : DivergenceError when |q|, |qd| or a weight exceeds it
    """

    n_hidden: int = 10
    Kv: float = 20.0
    Lambda: float = 5.0
    F: float = 10.0
    G: float = 10.0
    kappa: float = 0.1
    Kz: float = 0.01
    ZB: float = 10.0
    V_scale: float = 1.0
    state_bound: float = 1e4

    def __post_init__(self) -> None:
        if int(self.n_hidden) < 1:
            raise InvalidParameterError(f"n_hidden must be >= 1, got {self.n_hidden}")
        for name in ("Kv", "Lambda"):
            check_positive(name, getattr(self, name))
        for name in ("F", "G", "kappa", "Kz", "ZB", "V_scale"):
            check_positive(name, getattr(self, name), allow_zero=True)


@dataclass(frozen=True)
class NNRobotResult:
    """Closed-loop run sampled at t (T,): states (T, 2n), q_d (T, n), e (T, n), r (T, n),
    tau (T, n), W_norm and V_norm (T,) (Frobenius), final W (L, n) and V (1 + 5n, L)."""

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

    def rms_error(self, t_from: float = 0.0) -> float:
        """RMS of ||e(t)|| over the samples with t >= t_from."""
        sel = self.t >= t_from
        return float(np.sqrt(np.mean(np.sum(self.e[sel] ** 2, axis=-1))))


class NNRobotController:
    """Lewis-Yesildirek-Liu two-layer NN controller on a :class:`TwoLinkArm`.

    Parameters
    ----------
    arm : the plant (any object with ``n_inputs``, ``inertia``, ``coriolis``, ``xdot``)
    options : :class:`NNRobotControllerOptions`
    mode : ``"nn"`` (the NN controller) or ``"pd"`` (tau = K_v r alone)
    """

    def __init__(self, arm: TwoLinkArm, options: NNRobotControllerOptions | None = None, *,
                 mode: Literal["nn", "pd"] = "nn") -> None:
        check_option("mode", mode, ("nn", "pd"))
        self.arm, self.mode = arm, mode
        self.options = NNRobotControllerOptions() if options is None else options
        self.n = arm.n_inputs
        self.n_in = 1 + 5 * self.n
        self.L = int(self.options.n_hidden)

    # -- pure pieces -------------------------------------------------------------------------
    def nn_input(self, e: FloatArray, edot: FloatArray, qd: tuple[FloatArray, ...]) -> FloatArray:
        """x = [1, e, edot, q_d, qd_d, qdd_d] (1 + 5n,)."""
        return np.concatenate([[1.0], e, edot, *qd])

    def control(self, x: FloatArray, t: float, W: FloatArray, V: FloatArray, desired: Desired
                ) -> tuple[FloatArray, FloatArray, FloatArray, FloatArray, FloatArray]:
        """tau at (x, t) and the pieces the tuning laws need: (tau, r, z, sigma, sigma')."""
        o, n = self.options, self.n
        q, qdot = x[:n], x[n:]
        ref = desired(t)
        e, edot = ref[0] - q, ref[1] - qdot
        r = edot + o.Lambda * e
        if self.mode == "pd":
            return o.Kv * r, r, np.empty(0), np.empty(0), np.empty(0)
        z = self.nn_input(e, edot, ref)
        s = 0.5 * (1.0 + np.tanh(0.5 * (z @ V)))  # logistic sigma(V^T x), overflow-free
        ds = s * (1.0 - s)
        Zf = np.sqrt(np.sum(W**2) + np.sum(V**2))
        v = -o.Kz * (Zf + o.ZB) * r  # robust term
        return s @ W + o.Kv * r - v, r, z, s, ds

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
    def simulate(self, x0: ArrayLike, t_final: float, rng: np.random.Generator, *,
                 desired: Desired = sinusoidal_reference, n_samples: int = 1001,
                 rtol: float = 1e-6, atol: float = 1e-8) -> NNRobotResult:
        """Integrate plant + weights from x0 = [q, qd] (2n,) over [0, t_final].

        ``rng`` draws V^(0); the PD mode draws it too, so both modes consume ``rng`` alike.
        """
        o, n, L, ni = self.options, self.n, self.L, self.n_in
        x0 = as_float_array("x0", x0, ndim=1)
        check_last_axis("x0", x0, 2 * n)
        t_final = check_positive("t_final", t_final)
        if int(n_samples) < 2:
            raise InvalidParameterError(f"n_samples must be >= 2, got {n_samples}")
        V0 = rng.uniform(-o.V_scale, o.V_scale, size=(ni, L))
        W0 = np.zeros((L, n))
        nx, nW = 2 * n, L * n

        def unpack(sv: FloatArray) -> tuple[FloatArray, FloatArray, FloatArray]:
            return sv[:nx], sv[nx:nx + nW].reshape(L, n), sv[nx + nW:].reshape(ni, L)

        def rhs(t: float, sv: FloatArray) -> FloatArray:
            x, W, V = unpack(sv)
            tau, r, z, s, ds = self.control(x, t, W, V, desired)
            xdot = self.arm.xdot(x, tau)
            if self.mode == "pd":
                return np.concatenate([xdot, np.zeros(nW + ni * L)])
            Wdot, Vdot = self.weight_rates(W, V, r, z, s, ds)
            return np.concatenate([xdot, Wdot.ravel(), Vdot.ravel()])

        def blow_up(t: float, sv: FloatArray) -> float:
            return o.state_bound - float(np.max(np.abs(sv)))

        blow_up.terminal = True  # type: ignore[attr-defined]
        t_eval = np.linspace(0.0, t_final, int(n_samples))
        sol = solve_ivp(rhs, (0.0, t_final), np.concatenate([x0, W0.ravel(), V0.ravel()]),
                        t_eval=t_eval, rtol=rtol, atol=atol, events=blow_up)
        if sol.status != 0 or not np.all(np.isfinite(sol.y)):
            raise DivergenceError(f"NN robot closed loop failed at t = {sol.t[-1]:.4g}: "
                                  f"{sol.message} (state bound {o.state_bound:g})")
        Y = sol.y.T
        xs = Y[:, :nx]
        Ws = Y[:, nx:nx + nW].reshape(-1, L, n)
        Vs = Y[:, nx + nW:].reshape(-1, ni, L)
        refs = [desired(float(t)) for t in sol.t]
        qd = np.array([ref[0] for ref in refs])
        e = qd - xs[:, :n]
        r = (np.array([ref[1] for ref in refs]) - xs[:, n:]) + o.Lambda * e
        tau = np.array([self.control(xs[i], float(sol.t[i]), Ws[i], Vs[i], desired)[0]
                        for i in range(len(sol.t))])
        return NNRobotResult(sol.t, xs, qd, e, r, tau,
                             np.linalg.norm(Ws.reshape(len(sol.t), -1), axis=1),
                             np.linalg.norm(Vs.reshape(len(sol.t), -1), axis=1), Ws[-1], Vs[-1])
