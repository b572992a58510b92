"""Contract cases of the CT single online approximator (S0-11 learner) on a plant written
here; its quadratic critic gives the policy a CasADi form."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

import adpkit
from adpkit import QuadraticBasis, QuadraticCost, Solution, Status
from adpkit.costs import TanhSaturatedCost
from adpkit.learners.ct_single_approximator import CTSingleApproximator
from adpkit.systems.base import ContinuousTimeSystem
from tests.contract.cases import ContractCase


@dataclass(frozen=True)
class CubicSaddle(ContinuousTimeSystem):
    """x1' = -x1 + x2, x2' = 1.5 x1 - x2 - 0.1 x1^3 + (1 + 0.1 x1^2) u (unstable at 0)."""

    n_states: int = 2
    n_inputs: int = 1

    def f(self, x):
        x = np.asarray(x, dtype=float)
        x1, x2 = x[..., 0], x[..., 1]
        return np.stack([-x1 + x2, 1.5 * x1 - x2 - 0.1 * x1**3], axis=-1)

    def g(self, x):
        # x1 as a (..., 1) slice, not x[..., 0]: on the object array of CasADi symbols that
        # to_casadi traces, a 0-d slice would turn into a bare symbol that np.stack refuses
        x1 = x[..., :1]
        return np.concatenate([0.0 * x1, 1.0 + 0.1 * x1**2], axis=-1)[..., None]


PLANT = CubicSaddle()
X0 = np.array([1.0, -0.5])
STATES = np.array([[0.1, 0.2], [-0.3, 0.0], [0.5, -0.5]])


def _learner(cost=None, **options) -> CTSingleApproximator:
    cost = QuadraticCost(np.eye(2), 1.0) if cost is None else cost
    return CTSingleApproximator(PLANT, cost, QuadraticBasis(2), dt=0.02, t_probe=5.0,
                                **options)


def solve(throw: bool) -> Solution:
    return _learner().run(X0, 10.0, n_samples=26, throw=throw)


def solve_saturated(throw: bool) -> Solution:
    return _learner(TanhSaturatedCost(np.eye(2), 1.0, [1.5])).run(X0, 10.0, n_samples=26,
                                                                 throw=throw)


def fail(throw: bool) -> Solution:
    """A huge learning rate: RK4 cannot follow the weights (DIVERGED)."""
    return _learner(alpha=1e6).run(X0, 2.0, throw=throw)


CASES = [
    ContractCase(
        name="CTSingleApproximator", solve=solve,
        simulate=lambda sol: adpkit.simulate_ct(PLANT, sol.policy, X0, 5.0),
        states=STATES, fail=fail, fail_status=Status.DIVERGED, casadi=True),
    ContractCase(
        name="CTSingleApproximator[tanh]", solve=solve_saturated,
        simulate=lambda sol: adpkit.simulate_ct(PLANT, sol.policy, X0, 5.0),
        states=STATES, fail=fail, fail_status=Status.DIVERGED, casadi=True),
]
