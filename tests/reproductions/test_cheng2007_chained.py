"""cheng2007_chained: the documented extended-basis option (generic quick/full checks:
test_all_experiments.py)."""

import pytest

from adpkit.reproductions import get_experiment
from adpkit.reproductions._runner import run_experiment

NAME = "cheng2007_chained"


def test_extended_basis_option_meets_goal(tmp_path):
    pytest.importorskip("casadi", reason="the NLP reference needs CasADi (bench extra)")
    exp = get_experiment(NAME)
    cfg = exp.make_config(quick=True, overrides={"basis": "paper_x1x2x3", "n_initial_states": "5"})
    rec = run_experiment(exp, cfg, seed=1, out=tmp_path, figures=False)
    assert rec.passed, [c for c in rec.checks if not c.passed]
    m = rec.result.metrics
    # eq. (21) + x1 x2 x3 within the 0.5 %; the paper's basis (reported alongside) not
    assert m["nlp_gap_pct_max"] <= 0.5 and m["paper_gap_pct_median"] > 0.2
    assert any("NOT the paper's basis" in n for n in rec.result.notes)
