"""Experiment abukhalaf2006_hinf_pi: C3 and the S1-07 pole-placement caveat (generic quick/full
checks: test_all_experiments.py)."""

import numpy as np

from adpkit.reproductions import get_experiment
from adpkit.solvers.hinf_pi import HinfPIOptions


def test_quick_metrics(quick_run):
    m = quick_run("abukhalaf2006_hinf_pi").result.metrics
    assert m["lq_P_error"] < 1e-9
    # the pole-placement u0's closed loop has an L2 gain above gamma: its inner loop must fail
    assert m["pp_u0_closed_loop_hinf_norm"] > 10.0 > m["lqr_u0_closed_loop_hinf_norm"]
    # the 45-term values fit the nonlinear HJI far better than the game-ARE value x^T P x
    assert m["nl_hji_residual_ratio_to_game_are"] < 0.2
    assert m["con_hji_residual_ratio_to_game_are"] < 0.2
    # the learned LQ saddle gains (published beside S1-08's) are the game ARE's
    from adpkit.reproductions.abukhalaf2006_hinf_pi import PRINTED_D, PRINTED_U

    u = np.array([m[f"lq_u_gain_{i}"] for i in range(1, 5)])
    d = np.array([m[f"lq_d_gain_{i}"] for i in range(1, 5)])
    np.testing.assert_allclose(u, PRINTED_U, atol=5e-5)
    np.testing.assert_allclose(d, PRINTED_D, atol=5e-5)


def test_deterministic():
    exp = get_experiment("abukhalaf2006_hinf_pi")
    cfg = exp.make_config(quick=True)
    a = exp.run(cfg, np.random.default_rng(1))
    b = exp.run(cfg, np.random.default_rng(1))
    np.testing.assert_array_equal(a.arrays["nl_weights"], b.arrays["nl_weights"])


def test_config_nests_the_solver_options():
    exp = get_experiment("abukhalaf2006_hinf_pi")
    full, quick = exp.make_config(), exp.make_config(quick=True)
    assert isinstance(full.lq, HinfPIOptions) and isinstance(full.nl, HinfPIOptions)
    assert (full.lq.n_mesh, full.nl.n_mesh, full.nl.tol_outer) == (200, 1200, 1e-8)
    assert (quick.lq.max_outer, quick.nl.max_outer, quick.nl.n_mesh) == (40, 40, 600)
    assert exp.make_config(overrides={"nl.region": "0.3"}).nl.region == 0.3
