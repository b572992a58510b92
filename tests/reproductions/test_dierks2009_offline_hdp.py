"""Offline HDP on the identified model (S0-05a/b): assertions specific to these experiments
(the generic quick-run checks are in test_all_experiments.py)."""

import pytest

from adpkit.reproductions import get_experiment
from adpkit.reproductions._runner import run_experiment


def test_linear_quick_meets_b3_with_margin(quick_run):
    """Tier B3 is +-0.02; with the paper's LMS rule the quick run lands within 0.002 (measured
    3.5e-4, seed 0), so the check does not pass by a thin margin."""
    m = quick_run("dierks2009_offline_hdp_linear").result.metrics
    assert m["K_error"] < 0.002, m["K_error"]
    assert m["cost_ratio"] < 1.001


@pytest.mark.parametrize("seed", [1, 2])
def test_linear_quick_b3_other_seeds(seed, tmp_path):
    exp = get_experiment("dierks2009_offline_hdp_linear")
    rec = run_experiment(exp, exp.make_config(quick=True), seed=seed, out=tmp_path,
                         figures=False)
    assert rec.passed, rec.checks
    assert rec.result.metrics["K_error"] < 0.005


def test_linear_lstsq_option_is_labelled(tmp_path):
    exp = get_experiment("dierks2009_offline_hdp_linear")
    cfg = exp.make_config(quick=True, overrides={"identifier_method": "lstsq"})
    rec = run_experiment(exp, cfg, seed=0, out=tmp_path, figures=False)
    assert rec.result.metrics["K_error"] < 1e-3
    assert any("NOT the paper's rule" in n for n in rec.result.notes)
