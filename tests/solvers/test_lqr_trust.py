"""Issue 9: the DT LQR solvers' hints say what actually went wrong (plants written here).

- A valid but badly scaled problem (a weakly actuated unstable mode, B = [1e-7; 1]; a 10-state
  Jordan block) exceeds the absolute ``value_bound``: the message names value_bound and says the
  pair is stabilizable (PBH test), never "is (A, B) stabilizable?"; with a larger value_bound the
  model solvers solve it (compared with the scale-aware oracles.dare).
- An unstabilizable pair: the model solvers and VI from data say "not stabilizable" (PBH on the
  model or on the model fit to the batch); PI from data and Q-learning, whose evaluation
  regressor is rank deficient for such a closed loop, say NOT_STABILIZING, not "add probing noise".
- LQR options max_iter = 2.7, '5', inf, nan are InvalidParameterError.
"""

from __future__ import annotations

import numpy as np
import pytest

from adpkit import DiscreteLinearSystem, QuadraticCost
from adpkit.errors import DivergenceError, InvalidParameterError, NotStabilizingError
from adpkit.oracles import dare
from adpkit.solution import Status
from adpkit.solvers.lqr import (
    Exploration,
    LQROptions,
    policy_iteration,
    q_learning,
    relative_error,
    value_iteration,
)

#: an unstable mode 1.2 reached only through the input weight 1e-7: P* ~ 1.8e14 > value_bound
A_WEAK = np.array([[1.2, 0.0], [0.0, 0.5]])
B_WEAK = np.array([[1e-7], [1.0]])

OLD_HINT = "is (A, B) stabilizable?"
PROBE_HINT = "probing noise"


def _problem(A, B):
    n, m = B.shape
    return DiscreteLinearSystem(A, B), QuadraticCost(np.eye(n), np.eye(m))


def _jordan(n=10, lam=2.0):
    A = lam * np.eye(n) + np.diag(np.ones(n - 1), 1)
    B = np.zeros((n, 1))
    B[-1, 0] = 1.0
    return A, B


# --- misleading hints: a valid, badly scaled problem ------------------------------------------


def test_weakly_actuated_B_1e_7_names_value_bound_not_stabilizability():
    system, cost = _problem(A_WEAK, B_WEAK)
    ref = dare(A_WEAK, B_WEAK, cost.Q, cost.R)
    assert np.max(np.abs(ref.P)) > 1e12  # the true value is beyond the default bound
    for res in (
        value_iteration(system, cost, throw=False),
        policy_iteration(system, cost, ref.K, throw=False),
        value_iteration(system, cost, method="data", rng=0, throw=False),
    ):
        assert res.status is Status.DIVERGED
        assert "value_bound" in res.message and "badly scaled" in res.message
        assert "(A, B) is stabilizable (PBH test" in res.message
        assert OLD_HINT not in res.message
    with pytest.raises(DivergenceError, match="value_bound"):
        value_iteration(system, cost)


def test_weakly_actuated_B_1e_7_is_solved_with_a_larger_value_bound():
    system, cost = _problem(A_WEAK, B_WEAK)
    ref = dare(A_WEAK, B_WEAK, cost.Q, cost.R)
    vi = value_iteration(system, cost, value_bound=1e16)
    pi = policy_iteration(system, cost, ref.K, value_bound=1e16)
    for res in (vi, pi):
        assert res.status is Status.SUCCESS
        assert relative_error(res.P, ref.P) <= 1e-8
        assert res.stats["spectral_radius"] < 1


def test_weakly_actuated_B_1e_7_data_names_the_gain_scale_not_the_policy():
    # one-step data (reset_every=1) cannot run away: a state beyond divergence_bound after one
    # step means a large gain, which is this problem's true scale
    system, cost = _problem(A_WEAK, B_WEAK)
    ref = dare(A_WEAK, B_WEAK, cost.Q, cost.R)
    res = policy_iteration(system, cost, ref.K, method="data", rng=0, throw=False)
    assert res.status is Status.DIVERGED
    assert "divergence_bound" in res.message and "gain is large" in res.message
    assert "use reset_every=1" not in res.message


def test_jordan_block_10_states_names_value_bound_not_stabilizability():
    A, B = _jordan()
    system, cost = _problem(A, B)
    for res in (
        value_iteration(system, cost, throw=False),
        value_iteration(system, cost, method="data", rng=0, throw=False),
    ):
        assert res.status is Status.DIVERGED
        assert "value_bound" in res.message and "(A, B) is stabilizable" in res.message
        assert OLD_HINT not in res.message


# --- misleading hints: an unstabilizable pair -------------------------------------------------


@pytest.mark.parametrize("a", [1.0, 2.0])
def test_unstabilizable_pair_pi_data_and_q_learning_say_not_stabilizing_not_probing(a):
    # x1 is not moved by u; mode a >= 1: no gain stabilizes. Every evaluation regressor of a
    # closed loop with lambda_i lambda_j = 1 is rank deficient, however rich the data
    system, cost = _problem(np.diag([a, 0.5]), np.array([[0.0], [1.0]]))
    K0 = np.zeros((1, 2))
    for res in (
        policy_iteration(system, cost, K0, method="data", rng=0, throw=False),
        q_learning(system, cost, K0, rng=0, throw=False),
    ):
        assert res.status is Status.NOT_STABILIZING, res.message
        assert "not stabilizable" in res.message
        assert PROBE_HINT not in res.message
    with pytest.raises(NotStabilizingError, match="not stabilizable"):
        q_learning(system, cost, K0, rng=0)


def test_unstabilizable_pair_model_solvers_run_the_pbh_test():
    A, B = np.diag([2.0, 0.5]), np.array([[0.0], [1.0]])
    system, cost = _problem(A, B)
    vi = value_iteration(system, cost, throw=False)
    vi_data = value_iteration(system, cost, method="data", rng=0, throw=False)
    pi = policy_iteration(system, cost, np.zeros((1, 2)), throw=False)
    assert vi.status is Status.DIVERGED and vi_data.status is Status.DIVERGED
    assert pi.status is Status.NOT_STABILIZING
    for res in (vi, vi_data, pi):
        assert "(A, B) is not stabilizable (PBH test" in res.message
        assert "badly scaled" not in res.message


def test_unit_mode_unstabilizable_vi_names_it_at_max_iter():
    system, cost = _problem(np.diag([1.0, 0.5]), np.array([[0.0], [1.0]]))
    res = value_iteration(system, cost, max_iter=50, throw=False)
    assert res.status is Status.MAX_ITER
    assert "not stabilizable" in res.message


def test_missing_probing_noise_is_still_reported_as_excitation():
    # a stabilizable plant and a stabilizing K0: a rank deficiency here is the data's
    A = np.array([[0.0, -0.8], [0.8, 1.8]])
    B = np.array([[0.0], [-1.0]])
    system, cost = _problem(A, B)
    K0 = -np.array([[0.5, 1.4]])
    res = q_learning(system, cost, K0, rng=0, exploration=Exploration(probe_std=0.0),
                     throw=False)
    assert res.status is Status.NOT_EXCITED
    assert PROBE_HINT in res.message


# --- raw errors from options ------------------------------------------------------------------


@pytest.mark.parametrize("bad", [2.7, "5", float("inf"), float("nan")],
                         ids=["2.7", "'5'", "inf", "nan"])
def test_lqr_max_iter_bad_values_are_invalid_parameter_errors(bad):
    with pytest.raises(InvalidParameterError, match="max_iter"):
        LQROptions(max_iter=bad)
    system, cost = _problem(A_WEAK, np.array([[1.0], [1.0]]))
    with pytest.raises(InvalidParameterError, match="max_iter"):
        value_iteration(system, cost, max_iter=bad)
    with pytest.raises(InvalidParameterError, match="max_iter"):
        policy_iteration(system, cost, np.zeros((1, 2)), method="data", rng=0, max_iter=bad)
