"""Finite-horizon NN least-squares HJB/HJI solver: Riccati DE oracle (C2), tensor vs per-point
right-hand side, constrained inputs (C4), HJI saddle point (C5), residuals and bad input."""

import pickle
from dataclasses import dataclass

import numpy as np
import pytest

import adpkit
from adpkit import Status
from adpkit.bases import PolynomialBasis, QuadraticBasis
from adpkit.costs import QuadraticCost, TanhSaturatedCost
from adpkit.errors import (
    BackwardEscapeError,
    DivergenceError,
    InsufficientExcitationError,
    InvalidParameterError,
    NotAvailableError,
    ShapeError,
    UnknownOptionError,
)
from adpkit.mesh import grid_mesh, random_mesh
from adpkit.oracles.finite_horizon import riccati_de
from adpkit.simulate import simulate_ct
from adpkit.solvers.finite_horizon import (
    FiniteHorizonOptions,
    TerminalProjectionWarning,
    hji_hamiltonian,
    solve_finite_horizon,
)
from adpkit.systems.base import ContinuousTimeSystem
from adpkit.systems.linear import ContinuousLinearSystem
from adpkit.systems.rtac import RTAC

A_S104 = np.array([[2.0, 3.0], [5.0, 6.0]])
B_S104 = np.diag([1.0, 2.0])
TIGHT = FiniteHorizonOptions(method="DOP853", rtol=1e-12, atol=1e-12)


@dataclass(frozen=True)
class _Chained(ContinuousTimeSystem):
    """xdot1 = u1, xdot2 = u2, xdot3 = x1 u2 (S1-05), a test double of the experiment's system."""

    n_states: int = 3
    n_inputs: int = 2

    def f(self, x):
        return np.zeros_like(np.asarray(x, dtype=float))

    def g(self, x):
        x = np.asarray(x, dtype=float)
        G = np.zeros(x.shape[:-1] + (3, 2))
        G[..., 0, 0] = G[..., 1, 1] = 1.0
        G[..., 2, 1] = x[..., 0]
        return G


CHAINED_BASIS = PolynomialBasis(3, (2, 4))


@pytest.mark.parametrize("rhs", ["tensor", "points"])
def test_C2_quadratic_basis_equals_riccati_de(rhs):
    system = ContinuousLinearSystem(A_S104, B_S104)
    basis = QuadraticBasis(2)
    res = solve_finite_horizon(system, QuadraticCost(np.eye(2), np.eye(2)), basis,
                               grid_mesh(-1, 1, 5, 2), 10.0,
                               options=FiniteHorizonOptions(rhs=rhs, method="DOP853",
                                                            rtol=1e-12, atol=1e-12))
    oracle = riccati_de(A_S104, B_S104, np.eye(2), np.eye(2), 10.0)
    ts = np.linspace(0.0, 10.0, 41)
    err = max(np.max(np.abs(res.weights_at(t) - basis.weights_from_P(oracle(t)))) for t in ts)
    assert err < 1e-8
    for t, printed in {0.0: [3.1610, 5.6467, 3.6777], 9.5: [2.6733, 5.4665, 3.6106],
                       9.9: [0.1453, 0.1492, 0.2053]}.items():
        np.testing.assert_allclose(res.weights_at(t), printed, atol=6e-5)
    # exact basis: HJB residual on held-out states is at rounding level
    assert res.stats["hjb_residual_max"] < 1e-8
    assert res.stats["projection_residual"] == 0.0


def test_terminal_matrix_and_random_mesh_match_riccati(rng):
    system = ContinuousLinearSystem(A_S104, B_S104)
    basis = QuadraticBasis(2)
    S = 10 * np.eye(2)
    res = solve_finite_horizon(system, QuadraticCost(np.eye(2), np.eye(2)), basis,
                               random_mesh(-1, 1, 30, rng, 2), 10.0, terminal_cost=S,
                               options=TIGHT)
    oracle = riccati_de(A_S104, B_S104, np.eye(2), np.eye(2), 10.0, terminal_weight=S)
    for t in (0.0, 5.0, 9.7, 10.0):
        np.testing.assert_allclose(res.weights_at(t), basis.weights_from_P(oracle(t)), atol=1e-8)
    # the NN feedback is the Riccati feedback, so its closed-loop cost is x0^T P(0) x0
    x0 = np.array([2.0, 2.0])
    cost = QuadraticCost(np.eye(2), np.eye(2))
    traj = simulate_ct(system, res.policy, x0, 10.0, cost, rtol=1e-10, atol=1e-12)
    J = traj.accumulated_cost + traj.states[-1] @ S @ traj.states[-1]
    assert J == pytest.approx(oracle.cost(x0), rel=1e-6)


def test_hji_quadratic_basis_equals_game_riccati_de():
    A, B, E = RTAC().linearization()
    Q = np.diag([1.0, 0.1, 0.1, 0.1])
    system = ContinuousLinearSystem(A, B, E)
    basis = QuadraticBasis(4)
    res = solve_finite_horizon(system, QuadraticCost(Q, np.eye(1)), basis,
                               grid_mesh(-1, 1, 3, 4), 20.0, gamma=10.0, options=TIGHT)
    oracle = riccati_de(A, B, Q, np.eye(1), 20.0, E=E, gamma=10.0)
    for t in (0.0, 10.0, 19.0):
        np.testing.assert_allclose(res.weights_at(t), basis.weights_from_P(oracle(t)), atol=1e-8)
    x = np.array([0.3, -0.2, 0.5, 0.1])
    np.testing.assert_allclose(res.policy(x, 0.0), -oracle.gain(0.0) @ x, atol=1e-8)
    np.testing.assert_allclose(res.disturbance(x, 0.0), oracle.disturbance_gain(0.0) @ x,
                               atol=1e-8)


@pytest.mark.parametrize("gamma", [None, 3.0])
def test_tensor_rhs_equals_points_rhs(gamma, rng):
    if gamma is None:
        system, basis, L = _Chained(), CHAINED_BASIS, 21
        cost = QuadraticCost(np.eye(3), np.diag([1.0, 2.0]))
        mesh = grid_mesh(-1, 1, 7, 3)
    else:
        system, basis, L = RTAC(), PolynomialBasis(4, (2, 4)), 45
        cost = QuadraticCost(np.diag([1.0, 0.1, 0.1, 0.1]), np.eye(1))
        mesh = random_mesh(-1, 1, 400, rng, 4)
    res = solve_finite_horizon(system, cost, basis, mesh, 0.5, gamma=gamma,
                               options=FiniteHorizonOptions(n_validation=0))
    prob = res.problem
    prob.build_tensor()
    for _ in range(5):
        w = rng.standard_normal(L)
        a, b = prob.rhs_tensor(0.0, w), prob.rhs_points(0.0, w)
        np.testing.assert_allclose(a, b, rtol=1e-10, atol=1e-11 * np.abs(b).max())
    # naive loop over mesh points of eq. (17) with C(w)_i = w^T M(x_i) w
    w = rng.standard_normal(L)
    rows = []
    for x in mesh:
        J, g = basis.jacobian(x), system.g(x)
        N = 0.25 * g @ np.linalg.solve(cost.R, g.T)
        if gamma is not None:
            k = system.k(x)
            N = N - k @ k.T / (4 * gamma**2)
        rows.append(-(J @ system.f(x)) @ w + w @ (J @ N @ J.T) @ w - cost.state_cost(x))
    naive = np.linalg.lstsq(basis(mesh), np.array(rows), rcond=None)[0]
    np.testing.assert_allclose(prob.rhs_points(0.0, w), naive, rtol=1e-9, atol=1e-12)


def test_chained_short_horizon_integrates_and_long_horizon_escapes():
    cost = QuadraticCost(np.eye(3), np.eye(2))
    mesh = grid_mesh(-1, 1, 9, 3)
    res = solve_finite_horizon(_Chained(), cost, CHAINED_BASIS, mesh, 3.0)
    assert res.weights.shape == (201, 21) and np.all(np.isfinite(res.weights))
    assert 0 < res.stats["hjb_residual_rms"] < np.inf
    # seed-spec S1-05 "lesson from trials": Q = x^T x, R = I, phi = 0, 9^3 mesh, tf = 30 escapes
    with pytest.raises(BackwardEscapeError, match=r"at t = [0-9.]+ .*mesh.*basis.*horizon"):
        solve_finite_horizon(_Chained(), cost, CHAINED_BASIS, mesh, 30.0)


def test_constrained_controls_never_exceed_bounds(rng):
    A = np.array([[2.0, 1.0, 1.0], [1.0, -1.0, 0.0], [0.0, 0.0, 1.0]])
    B = np.array([[0.0, 0.0], [0.0, 1.0], [1.0, 0.0]])
    bounds = np.array([5.0, 20.0])
    cost = TanhSaturatedCost(np.eye(3), np.eye(2), bounds)
    basis = QuadraticBasis(3, "squares_first")
    res = solve_finite_horizon(ContinuousLinearSystem(A, B), cost, basis,
                               grid_mesh(-0.5, 0.5, 5, 3), 30.0, throw=False)
    assert res.rhs == "points"
    # saturation is active over most of [-0.5, 0.5]^3, where a quadratic V cannot fit the
    # saturated value (the cheng2007_constrained_linear3 reproduction measured NLP gaps of 8 %
    # median, 21 % max there): the residual check reports it, the bounds still hold
    assert res.status is Status.INACCURATE and res.stats["hjb_residual_relative"] > 1
    x = rng.uniform(-50, 50, size=(500, 3))
    for t in (0.0, 15.0, 29.9):
        u = res.policy(x, t)
        assert np.all(np.abs(u) <= bounds)  # tanh rounds to exactly 1 far out
        if t < 20:  # (near tf the weights -> w(tf) = 0 and nothing saturates)
            assert np.max(np.abs(u[:, 1])) > 0.99 * bounds[1]  # saturation reached far out
    with pytest.raises(InvalidParameterError, match="tensor"):
        solve_finite_horizon(ContinuousLinearSystem(A, B), cost, QuadraticBasis(3),
                             grid_mesh(-0.5, 0.5, 5, 3), 1.0,
                             options=FiniteHorizonOptions(rhs="tensor"))


def test_wide_bounds_recover_riccati():
    # W(u) -> u^T R u as the bounds grow, so the constrained ODE tends to the Riccati DE
    system = ContinuousLinearSystem(A_S104, B_S104)
    basis = QuadraticBasis(2)
    cost = TanhSaturatedCost(np.eye(2), np.eye(2), [1e4, 1e4])
    res = solve_finite_horizon(system, cost, basis, grid_mesh(-1, 1, 5, 2), 10.0, options=TIGHT)
    oracle = riccati_de(A_S104, B_S104, np.eye(2), np.eye(2), 10.0)
    np.testing.assert_allclose(res.weights_at(0.0), basis.weights_from_P(oracle(0.0)), rtol=1e-5)


def test_C5_hji_hamiltonian_saddle_point(rng):
    system = RTAC()
    cost = QuadraticCost(np.diag([1.0, 0.1, 0.1, 0.1]), np.array([[0.7]]))
    x = rng.uniform(-2, 2, size=(50, 4))
    p = rng.standard_normal((50, 4)) * 3
    direct, via = hji_hamiltonian(system, cost, x, p, gamma=10.0)
    np.testing.assert_allclose(direct, via, rtol=0, atol=1e-12 * max(1, np.abs(direct).max()))
    # u* minimizes and d* maximizes H: perturbations move H the right way
    g, k = system.g(x), system.k(x)
    u = cost.greedy_control(g, p)
    d = np.einsum("...nq,...n->...q", k, p) / 200.0

    def H(uu, dd):
        return (np.einsum("...n,...n->...", p, system.xdot(x, uu, dd)) + cost.state_cost(x)
                + cost.input_cost(uu) - 100.0 * np.sum(dd * dd, axis=-1))

    assert np.all(H(u + 0.1, d) >= direct) and np.all(H(u, d + 0.1) <= direct)


def test_terminal_cost_not_representable():
    system = ContinuousLinearSystem(A_S104, B_S104)
    cost = QuadraticCost(np.eye(2), np.eye(2))
    mesh = grid_mesh(-1, 1, 7, 2)

    def phi(x):
        return x[:, 0] ** 4

    with pytest.warns(TerminalProjectionWarning, match="projection residual"):
        res = solve_finite_horizon(system, cost, QuadraticBasis(2), mesh, 1.0, terminal_cost=phi,
                                   throw=False)
    assert res.stats["projection_residual"] > 0.05
    # and the quadratic V_L of this quartic phi goes negative on the mesh: the sign check says so
    assert res.status is Status.INACCURATE and res.stats["sign_check"] == "failed"
    with pytest.raises(InvalidParameterError, match="not representable"):
        solve_finite_horizon(system, cost, QuadraticBasis(2), mesh, 1.0, terminal_cost=phi,
                             options=FiniteHorizonOptions(on_unrepresentable="raise"))
    # representable phi: residual at rounding level and w(tf) exact
    res = solve_finite_horizon(system, cost, QuadraticBasis(2), mesh, 1.0,
                               terminal_cost=lambda x: 3 * x[:, 0] ** 2 + x[:, 0] * x[:, 1])
    assert res.stats["projection_residual"] < 1e-12
    np.testing.assert_allclose(res.terminal_weights, [3.0, 1.0, 0.0], atol=1e-12)
    with pytest.raises(ShapeError):
        solve_finite_horizon(system, cost, QuadraticBasis(2), mesh, 1.0,
                             terminal_cost=lambda x: x)


def test_bad_input():
    system = ContinuousLinearSystem(A_S104, B_S104)
    cost = QuadraticCost(np.eye(2), np.eye(2))
    with pytest.raises(InsufficientExcitationError, match="mesh"):
        solve_finite_horizon(system, cost, QuadraticBasis(2), np.array([[1.0, 0.0], [2.0, 0.0],
                                                                      [3.0, 0.0]]), 1.0)
    with pytest.raises(ShapeError):
        solve_finite_horizon(system, cost, QuadraticBasis(2), np.zeros((9, 3)), 1.0)
    with pytest.raises(InvalidParameterError, match="disturbance"):
        solve_finite_horizon(system, cost, QuadraticBasis(2), grid_mesh(-1, 1, 3, 2), 1.0,
                             gamma=5.0)
    with pytest.raises(ShapeError):
        solve_finite_horizon(system, QuadraticCost(np.eye(3), np.eye(2)), QuadraticBasis(2),
                             grid_mesh(-1, 1, 3, 2), 1.0)
    with pytest.raises(InvalidParameterError):
        grid_mesh([1, 1], [0, 2], 3)
    with pytest.raises(InvalidParameterError):
        FiniteHorizonOptions(rtol=-1.0)


def test_random_mesh_deterministic():
    a = random_mesh(-1, 1, 20, np.random.default_rng(3), 3)
    b = random_mesh(-1, 1, 20, np.random.default_rng(3), 3)
    np.testing.assert_array_equal(a, b)
    assert a.shape == (20, 3) and np.all(np.abs(a) <= 1)


# ----------------------------------------------------------------------------- fast feedback
@pytest.mark.parametrize("method", ["RK45", "DOP853", "LSODA"])
@pytest.mark.parametrize("bounded", [False, True])
def test_fast_feedback_equals_control(method, bounded, rng):
    Q, R = np.eye(3), np.diag([1.0, 2.0])
    cost = TanhSaturatedCost(Q, R, [1.0, 2.0]) if bounded else QuadraticCost(Q, R)
    res = solve_finite_horizon(_Chained(), cost, CHAINED_BASIS, grid_mesh(-0.6, 0.6, 7, 3), 3.0,
                               options=FiniteHorizonOptions(method=method, n_validation=0))
    ff = res.fast_feedback
    assert ff.polynomial and ff is res.fast_feedback  # built once
    # the piecewise polynomials reproduce the dense output (LSODA: order-12 fit, 1e-12)
    tol = 1e-12 if method == "LSODA" else 1e-13
    assert ff.interpolation_error < tol
    X = rng.uniform(-1.0, 1.0, size=(60, 3))
    T = rng.uniform(-0.2, 3.2, size=60)  # outside [t0, tf]: clipped, as control() does
    T[:3] = [0.0, 3.0, float(res.weight_history.breaks[5])]  # the ends and a step boundary
    ref = np.stack([res.policy(x, t) for x, t in zip(X, T, strict=True)])
    scale = np.abs(ref).max()
    single = np.stack([ff(x, t) for x, t in zip(X, T, strict=True)])
    np.testing.assert_allclose(single, ref, rtol=0, atol=tol * 10 * scale)
    np.testing.assert_allclose(ff(X, T), ref, rtol=0, atol=tol * 10 * scale)  # per-state times
    np.testing.assert_allclose(ff(X.reshape(6, 10, 3), 1.7), res.policy(X, 1.7).reshape(6, 10, 2),
                               rtol=0, atol=tol * 10 * scale)  # batch, shared time
    np.testing.assert_allclose(ff.weights(T[:5]), np.stack([res.weights_at(t) for t in T[:5]]),
                               rtol=0, atol=tol * 10 * np.abs(res.weights).max())
    np.testing.assert_allclose(ff.value_gradient(X, 0.4), res.value_gradient(X, 0.4), rtol=0,
                               atol=tol * 10 * np.abs(res.value_gradient(X, 0.4)).max())
    if bounded:
        assert np.all(np.abs(ff(X * 50, 0.0)) <= [1.0, 2.0])
    with pytest.raises(ShapeError):
        ff(np.zeros(2), 0.0)


def test_fast_feedback_generic_basis_and_closed_loop(rng):
    # a non-polynomial basis takes the interpolated w(t) with basis.jacobian
    from adpkit.bases import GaussianRBFBasis

    system = ContinuousLinearSystem(A_S104, B_S104)
    cost = QuadraticCost(np.eye(2), np.eye(2))
    basis = GaussianRBFBasis.grid([-1, -1], [1, 1], 4)
    res = solve_finite_horizon(system, cost, basis, grid_mesh(-1, 1, 9, 2), 0.5,
                               options=FiniteHorizonOptions(n_validation=0), throw=False)
    # 16 Gaussians (no V(0) = 0 structure) fit this V badly: negative values on the mesh
    assert res.status is Status.INACCURATE and res.stats["sign_check"] == "failed"
    ff = res.fast_feedback
    assert not ff.polynomial
    X = rng.uniform(-1, 1, size=(20, 2))
    ref = np.stack([res.policy(x, 0.3) for x in X])
    np.testing.assert_allclose(ff(X, 0.3), ref, rtol=0, atol=1e-13 * np.abs(ref).max())
    np.testing.assert_allclose(ff(X[0], 0.3), ref[0], rtol=0, atol=1e-13 * np.abs(ref).max())
    # the closed-loop cost does not depend on which evaluator the simulation calls
    chained = solve_finite_horizon(_Chained(), QuadraticCost(np.eye(3), np.eye(2)), CHAINED_BASIS,
                                   grid_mesh(-0.6, 0.6, 7, 3), 3.0,
                                   options=FiniteHorizonOptions(n_validation=0))
    X0 = rng.uniform(-0.5, 0.5, size=(4, 3))
    J_fast, _ = chained.closed_loop_cost(X0, fast=True)
    J_slow, _ = chained.closed_loop_cost(X0)
    np.testing.assert_allclose(J_fast, J_slow, rtol=1e-9)


# ----------------------------------------------------------------------------- issue 8 contract
@dataclass(frozen=True)
class _VanDerPol(ContinuousTimeSystem):
    """xdot1 = x2, xdot2 = -x1 + mu (1 - x1^2) x2 + u, written here (not adpkit's)."""

    mu: float = 0.5
    n_states: int = 2
    n_inputs: int = 1

    def f(self, x):
        x = np.asarray(x, dtype=float)
        x1, x2 = x[..., 0], x[..., 1]
        return np.stack([x2, -x1 + self.mu * (1 - x1**2) * x2], axis=-1)

    def g(self, x):
        x = np.asarray(x, dtype=float)
        return np.broadcast_to(np.array([[0.0], [1.0]]), x.shape[:-1] + (2, 1))


VDP_X0 = np.array([[0.8, -0.5], [-0.6, 0.6]])  # inside the mesh box [-1, 1]^2


def _vdp_linearization(mu):
    return np.array([[0.0, 1.0], [-1.0, mu]]), np.array([[0.0], [1.0]])


def test_van_der_pol_mu0_is_the_riccati_de():
    """mu = 0 is a linear plant: the quadratic part of the weights is the Riccati DE exactly,
    the quartic weights vanish, and simulate_ct with result.policy costs x0^T P(0) x0."""
    system = _VanDerPol(mu=0.0)
    cost = QuadraticCost(np.eye(2), np.eye(1))
    basis = PolynomialBasis(2, (2, 4))
    res = solve_finite_horizon(system, cost, basis, grid_mesh(-1, 1, 9, 2), 5.0, options=TIGHT)
    assert res.status is Status.SUCCESS and res.converged
    A, B = _vdp_linearization(0.0)
    oracle = riccati_de(A, B, np.eye(2), np.eye(1), 5.0)
    quad = [i for i, e in enumerate(basis.exponents) if sum(e) == 2]
    quart = [i for i, e in enumerate(basis.exponents) if sum(e) == 4]
    for t in (0.0, 2.5, 4.9):
        w = res.weights_at(t)
        np.testing.assert_allclose(w[quad], QuadraticBasis(2).weights_from_P(oracle(t)),
                                   atol=1e-8)
        np.testing.assert_allclose(w[quart], 0.0, atol=1e-8)
    traj = simulate_ct(system, res.policy, VDP_X0, 5.0, cost, rtol=1e-10, atol=1e-12)
    np.testing.assert_allclose(traj.accumulated_cost, oracle.cost(VDP_X0), rtol=1e-6)


@pytest.mark.parametrize("bounded", [False, True])
def test_van_der_pol_beats_the_linearized_feedback(bounded):
    """mu = 0.5: the NN feedback through simulate_ct costs less than the finite-horizon LQ
    feedback of the linearization (saturated the same way when bounded); unbounded, its cost
    agrees with the predicted value V(x0, t0)."""
    system = _VanDerPol(mu=0.5)
    cost = (TanhSaturatedCost(np.eye(2), np.eye(1), [1.0]) if bounded
            else QuadraticCost(np.eye(2), np.eye(1)))
    res = solve_finite_horizon(system, cost, PolynomialBasis(2, (2, 4)), grid_mesh(-1, 1, 9, 2),
                               5.0)
    assert res.status is Status.SUCCESS
    assert res.rhs == ("points" if bounded else "tensor")
    assert res.stats["hjb_residual_relative"] < 0.1
    traj = simulate_ct(system, res.policy, VDP_X0, 5.0, cost)
    A, B = _vdp_linearization(0.5)
    lq = riccati_de(A, B, np.eye(2), np.eye(1), 5.0)

    def lq_policy(x, t):
        u = -x @ lq.gain(t).T
        return np.tanh(u) if bounded else u

    lq_traj = simulate_ct(system, lq_policy, VDP_X0, 5.0, cost)
    assert np.all(traj.accumulated_cost < lq_traj.accumulated_cost)
    if bounded:
        assert np.all(np.abs(traj.inputs) <= 1.0)
    else:  # the degree-4 basis fits this V well (measured 7e-4); the tanh W(u) less so
        np.testing.assert_allclose(traj.accumulated_cost, res.value(VDP_X0, 0.0), rtol=1e-2)


def test_options_and_keywords():
    system = ContinuousLinearSystem(A_S104, B_S104)
    cost = QuadraticCost(np.eye(2), np.eye(2))
    mesh = grid_mesh(-1, 1, 5, 2)
    a = solve_finite_horizon(system, cost, QuadraticBasis(2), mesh, 1.0, options=TIGHT)
    b = solve_finite_horizon(system, cost, QuadraticBasis(2), mesh, 1.0, method="DOP853",
                             rtol=1e-12, atol=1e-12)
    np.testing.assert_array_equal(a.weights, b.weights)
    c = solve_finite_horizon(system, cost, QuadraticBasis(2), mesh, 1.0, options=TIGHT,
                             n_samples=11)
    assert c.t.shape == (11,)
    with pytest.raises(UnknownOptionError, match="rcond"):
        solve_finite_horizon(system, cost, QuadraticBasis(2), mesh, 1.0, rcond=1e-3)
    with pytest.raises(InvalidParameterError, match="options"):
        solve_finite_horizon(system, cost, QuadraticBasis(2), mesh, 1.0, options={"rtol": 1e-9})
    for bad in ({"n_samples": 1}, {"escape_bound": 0.0}, {"rank_rtol": 0.0},
                {"method": "Euler"}, {"n_validation": -1}):
        with pytest.raises(InvalidParameterError, match=next(iter(bad))):
            FiniteHorizonOptions(**bad)


def test_rank_rtol_is_the_mesh_rank_rule():
    """x1 x2 nearly vanishes on this mesh (|x2| <= 1e-7): rank 3 at the default cut-off 1e-10
    of the equilibrated A, refused when the cut-off is raised above its singular value."""
    system = ContinuousLinearSystem(A_S104, B_S104)
    cost = QuadraticCost(np.eye(2), np.eye(2))
    rng = np.random.default_rng(0)
    mesh = np.column_stack([rng.uniform(-1, 1, 40), 1e-7 * rng.uniform(-1, 1, 40)])
    res = solve_finite_horizon(system, cost, QuadraticBasis(2), mesh, 0.1, n_validation=0)
    assert res.status is Status.SUCCESS and res.stats["mesh_condition"] > 1.0
    with pytest.raises(InsufficientExcitationError, match="mesh"):
        solve_finite_horizon(system, cost, QuadraticBasis(2), mesh, 0.1, n_validation=0,
                             rank_rtol=0.5)


def test_escape_throw_false_returns_the_partial_solution():
    cost = QuadraticCost(np.eye(3), np.eye(2))
    mesh = grid_mesh(-1, 1, 9, 3)
    res = solve_finite_horizon(_Chained(), cost, CHAINED_BASIS, mesh, 30.0, n_validation=0,
                               throw=False)
    assert res.status is Status.ESCAPED and not res.converged
    t_esc = res.stats["escape_time"]
    assert 0.0 < t_esc < 30.0 and f"at t = {t_esc:.6g}" in res.message
    assert res.t0 == pytest.approx(t_esc) and res.t_final == 30.0
    assert np.all(np.diff(res.t) > 0) and res.weights.shape == (res.t.size, 21)
    np.testing.assert_allclose(res.weights_at(30.0), res.terminal_weights, atol=1e-12)
    assert np.isfinite(res.weights).all()
    with pytest.raises(BackwardEscapeError, match=f"at t = {t_esc:.6g}"):
        solve_finite_horizon(_Chained(), cost, CHAINED_BASIS, mesh, 30.0, n_validation=0)


@dataclass(frozen=True)
class _NaNPlant(ContinuousTimeSystem):
    """f is NaN away from x1 = 0: bad data on the mesh, not growth."""

    n_states: int = 2
    n_inputs: int = 1

    def f(self, x):
        x = np.asarray(x, dtype=float)
        with np.errstate(invalid="ignore", divide="ignore"):
            return np.stack([x[..., 1], np.log(-np.abs(x[..., 0]))], axis=-1)

    def g(self, x):
        x = np.asarray(x, dtype=float)
        return np.broadcast_to(np.array([[0.0], [1.0]]), x.shape[:-1] + (2, 1))


def test_nan_in_the_problem_is_diverged():
    cost = QuadraticCost(np.eye(2), np.eye(1))
    res = solve_finite_horizon(_NaNPlant(), cost, QuadraticBasis(2), grid_mesh(-1, 1, 5, 2), 1.0,
                               throw=False)
    assert res.status is Status.DIVERGED and "NaN" in res.message
    with pytest.raises(DivergenceError, match="NaN"):
        solve_finite_horizon(_NaNPlant(), cost, QuadraticBasis(2), grid_mesh(-1, 1, 5, 2), 1.0)


def test_policy_needs_the_time_and_solution_round_trips(tmp_path):
    system = ContinuousLinearSystem(A_S104, B_S104)
    cost = QuadraticCost(np.eye(2), np.eye(2))
    res = solve_finite_horizon(system, cost, QuadraticBasis(2), grid_mesh(-1, 1, 5, 2), 1.0,
                               terminal_cost=np.eye(2))
    x = np.array([[0.3, -0.1], [0.2, 0.4]])
    with pytest.raises(InvalidParameterError, match="needs the time"):
        res.policy(x)
    with pytest.raises(InvalidParameterError, match="needs the time"):
        res.value(x)
    for again in (pickle.loads(pickle.dumps(res)), _save_load(res, tmp_path)):
        np.testing.assert_array_equal(again.policy(x, 0.4), res.policy(x, 0.4))
        np.testing.assert_array_equal(again.value(x, 0.4), res.value(x, 0.4))
        J, _ = again.closed_loop_cost(x)
        np.testing.assert_array_equal(J, res.closed_loop_cost(x)[0])


def _save_load(res, tmp_path):
    path = tmp_path / "fh.npz"
    res.save(path)
    return adpkit.load(path)


def test_to_casadi_matches_the_policy_and_refuses_untraceable_g():
    pytest.importorskip("casadi")
    system = _VanDerPol(mu=0.5)
    for cost in (QuadraticCost(np.eye(2), np.eye(1)),
                 TanhSaturatedCost(np.eye(2), np.eye(1), [1.0])):
        res = solve_finite_horizon(system, cost, PolynomialBasis(2, (2, 4)),
                                   grid_mesh(-1, 1, 7, 2), 2.0, n_validation=0)
        F = res.to_casadi()
        breaks = res.weight_history.breaks
        for x, t in zip(VDP_X0, (0.0, float(breaks[3]), 1.234, 2.0, 5.0), strict=False):
            np.testing.assert_allclose(np.asarray(F(x, t), float).ravel(), res.policy(x, t),
                                       rtol=1e-10, atol=1e-12)
    # _Chained.g writes into a float array: it cannot be traced
    chained = solve_finite_horizon(_Chained(), QuadraticCost(np.eye(3), np.eye(2)),
                                   CHAINED_BASIS, grid_mesh(-0.6, 0.6, 5, 3), 0.5, n_validation=0)
    with pytest.raises(NotAvailableError, match="_Chained.g"):
        chained.to_casadi()
