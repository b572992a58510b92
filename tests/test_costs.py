"""Costs: validation and the greedy control u = -1/2 R^-1 g^T dV/dx."""

import numpy as np
import pytest

import adpkit
from adpkit.errors import NotPositiveDefiniteError, ShapeError


def test_quadratic_cost_values_batched(rng):
    Q = np.array([[2.0, 0.5], [0.5, 1.0]])
    R = np.array([[3.0]])
    c = adpkit.QuadraticCost(Q, R)
    x = rng.standard_normal((5, 2))
    u = rng.standard_normal((5, 1))
    naive = [xi @ Q @ xi + ui @ R @ ui for xi, ui in zip(x, u, strict=True)]
    np.testing.assert_allclose(c.stage(x, u), naive, rtol=1e-14)


def test_greedy_control_minimizes_the_ct_hamiltonian(rng):
    R = np.array([[2.0, 0.3], [0.3, 1.0]])
    c = adpkit.QuadraticCost(np.eye(3), R)
    g = rng.standard_normal((3, 2))
    dV = rng.standard_normal(3)
    u = c.greedy_control(g, dV)
    # closed form minimizer of u^T R u + dV^T g u
    np.testing.assert_allclose(u, -0.5 * np.linalg.solve(R, g.T @ dV), rtol=1e-12)
    H = lambda v: v @ R @ v + dV @ g @ v  # noqa: E731
    for _ in range(5):
        assert H(u) <= H(u + 1e-3 * rng.standard_normal(2))


@pytest.mark.parametrize(
    "Q, R, err, msg",
    [
        (np.eye(2), 0.0, NotPositiveDefiniteError, "R must be positive definite"),
        (np.eye(2), -1.0, NotPositiveDefiniteError, "R must be positive definite"),
        (-np.eye(2), 1.0, NotPositiveDefiniteError, "Q must be positive semidefinite"),
        ([[1.0, 2.0], [0.0, 1.0]], 1.0, NotPositiveDefiniteError, "Q must be symmetric"),
        (np.ones((2, 3)), 1.0, ShapeError, "Q must be square"),
    ],
)
def test_quadratic_cost_validation(Q, R, err, msg):
    with pytest.raises(err, match=msg):
        adpkit.QuadraticCost(Q, R)


def test_quadratic_cost_accepts_psd_q():
    c = adpkit.QuadraticCost(np.diag([1.0, 0.0]), 1.0)
    assert c.state_cost([0.0, 5.0]) == 0.0
