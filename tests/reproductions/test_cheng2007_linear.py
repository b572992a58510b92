"""cheng2007_linear: tier C2 and the printed S1-03 weights (generic checks:
test_all_experiments.py)."""

import pytest

from adpkit.errors import InvalidParameterError
from adpkit.reproductions import get_experiment
from adpkit.solvers.finite_horizon import FiniteHorizonOptions


def test_quick_metrics(quick_run):
    rec = quick_run("cheng2007_linear")
    assert any("UNKNOWN" in n for n in rec.result.notes)
    m = rec.result.metrics
    assert m["weight_error_max"] < 1e-8  # tier C2
    assert m["printed_error_t0"] < 6e-5


def test_config_nests_the_solver_options():
    exp = get_experiment("cheng2007_linear")
    assert exp.make_config().solver == FiniteHorizonOptions(method="DOP853", rtol=1e-12,
                                                            atol=1e-12)
    cfg = exp.make_config(overrides={"solver.rtol": "1e-9"})
    assert cfg.solver.rtol == 1e-9 and cfg.solver.method == "DOP853"
    with pytest.raises(InvalidParameterError, match="rtol"):
        exp.make_config(overrides={"solver.rtol": "-1"})
