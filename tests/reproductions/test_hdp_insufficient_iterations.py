"""Experiment hdp_insufficient_iterations (S0-05c, substitute plant): 10 iterations diverge,
1000 converge; the truncated policy is exactly the 10th Riccati difference iterate."""

import numpy as np
import pytest

from adpkit.reproductions import get_experiment
from adpkit.reproductions._runner import run_experiment

NAME = "hdp_insufficient_iterations"


def test_quick_run_is_labelled_a_substitute(quick_run):
    rec = quick_run(NAME)
    assert (rec.folder / "regulation_errors.png").is_file()
    assert any("SUBSTITUTE" in n for n in rec.result.notes)


def test_truncated_policy_is_riccati_iterate(quick_run):
    """Independent check: the 10-iteration closed loop equals the 10th VI gain from P_0 = 0."""
    cfg = get_experiment(NAME).make_config(quick=True)
    rec = quick_run(NAME)
    A = np.eye(2) + cfg.Ts * np.array([[0.0, 1.0], [cfg.a21, cfg.a22]])
    B = cfg.Ts * np.array([[0.0], [cfg.b]])
    P = np.zeros((2, 2))
    for _ in range(cfg.few_iterations):
        K = np.linalg.solve(1.0 + B.T @ P @ B, B.T @ P @ A)
        P = np.eye(2) + A.T @ P @ (A - B @ K)
    x = np.array(cfg.x0)
    for _ in range(15):
        x = (A - B @ K) @ x
    np.testing.assert_allclose(rec.result.arrays["e_few"][15], x, rtol=1e-6)


def test_every_check_has_an_independent_reference(quick_run):
    """The oracle references (Riccati difference / DARE trajectories) are computed without the
    HDP solver, and every check passes with a basis."""
    rec = quick_run(NAME)
    assert all(c.status == "pass" and c.basis for c in rec.checks), rec.checks
    bases = {c.metric: c.basis for c in rec.checks}
    assert bases["few_K_error_rde"] == "oracle" and bases["many_final_error"] == "oracle"


@pytest.mark.parametrize(("override", "must_fail"), [
    # enough iterations for the "few" run: it stabilizes, the divergence checks fail
    ({"few_iterations": "60"}, {"few_spectral_radius", "few_max_error_1p5s"}),
    # a loose stopping rule: the "converged" policy misses the DARE gain
    ({"hdp.tol": "1e-3"}, {"many_K_error"}),
])
def test_a_broken_setting_fails_a_check(override, must_fail):
    exp = get_experiment(NAME)
    rec = run_experiment(exp, exp.make_config(quick=True, overrides=override), seed=0,
                         figures=False)
    failed = {c.metric for c in rec.checks if c.status == "fail"}
    assert must_fail <= failed, (failed, rec.checks)
