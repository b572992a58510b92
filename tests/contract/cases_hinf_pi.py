"""Contract cases of :func:`adpkit.hinf_policy_iteration` on a plant written here.

The plant: a lightly damped linear oscillator with its input and its disturbance on the second
state, xdot1 = x2, xdot2 = -x1 - 0.2 x2 + u + 0.5 d (numpy operators and slices only, so g
traces into CasADi); the quadratic basis makes each policy evaluation exact. Failing cases: the
outer loop stopped after one iteration (MAX_ITER), and an initial gain that destabilizes the
loop (NOT_STABILIZING).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

import adpkit
from adpkit import Status
from adpkit.bases import QuadraticBasis
from adpkit.costs import QuadraticCost
from adpkit.systems.base import ContinuousTimeSystem
from tests.contract.cases import ContractCase


@dataclass(frozen=True)
class DampedGame(ContinuousTimeSystem):
    """xdot1 = x2, xdot2 = -x1 - 0.2 x2 + u + 0.5 d."""

    n_states: int = 2
    n_inputs: int = 1
    n_disturbances: int = 1

    def f(self, x):
        x = np.asarray(x)
        return np.concatenate([x[..., 1:2], -x[..., 0:1] - 0.2 * x[..., 1:2]], axis=-1)

    def g(self, x):
        x1 = np.asarray(x)[..., 0:1]
        return np.concatenate([0.0 * x1, 1.0 + 0.0 * x1], axis=-1)[..., None]

    def k(self, x):
        x1 = np.asarray(x)[..., 0:1]
        return np.concatenate([0.0 * x1, 0.5 + 0.0 * x1], axis=-1)[..., None]


PLANT = DampedGame()
COST = QuadraticCost(np.eye(2), np.eye(1))
BASIS = QuadraticBasis(2)
GAMMA = 5.0
K0 = np.array([[0.5, 0.5]])  # stabilizing: closed-loop poles of s^2 + 0.7 s + 1.5
STATES = np.array([[0.5, -0.3], [-0.8, 0.2], [0.1, 0.9]])


def _solve(throw: bool) -> adpkit.Solution:
    return adpkit.hinf_policy_iteration(PLANT, COST, BASIS, GAMMA, K0, rng=3, n_mesh=60,
                                        throw=throw)


def _simulate(sol: adpkit.Solution) -> adpkit.Trajectory:
    return adpkit.simulate_ct(PLANT, sol.policy, STATES[0], 5.0, COST, n_samples=21)


def _one_outer_iteration(throw: bool) -> adpkit.Solution:
    return adpkit.hinf_policy_iteration(PLANT, COST, BASIS, GAMMA, K0, rng=3, n_mesh=60,
                                        max_outer=1, throw=throw)


def _destabilizing_u0(throw: bool) -> adpkit.Solution:
    """u = -K x with K = [0, -1]: xdot2 = -x1 + 0.8 x2, unstable."""
    return adpkit.hinf_policy_iteration(PLANT, COST, BASIS, GAMMA, np.array([[0.0, -1.0]]),
                                        rng=3, n_mesh=60, throw=throw)


CASES = [
    ContractCase(
        name="hinf_policy_iteration[max_outer=1]",
        solve=_solve,
        simulate=_simulate,
        states=STATES,
        fail=_one_outer_iteration,
        fail_status=Status.MAX_ITER,
        casadi=True,
    ),
    ContractCase(
        name="hinf_policy_iteration[unstable u0]",
        solve=_solve,
        simulate=_simulate,
        states=STATES,
        fail=_destabilizing_u0,
        fail_status=Status.NOT_STABILIZING,
        casadi=True,
    ),
]
