"""Constrained chained system, |u1| <= 1, |u2| <= 2: tanh-cost HJB ODE (S1-09b, eqs. 25-27).

Dynamics and the 21-term basis as in :mod:`adpkit.reproductions.cheng2007_chained` (S1-05), with
the non-quadratic W(u) of eq. (22) and the saturated feedback u = -A tanh(R^{-1} g^T dV/dx / 2A)
of eq. (23), so the inputs never leave their bounds. Figs. 18-20 (weights, states, controls).
tf, x0, Q, R, phi and the mesh are UNKNOWN (see the unconstrained experiment for the defaults);
the NN feedback is compared with the CasADi NLP optimum under the same W(u) and bounds.
As there, the gap comes from the basis (eq. 21 lacks x1 x2 x3): over 200 states in
[-0.5, 0.5]^3 the paper's basis is 1.1 % (median) and 6.6 % (max) above the NLP, eq. (21) plus
x1 x2 x3 (reported alongside, ``compare_extended``) at most 0.042 %.

Checks (issue 10): the bound margins |u_i| <= a_i are no longer checks (they hold by
construction of the tanh feedback, eq. 23; the margins stay as metrics). What can fail is
judged instead: the NN's HJB residual against the Riccati value of the linearization, each
state's NLP gap against its verification bound (the NLP solved under the same W(u) and
bounds), and the median gap against the saturated LQ feedback u = -A tanh(K(t) x / A).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from adpkit.reproductions.base import Check, Experiment, Gap, Published, Result, register
from adpkit.reproductions.cheng2007_chained import Config as ChainedConfig
from adpkit.reproductions.cheng2007_chained import (
    escape_checks,
    gap_checks,
    identity_check,
    plot_chained,
    residual_check,
    run_chained,
)

BOUNDS = (1.0, 2.0)  # S1-09b, DECODED


@dataclass(frozen=True)
class Config(ChainedConfig):
    """As :class:`adpkit.reproductions.cheng2007_chained.Config` (all UNKNOWN, not in the source),
    plus the DECODED bounds |u1| <= 1, |u2| <= 2."""

    u1_bound: float = BOUNDS[0]
    u2_bound: float = BOUNDS[1]


def run(config: Config, rng: np.random.Generator) -> Result:
    bounds = (config.u1_bound, config.u2_bound)
    result = run_chained(config, rng, bounds)
    m = result.metrics
    m["u1_bound_margin"] = float(bounds[0] - m["max_abs_u1"])
    m["u2_bound_margin"] = float(bounds[1] - m["max_abs_u2"])
    return result


def plot(result: Result) -> dict:
    return plot_chained(result, (18, 19, 20))


def checks(config: Config) -> list[Check]:
    return ([residual_check("S1-09 eqs. (25)-(27)"), identity_check()] + escape_checks(config)
            + gap_checks(config))


EXPERIMENT = register(Experiment(
    name="cheng2007_constrained_chained",
    description="S1-09b chained system with |u1| <= 1, |u2| <= 2: tanh-cost HJB ODE vs NLP",
    config_type=Config, run=run, plot=plot, checks=checks,
    quick={"n_initial_states": 10, "nlp_intervals": 40},
    source="Cheng, Lewis & Abu-Khalaf, IEEE TNN 18(6) 2007; deck 001 slides 51-60 (S1-09b, "
           "eqs. 22-27 and 30-31, Figs. 18-20)",
    published=(
        Published("input bounds", "|u1| <= 1, |u2| <= 2", "S1-09b (DECODED)"),
        Published("weights over t in [0, 30] (as Fig. 4)", "range [-4, 10]", "S1-09b Fig. 18"),
        Published("states over t in [0, 25] (x0 UNKNOWN)", "range [-0.2, 1.2]",
                  "S1-09b Fig. 19"),
        Published("controls over t in [0, 25] (x0 UNKNOWN)", "range [-2, 0.5]",
                  "S1-09b Fig. 20"),
        Published("the constrained ODE escapes in backward time too (spec's trials)",
                  "escapes", "seed-spec S1-05 lesson", "escape_time"),
    ),
    gaps=(
        Gap("nlp_gap_pct_median", "direct NLP under the same W(u) and bounds (CasADi/IPOPT), "
            "median over the initial states [%]"),
        Gap("nlp_gap_pct_max", "direct NLP under the same W(u) and bounds (CasADi/IPOPT), "
            "largest over the initial states [%]"),
    ),
))
