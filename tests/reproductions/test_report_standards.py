"""The reporting standards of every registered reproduction (issue 10).

- every check states why its tolerance is what it is (``basis`` and ``source``);
- the experiment names its source and what the seeds report, with adpkit's metric beside it;
- every axis of every figure is labelled with a unit.
"""

import pytest

from adpkit.reproductions import BASES, get_experiment, registry

NAMES = sorted(registry())


@pytest.mark.parametrize("name", NAMES)
def test_every_check_states_its_reason(name):
    exp = get_experiment(name)
    for quick in (True, False):
        for c in exp.checks(exp.make_config(quick=quick)):
            assert c.basis in BASES, f"{name}: check {c.metric!r} has no basis ({BASES})"
            assert c.source.strip(), f"{name}: check {c.metric!r} has no source"
            if c.basis == "arithmetic":
                assert "arithmetic" in c.source.lower(), (name, c.metric)


@pytest.mark.parametrize("name", NAMES)
def test_pass_rates_are_judged_over_enough_seeds(name):
    exp = get_experiment(name)
    if any(c.pass_rate is not None for c in exp.checks(exp.make_config(quick=False))):
        assert exp.n_seeds(False) >= 20 and exp.n_seeds(True) >= 2, exp.pass_rate_seeds


@pytest.mark.parametrize("name", NAMES)
def test_experiment_names_source_and_published_numbers(name, quick_run):
    exp = get_experiment(name)
    assert exp.source.strip(), f"{name}: no source (paper, slide or figure)"
    metrics = quick_run(name).result.metrics
    for p in exp.published:
        assert p.quantity and p.value, (name, p)
        if p.metric:
            assert p.metric in metrics, f"{name}: published {p.quantity!r} names unknown metric"
    for g in exp.gaps:
        assert g.metric in metrics and g.optimum, (name, g)


@pytest.mark.parametrize("name", NAMES)
def test_every_axis_of_every_figure_is_labelled(name, quick_run, figure_problems):
    exp = get_experiment(name)
    assert exp.plot is not None, f"{name} draws no figure"
    folder = quick_run(name).folder
    problems = figure_problems[name]  # the written figures, inspected as they were drawn
    assert problems and all((folder / f"{key}.png").is_file() for key in problems)
    assert not any(problems.values()), {k: v for k, v in problems.items() if v}


def test_the_axis_rule_catches_missing_labels_and_units():
    from adpkit.plots import pyplot, unlabelled_axes

    plt = pyplot()
    fig, (a, b) = plt.subplots(2, 1, sharex=True)
    try:
        a.plot([0, 1], [0, 1])
        a.set_ylabel("x1")  # no unit
        b.plot([0, 1], [1, 0])
        b.set(xlabel="t [s]", ylabel="u [N]")  # the shared x label counts for the top panel
        assert unlabelled_axes(fig) == ["axes 0: y label 'x1' has no [unit]"]
        b.set_ylabel("")
        assert "axes 1: no y label" in unlabelled_axes(fig)
    finally:
        plt.close(fig)
