"""Contract cases for the DT LQR solvers (adpkit.solvers.lqr), on plants written here.

PLANT: a 3-state, 1-input linear plant, open-loop unstable (|eig| = 1.03, 1.03, 0.78),
controllable, with Q = diag(1, 0.5, 2), R = 0.3; K0 is the DARE gain of the same plant with
R = 3 (stabilizing, not optimal). UNDETECTABLE: A = diag(2, 0.5), B = [1; 1], Q = diag(0, 1),
R = 1: the unstable mode is not seen by Q, and VI from P_0 = 0 converges to a non-stabilizing
Riccati solution, which must be NOT_STABILIZING, never SUCCESS.
"""

from __future__ import annotations

import numpy as np

import adpkit
from adpkit import DiscreteLinearSystem, QuadraticCost, Solution, Status, Trajectory
from adpkit.oracles import dare
from adpkit.solvers.lqr import (
    Exploration,
    actor_critic,
    policy_iteration,
    q_learning,
    value_iteration,
)
from tests.contract.cases import ContractCase

A = np.array([[0.9, 0.3, 0.0], [-0.2, 1.1, 0.2], [0.0, 0.1, 0.8]])
B = np.array([[0.0], [1.0], [0.5]])
Q = np.diag([1.0, 0.5, 2.0])
R = np.array([[0.3]])
PLANT = DiscreteLinearSystem(A, B)
COST = QuadraticCost(Q, R)
K0 = dare(A, B, Q, 10.0 * R).K
X0 = np.array([1.0, -0.5, 0.8])
STATES = np.array([[1.0, -0.5, 0.8], [-0.3, 0.2, 0.1], [0.0, 1.0, -1.0]])

UNDETECTABLE = DiscreteLinearSystem(np.diag([2.0, 0.5]), [[1.0], [1.0]])
UNDETECTABLE_COST = QuadraticCost(np.diag([0.0, 1.0]), 1.0)


def _simulate(solution: Solution) -> Trajectory:
    return adpkit.simulate(PLANT, solution.policy, X0, 25, COST)


def _pi_model(throw: bool) -> Solution:
    return policy_iteration(PLANT, COST, K0, throw=throw)


def _pi_model_fail(throw: bool) -> Solution:  # K = 0 leaves the unstable plant alone
    return policy_iteration(PLANT, COST, np.zeros((1, 3)), throw=throw)


def _pi_data(throw: bool) -> Solution:
    return policy_iteration(PLANT, COST, K0, method="data", rng=1, throw=throw)


def _pi_data_fail(throw: bool) -> Solution:  # one iteration cannot meet tol
    return policy_iteration(PLANT, COST, K0, method="data", rng=1, max_iter=1, tol=1e-15,
                            throw=throw)


def _vi_model(throw: bool) -> Solution:
    return value_iteration(PLANT, COST, throw=throw)


def _vi_model_fail(throw: bool) -> Solution:
    return value_iteration(UNDETECTABLE, UNDETECTABLE_COST, throw=throw)


def _vi_data(throw: bool) -> Solution:
    return value_iteration(PLANT, COST, method="data", rng=2, throw=throw)


def _vi_data_fail(throw: bool) -> Solution:  # tol 1e-6: settles at the non-stabilizing solution
    return value_iteration(UNDETECTABLE, UNDETECTABLE_COST, method="data", rng=0, tol=1e-6,
                           throw=throw)


def _actor_critic(throw: bool) -> Solution:
    return actor_critic(PLANT, COST, K0, rng=3, throw=throw)


def _actor_critic_fail(throw: bool) -> Solution:  # K = 0 along 200-step trajectories
    return actor_critic(PLANT, COST, np.zeros((1, 3)), rng=3, divergence_bound=10.0,
                        exploration=Exploration(reset_every=200), throw=throw)


def _q_learning(throw: bool) -> Solution:
    return q_learning(PLANT, COST, K0, rng=4, throw=throw)


def _q_learning_fail(throw: bool) -> Solution:  # no probing: u = -K x never excites u
    return q_learning(PLANT, COST, K0, rng=4, exploration=Exploration(probe_std=0.0),
                      throw=throw)


def _case(name: str, solve, fail, fail_status: Status) -> ContractCase:
    return ContractCase(name=name, solve=solve, simulate=_simulate, states=STATES, fail=fail,
                        fail_status=fail_status, casadi=True)


CASES = [
    _case("policy_iteration[model]", _pi_model, _pi_model_fail, Status.NOT_STABILIZING),
    _case("policy_iteration[data]", _pi_data, _pi_data_fail, Status.MAX_ITER),
    _case("value_iteration[model]", _vi_model, _vi_model_fail, Status.NOT_STABILIZING),
    _case("value_iteration[data]", _vi_data, _vi_data_fail, Status.NOT_STABILIZING),
    _case("actor_critic", _actor_critic, _actor_critic_fail, Status.DIVERGED),
    _case("q_learning", _q_learning, _q_learning_fail, Status.NOT_EXCITED),
]
