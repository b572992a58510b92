"""One quick run per experiment per test session, shared by the generic and specific tests."""

from collections.abc import Callable

import pytest

from adpkit.reproductions import get_experiment
from adpkit.reproductions._runner import RunRecord, run_experiment


@pytest.fixture(scope="session")
def quick_run(tmp_path_factory) -> Callable[[str], RunRecord]:
    """``quick_run(name)``: the RunRecord of the experiment's quick mode (seed 0), written to a
    session folder; computed once and cached."""
    cache: dict[str, RunRecord] = {}
    out = tmp_path_factory.mktemp("quick_runs")

    def get(name: str) -> RunRecord:
        if name not in cache:
            exp = get_experiment(name)
            cache[name] = run_experiment(exp, exp.make_config(quick=True), seed=0, out=out)
        return cache[name]

    return get
