r"""Per-robot controllers of the wedge formation (Brenner, Dierks & Jagannathan, ADPRL 2011;
seed-spec S0-10; RECONSTRUCTED, UNVERIFIED).

Each robot is a :class:`~adpkit.applications.unicycle.LookAheadUnicycle`; its look-ahead point p
tracks a desired p_d (the reference for the leader, the wedge slot for a follower) through the DT
error dynamics e_{k+1} = f_e + g(x_k) u_e, e = p - p_d, g(x_k) = T G(th_k) (time-varying).

Optimal controller: the S0-07 online tracker (:class:`~adpkit.learners.online_tracker.
OnlineTracker`, feedforward + critic/actor feedback) with the output map y = p, g = T G(th)
and the initial stabilizing control of S0-10, u_e0 = -k g^{-1}(x_k) e_k with k = 1.3 (leader)
or 1.4 (follower). The robot takes the world velocity of its look-ahead point as input
(``inputs="world"``, (v, w) = G^{-1}(th) nu), so the tracker's g = T I.
The slide's "1.3 g_i(k) e_ic(k)" lost its sign and whether g or g^{-1}
appears; with -k g^{-1} the error map is e+ = (1 - k) e + (feedforward error), contracting for
0 < k < 2 (|1 - k| = 0.3, 0.4), which is why that reading is used.

Non-optimal comparison (Jagannathan 2006, S0-10):

    u_NN(k) = B^{-1}(k) (K e(k) - W_c^T sigma(V^T z(k))),
    W_c(k+1) = W_c(k) + alpha sigma(k) e(k+1)^T - Gamma ||e(k+1)|| W_c(k),

with B(k) = g(x_k) = T G(th_k), e = p - p_d and z = [e, p_d]. Signs (UNVERIFIED): with
e = x - x_d (the book's convention) the closed loop is e(k+1) = K e(k) + (f_e' - W_c^T sigma),
f_e' = p_k - p_{d,k+1}, so the NN must learn f_e'; then +alpha sigma e(k+1)^T is gradient
descent on ||e(k+1)||^2 / 2 and -Gamma ||e(k+1)|| W_c the damping decoded from the slide.
"""

from __future__ import annotations

from dataclasses import dataclass, replace
from typing import Any

import numpy as np

from adpkit._linalg import as_generator
from adpkit._typing import ArrayLike, FloatArray
from adpkit._validation import as_float_array, check_last_axis, check_positive
from adpkit.applications.unicycle import LookAheadUnicycle
from adpkit.bases.base import Basis
from adpkit.bases.neural import GaussianRBFBasis
from adpkit.bases.polynomial import PolynomialBasis, QuadraticBasis
from adpkit.costs.quadratic import QuadraticCost
from adpkit.errors import InvalidParameterError, ShapeError
from adpkit.learners.online_tracker import OnlineTracker, OnlineTrackerOptions
from adpkit.options import Options, option, resolve_options
from adpkit.solution import Solution, Status, finish


def formation_tracker(robot: LookAheadUnicycle, desired: ArrayLike, k0: float,
                      options: OnlineTrackerOptions | None = None, *, Q: float = 1.0,
                      R: float = 1.0, rbf_per_axis: int = 5, learn: bool = True
                      ) -> OnlineTracker:
    """The S0-07 online tracker for one robot's look-ahead point (``robot.inputs == "world"``).

    Feedforward: 25 RBFs on a 5 x 5 grid over the bounding box of ``desired`` (T+1, 2) (+10 %).
    Critic phi(e) = quadratic monomials (3) and actor sigma(e) = e (2): errors are centimetres,
    where sigmoid units are nearly linear and cannot carry J_e = e^T P e (sigmoid critics
    diverged in trials); with these bases the feedback problem is an LQ one whose DARE the
    experiment compares with. Cost r_e = Q ||e||^2 + u_e^T R_e u_e with R_e = R T^2 I =
    R g^T g, so R weighs the displacement the feedback commands. u_e0 = -k0 g^{-1} e, i.e.
    K0 = -k0 / T since g = T I (module docstring).
    """
    if robot.inputs != "world":
        raise InvalidParameterError(
            "formation_tracker needs LookAheadUnicycle(inputs='world') (u = pdot): the actor "
            f"sigma(e) cannot represent a heading-dependent g^{{-1}}; got inputs={robot.inputs!r}")
    pd = as_float_array("desired", desired, ndim=2)
    check_last_axis("desired", pd, 2)
    check_positive("k0", k0)
    lo, hi = pd.min(axis=0), pd.max(axis=0)
    pad = 0.1 * np.maximum(hi - lo, 1e-3)
    ff = GaussianRBFBasis.grid(lo - pad, hi + pad, rbf_per_axis)
    opts = OnlineTrackerOptions() if options is None else options
    opts = replace(opts, K0=-float(k0) / robot.T)
    cost = QuadraticCost(Q * np.eye(2), R * robot.T**2 * np.eye(2))
    return OnlineTracker(robot, cost, QuadraticBasis(2), PolynomialBasis(2, degrees=[1]), ff,
                         g=robot.output_g, options=opts, learn=learn, output=robot.output)


@dataclass(frozen=True)
class NNFormationOptions(Options):
    """Tuning of :class:`NNFormationController` (none of it is in the source).

    Attributes
    ----------
    K : diagonal of the error gain K, in [0, 1) (default 0.3: the contraction |1 - 1.3| of the
        optimal loop's initial control, so both start from the same closed-loop rate)
    alpha : learning rate, >= 0 (alpha ||sigma||^2 < 1 keeps the step stable)
    Gamma : damping of the update, in [0, 1)
    noise_variance : probing noise added to x_{k+1}, >= 0, as in the tracker (same draws for
        the same rng)
    state_bound, weight_bound : DivergenceError (status DIVERGED) beyond these (> 0)
    """

    K: float = option(0.3, ge=0.0, lt=1.0)
    alpha: float = option(0.05, ge=0.0)
    Gamma: float = option(0.01, ge=0.0, lt=1.0)
    noise_variance: float = option(0.0, ge=0.0)
    state_bound: float = option(1e4, gt=0.0)
    weight_bound: float = option(1e6, gt=0.0)


@dataclass(frozen=True, eq=False)
class NNFormationResult(Solution):
    """A run of :class:`NNFormationController` (a :class:`~adpkit.Solution`).

    Attributes
    ----------
    states : (T+1, 3) look-ahead states (p, th)
    desired : (T+1, 2) the tracked p_d
    errors : (T+1, 2) e = p - p_d
    inputs : (T, 2)
    W_hist : (T+1, L, 2) the weights W_c(k)
    robot, basis, K : the plant, sigma(V^T z) and the error gain, so that :meth:`policy` is the
        final control law

    ``n_iter`` is the number of steps run; with ``throw=False`` a divergence ends the run with
    status DIVERGED and the arrays hold the steps before it.
    """

    states: FloatArray
    desired: FloatArray
    errors: FloatArray
    inputs: FloatArray
    W_hist: FloatArray
    robot: LookAheadUnicycle
    basis: Basis
    K: float

    def policy(self, x: ArrayLike, t: float | None = None) -> FloatArray:
        """The final learned law along the stored reference, frozen:
        u = B^{-1}(x) (K e - W_c^T sigma([e, p_d(k)])), e = p - p_d(k), W_c the last weights.

        ``t`` is the step index k in [0, T] of the reference ``desired`` (the law tracks that
        reference, so it has no meaning without k; ``adpkit.simulate`` passes k); x is (..., 3),
        u (..., 2). The law no longer adapts, so away from the states the run visited it need
        not track as the learning loop did.
        """
        if t is None:
            raise InvalidParameterError(
                "NNFormationResult.policy needs the step index t = k of the stored reference "
                f"(0 <= k <= {len(self.desired) - 1})")
        k = float(t)
        if not k.is_integer() or not 0 <= k < len(self.desired):
            raise InvalidParameterError(
                f"t must be a step index in [0, {len(self.desired) - 1}], got {t!r}")
        x = as_float_array("x", x)
        check_last_axis("x", x, 3)
        pd = self.desired[int(k)]
        e = self.robot.output(x) - pd
        sig = self.basis(np.concatenate([e, np.broadcast_to(pd, e.shape)], axis=-1))
        rhs = self.K * e - sig @ self.W_hist[-1]
        return np.linalg.solve(self.robot.output_g(x), rhs[..., None])[..., 0]


class NNFormationController:
    """u_NN = B^{-1}(K e - W_c^T sigma(V^T z)), z = [e, p_d] (module docstring).

    Parameters
    ----------
    robot : the :class:`LookAheadUnicycle`
    basis : sigma(V^T z) on z in R^4 (fixed input weights)
    options : :class:`NNFormationOptions`, or its fields as keywords (``**kwargs``)
    """

    def __init__(self, robot: LookAheadUnicycle, basis: Basis,
                 options: NNFormationOptions | None = None, **kwargs: Any) -> None:
        if basis.n_inputs != 4:
            raise ShapeError(f"basis must take z = [e, p_d] (4 inputs), got {basis.n_inputs}")
        self.robot, self.sigma = robot, basis
        self.options = resolve_options(NNFormationOptions, options, kwargs)

    def run(self, x0: ArrayLike, desired: ArrayLike, rng: np.random.Generator | int, *,
            throw: bool = True) -> NNFormationResult:
        """Track ``desired`` (T+1, 2) from x0 = (p, th) (3,); noise (T, 3) drawn from ``rng``
        (a Generator or an int seed).

        With ``throw=True`` a state beyond ``state_bound`` or a weight beyond ``weight_bound``
        raises :class:`DivergenceError`; with ``throw=False`` the result has status DIVERGED.
        """
        o, robot = self.options, self.robot
        x = as_float_array("x0", x0, ndim=1)
        check_last_axis("x0", x, 3)
        pd = as_float_array("desired", desired, ndim=2)
        check_last_axis("desired", pd, 2)
        rng = as_generator(rng)
        T = pd.shape[0] - 1
        w = rng.normal(0.0, np.sqrt(o.noise_variance), size=(T, 3))
        W = np.zeros((self.sigma.n_features, 2))
        xs, us, Wh = np.empty((T + 1, 3)), np.empty((T, 2)), np.empty((T + 1,) + W.shape)
        xs[0], Wh[0] = x, W
        status, message, done = Status.SUCCESS, f"tracked {T} steps", T
        for k in range(T):
            e = robot.output(x) - pd[k]
            sig = self.sigma(np.r_[e, pd[k]])
            u = np.linalg.solve(robot.output_g(x), o.K * e - sig @ W)
            x = robot.step(x, u) + w[k]
            e_next = robot.output(x) - pd[k + 1]
            big = float(np.max(np.abs(x)))
            if not np.isfinite(big) or big > o.state_bound:
                status, done = Status.DIVERGED, k
                message = (f"NN formation controller diverged at step {k + 1}: max |x| = "
                           f"{big:.3g} exceeds {o.state_bound:g}")
                break
            W = W + o.alpha * np.outer(sig, e_next) - o.Gamma * np.linalg.norm(e_next) * W
            if not np.all(np.isfinite(W)) or np.max(np.abs(W)) > o.weight_bound:
                status, done = Status.DIVERGED, k
                message = (f"NN formation weights diverged at step {k + 1}: max |W| "
                           f"exceeds {o.weight_bound:g} or is not finite")
                break
            xs[k + 1], us[k], Wh[k + 1] = x, u, W
        xs, Wh = xs[:done + 1], Wh[:done + 1]
        result = NNFormationResult(
            xs, pd[:done + 1], robot.output(xs) - pd[:done + 1], us[:done], Wh, robot,
            self.sigma, o.K, status=status, message=message, n_iter=done,
            stats={"max_weight_norm": float(np.max(np.linalg.norm(Wh.reshape(done + 1, -1),
                                                                   axis=1)))})
        return finish(result, throw)
