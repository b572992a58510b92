"""adpkit: neural-network and adaptive-dynamic-programming optimal control.

Define a system and a cost, pick a solver or a learner, get a controller, simulate it, and see
how far it is from the exact optimum (DARE/CARE, Riccati differential equation, direct NLP).

>>> import numpy as np, adpkit
>>> from adpkit.solvers.lqr import policy_iteration
>>> sys = adpkit.DiscreteLinearSystem([[0, -0.8], [0.8, 1.8]], [[0], [-1]])
>>> cost = adpkit.QuadraticCost(np.eye(2), 1.0)
>>> res = policy_iteration(sys, cost, K0=[[-0.5, -1.4]])
>>> bool(np.allclose(res.P, adpkit.oracles.dare(sys.A, sys.B, cost.Q, cost.R).P))
True
"""

from adpkit import errors, oracles
from adpkit.bases import (
    Basis,
    GaussianRBFBasis,
    PolynomialBasis,
    QuadraticBasis,
    SigmoidLayerBasis,
)
from adpkit.costs import QuadraticCost, TanhSaturatedCost
from adpkit.errors import AdpkitError, ConvergenceWarning
from adpkit.simulate import Trajectory, linear_policy, simulate, simulate_ct
from adpkit.systems import (
    ContinuousLinearSystem,
    ContinuousTimeSystem,
    ControlAffineSystem,
    DiscreteLinearSystem,
    DiscreteTimeSystem,
    check_system,
)

__version__ = "0.1.0"

__all__ = [
    "AdpkitError",
    "Basis",
    "ContinuousLinearSystem",
    "ContinuousTimeSystem",
    "ControlAffineSystem",
    "ConvergenceWarning",
    "DiscreteLinearSystem",
    "DiscreteTimeSystem",
    "GaussianRBFBasis",
    "PolynomialBasis",
    "QuadraticBasis",
    "QuadraticCost",
    "SigmoidLayerBasis",
    "TanhSaturatedCost",
    "Trajectory",
    "__version__",
    "check_system",
    "errors",
    "linear_policy",
    "oracles",
    "simulate",
    "simulate_ct",
]
