"""Experiment dierks2010_ct_single_approximator: checks pass (quick = full, ~4 s)."""

from adpkit.experiments import get_experiment
from adpkit.experiments._runner import run_experiment

NAME = "dierks2010_ct_single_approximator"


def test_quick_mode_passes_checks(tmp_path):
    exp = get_experiment(NAME)
    rec = run_experiment(exp, exp.make_config(quick=True), seed=0, out=tmp_path)
    assert rec.passed, [c for c in rec.checks if not c.passed]
    assert len(list((tmp_path / NAME).glob("*.png"))) == 2
