"""Experiment dierks2012_online_regulation_linear: B1/B2 checks pass (quick = full, ~1.5 s)."""

from adpkit.experiments import get_experiment
from adpkit.experiments._runner import run_experiment

NAME = "dierks2012_online_regulation_linear"


def test_quick_mode_passes_checks(tmp_path):
    exp = get_experiment(NAME)
    rec = run_experiment(exp, exp.make_config(quick=True), seed=0, out=tmp_path)
    assert rec.passed, [c for c in rec.checks if not c.passed]
    assert len(list((tmp_path / NAME).glob("*.png"))) == 3
    m = rec.result.metrics
    assert abs(m["Wc_1"] - 1.5063) < 0.01 and abs(m["WA_2"] - 1.2561) < 0.015
