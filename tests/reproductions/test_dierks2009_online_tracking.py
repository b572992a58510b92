"""dierks2009_online_tracking: Figs. 17-20 analogues written (generic checks:
test_all_experiments.py)."""


def test_quick_figures(quick_run):
    assert len(list(quick_run("dierks2009_online_tracking").folder.glob("*.png"))) == 4


def test_config_nests_the_tracker_options():
    from adpkit.learners.online_tracker import OnlineTrackerOptions
    from adpkit.reproductions.base import get_experiment

    exp = get_experiment("dierks2009_online_tracking")
    config = exp.make_config(overrides={"tracker.rcond": "0.2", "tracker.j": "12"})
    assert isinstance(config.tracker, OnlineTrackerOptions)
    assert config.tracker.rcond == 0.2 and config.tracker.j == 12
    assert config.tracker.alpha_d == OnlineTrackerOptions().alpha_d  # the others untouched
    assert exp.make_config().tracker == OnlineTrackerOptions()  # one source of the defaults
