"""dierks2010_ct_single_approximator: both figures written (generic checks:
test_all_experiments.py)."""


def test_quick_figures(quick_run):
    assert len(list(quick_run("dierks2010_ct_single_approximator").folder.glob("*.png"))) == 2
