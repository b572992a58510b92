"""Exact answers: DARE/CARE, Lyapunov policy costs (and finite-horizon and game Riccati)."""

from adpkit.oracles.riccati import (
    RiccatiSolution,
    care,
    care_residual,
    ct_policy_cost,
    dare,
    dare_residual,
    dt_policy_cost,
    spectral_radius,
)

__all__ = [
    "RiccatiSolution",
    "care",
    "care_residual",
    "ct_policy_cost",
    "dare",
    "dare_residual",
    "dt_policy_cost",
    "spectral_radius",
]
