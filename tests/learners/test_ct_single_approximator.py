"""CT single online approximator (S0-11): converse-HJB V*, CARE, tracker form, the learner
protocol (init / pure update / run over B learners, on_divergence, throw), bad input."""

from dataclasses import dataclass

import numpy as np
import pytest

import adpkit
from adpkit import ContinuousLinearSystem, QuadraticBasis, QuadraticCost, Status, check_system
from adpkit.costs import TanhSaturatedCost
from adpkit.errors import (
    DivergenceError,
    InvalidParameterError,
    NotAvailableError,
    ShapeError,
    UnknownOptionError,
)
from adpkit.learners.ct_single_approximator import (
    CTSingleApproximator,
    CTSingleApproximatorOptions,
    CTSingleApproximatorResult,
    CTStepData,
)
from adpkit.oracles import care
from adpkit.systems.base import ContinuousTimeSystem
from adpkit.systems.converse_hjb import OPTIMAL_WEIGHTS, ConverseHJBSystem

COST = QuadraticCost(np.eye(2), 1.0)
LIN = ContinuousLinearSystem([[-1.0, 2.0], [2.2, 1.7]], [[2.0], [1.6]])  # open-loop unstable


@dataclass(frozen=True)
class SoftSpring(ContinuousTimeSystem):
    """A plant written here: x1' = -x1 + x2, x2' = 1.5 x1 - x2 - 0.1 x1^3 + u (open-loop
    unstable at 0: eigenvalue -1 + sqrt(1.5) > 0)."""

    n_states: int = 2
    n_inputs: int = 1

    def f(self, x):
        x = np.asarray(x, dtype=float)
        x1, x2 = x[..., 0], x[..., 1]
        return np.stack([-x1 + x2, 1.5 * x1 - x2 - 0.1 * x1**3], axis=-1)

    def g(self, x):
        # numpy operators on a (..., 1) slice only, so that to_casadi can trace it
        x1 = x[..., :1]
        return np.concatenate([0.0 * x1, 1.0 + 0.0 * x1], axis=-1)[..., None]


SPRING = SoftSpring()


def spring_learner(cost=COST, **options):
    return CTSingleApproximator(SPRING, cost, QuadraticBasis(2), dt=0.01, t_probe=10.0,
                                **options)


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
    with pytest.raises(ShapeError, match="W0"):
        learner.run(np.zeros((2, 2)), 1.0, W0=np.zeros((3, 3)))
    with pytest.raises(ShapeError, match="x0"):
        learner.run(np.zeros((2, 2, 2)), 1.0)
    with pytest.raises(InvalidParameterError, match="n_samples"):
        learner.run([1.0, 1.0], 1.0, n_samples=1)


def test_own_plant_is_regulated_and_the_policy_is_the_greedy_control():
    learner = spring_learner()
    res = learner.run([1.0, -0.5], 20.0, n_samples=41)
    assert isinstance(res, CTSingleApproximatorResult) and res.converged
    assert res.n_iter == 2000 and "2000 RK4 steps" in res.message
    assert np.max(np.abs(res.states[-1])) < 1e-2 and np.max(np.abs(res.residual[-5:])) < 1e-4
    x = np.random.default_rng(0).uniform(-1, 1, (5, 2))
    np.testing.assert_allclose(res.policy(x), learner.control(res.W, x), rtol=1e-14)
    np.testing.assert_allclose(res.value(x), QuadraticBasis(2).value(res.W, x), rtol=1e-14)
    # the policy goes into simulate_ct as it is, and regulates without the probing
    traj = adpkit.simulate_ct(SPRING, res.policy, [1.0, -0.5], 10.0, COST)
    assert np.max(np.abs(traj.states[-1])) < 1e-2


def test_batch_equals_separate_runs():
    learner = spring_learner()
    x0 = np.array([[1.0, -0.5], [-0.5, 0.8], [0.2, 0.2]])
    W0 = np.array([[0.0, 0.0, 0.0], [0.5, 0.0, 0.5], [1.0, 0.1, 0.3]])
    batch = learner.run(x0, 6.0, W0=W0, n_samples=13)
    assert batch.states.shape == (13, 3, 2) and batch.W.shape == (3, 3)
    assert batch.residual.shape == (13, 3) and batch.inputs.shape == (13, 3, 1)
    for b in range(3):
        one = learner.run(x0[b], 6.0, W0=W0[b], n_samples=13)
        for name in ("states", "weights", "inputs", "residual"):
            np.testing.assert_allclose(getattr(batch, name)[:, b], getattr(one, name),
                                       rtol=1e-12, atol=1e-14, err_msg=name)
        np.testing.assert_allclose(batch.policy(x0)[b], one.policy(x0[b]), rtol=1e-13)


def test_update_is_pure_and_matches_run():
    learner = spring_learner()
    st0 = learner.init([1.0, -0.5])
    data = CTStepData(0.0, 0.01, 8.0)
    a, b = learner.update(st0, data), learner.update(st0, data)
    np.testing.assert_array_equal(a.W, b.W)
    assert st0.k == 0 and np.all(st0.W == 0) and a.k == 1
    res = learner.run([1.0, -0.5], 1.0, n_samples=2)  # t_probe = 10: probing throughout
    st = st0
    for k in range(100):
        st = learner.update(st, CTStepData(k * 0.01, 0.01, 10.0))
    np.testing.assert_array_equal(st.x, res.states[-1])
    np.testing.assert_array_equal(st.W, res.W)


def test_divergence_raise_and_freeze():
    wild = spring_learner(alpha=1e6)  # a huge learning rate: RK4 cannot follow the weights
    with pytest.raises(DivergenceError, match="diverged at t"):
        wild.run([1.0, -0.5], 2.0)
    res = wild.run([1.0, -0.5], 2.0, throw=False)
    assert res.status is Status.DIVERGED and "diverged at t" in res.message
    assert res.n_iter < 200 and np.all(np.isfinite(res.states))
    frz = spring_learner(on_divergence="freeze", state_bound=50.0)
    x0 = np.array([[1.0, -0.5], [1.0, -0.5]])
    W0 = np.array([[0.0, 0.0, 0.0], [0.0, 0.0, -300.0]])  # u = +300 x2: throws the state out
    out = frz.run(x0, 2.0, W0=W0, n_samples=5, throw=False)
    assert out.status is Status.DIVERGED and "1 of 2 learners" in out.message
    np.testing.assert_array_equal(out.diverged, [False, True])
    assert out.diverged_step[0] == -1 and out.diverged_step[1] > 0
    healthy = frz.run(x0[0], 2.0, W0=W0[0], n_samples=5)
    np.testing.assert_allclose(out.states[:, 0], healthy.states, rtol=1e-12, atol=1e-14)
    with pytest.raises(DivergenceError, match="1 of 2 learners"):
        frz.run(x0, 2.0, W0=W0, n_samples=5)


@pytest.mark.parametrize("cost", [COST, TanhSaturatedCost(np.eye(2), 1.0, [0.5])],
                         ids=["quadratic", "tanh"])
def test_stabilizing_term_is_the_descent_direction_of_dJs_dt(cost, rng):
    # the closed-form stabilizing term must equal -alpha_s d(dJ_s/dt)/dW (where dJ_s/dt > 0),
    # checked by central differences of dJ_s/dt = x^T (f + g u^(W)) through the cost's greedy
    # control (for the tanh cost this checks the factor D = diag(1 - (u / A)^2))
    on, off = spring_learner(cost, alpha_s=2.0), spring_learner(cost, alpha_s=0.0)
    for _ in range(5):
        x, W = rng.uniform(-1, 1, 2), rng.uniform(-1, 1, 3)

        def Jsdot(W, x=x):
            u = off.control(W, x)
            return x @ (SPRING.f(x) + SPRING.g(x) @ u)

        stab = on.weight_rate(W, x) - off.weight_rate(W, x)
        if Jsdot(W) <= 0:
            np.testing.assert_array_equal(stab, 0.0)
            continue
        eps = 1e-6
        grad = np.array([(Jsdot(W + eps * e) - Jsdot(W - eps * e)) / (2 * eps)
                         for e in np.eye(3)])
        np.testing.assert_allclose(stab, -2.0 * grad, rtol=1e-6, atol=1e-9)


def test_saturated_cost_run_keeps_the_input_in_its_box():
    cost = TanhSaturatedCost(np.eye(2), 1.0, [1.5])
    res = spring_learner(cost).run([1.0, -0.5], 20.0, n_samples=21)
    assert res.converged and np.max(np.abs(res.states[-1])) < 1e-2
    assert np.max(np.abs(res.inputs[res.t >= 10.0])) < 1.5  # no probing after t_probe
    x = np.random.default_rng(1).uniform(-3, 3, (50, 2))
    assert np.max(np.abs(res.policy(x))) < 1.5
    # the residual is the Hamiltonian with the saturated W(u)
    u = res.policy(x)
    dV = np.einsum("bln,l->bn", QuadraticBasis(2).jacobian(x), res.W)
    H = np.einsum("bn,bn->b", dV, SPRING.f(x) + np.einsum("bnm,bm->bn", SPRING.g(x), u))
    np.testing.assert_allclose(res.learner.hjb_residual(res.W, x),
                               H + cost.state_cost(x) + cost.input_cost(u), rtol=1e-12)


def test_tracker_form_policy_needs_the_time():
    B = np.array([[2.0, 0.0], [0.0, 1.6]])
    plant = ContinuousLinearSystem(LIN.A, B)
    cost = QuadraticCost(np.eye(2), np.eye(2))
    ref = (_xd, _xd_dot)
    res = CTSingleApproximator(plant, cost, QuadraticBasis(2)).run([0.5, -0.5], 2.0,
                                                                  reference=ref)
    with pytest.raises(InvalidParameterError, match="time t"):
        res.policy([0.0, 0.0])
    x, t = np.array([0.3, 0.1]), 1.3
    u_d = np.linalg.solve(B, _xd_dot(t) - LIN.A @ _xd(t))
    e = x - _xd(t)
    u_e = cost.greedy_control(B, QuadraticBasis(2).jacobian(e).T @ res.W)
    np.testing.assert_allclose(res.policy(x, t), u_d + u_e, rtol=1e-12)
    np.testing.assert_allclose(res.value(x, t), QuadraticBasis(2).value(res.W, e))
    pytest.importorskip("casadi")
    with pytest.raises(NotAvailableError, match="regulation form"):
        res.to_casadi()


def test_to_casadi_of_a_batch_is_refused_but_each_learner_has_one():
    pytest.importorskip("casadi")
    res = spring_learner().run(np.array([[1.0, -0.5], [0.5, 0.5]]), 1.0, n_samples=3)
    with pytest.raises(NotAvailableError, match="single learner"):
        res.to_casadi()
    one = spring_learner().run([0.5, 0.5], 1.0, n_samples=3)
    F = one.to_casadi()
    x = np.array([0.3, -0.7])
    np.testing.assert_allclose(np.asarray(F(x, 0.0), float).ravel(), one.policy(x), rtol=1e-12)
    np.testing.assert_allclose(one.policy(x), res.policy(np.array([x, x]))[1], rtol=1e-12)


def _xd(t):
    return np.array([np.sin(t), np.cos(t)])


def _xd_dot(t):
    return np.array([np.cos(t), -np.sin(t)])


def test_options_keywords_or_object():
    learner = spring_learner(alpha=20.0)
    assert learner.options.alpha == 20.0 and learner.options.dt == 0.01
    with pytest.raises(UnknownOptionError, match="alfa"):
        CTSingleApproximator(LIN, COST, QuadraticBasis(2), alfa=1.0)
    with pytest.raises(InvalidParameterError, match="mapping"):
        CTSingleApproximator(LIN, COST, QuadraticBasis(2), options={"alpha": 1.0})
    with pytest.raises(InvalidParameterError, match="t_probe"):
        CTSingleApproximatorOptions(t_probe=-1.0)
