"""The jagannathan_lqr_pi_vi experiment: quick mode passes its A1/A2/A4/A6 checks; CLI --json."""

from __future__ import annotations

import json
import subprocess
import sys

import numpy as np
import pytest
import scipy.linalg as sla

from adpkit.reproductions import get_experiment
from adpkit.reproductions._runner import run_experiment
from adpkit.solvers.lqr import Exploration, LQROptions
from tests.reproductions.seeds import over_seeds

NAME = "jagannathan_lqr_pi_vi"
ALGS = ("pi_model", "vi_model", "pi_data", "vi_data", "actor_critic", "q_learning")


def _P_dare() -> np.ndarray:
    A = np.array([[0.0, -0.8], [0.8, 1.8]])
    B = np.array([[0.0], [-1.0]])
    return sla.solve_discrete_are(A, B, np.eye(2), np.eye(1))


def test_quick_mode_metrics_and_figures(quick_run):
    rec = quick_run(NAME)
    m = rec.result.metrics
    P = _P_dare()
    np.testing.assert_allclose(
        [m["dare_P11"], m["dare_2P12"], m["dare_P22"]], [P[0, 0], 2 * P[0, 1], P[1, 1]], rtol=1e-12
    )
    for name in ALGS:
        assert m[f"{name}_P_rel_error"] <= 1e-8
        assert m[f"{name}_converged"] == 1.0
        h = rec.result.arrays[f"{name}_p_history"]
        np.testing.assert_allclose(h[-1], [P[0, 0], 2 * P[0, 1], P[1, 1]], rtol=1e-8)
    assert m["pi_model_n_samples"] == 0 and m["pi_data_n_samples"] > 0
    # every A-tier check is present, and every check passed with its reason stated
    for tier in ("A1", "A2", "A4", "A6"):
        assert any(tier in c.source for c in rec.checks), tier
    assert all(c.status == "pass" and c.basis for c in rec.checks), rec.checks
    folder = rec.folder
    for f in ("P_entries.png", "K_entries.png"):
        assert (folder / f).is_file(), f


def _hewer_and_riccati_iterates(n_pi: int, n_vi: int) -> tuple[list, list]:
    """Model-based PI (Hewer: Lyapunov solve + gain) from K0 and VI (Riccati difference
    equation) from P0 = 0, written out here with numpy/scipy only (independent of adpkit)."""
    A = np.array([[0.0, -0.8], [0.8, 1.8]])
    B = np.array([[0.0], [-1.0]])
    Q, R = np.eye(2), np.eye(1)
    K = -np.array([[0.5, 1.4]])
    pi = []
    for _ in range(n_pi):
        Acl = A - B @ K
        P = sla.solve_discrete_lyapunov(Acl.T, Q + K.T @ R @ K)
        pi.append(P)
        K = np.linalg.solve(R + B.T @ P @ B, B.T @ P @ A)
    vi, P = [], np.zeros((2, 2))
    for _ in range(n_vi):
        K = np.linalg.solve(R + B.T @ P @ B, B.T @ P @ A)
        P = Q + K.T @ R @ K + (A - B @ K).T @ P @ (A - B @ K)
        vi.append(P)
    return pi, vi


def test_model_iterates_equal_hewer_and_riccati_difference(quick_run):
    """Each iterate (not only the limit) against an independent computation: PI is Hewer's
    algorithm, VI from P0 = 0 the Riccati difference equation (agreement to rounding)."""
    a = quick_run(NAME).result.arrays
    h_pi, h_vi = a["pi_model_p_history"], a["vi_model_p_history"]
    pi, vi = _hewer_and_riccati_iterates(len(h_pi), len(h_vi))
    w = lambda P: [P[0, 0], 2 * P[0, 1], P[1, 1]]  # noqa: E731
    np.testing.assert_allclose(h_pi, [w(P) for P in pi], rtol=1e-12, atol=1e-12)
    np.testing.assert_allclose(h_vi, [w(P) for P in vi], rtol=1e-11, atol=1e-11)


def test_pass_rate_checks_over_three_seeds():
    """Quick mode judges the data-driven solvers on 3 seeds (pass rate 1: exact for every
    full-rank draw); the per-seed values are recorded."""
    exp = get_experiment(NAME)
    cfg = exp.make_config(quick=True)
    assert exp.n_seeds(True) == 3
    rec = over_seeds(exp, cfg, (1, 2))
    rated = [c for c in rec.checks if c.pass_rate is not None]
    assert {c.metric for c in rated} >= {f"{a}_P_rel_error" for a in ALGS[2:]}
    for c in rated:
        assert c.seeds == (0, 1, 2) and c.status == "pass" and c.value == 1.0, c
    assert rec.passed


@pytest.mark.filterwarnings("ignore::adpkit.errors.ConvergenceWarning")
def test_a_broken_setting_fails_the_iteration_checks():
    """Stopping the solvers after 3 iterations leaves every solver short of 1e-8: the A6
    checks fail (they can fail), and the figures still draw."""
    exp = get_experiment(NAME)
    cfg = exp.make_config(quick=True, overrides={"lqr.max_iter": "3"})
    rec = run_experiment(exp, cfg, seed=0, figures=False)
    failed = {c.metric for c in rec.checks if c.status == "fail"}
    assert {"pi_model_iters_to_1e-8", "vi_model_iters_to_1e-8", "pi_model_P_rel_error",
            "vi_data_P_rel_error"} <= failed
    assert "dare_P11" not in failed


def test_same_seed_same_arrays():
    exp = get_experiment(NAME)
    cfg = exp.make_config(quick=True)
    a = run_experiment(exp, cfg, seed=3, figures=False).result.arrays
    b = run_experiment(exp, cfg, seed=3, figures=False).result.arrays
    assert a.keys() == b.keys()
    for k in a:
        np.testing.assert_array_equal(a[k], b[k])


def test_cli_quick_json(tmp_path):
    proc = subprocess.run(
        [sys.executable, "-m", "adpkit", "run", NAME, "--quick", "--json", "--out", str(tmp_path)],
        capture_output=True,
        text=True,
        timeout=120,
    )
    assert proc.returncode == 0, proc.stderr
    payload = json.loads(proc.stdout)
    assert payload["passed"] is True
    assert payload["metrics"]["q_learning_P_rel_error"] <= 1e-8
    assert set(payload["metrics"]) >= {f"{a}_n_iter" for a in ALGS}


@pytest.mark.slow
def test_full_mode_pass_rates_over_30_seeds():
    """Full mode: the pass-rate checks hold on every one of seeds 0-29."""
    exp = get_experiment(NAME)
    cfg = exp.make_config(quick=False)
    n = exp.n_seeds(False)
    assert n >= 20
    rec = over_seeds(exp, cfg, range(1, n), figures=False)
    for c in rec.checks:
        if c.pass_rate is not None:
            assert len(c.seeds) == n and all(c.seed_passed), c
    assert rec.passed, [c for c in rec.checks if c.status != "pass"]


@pytest.mark.slow
def test_full_mode_uses_20_samples_per_iteration():
    exp = get_experiment(NAME)
    rec = run_experiment(exp, exp.make_config(quick=False), seed=1)
    assert rec.passed, [c for c in rec.checks if not c.passed]
    assert rec.result.metrics["pi_data_n_samples"] == 20 * rec.result.metrics["pi_data_n_iter"]


def test_config_nests_the_solver_options():
    exp = get_experiment(NAME)
    cfg = exp.make_config(quick=True)
    assert isinstance(cfg.lqr, LQROptions) and isinstance(cfg.q_exploration, Exploration)
    assert (cfg.lqr.samples_per_iter, cfg.lqr.max_iter, cfg.lqr.tol) == (10, 60, 1e-12)
    cfg = exp.make_config(overrides={"lqr.tol": "1e-9", "q_exploration.probe_std": "0.5"})
    assert cfg.lqr.tol == 1e-9 and cfg.q_exploration.probe_std == 0.5
    assert cfg.lqr.samples_per_iter == 20  # full mode
