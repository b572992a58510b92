"""dierks2010_ct_single_approximator: both figures written (generic checks:
test_all_experiments.py)."""


def test_quick_figures(quick_run):
    assert len(list(quick_run("dierks2010_ct_single_approximator").folder.glob("*.png"))) == 2


def test_config_nests_the_approximator_options():
    from adpkit.learners.ct_single_approximator import CTSingleApproximatorOptions
    from adpkit.reproductions.base import get_experiment

    config = get_experiment("dierks2010_ct_single_approximator").make_config(
        overrides={"approximator.alpha": "20"})
    assert isinstance(config.approximator, CTSingleApproximatorOptions)
    assert config.approximator.alpha == 20.0 and config.approximator.dt == 0.01
