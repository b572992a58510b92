"""dierks2009_online_tracking: Figs. 17-20 analogues written (generic checks:
test_all_experiments.py)."""


def test_quick_figures(quick_run):
    assert len(list(quick_run("dierks2009_online_tracking").folder.glob("*.png"))) == 4
