"""Dynamics: DT x+ = f + g u, CT xdot = f + g u (+ k d)."""

from adpkit.systems.base import (
    ContinuousTimeSystem,
    ControlAffineSystem,
    DiscreteTimeSystem,
    check_system,
    numerical_jacobian,
)
from adpkit.systems.linear import ContinuousLinearSystem, DiscreteLinearSystem

__all__ = [
    "ContinuousLinearSystem",
    "ContinuousTimeSystem",
    "ControlAffineSystem",
    "DiscreteLinearSystem",
    "DiscreteTimeSystem",
    "check_system",
    "numerical_jacobian",
]
