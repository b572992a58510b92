"""CT single online approximator (S0-11): converse-HJB V*, CARE, tracker form, bad input."""

import numpy as np
import pytest

from adpkit import ContinuousLinearSystem, QuadraticBasis, QuadraticCost, check_system
from adpkit.errors import DivergenceError, InvalidParameterError, ShapeError
from adpkit.learners.ct_single_approximator import (
    CTSingleApproximator,
    CTSingleApproximatorOptions,
)
from adpkit.oracles import care
from adpkit.systems.converse_hjb import OPTIMAL_WEIGHTS, ConverseHJBSystem

COST = QuadraticCost(np.eye(2), 1.0)
LIN = ContinuousLinearSystem([[-1.0, 2.0], [2.2, 1.7]], [[2.0], [1.6]])  # open-loop unstable


def test_converse_hjb_system_is_consistent(rng):
    sys = ConverseHJBSystem()
    check_system(sys, rng=rng)
    x = rng.uniform(-2, 2, (200, 2))
    dV = sys.optimal_value_gradient(x)
    g = sys.g(x)
    # HJB residual of the closed-form V*: dV^T f + Q - 1/4 dV^T g R^-1 g^T dV = 0
    gdV = np.einsum("bij,bi->bj", g, dV)[:, 0]
    hjb = np.einsum("bi,bi->b", dV, sys.f(x)) + np.sum(x * x, axis=1) - 0.25 * gdV**2
    np.testing.assert_allclose(hjb, 0.0, atol=1e-12)
    np.testing.assert_allclose(sys.optimal_control(x), COST.greedy_control(g, dV), atol=1e-14)
    np.testing.assert_allclose(QuadraticBasis(2).value(OPTIMAL_WEIGHTS, x), sys.optimal_value(x))


def test_converse_hjb_weights_reach_v_star():
    learner = CTSingleApproximator(ConverseHJBSystem(), COST, QuadraticBasis(2))
    res = learner.run([1.0, 1.0], 40.0, n_samples=41)
    # no initial stabilizing control (W0 = 0, open-loop unstable); tolerance 5e-3 covers the
    # residual probing-driven error after probing stops at 32 s (measured 6e-4)
    np.testing.assert_allclose(res.W, OPTIMAL_WEIGHTS, atol=5e-3)
    assert np.max(np.abs(res.states[-1])) < 1e-2
    assert np.max(np.abs(res.residual[-5:])) < 1e-3


def test_linear_weights_reach_care():
    P = care(LIN.A, LIN.B, COST.Q, COST.R).P
    W_star = QuadraticBasis(2).weights_from_P(P)
    res = CTSingleApproximator(LIN, COST, QuadraticBasis(2)).run([1.0, 1.0], 40.0)
    np.testing.assert_allclose(res.W, W_star, atol=5e-3)


def test_stabilizing_term_matters_without_it_the_run_diverges():
    opts = CTSingleApproximatorOptions(alpha_s=0.0, state_bound=1e3)
    with pytest.raises(DivergenceError, match="diverged at t"):
        CTSingleApproximator(LIN, COST, QuadraticBasis(2), options=opts).run(
            [1.0, 1.0], 40.0)


def test_weight_rate_is_batched_and_matches_loop(rng):
    learner = CTSingleApproximator(ConverseHJBSystem(), COST, QuadraticBasis(2))
    W, x = rng.normal(size=(6, 3)), rng.uniform(-1, 1, (6, 2))
    batch = learner.weight_rate(W, x)
    for b in range(6):
        np.testing.assert_allclose(batch[b], learner.weight_rate(W[b], x[b]), rtol=1e-13)
    # at V*, the HJB residual vanishes (so only the stabilizing term can act)
    np.testing.assert_allclose(learner.hjb_residual(np.broadcast_to(OPTIMAL_WEIGHTS, (6, 3)), x),
                               0.0, atol=1e-12)


def test_tracker_form_error_critic_reaches_care():
    # linear plant with square B: the error system edot = A e + B u_e is LTI, so the error
    # critic must converge to the CARE of (A, B) while x tracks x_d = [sin t, cos t]
    B = np.array([[2.0, 0.0], [0.0, 1.6]])
    plant = ContinuousLinearSystem(LIN.A, B)
    cost = QuadraticCost(np.eye(2), np.eye(2))
    W_star = QuadraticBasis(2).weights_from_P(care(plant.A, B, cost.Q, cost.R).P)
    ref = (lambda t: np.array([np.sin(t), np.cos(t)]), lambda t: np.array([np.cos(t), -np.sin(t)]))
    res = CTSingleApproximator(plant, cost, QuadraticBasis(2)).run(
        [0.5, -0.5], 40.0, reference=ref)
    np.testing.assert_allclose(res.W, W_star, atol=1e-2)
    xd_final = ref[0](res.t[-1])
    assert np.max(np.abs(res.states[-1] - xd_final)) < 1e-2


def test_bad_input():
    learner = CTSingleApproximator(LIN, COST, QuadraticBasis(2))
    with pytest.raises(ShapeError, match="W0"):
        learner.run([1.0, 1.0], 1.0, W0=np.zeros(4))
    with pytest.raises(ShapeError, match="square invertible"):
        learner.run([1.0, 1.0], 1.0, reference=(np.sin, np.cos))
    with pytest.raises(InvalidParameterError, match="alpha"):
        CTSingleApproximatorOptions(alpha=-1.0)
    with pytest.raises(ShapeError, match="basis"):
        CTSingleApproximator(LIN, COST, QuadraticBasis(3))
