"""Rollouts: batched DT simulation, accumulated cost = x0^T P x0, CT integration, divergence."""

from dataclasses import dataclass

import numpy as np
import pytest

import adpkit
from adpkit.errors import DivergenceError, ShapeError
from adpkit.systems.jagannathan import online_example1


def test_dt_accumulated_cost_equals_dare_value(rng):
    s = online_example1()
    c = adpkit.QuadraticCost(np.eye(2), 1.0)
    sol = adpkit.oracles.dare(s.A, s.B, c.Q, c.R)
    x0 = rng.uniform(-1, 1, size=(6, 2))
    tr = adpkit.simulate(s, adpkit.linear_policy(sol.K), x0, 200, c)
    assert tr.states.shape == (201, 6, 2) and tr.inputs.shape == (200, 6, 1)
    np.testing.assert_allclose(tr.accumulated_cost, np.einsum("bi,ij,bj->b", x0, sol.P, x0),
                               rtol=1e-10)


def test_batched_rollout_equals_single_rollouts(rng):
    s = online_example1()
    K = -np.array([[0.5, 1.4]])
    x0 = rng.standard_normal((3, 2))
    batched = adpkit.simulate(s, adpkit.linear_policy(K), x0, 30)
    for b in range(3):
        single = adpkit.simulate(s, adpkit.linear_policy(K), x0[b], 30)
        np.testing.assert_allclose(batched.states[:, b], single.states, rtol=1e-12, atol=1e-15)


def test_divergence_stops_with_a_diagnostic():
    s = online_example1()
    with pytest.raises(DivergenceError, match="diverged at step"):
        adpkit.simulate(s, lambda x, k: np.zeros(x.shape[:-1] + (1,)), [1.0, 1.0], 500,
                        divergence_bound=1e3)


def test_ct_cost_equals_care_value():
    s = adpkit.ContinuousLinearSystem([[0.0, 1.0], [-1.0, 0.5]], [[0.0], [1.0]])
    c = adpkit.QuadraticCost(np.eye(2), 1.0)
    sol = adpkit.oracles.care(s.A, s.B, c.Q, c.R)
    x0 = np.array([[1.0, -0.5], [0.2, 0.3]])
    tr = adpkit.simulate_ct(s, lambda x, t: -x @ sol.K.T, x0, 40.0, c)
    np.testing.assert_allclose(tr.accumulated_cost, np.einsum("bi,ij,bj->b", x0, sol.P, x0),
                               rtol=1e-6)


@dataclass(frozen=True, eq=False)
class GainSolution(adpkit.Solution):
    """A minimal Solution whose policy is u = -K x (a plant-free stand-in for a solver's)."""

    K: np.ndarray

    def policy(self, x, t=None):
        return -(np.asarray(x, dtype=float) @ self.K.T)


def test_solution_policy_bound_method_goes_in_unchanged():
    s = online_example1()
    sol = GainSolution(K=np.array([[-0.5, -1.4]]))
    tr = adpkit.simulate(s, sol.policy, [[1.0, -1.0], [0.5, 0.2]], 20)
    ref = adpkit.simulate(s, adpkit.linear_policy(sol.K), [[1.0, -1.0], [0.5, 0.2]], 20)
    np.testing.assert_allclose(tr.states, ref.states, rtol=0, atol=0)
    ct = adpkit.ContinuousLinearSystem([[0.0, 1.0], [-1.0, 0.5]], [[0.0], [1.0]])
    tr_ct = adpkit.simulate_ct(ct, GainSolution(K=np.array([[1.0, 2.0]])).policy, [1.0, 0.0],
                               2.0, n_samples=11)
    np.testing.assert_allclose(tr_ct.inputs, -tr_ct.states @ np.array([[1.0, 2.0]]).T,
                               rtol=0, atol=0)


def test_policy_times_are_the_sample_index_and_the_time():
    s = online_example1()
    seen = []
    adpkit.simulate(s, lambda x, k: (seen.append(k), np.zeros(1))[1], [0.1, 0.1], 3)
    assert seen == [0, 1, 2]


def test_wrong_policy_shape_names_the_output_shape():
    s = online_example1()
    with pytest.raises(ShapeError, match=r"policy returned shape \(3,\).*expected \(2, 1\)"):
        adpkit.simulate(s, lambda x, k: np.zeros(3), np.zeros((2, 2)), 5)
    with pytest.raises(ShapeError, match="numeric array"):
        adpkit.simulate(s, lambda x, k: "u", np.zeros(2), 5)
    ct = adpkit.ContinuousLinearSystem([[0.0, 1.0], [-1.0, 0.5]], [[0.0], [1.0]])
    with pytest.raises(ShapeError, match=r"policy returned shape \(2, 2\)"):
        adpkit.simulate_ct(ct, lambda x, t: np.zeros((2, 2)), [1.0, 0.0], 1.0)
