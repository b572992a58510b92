"""shih2008_egr (S0-09): effects of controller and enrichment separated, observer closed form,
the observer output estimate y^ recorded by run_closed_loop, hardware numbers disclosed."""

import numpy as np
import pytest

from adpkit.applications.engine import DawEngine, egr_engine
from adpkit.applications.engine_controller import EngineController, run_closed_loop

NAME = "shih2008_egr"


def test_controller_and_enrichment_effects_are_ordered(quick_run):
    m = quick_run(NAME).result.metrics
    # uncontrolled > controller alone > enrichment alone > both (same noise)
    assert (m["cov_uncontrolled"] > m["cov_controller_alone"] > m["cov_enrichment_alone"]
            > m["cov_controlled"]), m
    assert m["ratio_controlled"] == pytest.approx(m["cov_controlled"] / m["cov_uncontrolled"])
    # the enrichment does most of it: alone it is within 15 % of controller + enrichment
    assert m["ratio_controlled_vs_enrichment"] > 0.85
    # the controller alone restores the deterministic fixed point's mean heat release (+-1 %)
    assert m["mean_y_over_fixed_point_uncontrolled"] < 0.97
    assert m["mean_y_over_fixed_point_controller_alone"] == pytest.approx(1.0, abs=0.01)


def test_same_noise_before_switch_on(quick_run):
    a = quick_run(NAME).result.arrays
    on = int(a["switch_on"])
    np.testing.assert_allclose(a["y_controller_alone"][:on], a["y_uncontrolled"][:on],
                               rtol=1e-12)
    assert np.all(a["u"][:on] == 0.0) and np.all(a["u_controller_alone"][:on] == 0.0)
    assert np.any(a["u"][on:] != 0.0)


def test_observer_error_obeys_the_ar1_law_on_the_egr_plant():
    eng = egr_engine(DawEngine(phi0=1.0), 0.18)
    xs = eng.fixed_point()
    T, on = 400, 100
    d = eng.sample_noise(np.random.default_rng(3), (T,))
    ctrl = EngineController(eng, xs[0], xs[1], np.random.default_rng(4))
    run = run_closed_loop(eng, ctrl, xs, d, switch_on=on, x_hat0=xs * [1.05, 0.95])
    e = run.states - run.estimates
    # default gains l1 = R F_E, l2 = F_E: e(k+1) = F_E e(k) + d(k) exactly (up to rounding)
    np.testing.assert_allclose(e[1:], eng.F * e[:-1] + d, rtol=0, atol=1e-13)
    assert eng.F == pytest.approx(0.14 + 0.18 * 0.86)


def test_output_estimates_are_the_observers_y_hat():
    eng = egr_engine(DawEngine(phi0=1.0), 0.18)
    xs = eng.fixed_point()
    T = 60
    d = eng.sample_noise(np.random.default_rng(5), (T,))
    ctrl = EngineController(eng, xs[0], xs[1], np.random.default_rng(6))
    run = run_closed_loop(eng, ctrl, xs, d, switch_on=20)
    assert run.output_estimates.shape == (T,) and run.output_estimates[0] == 0.0  # W_o = 0
    # replay by hand: y^(k) drives the normalized output-NN law W_o += a s_o (y - y^)/(1+|s_o|^2)
    state = ctrl.init()
    for k in range(T):
        y_hat = ctrl.output_estimate(state)
        assert y_hat == run.output_estimates[k]
        s_o = ctrl._s_o(state.x_hat)
        new, _ = ctrl.step(state, run.heat_release[k], active=k >= 20)
        expected = state.W_o + ctrl.options.alpha_o * s_o * (run.heat_release[k] - y_hat) / (
            1.0 + s_o @ s_o)
        np.testing.assert_allclose(new.W_o, expected, rtol=1e-12, atol=1e-15)
        state = new
    assert abs(run.output_estimates[-1] - run.heat_release[-1]) < 0.5 * run.heat_release[-1]


def test_notes_disclose_reconstruction_and_hardware_numbers(quick_run):
    notes = " ".join(quick_run(NAME).result.notes)
    for word in ("RECONSTRUCTION", "UNKNOWN", "NOT reproducible", "-4.76e-6", "-0.00229",
                 "secondary EGR-loop controller"):
        assert word in notes, word
