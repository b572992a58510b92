"""Quick run of cheng2007_linear: all checks pass (full run: slow)."""

import numpy as np
import pytest

from adpkit.experiments import get_experiment
from adpkit.experiments._runner import run_experiment

NAME = "cheng2007_linear"


def test_quick_run_passes_checks(tmp_path):
    exp = get_experiment(NAME)
    rec = run_experiment(exp, exp.make_config(quick=True), seed=0, out=tmp_path)
    assert rec.passed, [c for c in rec.checks if not c.passed]
    assert rec.checks, "the experiment must define acceptance checks"
    assert (tmp_path / NAME / "metrics.json").is_file()
    assert all(np.isfinite(v) for k, v in rec.result.metrics.items() if k != "escape_time")
    assert any("UNKNOWN" in n for n in rec.result.notes)
    m = rec.result.metrics
    assert m["weight_error_max"] < 1e-8  # tier C2
    assert m["printed_error_t0"] < 6e-5


@pytest.mark.slow
def test_full_run_passes_checks(tmp_path):
    exp = get_experiment(NAME)
    rec = run_experiment(exp, exp.make_config(quick=False), seed=0, out=tmp_path, figures=False)
    assert rec.passed, [c for c in rec.checks if not c.passed]
