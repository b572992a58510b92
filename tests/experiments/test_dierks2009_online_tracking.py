"""Experiment dierks2009_online_tracking: quick mode passes its checks; full mode slow."""

import pytest

from adpkit.experiments import get_experiment
from adpkit.experiments._runner import run_experiment

NAME = "dierks2009_online_tracking"


def test_quick_mode_passes_checks(tmp_path):
    exp = get_experiment(NAME)
    rec = run_experiment(exp, exp.make_config(quick=True), seed=0, out=tmp_path)
    assert rec.passed, [c for c in rec.checks if not c.passed]
    assert len(list((tmp_path / NAME).glob("*.png"))) == 4


@pytest.mark.slow
def test_full_mode_passes_checks(tmp_path):
    exp = get_experiment(NAME)
    rec = run_experiment(exp, exp.make_config(quick=False), seed=0, out=tmp_path)
    assert rec.passed, [c for c in rec.checks if not c.passed]
