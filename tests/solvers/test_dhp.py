"""DHP and GDHP (adpkit.solvers.dhp): the LQR forms against scipy's DARE on random stabilizable
plants written here, the identified-model path (an identifier that is the plant exactly), GDHP
with beta = 1 against HDP, the nonlinear offline example 2 against HDP's closed-loop cost, and
the error paths."""

import numpy as np
import pytest

import adpkit
from adpkit import Status
from adpkit.bases import PolynomialBasis, QuadraticBasis
from adpkit.costs.quadratic import QuadraticCost
from adpkit.errors import (
    InsufficientExcitationError,
    InvalidParameterError,
    NotStabilizingError,
    ShapeError,
    UnknownOptionError,
)
from adpkit.learners.identifier import NNIdentifier
from adpkit.mesh import grid_mesh
from adpkit.solvers.dhp import _CostateModel, _line_integral, dhp, dhp_online, gdhp
from adpkit.solvers.hdp import hdp
from adpkit.systems.base import numerical_jacobian
from adpkit.systems.jagannathan import DierksOfflineNonlinear
from tests.solvers.random_dt_lqr import random_dt_lqr

#: the issue's bound: the quadratic-critic forms reach the DARE to 1e-6 (relative, Frobenius)
DARE_TOL = 1e-6
SEEDS = (0, 1, 2)


def random_problem(seed: int, n: int = 3, m: int = 2):
    """:func:`tests.solvers.random_dt_lqr.random_dt_lqr`: the plant, the cost, the DARE."""
    A, B, Q, R, P, K, _ = random_dt_lqr(seed, n, m)
    return adpkit.DiscreteLinearSystem(A, B), QuadraticCost(Q, R), P, K


def rel(P, P_ref):
    return np.linalg.norm(P - P_ref) / np.linalg.norm(P_ref)


@pytest.mark.parametrize("seed", SEEDS)
def test_dhp_and_gdhp_lqr_forms_reach_the_dare(seed):
    system, cost, P, K = random_problem(seed)
    n = system.n_states
    lin = PolynomialBasis(n, (1,))
    X = grid_mesh(-1.0, 1.0, 3, n)
    d = dhp(system, cost, lin, lin, X)
    assert d.status is Status.SUCCESS, d.message
    assert rel(d.P, P) < DARE_TOL and rel(d.K, K) < DARE_TOL
    assert d.stats["costate_asymmetry"] < 1e-8
    assert d.stats["spectral_radius"] < 1.0
    for beta in (0.5,) if seed else (0.0, 0.5, 1.0):
        g = gdhp(system, cost, QuadraticBasis(n), lin, X, beta=beta)
        assert g.status is Status.SUCCESS, g.message
        assert rel(g.P, P) < DARE_TOL and rel(g.K, K) < DARE_TOL
    # the policy goes into simulate as it is; value is x^T P x
    x0 = np.random.default_rng(seed).uniform(-1, 1, (4, n))
    tr = adpkit.simulate(system, d.policy, x0, 5)
    np.testing.assert_allclose(tr.inputs[0], -x0 @ K.T, atol=1e-6 * np.abs(K).max())
    np.testing.assert_allclose(d.value(x0), np.einsum("bi,ij,bj->b", x0, P, x0),
                               rtol=1e-6)


def test_online_dhp_reaches_the_dare():
    """Per-sample DHP on measured transitions (the plant's step, the model's Jacobians)."""
    system, cost, P, K = random_problem(0)
    lin = PolynomialBasis(3, (1,))
    d = dhp_online(system, cost, lin, lin, rng=0)
    assert d.status is Status.SUCCESS, d.message
    assert rel(d.P, P) < DARE_TOL and rel(d.K, K) < DARE_TOL
    assert d.stats["n_samples"] == d.n_iter * 4 * lin.n_features
    with pytest.raises(InvalidParameterError, match="rng"):
        dhp_online(system, cost, lin, lin, rng=None)
    with pytest.raises(InvalidParameterError, match="DiscreteTimeSystem"):
        dhp_online(object(), cost, lin, lin, rng=0)


def test_dhp_on_an_identified_model_that_is_the_plant():
    """The identified-model path (x_next, g_hat and dF/dx from the identifier's basis): an
    identifier whose hidden layer is z itself and whose weights are [A B]^T is the plant
    exactly, so DHP on it must return the DARE too."""
    system, cost, P, _ = random_problem(7, n=2, m=1)
    ident = NNIdentifier(PolynomialBasis(3, (1,)), 2, 1)
    model = ident.model(np.vstack([system.A.T, system.B.T]))
    lin = PolynomialBasis(2, (1,))
    d = dhp(model, cost, lin, lin, grid_mesh(-1.0, 1.0, 5, 2))
    assert d.status is Status.SUCCESS, d.message
    assert d.stats["jacobian_method"] == "identifier basis (analytic)"
    assert rel(d.P, P) < DARE_TOL


def test_identifier_state_jacobian_against_central_differences():
    ident = NNIdentifier.random(2, 1, np.random.default_rng(3), n_hidden=8)
    W = np.random.default_rng(4).standard_normal((9, 2))
    model = ident.model(W)
    X = grid_mesh(-0.5, 0.5, 4, 2)
    U = np.linspace(-1, 1, len(X))[:, None]
    ref = numerical_jacobian(lambda x: model.x_next(x, U), X)
    np.testing.assert_allclose(_CostateModel(model).Fx(X, U), ref, atol=1e-8)


def test_line_integral_of_a_gradient_field_is_the_potential():
    """V(x) = int_0^1 grad V(s x) . x ds is exact for a polynomial V of degree <= 15."""
    basis = PolynomialBasis.even(2, 6)
    w = np.random.default_rng(5).standard_normal(basis.n_features)
    X = np.random.default_rng(6).uniform(-1, 1, (20, 2))
    V = _line_integral(lambda x: basis.value_gradient(w, x), X, np.zeros(2))
    np.testing.assert_allclose(V, basis(X) @ w, atol=1e-12)


EX2 = DierksOfflineNonlinear()
EX2_COST = QuadraticCost(np.eye(2), 1.0)


def ex2_cost(policy, x0s):
    return float(adpkit.simulate(EX2, policy, x0s, 100, EX2_COST).require_costs()[1].mean())


def test_gdhp_with_beta_one_is_hdp():
    """beta = 1 drops the costate targets: the iteration is HDP's (same minimization, same
    least squares), so the weights agree to rounding."""
    X = grid_mesh(-0.5, 0.5, 7, 2)
    crit, act = PolynomialBasis.even(2, 4), PolynomialBasis.odd(2, 3)
    h = hdp(EX2, EX2_COST, crit, act, X, u_bounds=(-1.5, 1.5), max_iter=8, throw=False)
    g = gdhp(EX2, EX2_COST, crit, act, X, u_bounds=(-1.5, 1.5), max_iter=8, beta=1.0,
             throw=False)
    assert g.n_iter == h.n_iter == 8
    np.testing.assert_allclose(g.W_V, h.W_V, atol=1e-12)
    np.testing.assert_allclose(g.W_A, h.W_A, atol=1e-12)


def test_dhp_and_gdhp_on_offline_example2_reach_hdp_cost():
    """Offline example 2 (Dierks et al. 2009; the known f, g): DHP (odd costate critic, the
    gradient of HDP's even critic) and GDHP (beta = 0.5) within 1 % of HDP's closed-loop cost
    from 20 random initial states (the issue's bound)."""
    X = grid_mesh(-0.5, 0.5, 7, 2)
    x0s = np.random.default_rng(0).uniform(-0.5, 0.5, (20, 2))
    h = hdp(EX2, EX2_COST, PolynomialBasis.even(2, 6), PolynomialBasis.odd(2, 5), X,
            u_bounds=(-1.5, 1.5))
    d = dhp(EX2, EX2_COST, PolynomialBasis.odd(2, 5), PolynomialBasis.odd(2, 5), X,
            u_bounds=(-1.5, 1.5))
    assert h.converged and d.status is Status.SUCCESS, d.message
    J_h = ex2_cost(h.policy, x0s)
    assert abs(ex2_cost(d.policy, x0s) / J_h - 1.0) < 0.01
    g = gdhp(EX2, EX2_COST, PolynomialBasis.even(2, 6), PolynomialBasis.odd(2, 5), X,
             u_bounds=(-1.5, 1.5), beta=0.5)
    assert g.status is Status.SUCCESS, g.message
    assert abs(ex2_cost(g.policy, x0s) / J_h - 1.0) < 0.01


# ------------------------------------------------------------------------------ errors
LIN2 = PolynomialBasis(2, (1,))
SYS2 = adpkit.DiscreteLinearSystem([[0.3, -0.8], [0.8, 1.8]], [[0.0], [-1.0]])


def test_bad_inputs_raise_clear_errors():
    X = grid_mesh(-0.5, 0.5, 3, 2)
    with pytest.raises(InvalidParameterError, match="equilibrium"):
        dhp(SYS2, EX2_COST, LIN2, LIN2, X + 1.0)
    with pytest.raises(ShapeError, match="critic_basis"):
        dhp(SYS2, EX2_COST, PolynomialBasis(3, (1,)), LIN2, X)
    with pytest.raises(ShapeError, match="W_L0"):
        dhp(SYS2, EX2_COST, LIN2, LIN2, X, W_L0=np.zeros(3))
    with pytest.raises(UnknownOptionError):
        dhp(SYS2, EX2_COST, LIN2, LIN2, X, not_an_option=1)
    with pytest.raises(InvalidParameterError, match="cost"):
        dhp(SYS2, object(), LIN2, LIN2, X)
    with pytest.raises(InvalidParameterError, match="model"):
        dhp(object(), EX2_COST, LIN2, LIN2, X)
    for beta in (-0.1, 1.5, float("nan")):
        with pytest.raises(InvalidParameterError, match="beta"):
            gdhp(SYS2, EX2_COST, QuadraticBasis(2), LIN2, X, beta=beta)


def test_rank_deficient_training_states():
    X = np.array([[0.0, 0.0], [0.1, 0.1], [-0.2, -0.2]])  # on a line: rank 1 < 2
    with pytest.raises(InsufficientExcitationError, match="rank 1"):
        dhp(SYS2, EX2_COST, LIN2, LIN2, X)
    res = dhp(SYS2, EX2_COST, LIN2, LIN2, X, throw=False)
    assert res.status is Status.NOT_EXCITED
    # beta = 0 cannot determine a constant feature of the value critic
    with_const = PolynomialBasis(2, (0, 2))
    with pytest.raises(InsufficientExcitationError, match="constant"):
        gdhp(SYS2, EX2_COST, with_const, LIN2, grid_mesh(-0.5, 0.5, 3, 2), beta=0.0)


def test_undetectable_problem_is_not_stabilizing():
    """VI from V_0 = 0 on A = diag(2, 0.5), B = [1; 1], Q = diag(0, 1): the unstable mode costs
    nothing, so the converged gain ignores it; DHP must not call that SUCCESS."""
    system = adpkit.DiscreteLinearSystem(np.diag([2.0, 0.5]), [[1.0], [1.0]])
    cost = QuadraticCost(np.diag([0.0, 1.0]), 1.0)
    X = grid_mesh(-1.0, 1.0, 3, 2)
    with pytest.raises(NotStabilizingError, match="spectral radius 2 "):
        dhp(system, cost, LIN2, LIN2, X)
    res = dhp(system, cost, LIN2, LIN2, X, throw=False)
    assert res.status is Status.NOT_STABILIZING and abs(res.stats["spectral_radius"] - 2) < 1e-9
