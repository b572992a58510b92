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


def test_a_loose_weight_ode_fails_tier_C2(tmp_path):
    """The C2 check can fail: with rtol = 1e-6 the weight ODE misses the Riccati DE by more
    than 1e-8 (the printed-value checks, at 5e-5, still pass)."""
    from adpkit.reproductions._runner import run_experiment

    exp = get_experiment("cheng2007_linear")
    cfg = exp.make_config(overrides={"solver.rtol": "1e-6", "solver.atol": "1e-6"})
    rec = run_experiment(exp, cfg, seed=0, out=tmp_path, figures=False)
    status = {c.metric: c.status for c in rec.checks}
    assert status["weight_error_max"] == "fail"
    assert status["printed_error_t0"] == "pass"
    assert not rec.passed
