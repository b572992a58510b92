"""HDP / value iteration (adpkit.solvers.hdp): exact DARE on the linear examples (Tier C1),
the Riccati difference equation iterate by iterate, the nonlinear example against the DARE of
its linearization, the pointwise minimizer against scipy, and the error paths."""

import warnings

import numpy as np
import pytest
from scipy.optimize import minimize_scalar

from adpkit.bases import PolynomialBasis, QuadraticBasis
from adpkit.costs.quadratic import QuadraticCost
from adpkit.errors import (
    ConvergenceWarning,
    DivergenceError,
    InsufficientExcitationError,
    InvalidParameterError,
    ShapeError,
    UnknownOptionError,
)
from adpkit.oracles.riccati import dare
from adpkit.solvers.hdp import _bounded_argmin, _Model, hdp
from adpkit.systems.jagannathan import DierksOfflineNonlinear, offline_example1, online_example1

C1_TOL = 1e-8  # seed-spec Tier C1
COST = QuadraticCost(np.eye(2), 1.0)
CRITIC, ACTOR = PolynomialBasis.even(2, 6), PolynomialBasis.odd(2, 5)


def mesh(half: float = 0.5, per_axis: int = 21) -> np.ndarray:
    g = np.linspace(-half, half, per_axis)
    return np.stack(np.meshgrid(g, g, indexing="ij"), axis=-1).reshape(-1, 2)


@pytest.mark.parametrize("make", [offline_example1, online_example1])
def test_c1_known_dynamics_returns_dare(make):
    sys = make()
    sol = dare(sys.A, sys.B, COST.Q, COST.R)
    res = hdp(sys, COST, CRITIC, ACTOR, mesh())
    assert res.converged, res.message
    p = QuadraticBasis(2).weights_from_P(sol.P)
    np.testing.assert_allclose(res.W_V[:3], p, atol=C1_TOL)
    assert np.max(np.abs(res.W_V[3:])) < C1_TOL
    np.testing.assert_allclose(res.W_A[:2, 0], -sol.K[0], atol=C1_TOL)
    assert np.max(np.abs(res.W_A[2:])) < C1_TOL
    assert res.stats["bellman_residual"] < 1e-9
    # policy is batched: (..., n) -> (..., m)
    x = np.random.default_rng(0).uniform(-1, 1, (3, 4, 2))
    np.testing.assert_allclose(res.policy(x), -(x @ sol.K.T), atol=1e-8)
    assert res.value(x).shape == (3, 4)


def test_history_is_the_riccati_difference_equation():
    """V_i of HDP from V_0 = 0 equals model-based VI:
    P_{i+1} = Q + A'P A - A'P B (R + B'P B)^-1 B'P A."""
    sys = offline_example1()
    res = hdp(sys, COST, CRITIC, ACTOR, mesh())
    A, B, Q, R = sys.A, sys.B, COST.Q, COST.R
    P = np.zeros((2, 2))
    qb = QuadraticBasis(2)
    for i in range(res.n_iter + 1):
        np.testing.assert_allclose(res.W_V_history[i, :3], qb.weights_from_P(P), atol=1e-9)
        BtPA = B.T @ P @ A
        P = Q + A.T @ P @ A - BtPA.T @ np.linalg.solve(R + B.T @ P @ B, BtPA)
    # VI from zero is monotonically nondecreasing (on the mesh)
    V = res.W_V_history @ CRITIC(mesh()).T
    assert np.all(np.diff(V, axis=0) >= -1e-10)


def test_nonlinear_example2_quadratic_part_near_linearized_dare():
    """S0-05b: the quadratic critic part and linear actor part lie close to the DARE of the
    linearization A = [[0, -0.5], [-0.9, 0]] (P = diag(1.4678, 1.3669), u = 0.5198 x1).

    Tolerance 5e-3: the higher-order terms of f over [-0.5, 0.5]^2 shift the LS fit slightly.
    """
    sys = DierksOfflineNonlinear()
    res = hdp(sys, COST, CRITIC, ACTOR, mesh())
    assert res.converged, res.message
    sol = dare([[0, -0.5], [-0.9, 0]], [[0], [1]], COST.Q, COST.R)
    np.testing.assert_allclose(res.W_V[:3], QuadraticBasis(2).weights_from_P(sol.P), atol=5e-3)
    np.testing.assert_allclose(res.W_A[:2, 0], -sol.K[0], atol=5e-3)
    # the final weights satisfy the Bellman equation on the mesh up to the basis error
    assert res.stats["bellman_residual"] < 1e-3


def test_bounded_argmin_matches_scipy_pointwise():
    """The batched bounded minimizer against scipy's bounded scalar minimizer, point by point."""
    sys = DierksOfflineNonlinear()
    with pytest.warns(ConvergenceWarning):
        res = hdp(sys, COST, CRITIC, ACTOR, mesh(), max_iter=4, tol=1e-3)
    W_V = res.W_V_history[3]
    X = np.random.default_rng(1).uniform(-0.5, 0.5, (25, 2))
    Qx = COST.state_cost(X)
    lo, hi = np.array([-2.0]), np.array([2.0])
    U = _bounded_argmin(_Model(sys), COST, CRITIC, W_V, X, Qx, np.zeros((25, 1)), lo, hi,
                        res.options)
    for k in range(len(X)):
        def J(u, x=X[k]):
            return float(x @ x + u * u + CRITIC.value(W_V, sys.step(x, [u])))
        ref = minimize_scalar(J, bounds=(-2, 2), method="bounded", options={"xatol": 1e-12})
        assert J(U[k, 0]) <= ref.fun + 1e-12
        assert abs(U[k, 0] - ref.x) < 1e-5


def test_gradient_actor_loop_reaches_dare_gain():
    """Eqs. (18)-(19) with alpha = 0.01: the actor of the gradient loop matches the DARE gain.

    Tolerance 1e-3: the loop stops at a finite number of inner steps (not at rounding level).
    """
    sys = offline_example1()
    sol = dare(sys.A, sys.B, COST.Q, COST.R)
    res = hdp(sys, COST, QuadraticBasis(2), PolynomialBasis(2, (1,)), mesh(per_axis=11),
              actor="gradient", actor_iter=400, actor_tol=1e-9)
    assert res.converged, res.message
    np.testing.assert_allclose(res.W_A[:, 0], -sol.K[0], atol=1e-3)
    np.testing.assert_allclose(res.W_V, QuadraticBasis(2).weights_from_P(sol.P), atol=1e-3)


class _DuckModel:
    """An identified-model look-alike: x_next(x, u) and g_hat(x, u), no DiscreteTimeSystem."""

    def __init__(self, sys):
        self.sys, self.n_states, self.n_inputs = sys, sys.n_states, sys.n_inputs

    def x_next(self, x, u):
        return self.sys.step(x, u)

    def g_hat(self, x, u):
        return np.broadcast_to(self.sys.B, np.shape(x)[:-1] + self.sys.B.shape)


def test_identified_model_interface_gives_same_answer():
    sys = offline_example1()
    a = hdp(sys, COST, CRITIC, ACTOR, mesh(per_axis=11))
    b = hdp(_DuckModel(sys), COST, CRITIC, ACTOR, mesh(per_axis=11))
    np.testing.assert_allclose(a.W_V, b.W_V, atol=1e-12)
    np.testing.assert_allclose(a.W_A, b.W_A, atol=1e-12)


def test_not_converged_warns_and_flags():
    with pytest.warns(ConvergenceWarning, match="not converged"):
        res = hdp(offline_example1(), COST, CRITIC, ACTOR, mesh(per_axis=11), max_iter=3)
    assert not res.converged and res.n_iter == 3
    assert "not converged after 3 iterations" in res.message
    assert res.W_V_history.shape == (4, 15) and res.W_A_history.shape == (4, 12, 1)


def test_wide_minimization_box_diverges_with_clear_error():
    """III note 3: a wide box lets the 6th-order critic pull F(x, u) out of Omega."""
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", ConvergenceWarning)
        with pytest.raises(DivergenceError, match="HDP diverged at iteration"):
            hdp(DierksOfflineNonlinear(), COST, CRITIC, ACTOR, mesh(), u_bounds=(-5.0, 5.0))


def test_bad_input():
    sys, X = offline_example1(), mesh(per_axis=11)
    with pytest.raises(ShapeError, match="critic_basis takes 3 inputs"):
        hdp(sys, COST, PolynomialBasis.even(3, 2), ACTOR, X)
    with pytest.raises(ShapeError, match="actor_basis takes 1 inputs"):
        hdp(sys, COST, CRITIC, PolynomialBasis(1, (1,)), X)
    with pytest.raises(ShapeError, match=r"training_states must have shape \(N, 2\)"):
        hdp(sys, COST, CRITIC, ACTOR, np.zeros((10, 3)))
    with pytest.raises(InvalidParameterError, match="must contain the equilibrium"):
        hdp(sys, COST, CRITIC, ACTOR, X + 1.0)
    with pytest.raises(InsufficientExcitationError,
                       match=r"critic least squares \(eq. 17\): 10 samples for 15 unknowns"):
        hdp(sys, COST, CRITIC, ACTOR, X[::12][:10])
    with pytest.raises(UnknownOptionError, match="HDPOptions.actor must be one of 'minimize'"):
        hdp(sys, COST, CRITIC, ACTOR, X, actor="newton")
    with pytest.raises(InvalidParameterError, match="x_next"):
        hdp(object(), COST, CRITIC, ACTOR, X)
    with pytest.raises(InvalidParameterError, match="u_bounds"):
        hdp(sys, COST, CRITIC, ACTOR, X, u_bounds=(1.0, -1.0))
    with pytest.raises(ShapeError, match="cost is for"):
        hdp(sys, QuadraticCost(np.eye(3), 1.0), CRITIC, ACTOR, X)


def _reference_gradient_actor(sys, W_V, X, W_A, alpha, n_iter):
    """Eqs. (18)-(19) written literally, one training state at a time (known dynamics)."""
    W = W_A.copy()
    for _ in range(n_iter):
        step = np.zeros_like(W)
        for x in X:
            s = ACTOR(x)
            u = s @ W
            x_next = sys.step(x, u)
            e_a = u + 0.5 * sys.g(x).T @ CRITIC.value_gradient(W_V, x_next)  # R = 1
            step += np.outer(s, e_a) / (s @ s + 1.0)
        W = W - alpha * step
    return W


@pytest.mark.parametrize("make", [offline_example1, DierksOfflineNonlinear])
def test_gradient_actor_equals_per_state_reference(make):
    """The batched, Chebyshev-interpolated inner loop (19) against the literal per-state loop
    and against exact evaluation, on a mid-iteration critic."""
    from adpkit.solvers.hdp import HDPOptions, _gradient_actor

    sys, X = make(), mesh(per_axis=7)
    with pytest.warns(ConvergenceWarning):
        W_V = hdp(sys, COST, CRITIC, ACTOR, X, max_iter=3).W_V
    W_A0 = np.random.default_rng(2).uniform(-0.1, 0.1, (12, 1))
    Sig, lo, hi = ACTOR(X), np.array([-1.5]), np.array([1.5])
    ref = _reference_gradient_actor(sys, W_V, X, W_A0, 0.01, 30)
    for interp in (True, False):
        opts = HDPOptions(actor_iter=30, actor_tol=1e-300, actor_interpolation=interp)
        W = _gradient_actor(_Model(sys), COST, CRITIC, W_V, X, Sig, W_A0, opts, lo, hi)
        np.testing.assert_allclose(W, ref, rtol=1e-11, atol=1e-13)


def test_gradient_actor_interpolation_on_identified_model():
    """The NN identifier's action error is not polynomial in u; the interpolated loop still
    reproduces the exact one (accepted interpolant at relative accuracy 1e-13)."""
    from adpkit.learners.identifier import NNIdentifier

    rng = np.random.default_rng(4)
    ident = NNIdentifier.random(2, 1, rng, n_hidden=20, scale=0.3)
    W = rng.uniform(-0.5, 0.5, (21, 2))
    model, X = ident.model(W), mesh(per_axis=7)
    kw = dict(actor="gradient", actor_iter=50, max_iter=4, u_bounds=(-1.5, 1.5))
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", ConvergenceWarning)
        a = hdp(model, COST, CRITIC, ACTOR, X, **kw)
        b = hdp(model, COST, CRITIC, ACTOR, X, actor_interpolation=False, **kw)
    np.testing.assert_allclose(a.W_A, b.W_A, rtol=1e-10, atol=1e-12)
    np.testing.assert_allclose(a.W_V, b.W_V, rtol=1e-10, atol=1e-12)
