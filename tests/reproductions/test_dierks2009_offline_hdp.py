"""Offline HDP on the identified model (S0-05a/b): assertions specific to these experiments
(the generic quick-run checks are in test_all_experiments.py)."""

from dataclasses import fields

import numpy as np
import pytest

from adpkit.errors import InsufficientExcitationError, InvalidParameterError
from adpkit.learners.identifier import IdentifierOptions
from adpkit.reproductions import get_experiment
from adpkit.reproductions._runner import run_experiment
from adpkit.solvers.hdp import HDPOptions
from tests.reproductions.seeds import over_seeds


def test_linear_quick_meets_b3_with_margin(quick_run):
    """Tier B3 is +-0.02; with the paper's LMS rule the quick run lands within 0.002 (measured
    3.5e-4, seed 0), so the check does not pass by a thin margin."""
    rec = quick_run("dierks2009_offline_hdp_linear")
    m = rec.result.metrics
    assert m["K_error"] < 0.002, m["K_error"]
    assert m["cost_ratio"] < 1.001
    assert all(c.status == "pass" and c.basis for c in rec.checks), rec.checks


def _with_seeds(name: str, quick: bool, **kw):
    """Run ``name`` at seed 0 and judge its pass-rate checks over exp.n_seeds(quick) seeds."""
    exp = get_experiment(name)
    cfg = exp.make_config(quick=quick)
    n = exp.n_seeds(quick)
    return over_seeds(exp, cfg, range(1, n), **kw)


@pytest.mark.slow
def test_linear_quick_pass_rates_over_three_seeds():
    """Quick mode: the identifier-dependent checks (B3, its cost and g_hat forms, the
    identification error) are judged over seeds 0-2 and hold on each."""
    rec = _with_seeds("dierks2009_offline_hdp_linear", quick=True, figures=False)
    rated = [c for c in rec.checks if c.pass_rate is not None]
    assert {c.metric for c in rated} == {"K_error", "cost_ratio", "g_hat_error",
                                         "ident_error_ratio"}
    for c in rated:
        assert c.seeds == (0, 1, 2) and all(c.seed_passed), c
    k = next(c for c in rated if c.metric == "K_error")
    assert max(k.seed_values) < 0.005  # B3 is 0.02: the seeds do not pass by a thin margin
    assert rec.passed, rec.checks


@pytest.mark.slow
def test_linear_full_pass_rates_over_20_seeds():
    rec = _with_seeds("dierks2009_offline_hdp_linear", quick=False, figures=False)
    for c in rec.checks:
        if c.pass_rate is not None:
            assert len(c.seeds) == 20, c
    assert rec.passed, [c for c in rec.checks if c.status != "pass"]


def test_linear_derived_tolerances():
    """The B3-derived bounds (checks of cost_ratio and g_hat_error) mean what they say: a gain
    on the corner of B3's box costs at most the bound and reaches it to grid accuracy; an
    input-matrix error of the derived size moves the DARE gain by <= 0.02 (to first order)."""
    from adpkit.oracles.riccati import dare, dt_policy_cost
    from adpkit.reproductions.dierks2009_offline_hdp_linear import (
        B3_TOL,
        _plant,
        gain_box_cost_bound,
        input_matrix_tolerance,
    )

    A, B = _plant()
    A_, B_ = np.array(A), np.array(B)
    sol = dare(A_, B_, np.eye(2), np.eye(1))
    bound = gain_box_cost_bound(A, B)
    assert 1.0 < bound < 1.01
    ratios = []
    for s1 in (-1, 1):
        for s2 in (-1, 1):
            K = sol.K + B3_TOL * np.array([[s1, s2]])
            P_K = dt_policy_cost(A_, B_, np.eye(2), np.eye(1), K)
            ratios.append(np.max(np.linalg.eigvals(np.linalg.solve(sol.P, P_K)).real))
    assert max(ratios) <= bound + 1e-12 and max(ratios) > 1 + 0.9 * (bound - 1)
    tol = input_matrix_tolerance(A, B)
    assert 0.005 < tol < B3_TOL
    worst = 0.0
    for d in ([tol, tol], [tol, -tol], [-tol, tol], [-tol, -tol]):
        K = dare(A_, B_ + np.array(d)[:, None], np.eye(2), np.eye(1)).K
        worst = max(worst, float(np.max(np.abs(K - sol.K))))
    assert 0.5 * B3_TOL < worst <= 1.1 * B3_TOL


def test_linear_a_broken_identifier_fails_b3(tmp_path):
    """3 passes of the tuning laws instead of 40: the identified model is poor, and B3, its
    cost form and the g_hat check fail, while the known-model C1 checks still pass."""
    exp = get_experiment("dierks2009_offline_hdp_linear")
    rec = run_experiment(exp, exp.make_config(quick=True, overrides={"n_epochs": "3"}),
                         seed=0, figures=False)
    failed = {c.metric for c in rec.checks if c.status == "fail"}
    assert {"K_error", "cost_ratio", "g_hat_error"} <= failed
    assert not failed & {"known_K_error", "known_p_error", "known_higher_order_max"}


def test_linear_lstsq_option_is_labelled(tmp_path):
    """The batch least squares needs full-rank features (the rule of adpkit._linalg): 30 units
    at scale 0.1 give them (measured K_error 2.7e-6, seed 0); the default 100 units at scale
    0.03 are numerically collinear and are refused instead of truncated."""
    exp = get_experiment("dierks2009_offline_hdp_linear")
    cfg = exp.make_config(quick=True, overrides={"identifier_method": "lstsq", "n_hidden": "30",
                                                 "input_scale": "0.1"})
    rec = run_experiment(exp, cfg, seed=0, out=tmp_path, figures=False)
    assert rec.result.metrics["K_error"] < 1e-3
    assert any("NOT the paper's rule" in n for n in rec.result.notes)
    cfg = exp.make_config(quick=True, overrides={"identifier_method": "lstsq"})
    with pytest.raises(InsufficientExcitationError, match=r"rank \d+ but there are 101 unknowns"):
        run_experiment(exp, cfg, seed=0, out=tmp_path / "collinear", figures=False)


def test_configs_nest_the_options():
    """The Configs hold the solver's and the identifier's Options (no copied fields), and
    --set reaches them by dotted keys."""
    for name in ("dierks2009_offline_hdp_linear", "dierks2009_offline_hdp_nonlinear"):
        exp = get_experiment(name)
        cfg = exp.make_config(quick=True, overrides={"hdp.max_iter": "7",
                                                     "identifier.alpha_s": "0.05"})
        assert cfg.hdp == HDPOptions(u_bounds=(-1.5, 1.5), max_iter=7)
        assert cfg.identifier == IdentifierOptions(alpha_s=0.05)
        assert not {"alpha_s", "max_iter", "u_bound"} & {f.name for f in fields(cfg)}
    exp = get_experiment("hdp_insufficient_iterations")
    assert exp.make_config().hdp == HDPOptions(u_bounds=(-1e4, 1e4))
    with pytest.raises(InvalidParameterError, match="HDPOptions.max_iter"):
        exp.make_config(overrides={"hdp.max_iter": "0"})


NONLINEAR = "dierks2009_offline_hdp_nonlinear"


def test_nonlinear_quick_checks_and_gaps(quick_run):
    """Every check passes with its basis; the known-dynamics HDP is at the exact optimum to
    rounding of the cost (the NLP oracle), the identified-model policy a few 1e-3 above."""
    rec = quick_run(NONLINEAR)
    assert all(c.status == "pass" and c.basis for c in rec.checks), rec.checks
    m = rec.result.metrics
    assert 0 <= m["cost_gap_known"] < 1e-6
    assert 0 < m["cost_gap_identified"] < 0.01
    assert abs(m["cost_gap_identified"] - (m["cost_ratio"] - 1)) < 1e-6  # known ~ optimum


def test_dt_optimal_costs_equals_the_riccati_difference_equation():
    """The NLP oracle on a linear plant: the T-step optimum without terminal cost is
    x0^T P_T x0, P_T from the Riccati difference equation with P_0 = 0 (independent)."""
    from adpkit.costs.quadratic import QuadraticCost
    from adpkit.reproductions.dierks2009_offline_hdp_nonlinear import dt_optimal_costs
    from adpkit.systems import DiscreteLinearSystem

    A = np.array([[0.0, -0.5], [-0.9, 0.0]])
    B = np.array([[0.0], [1.0]])
    T = 30
    x0s = np.array([[0.5, -0.3], [-0.2, 0.4], [0.1, 0.1]])
    J, grad = dt_optimal_costs(DiscreteLinearSystem(A, B), QuadraticCost(np.eye(2), 1.0), x0s,
                               T, np.zeros((T, 3, 1)))
    P = np.zeros((2, 2))
    for _ in range(T):
        K = np.linalg.solve(1.0 + B.T @ P @ B, B.T @ P @ A)
        P = np.eye(2) + K.T @ K + (A - B @ K).T @ P @ (A - B @ K)
    np.testing.assert_allclose(J, np.einsum("bi,ij,bj->b", x0s, P, x0s), rtol=1e-9)
    assert grad < 1e-6


def test_central_difference_linearization_matches_the_analytic_jacobian():
    from adpkit.reproductions.dierks2009_offline_hdp_nonlinear import (
        A_LIN,
        central_difference_linearization,
    )
    from adpkit.systems.jagannathan import DierksOfflineNonlinear

    sysm = DierksOfflineNonlinear()
    A_fd, B_fd = central_difference_linearization(sysm)
    np.testing.assert_allclose(A_fd, sysm.f_jacobian(np.zeros(2)), atol=1e-9)
    np.testing.assert_allclose(A_fd, A_LIN, atol=1e-9)
    np.testing.assert_allclose(B_fd, [[0.0], [1.0]], atol=1e-9)


@pytest.mark.slow
def test_nonlinear_a_broken_identifier_fails_the_baseline():
    """3 passes of the tuning laws: the identified-model policy loses to the least-squares
    linear model + DARE from the same data by more than B3's cost resolution."""
    exp = get_experiment(NONLINEAR)
    rec = run_experiment(exp, exp.make_config(quick=True, overrides={"n_epochs": "3"}),
                         seed=0, figures=False)
    failed = {c.metric for c in rec.checks if c.status == "fail"}
    assert "cost_identified_vs_ls_baseline" in failed, rec.checks
    assert not failed & {"known_p_lin_order", "lin_P11", "nlp_max_gradient"}


@pytest.mark.slow
def test_nonlinear_quick_pass_rates_over_three_seeds():
    rec = _with_seeds(NONLINEAR, quick=True, figures=False)
    rated = [c for c in rec.checks if c.pass_rate is not None]
    assert len(rated) == 4
    for c in rated:
        assert c.seeds == (0, 1, 2) and all(c.seed_passed), c
    assert rec.passed, rec.checks


@pytest.mark.slow
def test_nonlinear_full_pass_rates_over_20_seeds():
    rec = _with_seeds(NONLINEAR, quick=False, figures=False)
    for c in rec.checks:
        if c.pass_rate is not None:
            assert len(c.seeds) == 20, c
    assert rec.passed, [c for c in rec.checks if c.status != "pass"]
