"""One quick run per experiment per test session, shared by the generic and specific tests."""

import dataclasses
from collections.abc import Callable

import pytest

from adpkit.plots import unlabelled_axes
from adpkit.reproductions import get_experiment
from adpkit.reproductions._runner import RunRecord, run_experiment

#: {experiment: {figure: unlabelled_axes(figure)}} of the figures the quick runs wrote
FIGURE_PROBLEMS: dict[str, dict[str, list[str]]] = {}


@pytest.fixture(scope="session")
def quick_run(tmp_path_factory) -> Callable[[str], RunRecord]:
    """``quick_run(name)``: the RunRecord of the experiment's quick mode (seed 0), written to a
    session folder; computed once and cached. The axes of every figure it writes are inspected
    on the way (:data:`FIGURE_PROBLEMS`), so the figure test needs no second drawing."""
    cache: dict[str, RunRecord] = {}
    out = tmp_path_factory.mktemp("quick_runs")

    def get(name: str) -> RunRecord:
        if name not in cache:
            exp = get_experiment(name)
            plot = exp.plot

            def inspected_plot(result):  # the figures written, with their axes inspected
                figs = dict(plot(result))
                FIGURE_PROBLEMS[name] = {k: unlabelled_axes(f) for k, f in figs.items()}
                return figs

            traced = dataclasses.replace(exp, plot=inspected_plot) if plot else exp
            cache[name] = run_experiment(traced, exp.make_config(quick=True), seed=0, out=out)
        return cache[name]

    return get


@pytest.fixture(scope="session")
def figure_problems() -> dict[str, dict[str, list[str]]]:
    """:data:`FIGURE_PROBLEMS`, filled by :func:`quick_run` as it draws."""
    return FIGURE_PROBLEMS
