"""Dierks & Jagannathan ACC 2010, CT single online approximator (seed-spec S0-11).

The tuning law is DERIVED (the source slide has no equations; see
:mod:`adpkit.learners.ct_single_approximator`). Checked on the converse-HJB system of
Vamvoudakis & Lewis 2010 (V* = 0.5 x1^2 + x2^2 -> [0.5, 0, 1]) and on an open-loop-unstable CT
linear system against the CARE, both from W(0) = 0 (no initial stabilizing control).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np

from adpkit import ContinuousLinearSystem, QuadraticBasis, QuadraticCost
from adpkit.learners.ct_single_approximator import (
    CTSingleApproximator,
    CTSingleApproximatorOptions,
)
from adpkit.oracles import care
from adpkit.oracles.riccati import ct_policy_cost
from adpkit.reproductions.base import Check, Experiment, Gap, Published, Result, register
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
    # added for issue 10: the learned critic's greedy gain on the CT linear system (stability
    # and cost gap to the CARE optimum from x0), and the decay of the closed-form V* of the
    # converse system after the probing stops (theory: V*dot <= -2 V* under u*)
    P_care = care(lin_sys.A, lin_sys.B, cost.Q, cost.R).P
    K_lin = np.linalg.solve(cost.R, lin_sys.B.T @ basis.P_from_weights(lin.W))
    x0 = np.asarray(config.x0, float)
    lin_cl = float(np.max(np.linalg.eigvals(lin_sys.A - lin_sys.B @ K_lin).real))
    cost_gap = (float(x0 @ ct_policy_cost(lin_sys.A, lin_sys.B, cost.Q, cost.R, K_lin) @ x0)
                / float(x0 @ P_care @ x0) - 1.0) if lin_cl < 0 else float("inf")
    t_probe = (0.8 * config.t_final if opts.t_probe is None else opts.t_probe)
    k_probe = int(np.searchsorted(conv.t, t_probe - 1e-9))

    def v_star(x: np.ndarray) -> float:
        return float(0.5 * x[0] ** 2 + x[1] ** 2)

    metrics = {
        "converse_W1": float(conv.W[0]), "converse_W2": float(conv.W[1]),
        "converse_W3": float(conv.W[2]),
        "converse_error_vs_Vstar": float(np.max(np.abs(conv.W - OPTIMAL_WEIGHTS))),
        "linear_error_vs_care": float(np.max(np.abs(lin.W - W_care))),
        "converse_final_state_norm": float(np.linalg.norm(conv.states[-1])),
        "linear_open_loop_max_real": float(np.max(np.linalg.eigvals(lin_sys.A).real)),
        "linear_closed_loop_max_real": lin_cl,
        "linear_cost_gap": cost_gap,
        # mean exponential decay rate of V*(x) from probing off to t_final [1/s]
        "converse_decay_rate": float(
            -np.log(v_star(conv.states[-1]) / v_star(conv.states[k_probe]))
            / (conv.t[-1] - conv.t[k_probe])),
    }
    return Result(metrics=metrics, arrays={
        "t": conv.t, "converse_W": conv.weights, "converse_x": conv.states,
        "linear_W": lin.weights, "linear_x": lin.states, "W_star": OPTIMAL_WEIGHTS,
        "W_care": W_care, "t_probe": np.array(t_probe)}, notes=[
        "the ACC 2010 tuning law is not on the slide (S0-11 UNVERIFIED); the law used is derived "
        "here (normalized HJB-residual gradient + switched Lyapunov stabilizing term)",
        "gains, probing signal (Vamvoudakis-Lewis sum of sinusoids, on for 0.8 t_final), x0 and "
        "the CT linear system (A = [[-1, 2], [2.2, 1.7]], B = [2, 1.6]^T) are not in the source",
        "f is used in the HJB residual (whether the source needs f is UNVERIFIED)",
        "both plants are open-loop unstable (converse linearization eigenvalue 3.90; linear "
        f"system max Re eig(A) = {metrics['linear_open_loop_max_real']:.3f}) and W(0) = 0, so "
        "the run exercises the claim that no initial stabilizing control is needed",
        "S0-11 prints no numbers: the reference values are the closed-form V* of the "
        "converse-HJB construction and the CARE, not numbers of the source",
    ])


def _weights_figure(t: np.ndarray, W: np.ndarray, ref: np.ndarray, t_probe: float,
                    ref_label: str, title: str) -> Any:
    from adpkit.plots import match_with_error

    names = QuadraticBasis(2).feature_names
    fig = match_with_error(t, W, np.broadcast_to(ref, W.shape), names, xlabel="t [s]",
                           ylabel="critic weight [-]", title=title, reference_label=ref_label)
    for ax in fig.get_axes():
        ax.axvline(t_probe, color="0.5", ls=":", lw=1.0)
    top, low = fig.get_axes()[:2]
    err = np.abs(W - ref)
    # match_with_error draws exact zeros (W(0) = 0 against V*'s zero x1 x2 weight) at 1e-300
    low.set_ylim(max(1e-17, 0.3 * float(np.min(err[err > 0]))), 3.0 * float(np.max(err)))
    top.text(t_probe, top.get_ylim()[1], " probing off", va="top", fontsize=7, color="0.3")
    return fig


def plot(result: Result) -> dict:
    a = result.arrays
    tp = float(a["t_probe"])
    return {
        "converse_hjb_weights": _weights_figure(
            a["t"], a["converse_W"], a["W_star"], tp, "V*",
            "Converse-HJB system: critic weights from W(0) = 0 (dashed: V*)"),
        "linear_weights": _weights_figure(
            a["t"], a["linear_W"], a["W_care"], tp, "CARE",
            "CT linear system: critic weights from W(0) = 0 (dashed: CARE)"),
    }


_B1 = ("tolerance: seed-spec B1's +-0.01 for an online critic's learned quadratic weights "
       "(the deck's own online critic is within it of the DARE, S0-06); S0-11 prints no "
       "numbers of its own, so that standard is carried over")


def checks(config: Config) -> list[Check]:
    return [
        Check("converse_error_vs_Vstar", 0.0, 0.01, "le", basis="precision",
              source=f"reference: closed-form V* = 0.5 x1^2 + x2^2 of the converse-HJB "
              f"system (exact, in the basis); {_B1}"),
        Check("linear_error_vs_care", 0.0, 0.01, "le", basis="precision",
              source=f"reference: the CARE (scipy; residual ~1e-15); {_B1}"),
        Check("linear_closed_loop_max_real", 0.0, 0.0, "le", basis="theory",
              source="the learned critic's greedy gain stabilizes the open-loop-unstable "
              "plant (max Re eig(A - B K) < 0), learned from W(0) = 0: S0-11's claim that "
              "no initial stabilizing control is required"),
        Check("converse_decay_rate", 1.0, 0.0, "ge", basis="theory",
              source="after the probing stops V*(x(t)) must fall at least like exp(-(t - "
              "t_probe)) (rate >= 1/s). Theory: under u* V*dot = -x^T x - u*^2 <= -2 V*; a "
              "critic within the 0.01 of the weight check changes u by -(c+2)(dW2 x1 + 2 dW3 "
              "x2)/2 and V*dot by at most 9 (0.01 |x1 x2| + 0.02 x2^2) <= 0.225 |x|^2 <= "
              "0.45 V*, so the rate stays >= 1.55 (replaces |x(t_final)| <= 0.01, a chosen "
              "bound)"),
    ]


EXPERIMENT = register(Experiment(
    name="dierks2010_ct_single_approximator",
    description="CT single online approximator (derived law) vs V* and the CARE (S0-11)",
    config_type=Config, run=run, plot=plot, checks=checks, quick={},
    source="Dierks & Jagannathan, ACC 2010 (CT single online approximator); Jagannathan CDC "
    "2011 deck 000, slide 67 (S0-11: block diagrams only, the law is derived here)",
    published=(
        Published("optimal value of the converse-HJB test system",
                  "V* = 0.5 x1^2 + x2^2, weights [0.5, 0, 1]",
                  "Vamvoudakis & Lewis 2010 construction (literature; S0-11 prints no "
                  "numbers)", "converse_W1"),
        Published("initial stabilizing control", "not required (slide 67)",
                  "slide 67 (S0-11)", "linear_closed_loop_max_real"),
    ),
    gaps=(
        Gap("converse_error_vs_Vstar", "closed-form V* (converse HJB): max |W - [0.5, 0, 1]|"),
        Gap("linear_error_vs_care", "CARE (scipy.linalg.solve_continuous_are): max |W - "
            "W_care|"),
        Gap("linear_cost_gap", "CARE: cost of the learned greedy gain from x0 over the "
            "optimum x0^T P_care x0, minus 1"),
    ),
))
