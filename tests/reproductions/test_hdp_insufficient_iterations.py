"""Experiment hdp_insufficient_iterations (S0-05c, substitute plant): 10 iterations diverge,
1000 converge; the truncated policy is exactly the 10th Riccati difference iterate."""

import numpy as np

from adpkit.reproductions import get_experiment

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
