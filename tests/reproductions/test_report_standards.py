"""The reporting standards of every registered reproduction (issue 10).

- every check states why its tolerance is what it is (``basis`` and ``source``);
- the experiment names its source and what the seeds report, with adpkit's metric beside it;
- every axis of every figure is labelled with a unit.
"""

import pytest

from adpkit.plots import pyplot, unlabelled_axes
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
def test_every_axis_of_every_figure_is_labelled(name, quick_run):
    exp = get_experiment(name)
    assert exp.plot is not None, f"{name} draws no figure"
    plt = pyplot()
    figs = exp.plot(quick_run(name).result)
    try:
        problems = {key: unlabelled_axes(fig) for key, fig in figs.items()}
    finally:
        for fig in figs.values():
            plt.close(fig)
    assert not any(problems.values()), {k: v for k, v in problems.items() if v}
