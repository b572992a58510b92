"""Lewis-Yesildirek-Liu NN controller (S1-01): closed-loop tracking vs the PD loop alone, the
no-learning limit equals the PD loop, reference derivatives, divergence and bad input."""

import numpy as np
import pytest

from adpkit.applications.nn_robot_controller import (
    NNRobotController,
    NNRobotControllerOptions,
    sinusoidal_reference,
)
from adpkit.applications.robot_arm import TwoLinkArm
from adpkit.errors import DivergenceError, InvalidParameterError, ShapeError, UnknownOptionError

ARM = TwoLinkArm()


def test_reference_derivatives():
    t, h = 0.7, 1e-5
    q, qd, qdd = sinusoidal_reference(t)
    np.testing.assert_allclose(qd, (sinusoidal_reference(t + h)[0]
                                    - sinusoidal_reference(t - h)[0]) / (2 * h), atol=1e-8)
    np.testing.assert_allclose(qdd, (sinusoidal_reference(t + h)[1]
                                     - sinusoidal_reference(t - h)[1]) / (2 * h), atol=1e-8)


def test_nn_tracks_better_than_pd_with_bounded_weights():
    nn = NNRobotController(ARM).run(np.zeros(4), 10.0, np.random.default_rng(1))
    pd = NNRobotController(ARM, mode="pd").run(np.zeros(4), 10.0, np.random.default_rng(1))
    assert nn.rms_error(5.0) < 0.3 * pd.rms_error(5.0)
    assert nn.W_norm.max() < 100 and nn.V_norm.max() < 100
    assert nn.e.shape == (1001, 2) and nn.W.shape == (10, 2) and nn.V.shape == (11, 10)
    # PD alone leaves the gravity error: with K_v Lambda = 100 it stays well above the NN's
    assert pd.rms_error(5.0) > 0.1


def test_no_learning_limit_equals_pd():
    opts = NNRobotControllerOptions(F=0.0, G=0.0, Kz=0.0)
    a = NNRobotController(ARM, opts).run([0.1, 0.2, 0, 0], 3.0, np.random.default_rng(2))
    b = NNRobotController(ARM, mode="pd").run([0.1, 0.2, 0, 0], 3.0,
                                                   np.random.default_rng(2))
    np.testing.assert_allclose(a.states, b.states, atol=1e-6)
    np.testing.assert_allclose(a.W_norm, 0.0, atol=0)


def test_tuning_law_output_weights_descend_the_filtered_error():
    # with sigma' V^T x = 0 (V = 0 makes the sigmoid layer constant: sigma = 1/2) and kappa = 0,
    # W' = F sigma r^T: d/dt (r^T f^) = F ||sigma||^2 ||r||^2 >= 0 pushes f^ along r
    c = NNRobotController(ARM, NNRobotControllerOptions(kappa=0.0))
    L, ni = c.L, c.n_in
    W, V = np.zeros((L, 2)), np.zeros((ni, L))
    r = np.array([0.3, -0.2])
    z = np.ones(ni)
    s = np.full(L, 0.5)
    Wdot, Vdot = c.weight_rates(W, V, r, z, s, s * (1 - s))
    np.testing.assert_allclose(Wdot, 10.0 * np.outer(s, r))
    np.testing.assert_allclose(Vdot, 0.0)


def test_divergence_and_bad_input():
    with pytest.raises(DivergenceError):
        NNRobotController(ARM, NNRobotControllerOptions(state_bound=1.5)).run(
            np.zeros(4), 5.0, np.random.default_rng(0))
    with pytest.raises(ShapeError, match="x0"):
        NNRobotController(ARM).run(np.zeros(3), 1.0, np.random.default_rng(0))
    with pytest.raises(UnknownOptionError):
        NNRobotController(ARM, mode="pid")
    with pytest.raises(InvalidParameterError):
        NNRobotControllerOptions(n_hidden=0)
    with pytest.raises(InvalidParameterError):
        NNRobotControllerOptions(Kv=-1.0)


def test_sinusoidal_reference_batched_equals_scalar_calls():
    t = np.linspace(0.0, 7.0, 13)
    batched = sinusoidal_reference(t)
    for i, ti in enumerate(t):
        for b, s in zip(batched, sinusoidal_reference(float(ti)), strict=True):
            np.testing.assert_allclose(b[i], s, rtol=0, atol=1e-15)
