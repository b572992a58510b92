"""The curated public API: every name in __all__ exists, the package doctest runs, and importing
adpkit pulls in no optional dependency."""

import doctest
import subprocess
import sys

import adpkit
import adpkit.oracles


def test_all_names_exist():
    for module in (adpkit, adpkit.oracles):
        for name in module.__all__:
            assert hasattr(module, name), f"{module.__name__}.{name}"


def test_package_docstring_example():
    failures, tried = doctest.testmod(adpkit, verbose=False)
    assert tried > 0 and failures == 0


def test_import_needs_only_numpy_and_scipy():
    code = (
        "import sys, adpkit, adpkit.oracles, adpkit.solvers.lqr, adpkit.cli;"
        "opt = ('matplotlib', 'casadi', 'control', 'dask', 'tqdm');"
        "bad = [m for m in opt if m in sys.modules];"
        "print(bad); sys.exit(1 if bad else 0)"
    )
    proc = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True)
    assert proc.returncode == 0, proc.stdout + proc.stderr
