"""Dynamics: DT x+ = f + g u, CT xdot = f + g u (+ k d); Jacobians, linearize, discretize."""

from adpkit.systems.base import (
    ContinuousTimeSystem,
    ControlAffineSystem,
    DiscreteTimeSystem,
    JacobianMismatchError,
    SystemCheck,
    as_state,
    automatic_jacobian,
    check_system,
    complex_step_jacobian,
    numerical_jacobian,
)
from adpkit.systems.linear import ContinuousLinearSystem, DiscreteLinearSystem
from adpkit.systems.transforms import DiscretizedSystem, discretize, linearize

__all__ = [
    "ContinuousLinearSystem",
    "ContinuousTimeSystem",
    "ControlAffineSystem",
    "DiscreteLinearSystem",
    "DiscreteTimeSystem",
    "DiscretizedSystem",
    "JacobianMismatchError",
    "SystemCheck",
    "as_state",
    "automatic_jacobian",
    "check_system",
    "complex_step_jacobian",
    "discretize",
    "linearize",
    "numerical_jacobian",
]
