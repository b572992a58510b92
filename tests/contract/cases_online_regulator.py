"""Contract cases of the online regulator (S0-06 scheme, eqs. 23-31) on a plant written here.

The plant is a 2-state DT linear system x+ = A x + B u with an unstable mode; the critic is the
quadratic basis (exact for x^T P x) and the actor the linear one (exact for u = -K x), so a
short run reaches the DARE. The failing case uses a huge actor rate alpha_a, which makes (31)
overshoot until the weights leave their bound: status DIVERGED.
"""

from __future__ import annotations

import numpy as np

import adpkit
from adpkit import PolynomialBasis, QuadraticBasis, QuadraticCost, Status
from adpkit.learners.online_regulator import OnlineRegulator
from adpkit.systems.base import DiscreteTimeSystem
from tests.contract.cases import ContractCase

A = np.array([[1.02, 0.1], [0.0, 0.95]])
B = np.array([[0.0], [0.1]])


class UnstablePair(DiscreteTimeSystem):
    """x1+ = 1.02 x1 + 0.1 x2, x2+ = 0.95 x2 + 0.1 u (written for this contract case)."""

    n_states, n_inputs = 2, 1

    def f(self, x: np.ndarray) -> np.ndarray:
        return np.asarray(x, dtype=float) @ A.T

    def g(self, x: np.ndarray) -> np.ndarray:
        return np.broadcast_to(B, np.shape(x)[:-1] + (2, 1))


PLANT = UnstablePair()
COST = QuadraticCost(np.eye(2), 1.0)
W_A0 = np.array([[-2.0], [-2.0]])  # u0 = -2 (x1 + x2): stabilizing


def _learner(**options: object) -> OnlineRegulator:
    return OnlineRegulator(PLANT, COST, QuadraticBasis(2), PolynomialBasis(2, (1,)), j=6,
                           reset_every=2, **options)


def solve(throw: bool) -> adpkit.Solution:
    return _learner().run([0.5, -0.5], 200, 0, W_A0=W_A0, throw=throw)


def fail(throw: bool) -> adpkit.Solution:
    return _learner(alpha_a=1e6, weight_bound=1e4).run([0.5, -0.5], 200, 0, W_A0=W_A0,
                                                       throw=throw)


def closed_loop(solution: adpkit.Solution) -> adpkit.Trajectory:
    return adpkit.simulate(PLANT, solution.policy, [[0.5, -0.5], [-1.0, 0.3]], 50, COST)


CASES = [
    ContractCase(
        name="OnlineRegulator[2-state linear, quadratic critic]",
        solve=solve,
        simulate=closed_loop,
        states=np.array([[0.5, -0.5], [-1.0, 0.3], [0.2, 0.9]]),
        fail=fail,
        fail_status=Status.DIVERGED,
        casadi=True,
    ),
]
