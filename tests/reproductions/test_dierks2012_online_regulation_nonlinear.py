"""dierks2012_online_regulation_nonlinear: S0-06 example 2 vs offline HDP and the linearized
DARE (generic quick/full checks: test_all_experiments.py)."""

import dataclasses

import numpy as np

from adpkit import PolynomialBasis
from adpkit.learners.online_regulator import OnlineRegulatorOptions
from adpkit.reproductions.base import get_experiment
from adpkit.simulate import simulate
from adpkit.systems.jagannathan import DierksOnlineNonlinear


def test_quick_metrics(quick_run):
    rec = quick_run("dierks2012_online_regulation_nonlinear")
    assert rec.passed, [c for c in rec.checks if not c.passed]
    assert {p.stem for p in rec.folder.glob("*.png")} == {
        "critic_weights", "actor_weights", "states_control", "closed_loop"}
    m, a = rec.result.metrics, rec.result.arrays
    # linearized DARE in closed form: A = diag(0, 1.8), B = [0, -1]^T, Q = I, R = 1 decouples;
    # P11 = q = 1 and P22 solves p^2 - 3.24 p - 1 = 0 (seed-spec S0-06: [1.0, 0, 3.5238])
    np.testing.assert_allclose(a["p_lin"], [1.0, 0.0, (3.24 + np.sqrt(3.24**2 + 4)) / 2],
                               atol=1e-10)
    np.testing.assert_allclose(a["p_lin"][2], 3.5238, atol=5e-5)
    # learning improves on u0, and the online actor's cost is close to the offline HDP's
    assert m["cost_online_median"] < m["cost_u0"]
    assert abs(m["cost_ratio_online_hdp_median"] - 1) < 0.03
    # the per-learner cost is the accumulated cost of u = W_A^T sigma(x) over the horizon,
    # recomputed here with a plain loop for the first healthy learner
    sigma = PolynomialBasis.odd(2, 5)
    sys = DierksOnlineNonlinear()
    ok = np.flatnonzero(~a["diverged"])
    W = a["W_A_final"][ok[0]]
    J = []
    for x in a["cost_states"]:
        total = 0.0
        for _ in range(100):  # Config.cost_horizon
            u = float(sigma(x) @ W)
            total += x @ x + u * u
            x = np.array([x[0] * x[1], x[0] ** 2 + 1.8 * x[1] - u])
        J.append(total)
    np.testing.assert_allclose(a["cost_online_per_learner"][0], np.mean(J), rtol=1e-10)
    tr = simulate(sys, lambda x, k: sigma(x) @ W[:, None], a["traj_online"][0],
                  len(a["u_online"]))
    np.testing.assert_allclose(tr.states, a["traj_online"], rtol=1e-12, atol=1e-14)
    assert np.all(a["diverged_step"][~a["diverged"]] == -1)


def test_config_nests_the_regulator_options():
    cfg = get_experiment("dierks2012_online_regulation_nonlinear").make_config(
        quick=True, overrides={"regulator.reset_every": "5"})
    assert cfg.regulator == OnlineRegulatorOptions(reset_low=-0.5, reset_high=0.5,
                                                   on_divergence="freeze", reset_every=5,
                                                   j=15, cond_warn=float("inf"))
    names = {f.name for f in dataclasses.fields(cfg)}
    assert not names & set(OnlineRegulatorOptions.field_names())
