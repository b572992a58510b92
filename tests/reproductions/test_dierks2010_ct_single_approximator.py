"""dierks2010_ct_single_approximator: both figures written, every check has a reason, and a
short learning time fails the weight checks (generic checks: test_all_experiments.py)."""

from adpkit.reproductions.base import get_experiment

NAME = "dierks2010_ct_single_approximator"


def test_quick_figures(quick_run):
    rec = quick_run(NAME)
    assert len(list(rec.folder.glob("*.png"))) == 2
    assert all(c.status == "pass" and c.basis for c in rec.checks), rec.checks
    m = rec.result.metrics
    # the claim exercised: open-loop unstable, W(0) = 0, the learned greedy gain stabilizes
    assert m["linear_open_loop_max_real"] > 0 > m["linear_closed_loop_max_real"]
    assert 0 <= m["linear_cost_gap"] < 1e-6


def test_config_nests_the_approximator_options():
    from adpkit.learners.ct_single_approximator import CTSingleApproximatorOptions

    config = get_experiment(NAME).make_config(
        overrides={"approximator.alpha": "20"})
    assert isinstance(config.approximator, CTSingleApproximatorOptions)
    assert config.approximator.alpha == 20.0 and config.approximator.dt == 0.01


def test_too_short_a_run_fails_the_weight_checks():
    """4 s instead of 40 s (probing 3.2 s): the critic has not converged, and the checks
    against V* and the CARE fail (they can fail)."""
    from adpkit.reproductions._runner import run_experiment

    exp = get_experiment(NAME)
    rec = run_experiment(exp, exp.make_config(overrides={"t_final": "4"}), seed=0,
                         figures=False)
    failed = {c.metric for c in rec.checks if c.status == "fail"}
    assert {"converse_error_vs_Vstar", "linear_error_vs_care"} <= failed
