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
    # every A-tier check is present
    sources = {c.source.split(" ")[1] for c in rec.checks if c.source.startswith("seed-spec")}
    assert {"A1", "A2", "A4", "A6"} <= sources
    folder = rec.folder
    for f in ("P_entries.png", "K_entries.png"):
        assert (folder / f).is_file(), f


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
