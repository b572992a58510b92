"""The result contract, parametrized over every solver and learner (issue 8).

For each case (``cases_*.py``): status and message, the policy goes into ``simulate`` as it is,
save / ``adpkit.load`` round trip with equal arrays, pickling, ``throw=False`` on a case built to
fail returns the matching status (and ``throw=True`` raises its error), and ``to_casadi`` where
the policy has polynomial or quadratic features.
"""

from __future__ import annotations

import dataclasses
import importlib.util
import pickle
import sys
import warnings
from pathlib import Path

import numpy as np
import pytest

import adpkit
from adpkit import STATUS_ERRORS, Solution, Status
from adpkit.errors import ConvergenceWarning, NotAvailableError

HERE = Path(__file__).parent


def _load_cases() -> list:
    cases = []
    for path in sorted(HERE.glob("cases_*.py")):
        name = f"contract_{path.stem}"
        if name not in sys.modules:
            spec = importlib.util.spec_from_file_location(name, path)
            module = importlib.util.module_from_spec(spec)
            sys.modules[name] = module  # importable by name: pickle and adpkit.load find it
            spec.loader.exec_module(module)
        cases.extend((sys.modules[name].__name__, c) for c in sys.modules[name].CASES)
    return cases


CASES = _load_cases()
IDS = [c.name for _, c in CASES]


@pytest.fixture(scope="module")
def solved() -> dict:
    return {}


def _solution(solved: dict, case) -> Solution:
    if case.name not in solved:
        solved[case.name] = case.solve(True)
    return solved[case.name]


def _assert_same(a, b, where: str = "solution") -> None:
    """Equal arrays and values, field by field, through dataclasses and containers."""
    if isinstance(a, np.ndarray):
        np.testing.assert_array_equal(a, b, err_msg=where)
        assert a.dtype == b.dtype, where
    elif dataclasses.is_dataclass(a) and not isinstance(a, type):
        assert type(a) is type(b), where
        for f in dataclasses.fields(a):
            _assert_same(getattr(a, f.name), getattr(b, f.name), f"{where}.{f.name}")
    elif isinstance(a, dict):
        assert a.keys() == b.keys(), where
        for k in a:
            _assert_same(a[k], b[k], f"{where}[{k!r}]")
    elif isinstance(a, list | tuple):
        assert type(a) is type(b) and len(a) == len(b), where
        for i, (x, y) in enumerate(zip(a, b, strict=True)):
            _assert_same(x, y, f"{where}[{i}]")
    elif isinstance(a, float) and np.isnan(a):
        assert np.isnan(b), where
    elif isinstance(a, int | float | str | bool | Status | type(None)):
        assert a == b, where
    elif hasattr(a, "__dict__") and not callable(a) or hasattr(a, "n_features"):
        assert type(a) is type(b), where
        _assert_same(vars(a), vars(b), where)


def _same_behaviour(a: Solution, b: Solution, case) -> None:
    if case.simulate is not None:
        np.testing.assert_array_equal(a.policy(case.states, case.t),
                                      b.policy(case.states, case.t))
    if case.has_value:
        np.testing.assert_array_equal(a.value(case.states, case.t), b.value(case.states, case.t))


def test_cases_cover_every_solver_and_learner():
    names = {i.split("[")[0] for i in IDS}
    for required in ("policy_iteration", "value_iteration", "q_learning", "actor_critic", "hdp",
                     "solve_finite_horizon", "hinf_policy_iteration", "NNIdentifier",
                     "OnlineRegulator", "OnlineTracker", "CTSingleApproximator"):
        assert required in names, f"no contract case for {required}"


@pytest.mark.parametrize(("module", "case"), CASES, ids=IDS)
def test_status_message_and_stats(solved, module, case):
    sol = _solution(solved, case)
    assert isinstance(sol, Solution)
    assert sol.status is Status.SUCCESS, sol.message
    assert sol.converged
    assert isinstance(sol.message, str) and sol.message
    assert isinstance(sol.n_iter, int) and sol.n_iter >= 0
    assert isinstance(sol.stats, dict)
    with pytest.raises(dataclasses.FrozenInstanceError):
        sol.status = Status.DIVERGED  # type: ignore[misc]


@pytest.mark.parametrize(("module", "case"), CASES, ids=IDS)
def test_policy_goes_into_simulate(solved, module, case):
    if case.simulate is None:
        with pytest.raises(NotAvailableError):
            _solution(solved, case).policy(case.states, case.t)
        return
    traj = case.simulate(_solution(solved, case))
    assert isinstance(traj, adpkit.Trajectory)
    assert np.all(np.isfinite(traj.states))
    if case.has_value:
        v = _solution(solved, case).value(case.states, case.t)
        assert v.shape == case.states.shape[:-1] and np.all(np.isfinite(v))


@pytest.mark.parametrize(("module", "case"), CASES, ids=IDS)
def test_save_load_round_trip(solved, module, case, tmp_path):
    sol = _solution(solved, case)
    path = tmp_path / "solution.npz"
    sol.save(path)
    loaded = adpkit.load(path, allow=(module,))
    assert type(loaded) is type(sol)
    _assert_same(sol, loaded)
    _same_behaviour(sol, loaded, case)


@pytest.mark.parametrize(("module", "case"), CASES, ids=IDS)
def test_pickle_round_trip(solved, module, case):
    sol = _solution(solved, case)
    again = pickle.loads(pickle.dumps(sol))
    _assert_same(sol, again)
    _same_behaviour(sol, again, case)


@pytest.mark.parametrize(("module", "case"), CASES, ids=IDS)
def test_throw_false_returns_the_failure_status(module, case):
    if case.fail is None:
        assert case.no_fail_reason, f"{case.name}: no failing case and no reason given"
        pytest.skip(case.no_fail_reason)
    sol = case.fail(False)
    assert isinstance(sol, Solution)
    assert sol.status is case.fail_status, (sol.status, sol.message)
    assert not sol.converged and sol.message
    if case.fail_status is Status.MAX_ITER:
        with pytest.warns(ConvergenceWarning):
            case.fail(True)
    else:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore", ConvergenceWarning)
            with pytest.raises(STATUS_ERRORS[case.fail_status]):
                case.fail(True)


@pytest.mark.parametrize(("module", "case"), [c for c in CASES if c[1].casadi],
                         ids=[c.name for _, c in CASES if c.casadi])
def test_to_casadi_matches_the_policy(solved, module, case):
    pytest.importorskip("casadi")
    sol = _solution(solved, case)
    F = sol.to_casadi()
    t = 0.0 if case.t is None else case.t
    for x in case.states:
        got = np.asarray(F(x, t), dtype=float).ravel()
        np.testing.assert_allclose(got, np.ravel(sol.policy(x, case.t)), rtol=1e-10, atol=1e-12)
