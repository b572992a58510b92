"""The issue-10 checks of the Cheng-Lewis experiments: without CasADi the NLP checks are listed
as ``skipped`` with the reason (never dropped), the residual baseline is judged on the solver's
own held-out states, and a broken setting makes a check fail."""

import sys

import numpy as np
import pytest

from adpkit.reproductions import get_experiment
from adpkit.reproductions._runner import run_experiment

#: cheap settings: no escape run, no second basis, two NLP states
TINY = {"escape_horizon": "0", "compare_extended": "false", "n_initial_states": "2"}
NLP_CHECKS = {
    "cheng2007_chained": {"nlp_gap_pct_min", "nlp_gap_over_bound_pct_max",
                          "nlp_gap_median_minus_lq_pct"},
    "cheng2007_constrained_chained": {"nlp_gap_pct_min", "nlp_gap_over_bound_pct_max",
                                      "nlp_gap_median_minus_lq_pct"},
    "cheng2007_constrained_linear3": {"nlp_gap_pct_min", "nlp_gap_over_bound_pct_max",
                                      "x0_nlp_gap_over_bound_pct"},
}
OVERRIDES = {
    "cheng2007_chained": TINY,
    "cheng2007_constrained_chained": TINY,
    # a shorter horizon and a coarser mesh (rank 6 needs 6 points; 3^3 = 27); at t_final = 3
    # the unstable end of the horizon takes x below the Fig. 16 axis and state_min fails
    "cheng2007_constrained_linear3": {"t_final": "5", "nlp_horizon": "3", "mesh_per_axis": "3",
                                      "n_initial_states": "2"},
}


@pytest.fixture
def no_casadi(monkeypatch):
    """`import casadi` raises ImportError, as on an install without the bench extra."""
    monkeypatch.setitem(sys.modules, "casadi", None)
    with pytest.raises(ImportError):
        import casadi  # noqa: F401


@pytest.mark.parametrize("name", sorted(NLP_CHECKS))
def test_without_casadi_nlp_checks_are_skipped_with_the_reason(name, no_casadi, tmp_path):
    exp = get_experiment(name)
    cfg = exp.make_config(quick=True, overrides=OVERRIDES[name])
    rec = run_experiment(exp, cfg, seed=0, out=tmp_path, figures=False)
    skipped = {c.metric: c for c in rec.checks if c.status == "skipped"}
    assert set(skipped) == NLP_CHECKS[name]
    for c in skipped.values():
        assert "CasADi is not installed" in c.reason and "adpkit[bench]" in c.reason
        assert c.basis and c.source  # still says what it would have checked, and why
    # the checks that need no NLP still run, and the run is not failed by the skipped rows
    assert any(c.status == "pass" for c in rec.checks)
    assert rec.passed and rec.n_skipped == len(NLP_CHECKS[name])
    # the gap metrics exist (NaN) so the report can list them
    for g in exp.gaps:
        assert g.metric in rec.result.metrics
    assert any("CasADi is not installed" in n for n in rec.result.notes)


def test_residual_baseline_uses_the_solvers_held_out_states():
    """relative_residual over held_out_states reproduces the solver's hjb_residual_relative,
    so the Riccati-value baseline is judged on exactly the same states and times."""
    from adpkit.mesh import grid_mesh
    from adpkit.reproductions.cheng2007_chained import (
        ChainedSystem,
        held_out_states,
        make_basis,
        make_cost,
        relative_residual,
    )
    from adpkit.solvers.finite_horizon import solve_finite_horizon

    cfg = get_experiment("cheng2007_chained").make_config()
    cost = make_cost(cfg, (1.0, 2.0))
    res = solve_finite_horizon(ChainedSystem(), cost, make_basis("paper"),
                               grid_mesh(-0.5, 0.5, 5, 3), 1.0, options=cfg.solver)
    V, ts = held_out_states(res, cfg.solver)
    np.testing.assert_allclose(relative_residual(res.hjb_residual, cost, V, ts),
                               res.stats["hjb_residual_relative"], rtol=1e-12)


def test_a_larger_mesh_box_fails_the_lq_baseline(tmp_path):
    """On [-1, 1]^3 the eq. (21) fit spreads over states the trajectories never reach and the
    NN's median gap exceeds the linearized LQ feedback's: the baseline check must fail."""
    pytest.importorskip("casadi", reason="the NLP reference needs CasADi (bench extra)")
    exp = get_experiment("cheng2007_chained")
    cfg = exp.make_config(quick=True, overrides=TINY | {"mesh_half_width": "1.0",
                                                        "n_initial_states": "6"})
    rec = run_experiment(exp, cfg, seed=0, out=tmp_path, figures=False)
    status = {c.metric: c.status for c in rec.checks}
    assert status["nlp_gap_median_minus_lq_pct"] == "fail"
    # the verification bound is a theorem: it holds for the poor fit too
    assert status["nlp_gap_over_bound_pct_max"] == "pass"
    assert status["closed_loop_identity_excess_pct_max"] == "pass"
    assert not rec.passed
