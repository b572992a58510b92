"""Direct NLP reference (CasADi + IPOPT) vs the Riccati differential equation and re-simulation."""

import sys

import numpy as np
import pytest
from scipy.integrate import solve_ivp

from adpkit.costs.quadratic import QuadraticCost
from adpkit.costs.saturated import TanhSaturatedCost
from adpkit.errors import InvalidParameterError, MissingDependencyError, ShapeError
from adpkit.systems.base import ContinuousTimeSystem
from adpkit.systems.linear import ContinuousLinearSystem
from adpkit.systems.rtac import RTAC

ca = pytest.importorskip("casadi", reason="casadi (the 'bench' extra) is not installed")

from adpkit.oracles.nlp import solve_ocp_nlp  # noqa: E402

A = np.array([[0.0, 1.0], [-1.0, 0.5]])  # open-loop unstable oscillator
B = np.array([[0.0], [1.0]])
Q = np.diag([1.0, 0.5])
R = np.array([[1.0]])
S = 5.0 * np.eye(2)
TF = 2.0
X0 = np.array([1.0, -0.5])


def rde_cost(A, B, Q, R, S, tf, x0):
    """x0^T P(0) x0, the Riccati DE -Pdot = A^T P + P A + Q - P B R^-1 B^T P, P(tf) = S."""
    n = A.shape[0]

    def rhs(t, p):
        P = p.reshape(n, n)
        return -(A.T @ P + P @ A + Q - P @ B @ np.linalg.solve(R, B.T @ P)).ravel()

    sol = solve_ivp(rhs, [tf, 0.0], S.ravel(), method="DOP853", rtol=1e-12, atol=1e-12)
    P0 = sol.y[:, -1].reshape(n, n)
    return float(x0 @ P0 @ x0)


@pytest.fixture(scope="module")
def lq():
    return ContinuousLinearSystem(A, B), QuadraticCost(Q, R), rde_cost(A, B, Q, R, S, TF, X0)


def test_collocation_matches_riccati_de(lq):
    system, cost, J_star = lq
    res = solve_ocp_nlp(system, cost, X0, TF, terminal_weight=S, n_intervals=40)
    assert res.success, res.status
    # Radau collocation of degree 3 is high order: 40 intervals give ~1e-10 relative
    np.testing.assert_allclose(res.cost, J_star, rtol=1e-8)
    np.testing.assert_allclose(res.running_cost + res.terminal_cost, res.cost, rtol=1e-12)
    np.testing.assert_allclose(res.states[0], X0, atol=0)
    assert res.states.shape == (41, 2)
    assert res.inputs.shape == (120, 1) and res.input_times.shape == (120,)


def test_multiple_shooting_second_order_in_h(lq):
    system, cost, J_star = lq
    errs = []
    for N in (50, 100):
        res = solve_ocp_nlp(
            system, cost, X0, TF, terminal_weight=S, n_intervals=N, method="multiple_shooting"
        )
        assert res.success, res.status
        errs.append(res.cost - J_star)
    # zero-order hold: the restricted input class costs O(h^2) more than the optimum
    assert errs[0] > 0 and errs[1] > 0
    assert abs(errs[1]) / J_star < 2e-5
    assert 3.5 < errs[0] / errs[1] < 4.5


def test_shooting_cost_equals_resimulated_open_loop():
    """The objective is the true cost of the returned zero-order-hold input, bounds active."""
    system = ContinuousLinearSystem(A, B)
    cost = TanhSaturatedCost(Q, R, [0.5])
    res = solve_ocp_nlp(
        system, cost, X0, TF, terminal_weight=S, n_intervals=80, method="multiple_shooting",
        rk4_substeps=8,
    )
    assert res.success, res.status
    assert np.all(np.abs(res.inputs) <= 0.5)
    assert np.max(np.abs(res.inputs)) > 0.499  # the bound is active

    h = TF / 80
    x, J = X0.copy(), 0.0
    for k in range(80):
        u = res.inputs[k]
        Wu = float(cost.input_cost(u))

        def rhs(t, z, u=u, Wu=Wu):
            xx = z[:2]
            return np.concatenate([A @ xx + B @ u, [xx @ Q @ xx + Wu]])

        sol = solve_ivp(rhs, [0, h], np.append(x, 0.0), method="DOP853", rtol=1e-12, atol=1e-12)
        x, J = sol.y[:2, -1], J + sol.y[2, -1]
        np.testing.assert_allclose(x, res.states[k + 1], atol=1e-9)
    J += x @ S @ x
    np.testing.assert_allclose(res.cost, J, rtol=1e-9)


def test_tanh_cost_bounds_and_methods_agree():
    system = ContinuousLinearSystem(A, B)
    cost = TanhSaturatedCost(Q, R, [0.5])
    col = solve_ocp_nlp(system, cost, X0, TF, terminal_weight=S, n_intervals=60)
    ms = solve_ocp_nlp(
        system, cost, X0, TF, terminal_weight=S, n_intervals=200, method="multiple_shooting"
    )
    assert col.success and ms.success
    assert np.all(np.abs(col.inputs) <= 0.5) and np.all(np.abs(ms.inputs) <= 0.5)
    # two transcriptions of one problem; shooting's O(h^2) error at h = 0.01 is ~1e-5
    np.testing.assert_allclose(col.cost, ms.cost, rtol=1e-4)
    assert ms.cost >= col.cost - 1e-9


def test_wide_bounds_recover_lq(lq):
    """W(u) -> u^T R u as the bound a -> inf (W = r u^2 + O(u^4 / a^2))."""
    system, _, J_star = lq
    cost = TanhSaturatedCost(Q, R, [1e3])
    res = solve_ocp_nlp(system, cost, X0, TF, terminal_weight=S, n_intervals=40)
    np.testing.assert_allclose(res.cost, J_star, rtol=1e-6)


def test_casadi_rhs_callable_and_terminal_cost(lq):
    """A user-supplied symbolic rhs and terminal cost give the same answer as the built-in ones."""
    system, cost, J_star = lq
    res = solve_ocp_nlp(
        system, cost, X0, TF, n_intervals=40,
        casadi_rhs=lambda x, u: ca.mtimes(ca.DM(A), x) + ca.mtimes(ca.DM(B), u),
        terminal_cost=lambda x: 5.0 * ca.sumsqr(x),
    )
    np.testing.assert_allclose(res.cost, J_star, rtol=1e-8)


def test_rtac_small_state_matches_linearization():
    """Near x = 0 the nonlinear RTAC optimum (numpy f, g traced) tends to the linearized LQ one."""
    rtac = RTAC()
    Al, Bl, _ = rtac.linearization()
    Qr = np.diag([1.0, 0.1, 0.1, 0.1])
    x0 = 1e-3 * np.array([1.0, 0.0, -1.0, 0.5])
    J_lin = rde_cost(Al, Bl, Qr, R, np.eye(4), 3.0, x0)
    res = solve_ocp_nlp(rtac, QuadraticCost(Qr, R), x0, 3.0, terminal_weight=np.eye(4),
                        n_intervals=40)
    assert res.success
    # the nonlinearity is O(|x|^2) relative: 1e-6 at |x| ~ 1e-3
    np.testing.assert_allclose(res.cost, J_lin, rtol=1e-5)


def test_warm_start_reproduces(lq):
    system, cost, _ = lq
    first = solve_ocp_nlp(system, cost, X0, TF, terminal_weight=S, n_intervals=30)
    again = solve_ocp_nlp(system, cost, X0, TF, terminal_weight=S, n_intervals=30,
                          warm_start=first)
    np.testing.assert_allclose(again.cost, first.cost, rtol=1e-10)
    assert again.iterations <= first.iterations
    with pytest.raises(InvalidParameterError, match="warm_start"):
        solve_ocp_nlp(system, cost, X0, TF, n_intervals=31, warm_start=first)


def test_bad_input(lq):
    system, cost, _ = lq

    class Opaque:
        n_states, n_inputs = 2, 1

    with pytest.raises(InvalidParameterError, match="casadi_rhs"):
        solve_ocp_nlp(Opaque(), cost, X0, TF)
    with pytest.raises(ShapeError, match="x0"):
        solve_ocp_nlp(system, cost, [1.0, 2.0, 3.0], TF)
    with pytest.raises(ShapeError, match="cost"):
        solve_ocp_nlp(system, QuadraticCost(np.eye(3), R), X0, TF)
    with pytest.raises(InvalidParameterError, match="t_final"):
        solve_ocp_nlp(system, cost, X0, -1.0)
    with pytest.raises(InvalidParameterError, match="not both"):
        solve_ocp_nlp(system, cost, X0, TF, terminal_weight=S, terminal_cost=lambda x: 0)
    with pytest.raises(ShapeError, match="casadi_rhs"):
        solve_ocp_nlp(system, cost, X0, TF, casadi_rhs=lambda x, u: u)
    with pytest.raises(ValueError, match="method"):
        solve_ocp_nlp(system, cost, X0, TF, method="shooting")


def test_missing_casadi_names_the_extra(lq, monkeypatch):
    system, cost, _ = lq
    monkeypatch.setitem(sys.modules, "casadi", None)
    with pytest.raises(MissingDependencyError, match="bench"):
        solve_ocp_nlp(system, cost, X0, TF)


class VanDerPol(ContinuousTimeSystem):
    """A user's CT plant in plain numpy, no CasADi code.

    xdot = [x2, mu (1 - x1^2) x2 - x1] + [0, 1] u.
    """

    n_states, n_inputs, mu = 2, 1, 1.0

    def f(self, x):
        x = np.asarray(x)
        x1, x2 = x[..., 0], x[..., 1]
        return np.stack([x2, self.mu * (1 - x1**2) * x2 - x1], axis=-1)

    def g(self, x):
        x = np.asarray(x)
        return np.broadcast_to(np.array([[0.0], [1.0]]), x.shape[:-1] + (2, 1))


class VanDerPolFloatCast(VanDerPol):
    """The same plant written with a float cast: it cannot be traced (SX -> NaN)."""

    def f(self, x):
        return super().f(np.asarray(x, dtype=float))


VDP_COST = QuadraticCost(np.eye(2), np.array([[1.0]]))
VDP_X0 = np.array([1.0, -0.5])


def test_user_van_der_pol_needs_no_casadi_code():
    """The numpy f, g are traced; the NLP objective is the true cost of its own input."""
    res = solve_ocp_nlp(VanDerPol(), VDP_COST, VDP_X0, 2.0, terminal_weight=np.eye(2),
                        n_intervals=40, method="multiple_shooting", rk4_substeps=8)
    assert res.success, res.status
    assert res.rhs_source == "traced"
    # re-simulate the zero-order-hold input on the numpy dynamics
    h, x, J = 2.0 / 40, VDP_X0.copy(), 0.0
    for k in range(40):
        u = res.inputs[k]

        def rhs(t, z, u=u):
            return np.concatenate([VanDerPol().xdot(z[:2], u), [z[:2] @ z[:2] + u @ u]])

        sol = solve_ivp(rhs, [0, h], np.append(x, 0.0), method="DOP853", rtol=1e-12, atol=1e-12)
        x, J = sol.y[:2, -1], J + sol.y[2, -1]
        # RK4 with h/8 = 6e-3 on a smooth field: local errors ~1e-10
        np.testing.assert_allclose(x, res.states[k + 1], atol=1e-8)
    np.testing.assert_allclose(res.cost, J + x @ x, rtol=1e-8)


def test_untraceable_user_code_falls_back_to_a_numpy_callback():
    traced = solve_ocp_nlp(VanDerPol(), VDP_COST, VDP_X0, 2.0, terminal_weight=np.eye(2),
                           n_intervals=20)
    cb = solve_ocp_nlp(VanDerPolFloatCast(), VDP_COST, VDP_X0, 2.0, terminal_weight=np.eye(2),
                       n_intervals=20)
    assert traced.rhs_source == "traced" and cb.rhs_source == "callback"
    assert traced.success and cb.success
    # one NLP, two evaluations of its dynamics: the optima agree to the IPOPT tolerance
    np.testing.assert_allclose(cb.cost, traced.cost, rtol=1e-7)
    np.testing.assert_allclose(cb.states, traced.states, atol=1e-5)


def test_discrete_time_system_is_refused():
    from adpkit.systems.jagannathan import online_example1

    with pytest.raises(InvalidParameterError, match="ContinuousTimeSystem"):
        solve_ocp_nlp(online_example1(), QuadraticCost(np.eye(2), R), X0, TF)
