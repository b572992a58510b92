"""The Solution base: status rules of throw, save/load and pickling, on a solution written here."""

from __future__ import annotations

import pickle
import warnings
from dataclasses import dataclass, field

import numpy as np
import pytest

import adpkit
from adpkit import Solution, Status
from adpkit.errors import (
    BackwardEscapeError,
    ConvergenceWarning,
    DivergenceError,
    InsufficientExcitationError,
    NotAvailableError,
    NotStabilizingError,
    SerializationError,
)
from adpkit.solution import finish, status_of


@dataclass(frozen=True, eq=False)
class GainSolution(Solution):
    K: np.ndarray = field(default_factory=lambda: np.zeros((1, 2)))
    basis: adpkit.Basis = field(default_factory=lambda: adpkit.QuadraticBasis(2))
    cost: adpkit.QuadraticCost = field(default_factory=lambda: adpkit.QuadraticCost(np.eye(2), 1))

    def policy(self, x, t=None):
        return -np.asarray(x) @ self.K.T

    def _casadi_n_states(self) -> int:
        return 2

    def _casadi_policy(self, x, t):
        return -self.K @ x


def test_converged_follows_status():
    assert GainSolution(message="ok").converged
    assert not GainSolution(status=Status.MAX_ITER).converged


def test_finish_applies_throw():
    ok = GainSolution(message="ok")
    assert finish(ok, throw=True) is ok
    late = GainSolution(status=Status.MAX_ITER, message="stopped at max_iter")
    with pytest.warns(ConvergenceWarning, match="max_iter"):
        assert finish(late, throw=True) is late
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        assert finish(late, throw=False) is late
    for status, error in ((Status.DIVERGED, DivergenceError), (Status.ESCAPED,
                          BackwardEscapeError), (Status.NOT_EXCITED, InsufficientExcitationError),
                          (Status.NOT_STABILIZING, NotStabilizingError)):
        bad = GainSolution(status=status, message=f"it {status.value}")
        with pytest.raises(error, match=status.value):
            finish(bad, throw=True)
        assert finish(bad, throw=False) is bad
        assert status_of(error("x")) is status
    assert status_of(ValueError("x")) is None


def test_save_load_and_pickle_round_trip(tmp_path):
    sol = GainSolution(message="ok", n_iter=3, K=np.array([[1.0, 2.0]]),
                       stats={"residual": 1e-12, "history": np.arange(3.0), "pair": (1, "a")})
    sol.save(tmp_path / "s")
    back = adpkit.load(tmp_path / "s.npz", allow=(__name__.split(".")[0],))
    assert type(back) is GainSolution and back.status is Status.SUCCESS
    np.testing.assert_array_equal(back.K, sol.K)
    np.testing.assert_array_equal(back.stats["history"], np.arange(3.0))
    assert back.stats["pair"] == (1, "a") and back.n_iter == 3
    np.testing.assert_array_equal(back.basis(np.ones(2)), sol.basis(np.ones(2)))
    np.testing.assert_array_equal(back.cost.solve_R(np.ones(1)), sol.cost.solve_R(np.ones(1)))
    again = pickle.loads(pickle.dumps(sol))
    np.testing.assert_array_equal(again.policy(np.ones(2)), sol.policy(np.ones(2)))


def test_load_refuses_modules_not_allowed(tmp_path):
    GainSolution(message="ok").save(tmp_path / "s.npz")
    with pytest.raises(SerializationError, match="allow="):
        adpkit.load(tmp_path / "s.npz")
    (tmp_path / "junk.npz").write_bytes(b"not an archive")
    with pytest.raises(SerializationError):
        adpkit.load(tmp_path / "junk.npz")


def test_lambdas_are_refused_with_the_path(tmp_path):
    sol = GainSolution(message="ok", stats={"f": lambda x: x})
    with pytest.raises(SerializationError, match=r"stats\.f"):
        sol.save(tmp_path / "s.npz")
    assert not list(tmp_path.iterdir())  # nothing half-written left behind


def test_no_policy_or_value_is_a_clear_error():
    with pytest.raises(NotAvailableError, match="no critic"):
        GainSolution().value(np.zeros(2))
    with pytest.raises(NotAvailableError, match="no policy"):
        Solution().policy(np.zeros(2))


def test_to_casadi():
    pytest.importorskip("casadi")
    sol = GainSolution(K=np.array([[1.0, -2.0]]))
    F = sol.to_casadi()
    np.testing.assert_allclose(np.asarray(F([0.3, 0.5], 0.0)).ravel(), sol.policy([0.3, 0.5]))
