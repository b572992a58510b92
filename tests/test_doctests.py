"""The docstring examples of adpkit run as doctests (issue 11), and the main public functions
have one."""

from __future__ import annotations

import doctest
import importlib
from pathlib import Path

import numpy as np
import pytest

import adpkit

PACKAGE = Path(adpkit.__file__).parent


def module_name(path: Path) -> str:
    parts = list(path.relative_to(PACKAGE.parent).with_suffix("").parts)
    return ".".join(parts[:-1] if parts[-1] == "__init__" else parts)


# every module whose source holds an example; found, not listed, so a new one is never missed
MODULES = sorted(module_name(p) for p in PACKAGE.rglob("*.py") if ">>>" in p.read_text())

# the functions issue 11 asks examples for, and their neighbours
WITH_EXAMPLES = [
    adpkit.oracles.dare, adpkit.oracles.care, adpkit.oracles.riccati_de,
    adpkit.policy_iteration, adpkit.value_iteration, adpkit.hdp, adpkit.solve_finite_horizon,
    adpkit.simulate, adpkit.simulate_ct, adpkit.linearize, adpkit.discretize,
    adpkit.OnlineRegulator, adpkit.PolynomialBasis,
]


def test_modules_with_examples_are_found():
    assert {"adpkit", "adpkit.oracles.riccati", "adpkit.solvers.hdp",
            "adpkit.solvers.finite_horizon", "adpkit.simulate"} <= set(MODULES)


@pytest.mark.parametrize("name", MODULES)
def test_docstring_examples(name):
    module = importlib.import_module(name)
    tests = doctest.DocTestFinder(exclude_empty=True).find(module, name)
    runner = doctest.DocTestRunner(
        optionflags=doctest.ELLIPSIS | doctest.NORMALIZE_WHITESPACE, verbose=False)
    report: list[str] = []
    with np.printoptions(legacy=False):
        for test in tests:
            runner.run(test, out=report.append)
    results = runner.summarize(verbose=False)
    assert results.attempted > 0, f"{name} has '>>>' in its source but no doctest ran"
    assert results.failed == 0, "".join(report)


@pytest.mark.parametrize("obj", WITH_EXAMPLES, ids=lambda o: o.__qualname__)
def test_main_public_functions_have_examples(obj):
    doc = obj.__doc__ or ""
    assert "Examples\n" in doc and ">>>" in doc, f"{obj.__qualname__} has no Examples section"
