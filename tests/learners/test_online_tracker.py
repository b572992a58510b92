"""Online tracker (S0-07): bounded weights, RMS error below the initial controller's, bad input."""

import numpy as np
import pytest

from adpkit import PolynomialBasis, QuadraticCost
from adpkit.bases.neural import GaussianRBFBasis
from adpkit.errors import InvalidParameterError, ShapeError
from adpkit.learners.online_tracker import (
    OnlineTracker,
    OnlineTrackerOptions,
    rotating_reference,
)
from adpkit.reproductions.paper_factories import dierks2009_tracker
from adpkit.systems.jagannathan import online_example1


def test_rotating_reference_is_the_rotation():
    xd = rotating_reference(50)
    c, s = np.cos(0.25), np.sin(0.25)
    Rot = np.array([[c, s], [-s, c]])
    np.testing.assert_allclose(xd[1:], xd[:-1] @ Rot.T, atol=1e-12)


@pytest.mark.parametrize("seed", [0, 1])
def test_tracker_bounded_and_better_than_initial_controller(seed):
    xd = rotating_reference(2000)
    learned = dierks2009_tracker(np.random.default_rng(seed)).run(
        [0.0, 0.0], xd, np.random.default_rng(100 + seed))
    alone = dierks2009_tracker(np.random.default_rng(seed), learn=False).run(
        [0.0, 0.0], xd, np.random.default_rng(100 + seed))
    # same probing noise (same seed) for both runs
    np.testing.assert_array_equal(alone.errors[0], learned.errors[0])
    assert learned.rms_error() < 0.5 * alone.rms_error()
    # every weight stays bounded, and the feedforward weights settle (last quarter drift small
    # relative to their size)
    for hist in (learned.theta_hist, learned.W_ec_hist, learned.W_ea_hist):
        assert np.all(np.isfinite(hist)) and np.max(np.abs(hist)) < 100.0
    th = learned.theta_hist
    assert np.max(np.abs(th[-1] - th[-500])) < 0.5 * np.max(np.abs(th[-1]))


def test_initial_controller_alone_keeps_weights_at_zero():
    res = dierks2009_tracker(np.random.default_rng(0), learn=False).run(
        [0.0, 0.0], rotating_reference(100), np.random.default_rng(0))
    assert np.all(res.theta_hist == 0) and np.all(res.W_ea_hist == 0)
    # u = K0 e only (no feedforward): u_k = 0.1 e_k
    np.testing.assert_allclose(res.inputs, 0.1 * res.errors[:-1], atol=1e-15)


def test_bad_input():
    basis = PolynomialBasis(2, (1,))
    rbf = GaussianRBFBasis.grid([-1, -1], [1, 1], 3)
    with pytest.raises(ShapeError, match="square invertible"):
        OnlineTracker(online_example1(), QuadraticCost(np.eye(2), 1.0), basis, basis, rbf)
    with pytest.raises(InvalidParameterError, match="j >= L"):
        dierks2009_tracker(np.random.default_rng(0), OnlineTrackerOptions(j=5))
    with pytest.raises(ShapeError, match="desired"):
        dierks2009_tracker(np.random.default_rng(0)).run([0.0, 0.0], np.zeros((10, 3)),
                                                         np.random.default_rng(0))
