"""Experiment abukhalaf2006_hinf_pi: quick mode in the default run, full mode marked slow."""

import numpy as np
import pytest

from adpkit.experiments import get_experiment
from adpkit.experiments._runner import run_experiment


def test_quick(tmp_path):
    exp = get_experiment("abukhalaf2006_hinf_pi")
    rec = run_experiment(exp, exp.make_config(quick=True), seed=0, out=tmp_path)
    assert rec.passed, rec.checks
    m = rec.result.metrics
    assert m["lq_P_error"] < 1e-9
    # the pole-placement u0's closed loop has an L2 gain above gamma: its inner loop must fail
    assert m["pp_u0_closed_loop_hinf_norm"] > 10.0 > m["lqr_u0_closed_loop_hinf_norm"]
    assert m["con_max_abs_u"] <= 2.0
    assert any(p.suffix == ".png" for p in tmp_path.rglob("*"))


def test_deterministic(tmp_path):
    exp = get_experiment("abukhalaf2006_hinf_pi")
    cfg = exp.make_config(quick=True)
    a = exp.run(cfg, np.random.default_rng(1))
    b = exp.run(cfg, np.random.default_rng(1))
    np.testing.assert_array_equal(a.arrays["nl_weights"], b.arrays["nl_weights"])


@pytest.mark.slow
def test_full(tmp_path):
    exp = get_experiment("abukhalaf2006_hinf_pi")
    rec = run_experiment(exp, exp.make_config(quick=False), seed=0, out=tmp_path)
    assert rec.passed, rec.checks
