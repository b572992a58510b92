"""Contract cases of :func:`adpkit.hdp` on a DT damped pendulum written here (known dynamics).

x1+ = x1 + dt x2,  x2+ = x2 + dt (-a sin x1 - b x2 + u),  dt = 0.3, a = 1, b = 1, Q = I, R = 1,
critic: even monomials of orders 2, 4 (8 terms), actor: odd monomials of orders 1, 3 (6 terms),
on a 9 x 9 mesh of [-0.5, 0.5]^2. One case with the quadratic cost (failing case: max_iter = 1,
MAX_ITER) and one with the tanh-saturated cost |u| < 0.5 (failing case: a mesh on a line, whose
regressor cannot excite the 8 critic weights, NOT_EXCITED).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

import adpkit
from adpkit import (
    DiscreteTimeSystem,
    PolynomialBasis,
    QuadraticCost,
    Solution,
    Status,
    TanhSaturatedCost,
    Trajectory,
)
from adpkit.mesh import grid_mesh
from tests.contract.cases import ContractCase


@dataclass(frozen=True)
class DampedPendulum(DiscreteTimeSystem):
    """Euler-sampled damped pendulum with a torque input (written for the contract test)."""

    dt: float = 0.3
    a: float = 1.0
    b: float = 1.0
    n_states: int = 2
    n_inputs: int = 1

    def f(self, x: np.ndarray) -> np.ndarray:
        x = np.asarray(x, dtype=float)
        x1, x2 = x[..., 0], x[..., 1]
        return np.stack([x1 + self.dt * x2,
                         x2 + self.dt * (-self.a * np.sin(x1) - self.b * x2)], axis=-1)

    def g(self, x: np.ndarray) -> np.ndarray:
        x = np.asarray(x, dtype=float)
        return np.broadcast_to(np.array([[0.0], [self.dt]]), x.shape[:-1] + (2, 1))


PLANT = DampedPendulum()
MESH = grid_mesh(-0.5, 0.5, 9, 2)
LINE = np.stack([np.linspace(-0.5, 0.5, 20)] * 2, axis=-1)  # x1 = x2: a degenerate mesh
CRITIC, ACTOR = PolynomialBasis.even(2, 4), PolynomialBasis.odd(2, 3)
FAST = {"tol": 1e-9, "n_grid": 0, "newton_iter": 8}
STATES = np.array([[0.3, -0.2], [-0.1, 0.4], [0.0, 0.0]])


def _solve(cost: object, mesh: np.ndarray, throw: bool, **kw: object) -> Solution:
    return adpkit.hdp(PLANT, cost, CRITIC, ACTOR, mesh, throw=throw, **FAST, **kw)


def solve_quadratic(throw: bool) -> Solution:
    return _solve(QuadraticCost(np.eye(2), 1.0), MESH, throw)


def fail_quadratic(throw: bool) -> Solution:
    return _solve(QuadraticCost(np.eye(2), 1.0), MESH, throw, max_iter=1)


def solve_saturated(throw: bool) -> Solution:
    return _solve(TanhSaturatedCost(np.eye(2), 1.0, [0.5]), MESH, throw)


def fail_saturated(throw: bool) -> Solution:
    return _solve(TanhSaturatedCost(np.eye(2), 1.0, [0.5]), LINE, throw)


def simulate(solution: Solution) -> Trajectory:
    return adpkit.simulate(PLANT, solution.policy, STATES, 20, QuadraticCost(np.eye(2), 1.0))


CASES = [
    ContractCase("hdp[pendulum]", solve_quadratic, simulate, STATES, fail_quadratic,
                 Status.MAX_ITER, casadi=True),
    ContractCase("hdp[pendulum, tanh-saturated cost]", solve_saturated, simulate, STATES,
                 fail_saturated, Status.NOT_EXCITED, casadi=True),
]
