"""RTAC model (S1-08) vs a direct solve of the Bupp-Bernstein-Coppola equations (tier A8)."""

import numpy as np
import pytest

from adpkit.errors import InvalidParameterError
from adpkit.systems.base import check_system, numerical_jacobian
from adpkit.systems.rtac import RTAC


def direct_accelerations(x, u, w, eps):
    """Solve xi'' + eps cos(th) th'' = -xi + eps th'^2 sin(th) + w, eps cos(th) xi'' + th'' = u."""
    xi, _, th, thd = x
    M = np.array([[1.0, eps * np.cos(th)], [eps * np.cos(th), 1.0]])
    b = np.array([-xi + eps * thd**2 * np.sin(th) + w, u])
    return np.linalg.solve(M, b)


@pytest.mark.parametrize("eps", [0.2, 0.5])
def test_A8_matches_direct_solve(eps, rng):
    rtac = RTAC(eps=eps)
    X = rng.uniform(-3, 3, (200, 4))
    U = rng.uniform(-2, 2, (200, 1))
    Wd = rng.uniform(-5, 5, (200, 1))
    xdot = rtac.xdot(X, U, Wd)
    for x, u, w, xd in zip(X, U[:, 0], Wd[:, 0], xdot, strict=True):
        acc = direct_accelerations(x, u, w, eps)
        np.testing.assert_allclose(xd, [x[1], acc[0], x[3], acc[1]], rtol=0, atol=1e-12)


def test_check_system_and_analytic_jacobian(rng):
    rtac = RTAC()
    X = rng.uniform(-3, 3, (50, 4))
    out = check_system(rtac, x=X, atol=1e-7)
    assert out.shapes_ok and out.f_jacobian_error < 1e-7
    assert rtac.k(X).shape == (50, 4, 1)


def test_linearization(rng):
    rtac = RTAC()
    A, B, E = rtac.linearization()
    x0 = np.zeros((1, 4))
    np.testing.assert_allclose(A, rtac.f_jacobian(x0)[0], atol=1e-15)
    np.testing.assert_allclose(A, numerical_jacobian(rtac.f, x0)[0], atol=1e-8)
    np.testing.assert_allclose(B, rtac.g(x0)[0], atol=1e-15)
    np.testing.assert_allclose(E, rtac.k(x0)[0], atol=1e-15)


def test_traced_rhs_equals_direct_solve(rng):
    """The numpy f, g, k traced into CasADi (no hand-written copy) solve the same equations."""
    ca = pytest.importorskip("casadi", reason="casadi (the 'bench' extra) is not installed")
    from adpkit._casadi import trace

    rtac = RTAC()
    z = ca.SX.sym("z", 6)
    expr = trace(lambda v: rtac.xdot(v[..., :4], v[..., 4:5], v[..., 5:6]), z)
    F = ca.Function("F", [z], [expr])
    for _ in range(20):
        xv, uv, dv = rng.uniform(-3, 3, 4), rng.uniform(-2, 2), rng.uniform(-5, 5)
        acc = direct_accelerations(xv, uv, dv, rtac.eps)
        np.testing.assert_allclose(
            np.asarray(F(np.r_[xv, uv, dv])).ravel(), [xv[1], acc[0], xv[3], acc[1]],
            rtol=0, atol=1e-12,
        )


def test_bad_eps():
    with pytest.raises(InvalidParameterError, match="eps"):
        RTAC(eps=1.0)
