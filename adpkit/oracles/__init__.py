"""Exact answers: DARE/CARE, Lyapunov policy costs, the Riccati differential equation, the game
Riccati equation (H-infinity) and a direct-method NLP optimum (CasADi, ``bench`` extra)."""

from adpkit.oracles.finite_horizon import RiccatiDESolution, riccati_de
from adpkit.oracles.game import GameRiccatiSolution, game_care, game_care_residual, min_attenuation
from adpkit.oracles.nlp import NLPResult, solve_ocp_nlp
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
    "GameRiccatiSolution",
    "NLPResult",
    "RiccatiDESolution",
    "RiccatiSolution",
    "care",
    "care_residual",
    "ct_policy_cost",
    "dare",
    "dare_residual",
    "dt_policy_cost",
    "game_care",
    "game_care_residual",
    "min_attenuation",
    "riccati_de",
    "solve_ocp_nlp",
    "spectral_radius",
]
