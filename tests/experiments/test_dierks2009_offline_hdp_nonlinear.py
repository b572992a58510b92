"""Experiment dierks2009_offline_hdp_nonlinear: quick mode passes its checks (default run),
full mode marked slow; the figures are written."""

import pytest

from adpkit.experiments import get_experiment
from adpkit.experiments._runner import run_experiment

NAME = "dierks2009_offline_hdp_nonlinear"


def test_quick_mode_passes_checks(tmp_path):
    exp = get_experiment(NAME)
    rec = run_experiment(exp, exp.make_config(quick=True), seed=0, out=tmp_path)
    assert rec.passed, [c for c in rec.checks if not c.passed]
    assert (tmp_path / NAME / "metrics.json").is_file()
    assert len(list((tmp_path / NAME).glob("*.png"))) >= 2


@pytest.mark.slow
def test_full_mode_passes_checks(tmp_path):
    exp = get_experiment(NAME)
    rec = run_experiment(exp, exp.make_config(quick=False), seed=0, out=tmp_path)
    assert rec.passed, [c for c in rec.checks if not c.passed]
