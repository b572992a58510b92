"""Formation controllers (S0-10): the S0-07 tracker on a robot's look-ahead point (the output
option of OnlineTracker) and the NN comparison controller."""

import numpy as np
import pytest

from adpkit.applications.formation import (
    NNFormationController,
    NNFormationOptions,
    formation_tracker,
)
from adpkit.applications.unicycle import LookAheadUnicycle, reference_circle
from adpkit.bases.neural import SigmoidLayerBasis
from adpkit.errors import InvalidParameterError, ShapeError
from adpkit.learners.online_tracker import OnlineTracker, OnlineTrackerOptions

ROBOT = LookAheadUnicycle(T=0.1, d=0.15, inputs="world")
REF = reference_circle(400, 0.1)
P_D = ROBOT.from_pose(REF)[:, :2]
X0 = ROBOT.from_pose(REF[0] + [0.05, -0.05, 0.0])
OPTS = OnlineTrackerOptions(noise_variance=1e-6)


def test_tracker_follows_the_circle_and_beats_its_initial_controller():
    res = formation_tracker(ROBOT, P_D, 1.3, OPTS).run(X0, P_D, np.random.default_rng(0))
    base = formation_tracker(ROBOT, P_D, 1.3, OPTS, learn=False).run(
        X0, P_D, np.random.default_rng(0))
    assert res.errors.shape == (401, 2) and res.states.shape == (401, 3)
    np.testing.assert_allclose(res.errors, ROBOT.output(res.states) - P_D)
    # u_e0 = -1.3 g^-1 e: the first step maps e to (1 - 1.3) e plus the feedforward miss,
    # which is the desired displacement (theta = 0 at the start)
    e0 = X0[:2] - P_D[0]
    np.testing.assert_allclose(res.errors[1], -0.3 * e0 - (P_D[1] - P_D[0]), atol=5e-3)
    # the initial controller alone lags by the per-step displacement / 1.3; learning removes it
    assert res.rms_error(0.25) < 0.5 * base.rms_error(0.25)
    assert res.rms_error(0.25) < 3e-3


def test_nn_controller_tracks_and_is_deterministic():
    sigma = SigmoidLayerBasis.random(4, 10, np.random.default_rng(3), bias_unit=True)
    c = NNFormationController(ROBOT, sigma, NNFormationOptions(noise_variance=1e-6))
    a = c.run(X0, P_D, np.random.default_rng(1))
    b = c.run(X0, P_D, np.random.default_rng(1))
    np.testing.assert_array_equal(a.states, b.states)
    assert np.sqrt(np.mean(a.errors[-100:] ** 2)) < 0.05
    # without learning the loop is e+ = (1 + K) e - (p_d+ - p_d): it must drift away
    frozen = NNFormationController(ROBOT, sigma, NNFormationOptions(alpha=0.0, Gamma=0.0))
    with pytest.raises(Exception, match="diverged"):
        frozen.run(X0, P_D, np.random.default_rng(1))


def test_bad_input():
    with pytest.raises(InvalidParameterError, match="inputs"):
        formation_tracker(LookAheadUnicycle(), P_D, 1.3)
    with pytest.raises(ShapeError, match="4 inputs"):
        NNFormationController(ROBOT, SigmoidLayerBasis.random(2, 5, np.random.default_rng(0)))
    with pytest.raises(InvalidParameterError, match="K"):
        NNFormationOptions(K=1.2)
    tr = formation_tracker(ROBOT, P_D, 1.3)
    with pytest.raises(ShapeError):  # 3-state robot without an output map is not square
        OnlineTracker(ROBOT, tr.cost, tr.phi, tr.sigma, tr.psi)
    with pytest.raises(InvalidParameterError, match="give g"):
        OnlineTracker(ROBOT, tr.cost, tr.phi, tr.sigma, tr.psi, output=ROBOT.output)
    with pytest.raises(ShapeError, match="desired"):
        tr.run(X0, np.zeros((10, 3)), np.random.default_rng(0))
