"""shih2008_egr (S0-09): effects of controller and enrichment separated, observer closed form,
the observer output estimate y^ recorded by run_closed_loop, hardware numbers disclosed, the
checks judged against fair baselines (pass rates over seeds) and closed forms."""

import numpy as np
import pytest

from adpkit.applications.engine import DawEngine, egr_engine
from adpkit.applications.engine_controller import EngineController, run_closed_loop
from adpkit.reproductions import get_experiment
from adpkit.reproductions._runner import evaluate_checks
from tests.reproductions.seeds import over_seeds

NAME = "shih2008_egr"


def test_controller_and_enrichment_effects_are_ordered(quick_run):
    m = quick_run(NAME).result.metrics
    # uncontrolled > controller alone > enrichment alone > both (same noise)
    assert (m["cov_uncontrolled"] > m["cov_controller_alone"] > m["cov_enrichment_alone"]
            > m["cov_controlled"]), m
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


def test_same_fuel_baseline_gets_the_controllers_net_fuel(quick_run):
    m = quick_run(NAME).result.metrics
    # the controller alone adds net fuel, less than the 3.9 % enrichment; open loop, more fuel
    # lowers the COV monotonically: enrichment alone < same fuel < uncontrolled
    assert 0.0 < m["mean_u_over_MF_controller_alone"] < 0.039
    assert m["cov_enrichment_alone"] < m["cov_same_fuel_open_loop"] < m["cov_uncontrolled"]


def test_no_egr_cov_is_the_fuel_noise():
    # closed form of the check cov_no_egr_over_noise: CE = 1 at phi = 1, so y = MF (1 + s xi)
    eng = DawEngine(phi0=1.0, noise_AF=0.01, noise_MF=0.01)
    d = eng.sample_noise(np.random.default_rng(7), (4000,))
    y = eng.rollout(eng.fixed_point(), 4000, noise=d).heat_release
    np.testing.assert_allclose(y[1:], eng.MF + d[:-1, 1], rtol=1e-6)


def test_checks_state_bases_and_tolerances_from_the_run_length():
    exp = get_experiment(NAME)
    quick, full = (exp.checks(exp.make_config(quick=q)) for q in (True, False))
    by = {c.metric: c for c in quick}
    assert {c.metric for c in quick if c.basis == "pass_rate"} == {
        "cov_uncontrolled", "ratio_controller_alone", "ratio_controller_alone_vs_same_fuel",
        "ratio_controlled_vs_enrichment", "max_weight_norm"}
    assert all(c.pass_rate == 0.9 for c in quick if c.basis == "pass_rate")
    # 5 sampling sigmas: 1/sqrt(2N) over N = 1500 - 500 - 100 cycles (quick)
    assert by["cov_no_egr_over_noise"].tolerance == pytest.approx(5 / np.sqrt(2 * 900))
    tol_full = {c.metric: c.tolerance for c in full}
    assert tol_full["cov_no_egr_over_noise"] < by["cov_no_egr_over_noise"].tolerance
    assert tol_full["rms_e_x1_over_ar1"] < by["rms_e_x1_over_ar1"].tolerance
    # the identity ratio_controlled = cov_controlled / cov_uncontrolled is no check
    assert "ratio_controlled" not in by


def test_same_fuel_check_fails_on_seed_0(quick_run):
    """The strongest fair baseline of the controller alone beats it: the check fails (a finding
    of the reconstruction, documented in the notes), the weaker baseline passes."""
    rec = quick_run(NAME)
    status = {c.metric: c.status for c in rec.checks}
    assert status["ratio_controller_alone_vs_same_fuel"] == "known_failure"
    assert status["ratio_controller_alone"] == "pass"
    assert "does NOT do better than its extra fuel" in " ".join(rec.result.notes)


def _pass_rates(quick: bool) -> dict[str, float]:
    exp = get_experiment(NAME)
    cfg = exp.make_config(quick=quick)
    n = exp.n_seeds(quick)
    rec = over_seeds(exp, cfg, range(1, n))
    assert all(len(c.seeds) == n for c in rec.checks if c.pass_rate is not None)
    return {c.metric: c.value for c in rec.checks if c.pass_rate is not None}


@pytest.mark.slow
@pytest.mark.parametrize("quick", [True, False])
def test_pass_rates_over_seeds(quick):
    rates = _pass_rates(quick)
    for metric in ("cov_uncontrolled", "ratio_controller_alone",
                   "ratio_controlled_vs_enrichment", "max_weight_norm"):
        assert rates[metric] >= 0.9, (metric, rates)
    assert rates["ratio_controller_alone_vs_same_fuel"] < 0.9, rates  # the documented FAIL


def test_pass_rate_checks_judge_every_seed():
    exp = get_experiment(NAME)
    checks = exp.checks(exp.make_config(quick=True))
    good = {"ratio_controller_alone": 0.8}
    out = evaluate_checks([c for c in checks if c.metric == "ratio_controller_alone"], good,
                          seed=0, other_seeds=[(1, {"ratio_controller_alone": 0.9}),
                                               (2, {"ratio_controller_alone": 1.1})])
    assert out[0].status == "fail" and out[0].seed_passed == (True, True, False)
