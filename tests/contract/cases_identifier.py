"""Contract case of :class:`adpkit.NNIdentifier` on data of a DT plant written here.

x1+ = 0.8 x1 + 0.2 x2,  x2+ = -0.3 sin(x1) + 0.5 x2 + u: 300 transitions from states and inputs
drawn uniformly in [-0.5, 0.5]^2 x [-1, 1] (each transition its own episode), 10 tanh units,
5 passes of the laws (8)-(9). The identifier has no controller and no critic (simulate=None,
has_value=False). Failing case: alpha_s = 5 (alpha_s ||sigma||^2 > 2, the LMS rule (8) is
unstable) gives DIVERGED.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from adpkit import DiscreteTimeSystem, NNIdentifier, Solution, Status
from tests.contract.cases import ContractCase


@dataclass(frozen=True)
class SlowPlant(DiscreteTimeSystem):
    """A stable 2-state plant with a sine nonlinearity (written for the contract test)."""

    n_states: int = 2
    n_inputs: int = 1

    def f(self, x: np.ndarray) -> np.ndarray:
        x = np.asarray(x, dtype=float)
        x1, x2 = x[..., 0], x[..., 1]
        return np.stack([0.8 * x1 + 0.2 * x2, -0.3 * np.sin(x1) + 0.5 * x2], axis=-1)

    def g(self, x: np.ndarray) -> np.ndarray:
        x = np.asarray(x, dtype=float)
        return np.broadcast_to(np.array([[0.0], [1.0]]), x.shape[:-1] + (2, 1))


def _data() -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    rng = np.random.default_rng(3)
    X = rng.uniform(-0.5, 0.5, (300, 2))
    U = rng.uniform(-1.0, 1.0, (300, 1))
    return X, U, SlowPlant().step(X, U)


def solve(throw: bool) -> Solution:
    ident = NNIdentifier.random(2, 1, 11, n_hidden=10)
    return ident.fit(*_data(), n_epochs=5, throw=throw)


def fail(throw: bool) -> Solution:
    ident = NNIdentifier.random(2, 1, 11, n_hidden=10, alpha_s=5.0)
    return ident.fit(*_data(), n_epochs=5, throw=throw)


CASES = [
    ContractCase("NNIdentifier[sine plant]", solve, None, np.array([[0.1, 0.2], [-0.3, 0.0]]),
                 fail, Status.DIVERGED, has_value=False),
]
