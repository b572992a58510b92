"""Adaptive-critic NN output-feedback engine controller (S0-08): observer, COV, purity, errors."""

import dataclasses

import numpy as np
import pytest

from adpkit.applications.engine import DawEngine, coefficient_of_variation
from adpkit.applications.engine_controller import (
    EngineController,
    EngineControllerOptions,
    run_closed_loop,
)
from adpkit.errors import DivergenceError, InvalidParameterError


def _setup(phi0=0.70, enrichment=0.039, seed=0, options=None):
    eng = DawEngine(phi0=phi0)
    xt = DawEngine(phi0=phi0 * (1 + enrichment)).fixed_point()
    ctrl = EngineController(eng, xt[0], xt[1], np.random.default_rng(seed), options)
    return eng, ctrl


def test_observer_error_decreases():
    eng, ctrl = _setup()
    xs = eng.fixed_point()
    T = 60
    # noise-free: the estimate from a 10 % wrong start converges geometrically (rate F)
    run = run_closed_loop(eng, ctrl, xs, np.zeros((T, 2)), switch_on=T, x_hat0=xs * [1.1, 0.9])
    err = np.linalg.norm(run.states - run.estimates, axis=1)
    assert err[0] > 1e-2 and err[-1] < 1e-12
    assert np.all(err[1:20] <= eng.F * err[:19] * (1 + 1e-9) + 1e-15)  # e(k+1) = F e(k)
    # with smaller injection gains the output NN carries the estimate: error still shrinks
    eng2, ctrl2 = _setup(options=EngineControllerOptions(l1=0.5 * eng.R * eng.F, l2=0.5 * eng.F))
    run2 = run_closed_loop(eng2, ctrl2, xs, np.zeros((400, 2)), switch_on=400,
                           x_hat0=xs * [1.1, 0.9])
    err2 = np.linalg.norm(run2.states - run2.estimates, axis=1)
    assert err2[-50:].max() < 0.1 * err2[0]


def test_controlled_cov_below_uncontrolled_on_same_noise():
    eng, ctrl = _setup()
    xs = eng.fixed_point()
    T, on = 1500, 500
    d = eng.sample_noise(np.random.default_rng(7), (T,))
    run = run_closed_loop(eng, ctrl, xs, d, switch_on=on)
    unc = eng.rollout(xs, T, noise=d)
    np.testing.assert_allclose(run.heat_release[:on], unc.heat_release[:on], rtol=1e-9)
    cov_u = float(coefficient_of_variation(unc.heat_release[on + 100:]))
    cov_c = float(coefficient_of_variation(run.heat_release[on + 100:]))
    assert cov_u > 0.1 and cov_c < 0.5 * cov_u, (cov_u, cov_c)
    assert np.all(run.inputs[:on] == 0.0) and np.any(run.inputs[on:] != 0.0)
    assert np.all(run.weight_norms < 10.0)


def test_step_is_pure_and_deterministic():
    eng, ctrl = _setup()
    s0 = ctrl.init()
    s1, u1 = ctrl.step(s0, 0.03)
    s1b, u1b = ctrl.step(s0, 0.03)
    assert u1 == u1b
    for f in dataclasses.fields(s1):
        np.testing.assert_array_equal(getattr(s1, f.name), getattr(s1b, f.name))
    assert s0.k == 0 and np.all(s0.W_1 == 0)  # the input state is untouched
    _, u_off = ctrl.step(s0, 0.03, active=False)
    assert u_off == 0.0


def test_bad_input_and_divergence():
    eng = DawEngine(phi0=0.7)
    with pytest.raises(InvalidParameterError, match="l5"):
        EngineControllerOptions(l5=1.5)
    with pytest.raises(InvalidParameterError, match="alpha_1"):
        EngineControllerOptions(alpha_1=-0.1)
    with pytest.raises(InvalidParameterError, match="x1d"):
        EngineController(eng, 5.0, 0.05, np.random.default_rng(0))
    eng, ctrl = _setup()
    with pytest.raises(InvalidParameterError, match="switch_on"):
        run_closed_loop(eng, ctrl, eng.fixed_point(), np.zeros((10, 2)), switch_on=20)
    with pytest.raises(DivergenceError):
        ctrl.step(ctrl.init(), float("nan"))
    tiny = EngineControllerOptions(weight_bound=1e-9)
    eng, ctrl = _setup(options=tiny)
    with pytest.raises(DivergenceError, match="diverged"):
        run_closed_loop(eng, ctrl, eng.fixed_point(), eng.sample_noise(
            np.random.default_rng(0), (50,)), switch_on=0)
