"""Contract cases of :func:`adpkit.solve_finite_horizon` on a plant written here.

The plant: a damped oscillator with a state-dependent input gain and a disturbance channel,
xdot1 = x2, xdot2 = -x1 - 0.5 x2 + (1 + 0.2 x1^2) u + d, written with numpy operators and
slices only (no scalar indexing) so that ``to_casadi`` can trace g. The failing case is the game
(gamma = 0.5 < 1) on a long horizon, whose weight ODE escapes in backward time (ESCAPED).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

import adpkit
from adpkit import Status
from adpkit.bases import PolynomialBasis
from adpkit.costs import QuadraticCost, TanhSaturatedCost
from adpkit.mesh import grid_mesh
from adpkit.systems.base import ContinuousTimeSystem
from tests.contract.cases import ContractCase


@dataclass(frozen=True)
class GainOscillator(ContinuousTimeSystem):
    """xdot1 = x2, xdot2 = -x1 - 0.5 x2 + (1 + 0.2 x1^2) u + d."""

    n_states: int = 2
    n_inputs: int = 1
    n_disturbances: int = 1

    def f(self, x):
        x = np.asarray(x)
        return np.concatenate([x[..., 1:2], -x[..., 0:1] - 0.5 * x[..., 1:2]], axis=-1)

    def g(self, x):
        x1 = np.asarray(x)[..., 0:1]
        return np.concatenate([0.0 * x1, 1.0 + 0.2 * x1**2], axis=-1)[..., None]

    def k(self, x):
        x1 = np.asarray(x)[..., 0:1]
        return np.concatenate([0.0 * x1, 1.0 + 0.0 * x1], axis=-1)[..., None]


PLANT = GainOscillator()
BASIS = PolynomialBasis(2, (2, 4))
MESH = grid_mesh(-1.0, 1.0, 7, 2)
T_FINAL = 2.0
STATES = np.array([[0.5, -0.3], [-0.8, 0.2], [0.1, 0.9]])
QUADRATIC = QuadraticCost(np.eye(2), np.eye(1))
SATURATED = TanhSaturatedCost(np.eye(2), np.eye(1), [0.5])


def _solve(cost):
    def solve(throw: bool) -> adpkit.Solution:
        return adpkit.solve_finite_horizon(PLANT, cost, BASIS, MESH, T_FINAL,
                                           terminal_cost=np.eye(2), n_validation=20,
                                           throw=throw)

    return solve


def _simulate(cost):
    def simulate(sol: adpkit.Solution) -> adpkit.Trajectory:
        return adpkit.simulate_ct(PLANT, sol.policy, STATES[0], T_FINAL, cost, n_samples=21)

    return simulate


def _escaping(throw: bool) -> adpkit.Solution:
    """gamma = 0.5: the game Riccati-like weight ODE blows up in finite backward time."""
    return adpkit.solve_finite_horizon(PLANT, QUADRATIC, BASIS, MESH, 20.0, gamma=0.5,
                                       n_validation=0, throw=throw)


CASES = [
    ContractCase(
        name="solve_finite_horizon[quadratic]",
        solve=_solve(QUADRATIC),
        simulate=_simulate(QUADRATIC),
        states=STATES,
        t=0.7,
        fail=_escaping,
        fail_status=Status.ESCAPED,
        casadi=True,
    ),
    ContractCase(
        name="solve_finite_horizon[tanh]",
        solve=_solve(SATURATED),
        simulate=_simulate(SATURATED),
        states=STATES,
        t=1.3,
        fail=_escaping,
        fail_status=Status.ESCAPED,
        casadi=True,
    ),
]
