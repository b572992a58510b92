"""Tanh-saturated input cost W(u) of eq. (22) (tier C4): closed form, derivative, bounds."""

import numpy as np
import pytest
from scipy.integrate import quad
from scipy.optimize import minimize_scalar

from adpkit.costs import TanhSaturatedCost
from adpkit.errors import InvalidParameterError, NotPositiveDefiniteError, ShapeError

BOUNDS = {"linear3": [5.0, 20.0], "chained": [1.0, 2.0], "rtac": [2.0]}


@pytest.mark.parametrize("name", sorted(BOUNDS))
def test_C4_derivative_matches_central_differences(name, rng):
    a = np.array(BOUNDS[name])
    m = a.size
    R = np.diag(rng.uniform(0.5, 2.0, m))
    cost = TanhSaturatedCost(np.eye(2), R, a)
    u = rng.uniform(-0.95, 0.95, size=(40, m)) * a
    h = 1e-6
    for i in range(m):
        e = np.zeros(m)
        e[i] = h
        fd = (cost.input_cost(u + e) - cost.input_cost(u - e)) / (2 * h)
        exact = 2 * np.diag(R)[i] * a[i] * np.arctanh(u[:, i] / a[i])  # C4 target
        np.testing.assert_allclose(cost.input_cost_gradient(u)[:, i], exact, rtol=1e-14)
        np.testing.assert_allclose(fd, exact, rtol=1e-6, atol=1e-7)


def test_closed_form_equals_the_integral_and_supremum():
    a, r = 2.0, 0.7
    cost = TanhSaturatedCost(np.eye(1), [[r]], [a])
    for u in (-1.9, -0.3, 0.0, 0.8, 1.999):
        integral = quad(lambda v: 2 * a * np.arctanh(v / a) * r, 0.0, u)[0]
        assert cost.input_cost([u]) == pytest.approx(integral, rel=1e-10, abs=1e-14)
    assert cost.input_cost([a]) == pytest.approx(2 * r * a**2 * np.log(2))
    assert cost.input_cost_supremum == pytest.approx(2 * r * a**2 * np.log(2))
    assert cost.input_cost([a * 1.01]) == np.inf
    # small u: W(u) ~ u^T R u
    assert cost.input_cost([1e-4]) == pytest.approx(r * 1e-8, rel=1e-6)


@pytest.mark.parametrize("name", sorted(BOUNDS))
def test_C4_greedy_control_is_the_bounded_minimizer(name, rng):
    """The greedy control minimizes dV^T g u + W(u) over the box |u_i| < a_i: compared with a
    bounded scalar minimization of each (separable, R diagonal) component, written here, from
    mild to fully saturating gradients. (|u| <= a alone would hold by construction of tanh.)"""
    a = np.array(BOUNDS[name])
    m = a.size
    R = np.diag(rng.uniform(0.5, 2.0, m))
    cost = TanhSaturatedCost(np.eye(3), R, a)
    g = rng.standard_normal((60, 3, m))
    dV = rng.standard_normal((60, 3)) * 10.0 ** rng.uniform(-3, 3, size=(60, 1))
    u = cost.greedy_control(g, dV)
    c = np.einsum("bnm,bn->bm", g, dV)  # the linear coefficient g^T dV of u
    r = np.diag(R)
    for b in range(60):
        for i in range(m):
            def h(v, b=b, i=i):
                if abs(v) >= a[i]:  # the limit of eq. (22) at the bound: 2 r a^2 ln 2
                    return c[b, i] * v + 2 * r[i] * a[i] ** 2 * np.log(2.0)
                w = 2 * r[i] * a[i] * (v * np.arctanh(v / a[i])
                                       + 0.5 * a[i] * np.log1p(-((v / a[i]) ** 2)))
                return c[b, i] * v + w
            ref = minimize_scalar(h, bounds=(-a[i], a[i]), method="bounded",
                                  options={"xatol": 1e-12 * a[i]})
            assert abs(u[b, i] - ref.x) <= 1e-5 * a[i], (b, i, u[b, i], ref.x)
            assert h(u[b, i]) <= ref.fun + 1e-9 * (1 + abs(ref.fun))  # rounding near a
    # strongly saturating gradients: |u_i| is at its bound to rounding, W(u) stays finite
    big = cost.greedy_control(g, dV * 1e6)
    sat = np.abs(c) * 1e6 / (2 * r * a) > 40  # tanh = 1 to rounding there
    assert sat.mean() > 0.9
    np.testing.assert_allclose(np.abs(big[sat]), np.broadcast_to(a, big.shape)[sat], rtol=1e-12)
    np.testing.assert_array_equal(np.sign(big[sat]), -np.sign(c[sat]))
    assert np.all(np.isfinite(cost.input_cost(big)))
    # u minimizes dV^T g u + W(u): the stationarity condition dW/du = -g^T dV holds off saturation
    inner = np.abs(u) < 0.999 * a
    with np.errstate(divide="ignore"):  # dW/du = inf where tanh rounded to exactly 1
        grad = cost.input_cost_gradient(u) + c
    assert np.max(np.abs(grad[inner])) < 1e-8 * max(1.0, np.abs(dV).max())


def test_bounds_of_wrong_shape_or_sign():
    with pytest.raises(ShapeError, match="bounds"):
        TanhSaturatedCost(np.eye(3), np.eye(2), [1.0, 2.0, 3.0])
    with pytest.raises(InvalidParameterError, match="bounds"):
        TanhSaturatedCost(np.eye(3), np.eye(2), [1.0, -2.0])
    with pytest.raises(InvalidParameterError, match="bounds"):
        TanhSaturatedCost(np.eye(3), np.eye(2), [0.0, 2.0])
    with pytest.raises(InvalidParameterError, match="diagonal"):
        TanhSaturatedCost(np.eye(3), [[1.0, 0.1], [0.1, 1.0]], [1.0, 2.0])
    with pytest.raises(NotPositiveDefiniteError):
        TanhSaturatedCost(np.eye(3), -np.eye(2), [1.0, 2.0])
