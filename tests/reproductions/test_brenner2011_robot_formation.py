"""brenner2011_robot_formation (S0-10): the baselines and oracles behind the checks (known-model
LQ tracker, fair NN, DARE critic), the Bellman-residual bias that explains the formation
critic's miss, the critic study, and pass rates over seeds."""

import dataclasses

import numpy as np
import pytest

from adpkit.applications.formation import NNFormationOptions
from adpkit.applications.unicycle import LookAheadUnicycle, reference_circle
from adpkit.bases.neural import SigmoidLayerBasis
from adpkit.reproductions import brenner2011_robot_formation as mod
from adpkit.reproductions import get_experiment
from tests.reproductions.seeds import over_seeds

NAME = "brenner2011_robot_formation"
ROBOT = LookAheadUnicycle(T=0.1, d=0.15, inputs="world")


def test_known_model_tracker_has_the_closed_loop_of_its_gain():
    """Exact feedforward: e(k+1) = (1 + T gain) e(k) along a moving reference, no noise."""
    p_d = ROBOT.from_pose(reference_circle(50, 0.1))[:, :2]
    x0 = np.r_[p_d[0] + [0.04, -0.03], 0.3]
    gain = -6.180339887498949
    xs, u_e = mod._known_model_tracker(ROBOT, p_d, x0, gain, np.zeros((50, 3)))
    e = xs[:, :2] - p_d
    np.testing.assert_allclose(e, (1 + 0.1 * gain) ** np.arange(51)[:, None] * e[0],
                               atol=1e-14)
    np.testing.assert_allclose(u_e, gain * e[:-1], atol=1e-14)


def test_fair_nn_contracts_at_K_with_the_identity_known():
    """With learning off and a fixed slot, the fair NN's error map is e(k+1) = K e(k): it is
    given f_e's identity part (the source's NN must learn it)."""
    p_d = np.tile([0.5, 0.9], (31, 1))
    sigma = SigmoidLayerBasis.random(4, 10, np.random.default_rng(0), bias_unit=True)
    opts = NNFormationOptions(K=0.4, alpha=0.0, Gamma=0.0)
    xs = mod._fair_nn(ROBOT, sigma, opts, np.r_[0.6, 0.8, 1.0], p_d, np.zeros((30, 3)))
    e = xs[:, :2] - p_d
    np.testing.assert_allclose(e, 0.4 ** np.arange(31)[:, None] * e[0], atol=1e-14)


def test_bellman_residual_least_squares_is_biased_to_half_the_stage_weight():
    """The explanation of the formation critic's miss: for e+ = a e + w (white w), the
    least-squares fit of r = c e^2 on e^2 - e+^2 tends to c / 2, not the value c / (1 - a^2)."""
    rng = np.random.default_rng(1)
    a, c, n = -0.3, 2.69, 400_000
    w = rng.standard_normal(n)
    e = np.empty(n)
    e[0] = 0.0
    for k in range(n - 1):
        e[k + 1] = a * e[k] + w[k]
    x = e[:-1] ** 2 - e[1:] ** 2
    p_hat = np.sum(c * e[:-1] ** 2 * x) / np.sum(x * x)
    assert p_hat == pytest.approx(c / 2, rel=0.02)
    assert abs(p_hat - c / (1 - a * a)) > 1.0


def test_formation_critic_misses_the_dare_and_the_study_reaches_it(quick_run):
    rec = quick_run(NAME)
    m = rec.result.metrics
    status = {c.metric: c.status for c in rec.checks}
    assert status["critic_tail_error_vs_dare"] == "known_failure"  # the method's excitation
    assert status["critic_study_error_vs_dare"] == "pass"
    assert "FAILS" in " ".join(rec.result.notes)
    # the leader's actor stays at K0 = -13 (DARE gain -6.18); its critic sits near the
    # Bellman-residual limit (Q + R T^2 K^2) / 2, not the DARE's 1.618
    assert m["gain_tail_leader"] == pytest.approx(-13.0, abs=0.05)
    assert m["critic_tail_mean_leader"] == pytest.approx(m["critic_ls_limit_leader"], rel=0.15)
    assert m["gain_study_error_vs_dare"] < 0.05
    # the known-model LQ tracker is the optimum of sum r_e: the learned tracker costs more
    for name in ("leader", "F1", "F2"):
        assert m[f"cost_ratio_vs_lq_{name}"] > 1.0
        # the source's NN is far weaker than the fair one
        assert m[f"J_nn_{name}"] > 10 * m[f"J_nn_fair_{name}"]


def test_a_broken_study_setting_fails_its_check():
    """Resets every 10 steps: each 11-transition window holds ~2 trajectories of a diagonal
    closed loop, X_k has rank <= 2 < 3 and the critic misses the DARE."""
    exp = get_experiment(NAME)
    good = exp.make_config(quick=True)
    w_star = np.array([1.618033988749895, 0.0, 1.618033988749895])
    for every, ok in ((1, True), (10, False)):
        cfg = dataclasses.replace(good, study_reset_every=every)
        W, _ = mod._critic_study(cfg, ROBOT, np.random.default_rng(0))
        err = np.max(np.abs(W[len(W) // 2:].mean(axis=0) - w_star))
        assert (err <= mod.B1_TOLERANCE) == ok, (every, err)


def test_checks_compare_with_the_fair_baselines_and_the_dare():
    exp = get_experiment(NAME)
    checks = {c.metric: c for c in exp.checks(exp.make_config())}
    assert set(checks) == {"ratio_fair_nn_leader", "ratio_fair_nn_F1", "ratio_fair_nn_F2",
                           "critic_tail_error_vs_dare", "critic_study_error_vs_dare"}
    assert all(c.pass_rate == 0.9 for c in checks.values())
    assert checks["critic_tail_error_vs_dare"].tolerance == 0.01  # seed-spec B1


@pytest.mark.slow
@pytest.mark.parametrize("quick", [True, False])
def test_pass_rates_over_seeds(quick):
    exp = get_experiment(NAME)
    cfg = exp.make_config(quick=quick)
    n = exp.n_seeds(quick)
    rec = over_seeds(exp, cfg, range(1, n))
    rates = {c.metric: c.value for c in rec.checks}
    assert all(len(c.seeds) == n for c in rec.checks)
    assert rates["critic_study_error_vs_dare"] >= 0.9
    assert rates["critic_tail_error_vs_dare"] == 0.0  # the documented FAIL, on every seed
