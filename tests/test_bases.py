"""Polynomial and quadratic bases: term order, exact P mapping, Jacobians, batching."""

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from adpkit.bases import PolynomialBasis, QuadraticBasis
from adpkit.errors import InvalidParameterError, ShapeError
from adpkit.systems import numerical_jacobian


def test_even_critic_and_odd_actor_of_s0_05():
    critic = PolynomialBasis.even(2, 6)
    actor = PolynomialBasis.odd(2, 5)
    assert critic.n_features == 15 and actor.n_features == 12
    assert critic.feature_names[:10] == [
        "x1^2", "x1*x2", "x2^2", "x1^4", "x1^3*x2", "x1^2*x2^2", "x1*x2^3", "x2^4", "x1^6",
        "x1^5*x2",
    ]
    assert critic.feature_names[-1] == "x2^6"
    assert actor.feature_names[:4] == ["x1", "x2", "x1^3", "x1^2*x2"]
    assert actor.feature_names[-1] == "x2^5"


def test_polynomial_values_against_explicit_monomials(rng):
    b = PolynomialBasis(2, (2, 4, 6))
    x = rng.standard_normal((6, 2))
    x1, x2 = x[:, 0], x[:, 1]
    explicit = np.stack([x1**a * x2**(d - a) for d in (2, 4, 6) for a in range(d, -1, -1)], -1)
    np.testing.assert_allclose(b(x), explicit, rtol=1e-13)


@pytest.mark.parametrize(
    "basis",
    [PolynomialBasis(2, (2, 4, 6)), PolynomialBasis(2, (1, 3, 5)), PolynomialBasis(3, (2, 4)),
     PolynomialBasis(4, (1, 2, 3)), QuadraticBasis(3), QuadraticBasis(3, "squares_first")],
    ids=repr,
)
def test_jacobian_matches_central_differences(basis, rng):
    x = rng.uniform(-1.2, 1.2, size=(7, basis.n_inputs))
    np.testing.assert_allclose(basis.jacobian(x), numerical_jacobian(basis, x), atol=1e-7)


def test_batched_call_equals_naive_loop(rng):
    b = PolynomialBasis(3, (2, 4))
    x = rng.standard_normal((2, 5, 3))
    phi, J = b(x), b.jacobian(x)
    for i in range(2):
        for j in range(5):
            np.testing.assert_allclose(phi[i, j], b(x[i, j]), rtol=1e-15)
            np.testing.assert_allclose(J[i, j], b.jacobian(x[i, j]), rtol=1e-15)


@settings(max_examples=25, deadline=None)
@given(n=st.integers(1, 6), seed=st.integers(0, 2**31 - 1),
       order=st.sampled_from(["lex", "squares_first"]))
def test_quadratic_basis_is_exact_for_any_symmetric_P(n, seed, order):
    r = np.random.default_rng(seed)
    M = r.standard_normal((n, n))
    P = M + M.T
    b = QuadraticBasis(n, order)
    p = b.weights_from_P(P)
    x = r.standard_normal((4, n))
    np.testing.assert_allclose(b(x) @ p, np.einsum("bi,ij,bj->b", x, P, x), rtol=1e-10, atol=1e-12)
    np.testing.assert_allclose(b.P_from_weights(p), P, rtol=1e-14)
    # gradient of V = 2 P x
    np.testing.assert_allclose(b.value_gradient(p, x), 2 * x @ P, rtol=1e-10, atol=1e-12)


def test_quadratic_basis_n2_weights_are_p11_2p12_p22():
    b = QuadraticBasis(2)
    assert b.feature_names == ["x1^2", "x1*x2", "x2^2"]
    np.testing.assert_allclose(b.weights_from_P([[1.5, 1.0], [1.0, 3.7]]), [1.5, 2.0, 3.7])


def test_basis_validation():
    with pytest.raises(ShapeError, match=r"x must have shape \(\.\.\., 2\)"):
        PolynomialBasis(2, (2,))(np.ones(3))
    with pytest.raises(InvalidParameterError, match="degrees"):
        PolynomialBasis(2, (2, 2))
    with pytest.raises(ShapeError, match="exponents"):
        PolynomialBasis(2, exponents=[[1, 0, 0]])
