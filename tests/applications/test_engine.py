"""Daw lean-engine model (S0-08/S0-09): CE curve, fixed points, COV trend, batching, Jacobian."""

import numpy as np
import pytest

from adpkit.applications.engine import DawEngine, coefficient_of_variation, egr_engine
from adpkit.errors import DivergenceError, InvalidParameterError
from adpkit.systems.base import check_system, numerical_jacobian


def test_ce_curve_values_from_the_spec():
    e = DawEngine()
    ce = e.combustion_efficiency([e.phi_l, e.phi_m, e.phi_u])
    np.testing.assert_allclose(ce, [1 / 11, 0.5, 10 / 11], rtol=1e-12)  # 9.1 %, 50 %, 90.9 %
    assert round(float(ce[0]), 3) == 0.091 and round(float(ce[2]), 3) == 0.909


@pytest.mark.parametrize("phi0", [0.6, 0.65, 0.68, 0.7, 0.72, 0.77, 0.9, 1.0])
def test_deterministic_fixed_point_is_stable_for_every_phi0(phi0):
    e = DawEngine(phi0=phi0)
    xs = e.fixed_point()
    np.testing.assert_allclose(e.step(xs, [0.0]), xs, atol=1e-13)
    assert np.max(np.abs(np.linalg.eigvals(e.f_jacobian(xs)))) < 1.0
    # the noise-free map settles there from a perturbed start
    r = e.rollout(xs * [1.05, 0.9], 400, noise=np.zeros((400, 2)))
    np.testing.assert_allclose(r.states[-1], xs, atol=1e-9)


def test_cov_grows_as_phi0_leans_out(rng):
    xi = rng.standard_normal((1500, 2))
    covs = []
    for phi0 in (0.9, 0.74, 0.72, 0.70, 0.68):
        e = DawEngine(phi0=phi0)
        r = e.rollout(e.fixed_point(), 1500, noise=xi * [e.AF * 0.01, e.MF * 0.01])
        covs.append(float(r.cov(100)))
    assert np.all(np.diff(covs) > 0), covs
    assert covs[0] < 0.02 < 0.1 < covs[-1]  # the noise level vs strong dispersion
    zero = DawEngine(phi0=0.68, noise_AF=0.0, noise_MF=0.0)
    assert float(zero.rollout(zero.fixed_point(), 500, rng).cov(100)) < 1e-10


def test_batched_rollout_equals_loop(rng):
    e = DawEngine(phi0=0.7)
    x0 = e.fixed_point() * rng.uniform(0.95, 1.05, size=(4, 2))
    d = e.sample_noise(rng, (50, 4))
    policy = lambda y, k: 0.01 * (0.04 - y)  # noqa: E731
    batch = e.rollout(x0, 50, noise=d, policy=policy)
    for b in range(4):
        x = x0[b].copy()
        for k in range(50):
            y = x[1] * e.combustion_efficiency(e.R * x[1] / x[0])
            assert batch.heat_release[k, b] == pytest.approx(y, rel=1e-12)
            x = e.step(x, [policy(y, k)]) + d[k, b]
        np.testing.assert_allclose(batch.states[-1, b], x, rtol=1e-12)


def test_jacobian_vs_central_differences(rng):
    e = DawEngine(phi0=0.7)
    x = e.fixed_point() * rng.uniform(0.9, 1.1, size=(20, 2))
    np.testing.assert_allclose(e.f_jacobian(x), numerical_jacobian(e.f, x, eps=1e-7),
                               atol=1e-6)
    assert check_system(e, x).f_jacobian_error < 1e-5  # its eps = 1e-6: O(eps^2) truncation
    np.testing.assert_array_equal(e.g(x)[..., :, 0], np.broadcast_to([0.0, 1.0], (20, 2)))


def test_cov_closed_form():
    y = np.array([1.0, 3.0])
    assert float(coefficient_of_variation(y)) == pytest.approx(0.5)


def test_egr_variant_is_the_daw_map_with_diluted_parameters():
    base = DawEngine(phi0=1.0)
    assert egr_engine(base, 0.0) == base
    e = egr_engine(base, 0.18)
    assert e.F == pytest.approx(0.14 + 0.18 * 0.86) and e.AF == pytest.approx(0.82)
    assert e.MF == pytest.approx(0.82 * base.MF)
    xi = np.random.default_rng(1).standard_normal((1500, 2))
    covs = [float(m.rollout(m.fixed_point(), 1500, noise=xi * [m.AF * 0.01, m.MF * 0.01]
                            ).cov(100)) for m in (egr_engine(base, E) for E in (0.0, 0.1, 0.2))]
    assert covs[0] < 0.02 and covs[2] > 0.1, covs


def test_bad_input():
    e = DawEngine()
    with pytest.raises(InvalidParameterError, match="masses"):
        e.f(np.array([[-1.0, 0.05]]))
    with pytest.raises(InvalidParameterError, match="masses"):
        e.heat_release([1.0, -0.01])
    with pytest.raises(InvalidParameterError, match="phi0"):
        DawEngine(phi0=3.0)
    with pytest.raises(InvalidParameterError, match="phi0"):
        DawEngine(phi0=-0.1)
    with pytest.raises(InvalidParameterError, match="F"):
        DawEngine(F=1.2)
    with pytest.raises(InvalidParameterError, match="phi_l < phi_m"):
        DawEngine(phi_m=0.7)
    with pytest.raises(InvalidParameterError, match="egr_fraction"):
        egr_engine(e, 1.5)
    with pytest.raises(InvalidParameterError, match="noise"):
        e.rollout(e.fixed_point(), 10, noise=np.zeros((5, 2)))
    with pytest.raises(DivergenceError):  # a fuel cut drives x2 negative
        e.rollout(e.fixed_point(), 10, noise=np.zeros((10, 2)), policy=lambda y, k: -1.0)
