"""vance2008_lean_engine (S0-08): A7 is labelled arithmetic, B4 is judged against the fair
baselines (enrichment alone, uncontrolled, the controller's own net fuel) as pass rates over
seeds, and a broken setting makes a check fail."""

import numpy as np
import pytest

from adpkit.reproductions import get_experiment
from adpkit.reproductions._runner import evaluate_checks
from tests.reproductions.seeds import over_seeds

NAME = "vance2008_lean_engine"


def test_a7_is_arithmetic_on_the_printed_constants():
    exp = get_experiment(NAME)
    for quick in (True, False):
        (a7,) = [c for c in exp.checks(exp.make_config(quick=quick))
                 if c.metric == "hardware_reduction"]
        assert a7.basis == "arithmetic" and "arithmetic" in a7.source
        assert a7.reference == pytest.approx(1 - 0.1364 / 0.3851, abs=a7.tolerance)
    # it is the only arithmetic check; the rest are judged over seeds
    others = [c for c in exp.checks(exp.make_config(quick=True))
              if c.metric != "hardware_reduction"]
    assert {c.basis for c in others} == {"pass_rate"}
    assert all(c.pass_rate == 0.9 for c in others)


def test_fair_comparisons_on_the_same_noise(quick_run):
    rec = quick_run(NAME)
    m, a = rec.result.metrics, rec.result.arrays
    on = int(a["switch_on"])
    # controller alone and uncontrolled see the same noise until the switch-on
    np.testing.assert_allclose(a["y_controller_alone"][:on], a["y_uncontrolled"][:on],
                               rtol=1e-12)
    # the raw B4 reduction is mostly the enrichment's: alone it gives > 90 % of it
    drop = m["cov_uncontrolled"] - m["cov_controlled"]
    assert m["cov_uncontrolled"] - m["cov_uncontrolled_enriched"] > 0.9 * drop
    assert m["cov_ratio"] < m["ratio_controller_alone"]
    # the controller alone adds a little net fuel (far below the 3.9 % enrichment); the open
    # loop given that fuel lies between the uncontrolled and the enriched engine
    assert 0.0 < m["mean_u_over_MF_no_enrichment"] < 0.039
    assert m["cov_uncontrolled_enriched"] < m["cov_same_fuel_open_loop"] < m["cov_uncontrolled"]
    assert all(c.status == "pass" for c in rec.checks), rec.checks


def test_a_broken_setting_fails_a_check():
    """A sluggish outer loop (l5 = 0.9) makes the controller alone worse than no control."""
    exp = get_experiment(NAME)
    cfg = exp.make_config(quick=True, overrides={"controller.l5": "0.9", "sweep_steps": "300",
                                                 "sweep_phi0": "[0.7]"})
    metrics = exp.run(cfg, np.random.default_rng(0)).metrics
    out = {c.metric: c for c in evaluate_checks(exp.checks(cfg), metrics)}
    assert out["ratio_controller_alone"].status == "fail"
    assert out["ratio_controller_alone_vs_same_fuel"].status == "fail"


@pytest.mark.slow
@pytest.mark.parametrize("quick", [True, False])
def test_pass_rates_over_seeds(quick):
    exp = get_experiment(NAME)
    cfg = exp.make_config(quick=quick)
    n = exp.n_seeds(quick)
    rec = over_seeds(exp, cfg, range(1, n))
    rated = [c for c in rec.checks if c.pass_rate is not None]
    assert rated and all(len(c.seeds) == n for c in rated)
    assert rec.passed, [(c.metric, c.value) for c in rec.checks if c.status != "pass"]
