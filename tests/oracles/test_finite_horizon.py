"""Riccati differential equation oracle: closed forms, the spec's printed values, CARE limit."""

import numpy as np
import pytest

from adpkit.errors import BackwardEscapeError, InvalidParameterError, NotPositiveDefiniteError
from adpkit.oracles import care
from adpkit.oracles.finite_horizon import riccati_de, riccati_de_rhs

A_S104 = np.array([[2.0, 3.0], [5.0, 6.0]])
B_S104 = np.diag([1.0, 2.0])


def test_scalar_closed_form():
    # xdot = u, Q = q, R = r, S = 0: P(t) = sqrt(q r) tanh(sqrt(q / r) (tf - t))
    q, r, tf = 2.0, 0.5, 3.0
    sol = riccati_de([[0.0]], [[1.0]], [[q]], [[r]], tf)
    t = np.linspace(0, tf, 17)
    expected = np.sqrt(q * r) * np.tanh(np.sqrt(q / r) * (tf - t))
    np.testing.assert_allclose(sol(t)[:, 0, 0], expected, atol=1e-11)
    at_samples = np.sqrt(q * r) * np.tanh(np.sqrt(q / r) * (tf - sol.t))
    np.testing.assert_allclose(sol.P[:, 0, 0], at_samples, atol=1e-11)


def test_spec_values_S103():
    # seed-spec S1-03: [P11, 2 P12, P22] at t = 0, 9.5, 9.9 (printed to 4 decimals)
    sol = riccati_de(A_S104, B_S104, np.eye(2), np.eye(2), 10.0)
    printed = {0.0: [3.1610, 5.6467, 3.6777], 9.5: [2.6733, 5.4665, 3.6106],
               9.9: [0.1453, 0.1492, 0.2053]}
    for t, ref in printed.items():
        P = sol(t)
        np.testing.assert_allclose([P[0, 0], 2 * P[0, 1], P[1, 1]], ref, atol=6e-5)


def test_long_horizon_reaches_care_and_residual_small():
    sol = riccati_de(A_S104, B_S104, np.eye(2), np.eye(2), 10.0)
    np.testing.assert_allclose(sol(0.0), care(A_S104, B_S104, np.eye(2), np.eye(2)).P, atol=1e-9)
    # the dense solution satisfies the DE: central difference of P(t) vs the right-hand side
    S_u = B_S104 @ B_S104.T
    for t in (1.0, 9.0, 9.8):
        h = 1e-5
        Pdot = (sol(t + h) - sol(t - h)) / (2 * h)
        np.testing.assert_allclose(Pdot, riccati_de_rhs(sol(t), A_S104, np.eye(2), S_u),
                                   atol=2e-5 * max(1.0, np.abs(Pdot).max()))


def test_terminal_weight_and_gain():
    S = 10 * np.eye(2)
    sol = riccati_de(A_S104, B_S104, np.eye(2), np.eye(2), 10.0, terminal_weight=S, t0=1.0)
    np.testing.assert_allclose(sol(10.0), S, atol=1e-12)
    np.testing.assert_allclose(sol.gain(5.0), np.linalg.solve(np.eye(2), B_S104.T @ sol(5.0)))
    x0 = np.array([2.0, 2.0])
    assert sol.cost(x0) == pytest.approx(x0 @ sol(1.0) @ x0)
    with pytest.raises(InvalidParameterError):
        sol(0.5)  # before t0


def test_game_escape_and_bad_input():
    # xdot = u + d with Q = 1, R = 1: gamma < 1 makes -Pdot = 1 + (1/gamma^2 - 1) P^2 escape
    with pytest.raises(BackwardEscapeError, match="escaped in backward time at t ="):
        riccati_de([[0.0]], [[1.0]], [[1.0]], [[1.0]], 20.0, E=[[1.0]], gamma=0.5)
    ok = riccati_de([[0.0]], [[1.0]], [[1.0]], [[1.0]], 20.0, E=[[1.0]], gamma=2.0)
    # stationary game value: 0 = 1 - (1 - 1/gamma^2) P^2
    assert ok(0.0)[0, 0] == pytest.approx(1 / np.sqrt(1 - 0.25), abs=1e-9)
    with pytest.raises(InvalidParameterError):
        riccati_de([[0.0]], [[1.0]], [[1.0]], [[1.0]], 1.0, E=[[1.0]])
    with pytest.raises(NotPositiveDefiniteError):
        riccati_de([[0.0]], [[1.0]], [[1.0]], [[0.0]], 1.0)
    with pytest.raises(InvalidParameterError):
        riccati_de([[0.0]], [[1.0]], [[1.0]], [[1.0]], -1.0)
