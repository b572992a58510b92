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
    place of x. K_0 = diag(0.1, 0.1) is the initial stabilizing feedback of the slide (signs
    lost, R2); it stays in the loop and the actor learns the correction, so that "all tunable
    parameters start at zero" holds.

Notes. A bias unit has dphi = 0, so X_k has a zero row and (26) is solved with the
pseudo-inverse (the bias weight stays at its minimum-norm value 0). Probing noise (variance
0.04) is added to the dynamics (S0-07), which also keeps e persistently exciting. The critic and
actor input weights are fixed at random (not in the source), the RBF centres lie on a 5 x 5 grid
over [-1.2, 1.2]^2 (not in the source).
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from adpkit._progress import progress
from adpkit._typing import ArrayLike, FloatArray
from adpkit._validation import as_float_array, check_last_axis, check_positive
from adpkit.bases.base import Basis
from adpkit.costs.quadratic import QuadraticCost
from adpkit.errors import DivergenceError, InvalidParameterError, ShapeError
from adpkit.learners.online_regulator import critic_update
from adpkit.systems.base import DiscreteTimeSystem


def rotating_reference(n_steps: int, omega: float = 0.25) -> FloatArray:
    """x_{d,k} = [sin(omega k), cos(omega k)], k = 0..n_steps, shape (n_steps + 1, 2) (S0-07)."""
    k = np.arange(int(n_steps) + 1)
    return np.stack([np.sin(omega * k), np.cos(omega * k)], axis=-1)


@dataclass(frozen=True)
class OnlineTrackerOptions:
    """Tuning of :class:`OnlineTracker` (defaults: S0-07 where given).

    Attributes
    ----------
    alpha_ec, alpha_ea, alpha_d : critic, actor and feedforward rates (slide: 0.1, 0.1, 0.05;
        a stray "10" near alpha_ec is unresolved)
    j : past values in (24) (slide: 11)
    K0 : diagonal of the fixed initial stabilizing feedback u_e0 = K0 e (slide 0.1, signs lost)
    noise_variance : variance of the zero-mean Gaussian probing noise added to x_{k+1} (0.04)
    rcond : relative pseudo-inverse cutoff of (26) (default 0.1, not in the source): the noisy
        error transitions make the exact j = L interpolation of (26) amplify the noise along
        the nearly collinear sigmoid features; cutoffs of 1e-2 and below diverged in trials
    state_bound, weight_bound : DivergenceError beyond these
    """

    alpha_ec: float = 0.1
    alpha_ea: float = 0.1
    alpha_d: float = 0.05
    j: int = 11
    K0: float = 0.1
    noise_variance: float = 0.04
    rcond: float = 0.1
    state_bound: float = 1e4
    weight_bound: float = 1e6

    def __post_init__(self) -> None:
        check_positive("alpha_ea", self.alpha_ea, allow_zero=True)
        check_positive("alpha_d", self.alpha_d, allow_zero=True)
        check_positive("noise_variance", self.noise_variance, allow_zero=True)
        if not 0.0 <= float(self.alpha_ec) < 1.0:
            raise InvalidParameterError(f"alpha_ec must lie in [0, 1), got {self.alpha_ec!r}")
        if int(self.j) < 1:
            raise InvalidParameterError(f"j must be >= 1, got {self.j}")


@dataclass(frozen=True)
class OnlineTrackerResult:
    """A tracking run: x (T+1, n), x_d (T+1, m), e (T+1, m) (e = h(x) - x_d), u (T, m), final
    weights and the weight histories theta (T+1, 25, m), W_ec (T+1, L), W_ea (T+1, La, m)."""

    states: FloatArray
    desired: FloatArray
    errors: FloatArray
    inputs: FloatArray
    theta_hist: FloatArray
    W_ec_hist: FloatArray
    W_ea_hist: FloatArray

    def rms_error(self, fraction: float = 0.25) -> float:
        """RMS of ||e_k|| over the last ``fraction`` of the run."""
        T = self.errors.shape[0]
        tail = self.errors[T - max(int(round(fraction * T)), 1):]
        return float(np.sqrt(np.mean(np.sum(tail**2, axis=-1))))


class OnlineTracker:
    """Dierks-Jagannathan online tracker: RBF feedforward (38)-(39) + critic/actor feedback (41).

    Parameters
    ----------
    system : DT plant with square invertible g(x) (n = m)
    cost : Q_e, R_e of r_e (34)
    critic_basis, actor_basis, feedforward_basis : phi(e), sigma(e), psi(x_d)
    g : the input matrix used by the controller (default system.g); with ``output`` it is the
        (m, m) input matrix of the tracked output, y_{k+1} = ... + g(x_k) u_k
    options : :class:`OnlineTrackerOptions`
    learn : False freezes every weight (the initial controller alone: u = K0 e, no feedforward)
    output : optional map y = h(x) (..., n) -> (..., m) of the tracked output when n != m (for
        instance a robot's look-ahead point); then e = h(x) - x_d, ``desired`` is (T+1, m), the
        bases take m inputs and ``g`` must be given. Default: y = x (n = m)
    """

    def __init__(
        self,
        system: DiscreteTimeSystem,
        cost: QuadraticCost,
        critic_basis: Basis,
        actor_basis: Basis,
        feedforward_basis: Basis,
        *,
        g: Callable[[FloatArray], FloatArray] | None = None,
        options: OnlineTrackerOptions | None = None,
        learn: bool = True,
        output: Callable[[FloatArray], FloatArray] | None = None,
    ) -> None:
        n, m = system.n_states, system.n_inputs
        if output is None and n != m:
            raise ShapeError(
                f"the tracker needs a square invertible g(x) (eq. 37): n = {n}, m = {m}"
            )
        if output is not None and g is None:
            raise InvalidParameterError("with output=h, give g: the (m, m) input matrix of h")
        for name, b in (("critic_basis", critic_basis), ("actor_basis", actor_basis),
                        ("feedforward_basis", feedforward_basis)):
            if b.n_inputs != m:
                raise ShapeError(f"{name} must take {m} inputs, got {b.n_inputs}")
        self.options = OnlineTrackerOptions() if options is None else options
        if self.options.j < critic_basis.n_features:
            raise InvalidParameterError(
                f"j = {self.options.j} < L = {critic_basis.n_features}: (26) needs j >= L "
                "(seed-spec III note 1)"
            )
        self.system, self.cost = system, cost
        self.phi, self.sigma, self.psi = critic_basis, actor_basis, feedforward_basis
        self.g = system.g if g is None else g
        self.learn = bool(learn)
        self.n, self.m = n, m
        self.h = (lambda x: x) if output is None else output

    def run(
        self, x0: ArrayLike, desired: ArrayLike, rng: np.random.Generator
    ) -> OnlineTrackerResult:
        """Track ``desired`` (T+1, m) from x0 (n,); noise drawn from ``rng`` (T, n) up front."""
        opt, n, m = self.options, self.n, self.m
        x = as_float_array("x0", x0, ndim=1)
        check_last_axis("x0", x, n)
        xd = as_float_array("desired", desired, ndim=2)
        check_last_axis("desired", xd, m)
        T = xd.shape[0] - 1
        w = rng.normal(0.0, np.sqrt(opt.noise_variance), size=(T, n))
        L, La, Ld, j = self.phi.n_features, self.sigma.n_features, self.psi.n_features, opt.j
        theta, W_ec, W_ea = np.zeros((Ld, m)), np.zeros(L), np.zeros((La, m))
        X, Y, E = np.zeros((L, j)), np.zeros(j), np.zeros(j)
        gx0 = np.asarray(self.g(x))
        if gx0.shape != (m, m):
            raise ShapeError(f"g(x) must return shape ({m}, {m}), got {gx0.shape}")
        xs, us = np.empty((T + 1, n)), np.empty((T, m))
        th_h, wc_h, wa_h = np.empty((T + 1, Ld, m)), np.empty((T + 1, L)), np.empty((T + 1, La, m))
        xs[0], th_h[0], wc_h[0], wa_h[0] = x, theta, W_ec, W_ea
        filled = 0
        for k in progress(range(T), total=T, desc="online tracker"):
            e = self.h(x) - xd[k]
            gx = np.asarray(self.g(x))
            psi = self.psi(xd[k])
            sig = self.sigma(e)
            u_e = opt.K0 * e + sig @ W_ea  # feedback (41) around u_e0 = K0 e
            u_d = np.linalg.solve(gx, psi @ theta)  # feedforward (38)
            u = u_d + u_e
            x_next = self.system.step(x, u) + w[k]
            e_next = self.h(x_next) - xd[k + 1]
            big = float(np.max(np.abs(x_next)))
            if not np.isfinite(big) or big > opt.state_bound:
                raise DivergenceError(f"online tracker diverged at step {k + 1}: max |x| = "
                                      f"{big:.3g} exceeds {opt.state_bound:g}")
            if self.learn:
                # (39): feedforward gradient step on e_{k+1} - g u^_e = f_e + theta~^T psi
                theta = theta - opt.alpha_d * np.outer(psi, e_next - gx @ u_e)
                # critic (24)-(26) on the error transitions
                r = self.cost.stage(e, u_e)
                X = np.column_stack([self.phi(e_next) - self.phi(e), X[:, :-1]])
                Y = np.r_[r, Y[:-1]]
                filled = min(filled + 1, j)
                if filled == j:
                    W_ec = critic_update(X, Y, E, opt.alpha_ec, rcond=opt.rcond)
                    # actor (30)-(31) at k+1
                    dJ = self.phi.jacobian(e_next).T @ W_ec
                    e_a = u_e - self.cost.greedy_control(gx, dJ)
                    W_ea = W_ea - opt.alpha_ea * np.outer(sig, e_a) / (sig @ sig + 1.0)
                E = Y + W_ec @ X
                wbig = max(np.max(np.abs(theta)), np.max(np.abs(W_ec)), np.max(np.abs(W_ea)))
                if not np.isfinite(wbig) or wbig > opt.weight_bound:
                    raise DivergenceError(f"online tracker weights diverged at step {k + 1}: "
                                          f"max |weight| = {wbig:.3g}")
            x = x_next
            xs[k + 1], us[k] = x, u
            th_h[k + 1], wc_h[k + 1], wa_h[k + 1] = theta, W_ec, W_ea
        return OnlineTrackerResult(xs, xd, self.h(xs) - xd, us, th_h, wc_h, wa_h)


