"""adpkit: neural-network and adaptive-dynamic-programming optimal control.

Define a system and a cost, pick a solver or a learner, get a controller, simulate it, and see
how far it is from the exact optimum (DARE/CARE, Riccati differential equation, direct NLP).

>>> import numpy as np, adpkit
>>> sys = adpkit.DiscreteLinearSystem([[0, -0.8], [0.8, 1.8]], [[0], [-1]])
>>> cost = adpkit.QuadraticCost(np.eye(2), 1.0)
>>> res = adpkit.policy_iteration(sys, cost, K0=[[-0.5, -1.4]])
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
    symmetric_monomials,
)
from adpkit.costs import QuadraticCost, TanhSaturatedCost
from adpkit.errors import AdpkitError, ConvergenceWarning
from adpkit.learners.ct_single_approximator import CTSingleApproximator
from adpkit.learners.identifier import NNIdentifier
from adpkit.learners.online_regulator import OnlineRegulator
from adpkit.learners.online_tracker import OnlineTracker
from adpkit.mesh import suggest_mesh
from adpkit.options import Options
from adpkit.simulate import Trajectory, linear_policy, simulate, simulate_ct
from adpkit.solution import STATUS_ERRORS, Solution, Status, load
from adpkit.solvers.adhdp import adhdp
from adpkit.solvers.basis_selection import select_basis
from adpkit.solvers.dhp import SolutionBatch, dhp, dhp_online, gdhp
from adpkit.solvers.finite_horizon import solve_finite_horizon
from adpkit.solvers.hdp import hdp
from adpkit.solvers.hinf_pi import hinf_policy_iteration
from adpkit.solvers.irl import irl_policy_iteration, off_policy_irl
from adpkit.solvers.lqr import actor_critic, policy_iteration, q_learning, value_iteration
from adpkit.systems import (
    ContinuousLinearSystem,
    ContinuousTimeSystem,
    ControlAffineSystem,
    DiscreteLinearSystem,
    DiscreteTimeSystem,
    check_system,
    discretize,
    linearize,
)

__version__ = "0.1.0"

__all__ = [
    "STATUS_ERRORS",
    "AdpkitError",
    "Basis",
    "CTSingleApproximator",
    "ContinuousLinearSystem",
    "ContinuousTimeSystem",
    "ControlAffineSystem",
    "ConvergenceWarning",
    "DiscreteLinearSystem",
    "DiscreteTimeSystem",
    "GaussianRBFBasis",
    "NNIdentifier",
    "OnlineRegulator",
    "OnlineTracker",
    "Options",
    "PolynomialBasis",
    "QuadraticBasis",
    "QuadraticCost",
    "SigmoidLayerBasis",
    "Solution",
    "SolutionBatch",
    "Status",
    "TanhSaturatedCost",
    "Trajectory",
    "__version__",
    "actor_critic",
    "adhdp",
    "check_system",
    "dhp",
    "dhp_online",
    "discretize",
    "errors",
    "gdhp",
    "hdp",
    "hinf_policy_iteration",
    "irl_policy_iteration",
    "linear_policy",
    "linearize",
    "load",
    "off_policy_irl",
    "oracles",
    "policy_iteration",
    "q_learning",
    "select_basis",
    "simulate",
    "simulate_ct",
    "solve_finite_horizon",
    "suggest_mesh",
    "symmetric_monomials",
    "value_iteration",
]
