"""Dierks & Jagannathan ACC 2010, CT single online approximator (seed-spec S0-11).

The tuning law is DERIVED (the source slide has no equations; see
:mod:`adpkit.learners.ct_single_approximator`). Checked on the converse-HJB system of
Vamvoudakis & Lewis 2010 (V* = 0.5 x1^2 + x2^2 -> [0.5, 0, 1]) and on an open-loop-unstable CT
linear system against the CARE, both from W(0) = 0 (no initial stabilizing control).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from adpkit import ContinuousLinearSystem, QuadraticBasis, QuadraticCost
from adpkit.learners.ct_single_approximator import (
    CTSingleApproximator,
    CTSingleApproximatorOptions,
)
from adpkit.oracles import care
from adpkit.reproductions.base import Check, Experiment, Result, register
from adpkit.systems.converse_hjb import OPTIMAL_WEIGHTS, ConverseHJBSystem


@dataclass(frozen=True)
class Config:
    """Every value here is not in the source (S0-11 is RECONSTRUCTED, UNVERIFIED).

    ``approximator`` holds the learner's options (``--set approximator.alpha=20``); the
    experiment integrates with dt = 0.01 (the learner's default is 0.005).
    """

    t_final: float = 40.0
    approximator: CTSingleApproximatorOptions = CTSingleApproximatorOptions(dt=0.01)
    x0: tuple[float, float] = (1.0, 1.0)


LIN_A = ((-1.0, 2.0), (2.2, 1.7))
LIN_B = ((2.0,), (1.6,))


def run(config: Config, rng: np.random.Generator) -> Result:
    opts = config.approximator
    cost, basis = QuadraticCost(np.eye(2), 1.0), QuadraticBasis(2)
    conv = CTSingleApproximator(ConverseHJBSystem(), cost, basis, options=opts).run(
        config.x0, config.t_final)
    lin_sys = ContinuousLinearSystem(np.array(LIN_A), np.array(LIN_B))
    W_care = basis.weights_from_P(care(lin_sys.A, lin_sys.B, cost.Q, cost.R).P)
    lin = CTSingleApproximator(lin_sys, cost, basis, options=opts).run(
        config.x0, config.t_final)
    metrics = {
        "converse_W1": float(conv.W[0]), "converse_W2": float(conv.W[1]),
        "converse_W3": float(conv.W[2]),
        "converse_error_vs_Vstar": float(np.max(np.abs(conv.W - OPTIMAL_WEIGHTS))),
        "linear_error_vs_care": float(np.max(np.abs(lin.W - W_care))),
        "converse_final_state_norm": float(np.linalg.norm(conv.states[-1])),
    }
    return Result(metrics=metrics, arrays={
        "t": conv.t, "converse_W": conv.weights, "converse_x": conv.states,
        "linear_W": lin.weights, "linear_x": lin.states, "W_star": OPTIMAL_WEIGHTS,
        "W_care": W_care}, notes=[
        "the ACC 2010 tuning law is not on the slide (S0-11 UNVERIFIED); the law used is derived "
        "here (normalized HJB-residual gradient + switched Lyapunov stabilizing term)",
        "gains, probing signal (Vamvoudakis-Lewis sum of sinusoids, on for 0.8 t_final), x0 and "
        "the CT linear system (A = [[-1, 2], [2.2, 1.7]], B = [2, 1.6]^T) are not in the source",
        "f is used in the HJB residual (whether the source needs f is UNVERIFIED)",
    ])


def plot(result: Result) -> dict:
    from adpkit.plots import lines_with_references

    a = result.arrays
    names = ["x1^2", "x1x2", "x2^2"]
    return {
        "converse_hjb_weights": lines_with_references(
            a["t"], a["converse_W"], names, list(a["W_star"]), xlabel="t [s]",
            title="Converse-HJB system: critic weights (dashed: V*)"),
        "linear_weights": lines_with_references(
            a["t"], a["linear_W"], names, list(a["W_care"]), xlabel="t [s]",
            title="CT linear system: critic weights (dashed: CARE)"),
    }


def checks(config: Config) -> list[Check]:
    return [
        Check("converse_error_vs_Vstar", 0.0, 5e-3, "abs",
              source="closed-form V* (converse HJB); tolerance: residual after probing stops"),
        Check("linear_error_vs_care", 0.0, 5e-3, "abs", source="CARE (scipy)"),
        Check("converse_final_state_norm", 0.01, 0.0, "le", source="regulation"),
    ]


EXPERIMENT = register(Experiment(
    name="dierks2010_ct_single_approximator",
    description="CT single online approximator (derived law) vs V* and the CARE (S0-11)",
    config_type=Config, run=run, plot=plot, checks=checks, quick={}))
