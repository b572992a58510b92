"""Quick run of cheng2007_constrained_chained: all checks pass (full run: slow)."""

import numpy as np
import pytest

from adpkit.experiments import get_experiment
from adpkit.experiments._runner import run_experiment

NAME = "cheng2007_constrained_chained"


def test_quick_run_passes_checks(tmp_path):
    exp = get_experiment(NAME)
    rec = run_experiment(exp, exp.make_config(quick=True), seed=0, out=tmp_path)
    assert rec.passed, [c for c in rec.checks if not c.passed]
    assert rec.checks, "the experiment must define acceptance checks"
    assert (tmp_path / NAME / "metrics.json").is_file()
    assert all(np.isfinite(v) for k, v in rec.result.metrics.items() if k != "escape_time")
    assert any("UNKNOWN" in n for n in rec.result.notes)


@pytest.mark.slow
def test_full_run_passes_checks(tmp_path):
    exp = get_experiment(NAME)
    rec = run_experiment(exp, exp.make_config(quick=False), seed=0, out=tmp_path, figures=False)
    assert rec.passed, [c for c in rec.checks if not c.passed]
