"""Gaussian RBF and sigmoid-layer bases: analytic Jacobians vs central differences, batch vs a
naive per-sample loop, z = [x; u] inputs, and bad input."""

import numpy as np
import pytest

from adpkit.bases import GaussianRBFBasis, SigmoidLayerBasis
from adpkit.errors import InvalidParameterError, ShapeError, UnknownOptionError
from adpkit.systems.base import numerical_jacobian

JAC_TOL = 1e-8  # central differences with eps = 1e-6 on smooth O(1) features: error ~ eps^2


def bases(rng):
    return [
        GaussianRBFBasis(rng.uniform(-1, 1, (7, 3)), rng.uniform(0.3, 1.0, 7)),
        GaussianRBFBasis.grid([-1, -1], [1, 1], 4),
        SigmoidLayerBasis.random(3, 6, rng, activation="tanh"),
        SigmoidLayerBasis.random(3, 5, rng, activation="sigmoid", bias_unit=True),
        SigmoidLayerBasis(rng.uniform(-2, 2, (2, 4)), activation="tanh", bias_unit=True),
    ]


def test_jacobians_match_central_differences(rng):
    for basis in bases(rng):
        x = rng.uniform(-1.5, 1.5, (11, basis.n_inputs))
        J = basis.jacobian(x)
        assert J.shape == (11, basis.n_features, basis.n_inputs)
        np.testing.assert_allclose(J, numerical_jacobian(basis, x), atol=JAC_TOL,
                                   err_msg=repr(basis))


def test_batch_equals_naive_loop(rng):
    for basis in bases(rng):
        x = rng.uniform(-1, 1, (4, 3, basis.n_inputs))
        phi, J = basis(x), basis.jacobian(x)
        for i in range(4):
            for j in range(3):
                xi = x[i, j]
                if isinstance(basis, GaussianRBFBasis):
                    ref = np.array([np.exp(-np.sum((xi - c) ** 2) / (2 * s**2))
                                    for c, s in zip(basis.centers, basis.widths, strict=True)])
                else:
                    a = xi @ basis.V + basis.b
                    ref = np.tanh(a) if basis.activation == "tanh" else 1 / (1 + np.exp(-a))
                    if basis.bias_unit:
                        ref = np.append(ref, 1.0)
                np.testing.assert_allclose(phi[i, j], ref, rtol=1e-13, atol=1e-15)
                np.testing.assert_allclose(J[i, j], basis.jacobian(xi), rtol=1e-13, atol=1e-15)


def test_basis_on_state_and_input(rng):
    """The identifier's use: a basis on z = [x; u] with n_inputs = n + m, Jacobian split by x, u."""
    n, m = 2, 1
    basis = SigmoidLayerBasis.random(n + m, 8, rng, bias_unit=True)
    x, u = rng.uniform(-1, 1, (5, n)), rng.uniform(-1, 1, (5, m))
    z = np.concatenate([x, u], axis=-1)
    J_u = basis.jacobian(z)[..., n:]
    ref = numerical_jacobian(lambda uu: basis(np.concatenate([x, uu], axis=-1)), u)
    np.testing.assert_allclose(J_u, ref, atol=JAC_TOL)


def test_names_and_sizes(rng):
    for basis in bases(rng):
        assert len(basis.feature_names) == basis.n_features
    assert GaussianRBFBasis.grid([-1, -1], [1, 1], 4).n_features == 16
    assert SigmoidLayerBasis.random(3, 5, rng, bias_unit=True).feature_names[-1] == "1"


def test_bad_input(rng):
    with pytest.raises(InvalidParameterError, match="widths"):
        GaussianRBFBasis(np.zeros((2, 2)), 0.0)
    with pytest.raises(InvalidParameterError, match="high > low"):
        GaussianRBFBasis.grid([1, 0], [0, 1], 3)
    with pytest.raises(UnknownOptionError, match="valid values"):
        SigmoidLayerBasis(np.ones((2, 3)), activation="relu")
    with pytest.raises(ShapeError, match="b must have shape"):
        SigmoidLayerBasis(np.ones((2, 3)), b=np.ones(2))
    with pytest.raises(ShapeError, match=r"x must have shape \(\.\.\., 3\)"):
        SigmoidLayerBasis.random(3, 4, rng)(np.zeros((5, 2)))
    with pytest.raises(ShapeError, match=r"x must have shape \(\.\.\., 2\)"):
        GaussianRBFBasis.grid([-1, -1], [1, 1], 3).jacobian(np.zeros(3))
