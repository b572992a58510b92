"""dierks2009_online_tracking: Figs. 17-20 analogues and the known-model LQ tracker baseline
(generic checks: test_all_experiments.py, test_report_standards.py)."""

import numpy as np
import pytest

from adpkit.oracles.riccati import dare
from adpkit.reproductions._runner import run_experiment
from adpkit.reproductions.base import get_experiment
from adpkit.reproductions.dierks2009_online_tracking import (
    lq_tracker_gains,
    simulate_tracker,
    tracking_cost,
)
from adpkit.systems.jagannathan import DierksTrackingSystem
from tests.reproductions.seeds import over_seeds

NAME = "dierks2009_online_tracking"


def test_quick_figures_and_baselines(quick_run):
    rec = quick_run(NAME)
    assert {p.stem for p in rec.folder.glob("*.png")} == {
        "tracking_x1", "tracking_x2", "tracking_errors", "tracking_cost", "weight_norms"}
    m = rec.result.metrics
    # regression references (quick mode, seed 0): these numbers must not move
    assert m["rms_error_last_quarter"] == pytest.approx(0.389928368, rel=1e-7)
    assert m["rms_ratio"] == pytest.approx(0.321223709, rel=1e-7)
    # the noise recovered from the run is the slide's: variance 0.04 (5 sampling sigmas of
    # a variance estimate from 2 * 1500 samples: 0.04 * sqrt(2 / 3000))
    assert abs(m["noise_variance_sample"] - 0.04) < 5 * 0.04 * np.sqrt(2 / 3000)
    # ordering: known-model LQ < known feedforward + 0.1 e < learned < initial controller,
    # and nothing beats the noise floor tr(Q_e) * 0.04 by more than its sampling error
    assert m["cost_lq"] < m["cost_ff_initial_feedback"] < m["cost_learned"] < m["cost_initial"]
    assert m["cost_lq"] > m["cost_noise_floor"] * (1 - 5 * np.sqrt(2 / 375))


def test_lq_gains_reduce_to_the_dare_on_a_constant_reference():
    """On x_d = const the time-varying Riccati recursion is the DARE iteration: its gains far
    from the end equal the DARE gain of (J_f(x_d), g(x_d)) (an independent oracle)."""
    sys = DierksTrackingSystem()
    xd = np.tile([0.3, -0.2], (61, 1))
    K = lq_tracker_gains(sys, xd, np.eye(2), np.eye(2), margin=40)
    sol = dare(sys.f_jacobian(xd[0]), np.eye(2), np.eye(2), np.eye(2))
    np.testing.assert_allclose(K[0], sol.K, atol=1e-10)
    assert K.shape == (20, 2, 2)


def test_exact_feedforward_without_noise_tracks_exactly():
    """The known-model feedforward (37) alone keeps x on x_d (e = 0, cost 0) without noise,
    and the cost (34) charges u_e = u - u_d with the true u_d."""
    sys = DierksTrackingSystem()
    k = np.arange(41)
    xd = np.stack([np.sin(0.25 * k), np.cos(0.25 * k)], axis=1)
    xs, us = simulate_tracker(sys, xd, np.zeros((40, 2)), xd[0], lambda k, e: 0.0 * e)
    np.testing.assert_allclose(xs, xd, atol=1e-12)
    assert np.max(tracking_cost(sys, xd, xs, us, np.eye(2), np.eye(2))) < 1e-20
    cost = tracking_cost(sys, xd, xs, us + 0.5, np.eye(2), np.eye(2))
    np.testing.assert_allclose(cost, 0.5, atol=1e-12)  # |u_e|^2 = 2 * 0.25


def test_no_feedforward_learning_fails_the_lq_check():
    """alpha_d = 0 leaves the feedforward at zero: the learned tracker is far from the LQ
    tracker and the check fails (the checks can fail). A short run."""
    exp = get_experiment(NAME)
    rec = run_experiment(exp, exp.make_config(overrides={
        "n_steps": "400", "tracker.alpha_d": "0"}), seed=0)
    status = {c.metric: c.status for c in rec.checks}
    assert status["cost_ratio_learned_lq"] == "fail" and status["cost_gap_closed"] == "fail"


def test_config_nests_the_tracker_options():
    from adpkit.learners.online_tracker import OnlineTrackerOptions

    exp = get_experiment(NAME)
    config = exp.make_config(overrides={"tracker.rcond": "0.2", "tracker.j": "12"})
    assert isinstance(config.tracker, OnlineTrackerOptions)
    assert config.tracker.rcond == 0.2 and config.tracker.j == 12
    assert config.tracker.alpha_d == OnlineTrackerOptions().alpha_d  # the others untouched
    assert exp.make_config().tracker == OnlineTrackerOptions()  # one source of the defaults


def _seeds_run(quick):
    exp = get_experiment(NAME)
    cfg = exp.make_config(quick=quick)
    n = exp.n_seeds(quick)
    return n, over_seeds(exp, cfg, range(1, n))


@pytest.mark.slow
def test_quick_pass_rate_over_three_seeds():
    n, rec = _seeds_run(True)
    assert n == 3 and rec.passed, [(c.metric, c.value) for c in rec.checks]


@pytest.mark.slow
def test_full_pass_rate_over_thirty_seeds():
    n, rec = _seeds_run(False)
    assert n >= 20 and rec.passed, [(c.metric, c.value) for c in rec.checks]
