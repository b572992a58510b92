"""Contract cases of the application controllers that learn a feedback (issue 8).

NNFormationController.run and NNRobotController.run return Solutions whose policy is the final
learned law along the stored reference (a law of (x, k) and of (x, t)). The engine controller
is a dynamic output feedback without a standalone policy; its Solution contract is tested in
tests/applications/test_solutions.py. Plants and references are written here.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from adpkit import Status, simulate, simulate_ct
from adpkit.applications.formation import NNFormationController
from adpkit.applications.nn_robot_controller import NNRobotController
from adpkit.bases.neural import SigmoidLayerBasis
from adpkit.systems.base import ContinuousTimeSystem, DiscreteTimeSystem
from tests.contract.cases import ContractCase


@dataclass(frozen=True)
class TurningPointRobot(DiscreteTimeSystem):
    """x = (p, th): p_{k+1} = p_k + T nu_k (world-velocity input), th_{k+1} = th_k + T w0."""

    T: float = 0.1
    w0: float = 0.2
    n_states: int = 3
    n_inputs: int = 2

    def f(self, x):
        x = np.array(x, dtype=float)
        x[..., 2] += self.T * self.w0
        return x

    def g(self, x):
        x = np.asarray(x, dtype=float)
        out = np.zeros(x.shape[:-1] + (3, 2))
        out[..., 0, 0] = out[..., 1, 1] = self.T
        return out

    def output(self, x):
        return np.asarray(x, dtype=float)[..., :2].copy()

    def output_g(self, x):
        return self.T * np.broadcast_to(np.eye(2), np.shape(x)[:-1] + (2, 2)).copy()


@dataclass(frozen=True)
class DampedPendulumArm(ContinuousTimeSystem):
    """qdd = -(grav / l) cos q - c qd + tau / (m l^2), x = (q, qd)."""

    m: float = 0.5
    length: float = 0.8
    grav: float = 9.8
    c: float = 0.3
    n_states: int = 2
    n_inputs: int = 1

    def f(self, x):
        x = np.asarray(x, dtype=float)
        return np.stack([x[..., 1], -self.grav / self.length * np.cos(x[..., 0])
                         - self.c * x[..., 1]], -1)

    def g(self, x):
        x = np.asarray(x, dtype=float)
        out = np.zeros(x.shape[:-1] + (2, 1))
        out[..., 1, 0] = 1.0 / (self.m * self.length**2)
        return out


def swing(t):
    """q_d = 0.4 cos(2 t) and its two derivatives, each (1,)."""
    c, s = np.cos(2.0 * t), np.sin(2.0 * t)
    return np.array([0.4 * c]), np.array([-0.8 * s]), np.array([-1.6 * c])


ROBOT = TurningPointRobot()
N_STEPS = 25
P_D = np.stack([0.5 + 0.2 * np.cos(0.05 * np.arange(N_STEPS + 1)),
                0.2 * np.sin(0.05 * np.arange(N_STEPS + 1))], -1)
X0 = np.array([0.72, -0.03, 0.1])
SIGMA = SigmoidLayerBasis.random(4, 5, np.random.default_rng(4), bias_unit=True)


def _formation(throw: bool, **options) -> object:
    return NNFormationController(ROBOT, SIGMA, noise_variance=1e-6, **options).run(
        X0, P_D, 3, throw=throw)


ARM = DampedPendulumArm()


def _arm(throw: bool, x0=(0.4, 0.0), **options) -> object:
    return NNRobotController(ARM, n_hidden=3, **options).run(
        np.array(x0), 1.5, 5, desired=swing, n_samples=16, throw=throw)


CASES = [
    ContractCase(
        name="NNFormationController",
        solve=_formation,
        simulate=lambda sol: simulate(ROBOT, sol.policy, X0, N_STEPS),
        states=np.array([[0.7, 0.0, 0.1], [0.6, 0.1, -0.2], [0.5, 0.2, 0.0]]),
        t=4,
        fail=lambda throw: _formation(throw, state_bound=0.1),
        fail_status=Status.DIVERGED,
        has_value=False,
    ),
    ContractCase(
        name="NNRobotController",
        solve=_arm,
        simulate=lambda sol: simulate_ct(ARM, sol.policy, np.array([0.4, 0.0]), 1.5,
                                         n_samples=16),
        states=np.array([[0.3, 0.1], [0.0, -0.5], [-0.2, 0.4]]),
        t=0.7,
        # from rest, q rises to q_d(0) = 0.4 and crosses the bound 0.3
        fail=lambda throw: _arm(throw, (0.0, 0.0), state_bound=0.3, V_scale=0.1),
        fail_status=Status.DIVERGED,
        has_value=False,
    ),
]
