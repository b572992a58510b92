"""Contract cases of the online tracker (S0-07 learner) on a plant written here."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

import adpkit
from adpkit import QuadraticCost, Solution, Status
from adpkit.bases.neural import GaussianRBFBasis, SigmoidLayerBasis
from adpkit.learners.online_tracker import OnlineTracker, rotating_reference
from adpkit.systems.base import DiscreteTimeSystem
from tests.contract.cases import ContractCase


@dataclass(frozen=True)
class DampedPendulumDT(DiscreteTimeSystem):
    """Euler-discretized damped pendulum, fully actuated (g invertible)."""

    n_states: int = 2
    n_inputs: int = 2

    def f(self, x):
        x = np.asarray(x, dtype=float)
        x1, x2 = x[..., 0], x[..., 1]
        return np.stack([x1 + 0.1 * x2, 0.95 * x2 - 0.1 * np.sin(x1)], axis=-1)

    def g(self, x):
        x = np.asarray(x, dtype=float)
        return np.broadcast_to(np.array([[0.5, 0.1], [0.0, 0.4]]), x.shape[:-1] + (2, 2))


PLANT = DampedPendulumDT()
XD = 0.5 * rotating_reference(120)
X0 = np.array([0.3, -0.2])


def _tracker(**options) -> OnlineTracker:
    rng = np.random.default_rng(7)
    critic = SigmoidLayerBasis.random(2, 6, rng, bias_unit=True)
    actor = SigmoidLayerBasis.random(2, 5, rng)
    ff = GaussianRBFBasis.grid([-0.7, -0.7], [0.7, 0.7], 3)
    return OnlineTracker(PLANT, QuadraticCost(np.eye(2), np.eye(2)), critic, actor, ff, j=7,
                         K0=-0.8, noise_variance=1e-4, **options)


def solve(throw: bool) -> Solution:
    return _tracker().run(X0, XD, 3, throw=throw)


def solve_batch(throw: bool) -> Solution:
    return _tracker().run(np.array([X0, -X0]), XD, [3, 4], throw=throw)


def fail(throw: bool) -> Solution:
    """A huge feedforward learning rate: the weights blow up (DIVERGED)."""
    return _tracker(alpha_d=1e4).run(X0, XD, 3, throw=throw)


def fail_frozen(throw: bool) -> Solution:
    """on_divergence="freeze": the batch goes on, its status says that one learner diverged."""
    return _tracker(alpha_d=1e4, on_divergence="freeze").run(
        np.array([X0, -X0]), XD, [3, 4], throw=throw)


CASES = [
    ContractCase(
        name="OnlineTracker", solve=solve,
        simulate=lambda sol: adpkit.simulate(PLANT, sol.policy, X0, 100),
        states=np.array([[0.1, 0.2], [-0.3, 0.0], [0.5, -0.5]]), t=3,
        fail=fail, fail_status=Status.DIVERGED),
    ContractCase(
        name="OnlineTracker[batch, freeze]", solve=solve_batch,
        simulate=lambda sol: adpkit.simulate(PLANT, sol.policy, np.array([X0, -X0]), 100),
        states=np.array([[0.1, 0.2], [-0.3, 0.0]]), t=5,
        fail=fail_frozen, fail_status=Status.DIVERGED),
]
