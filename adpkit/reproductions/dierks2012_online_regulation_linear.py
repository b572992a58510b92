"""Dierks & Jagannathan 2012, online regulation example 1 (seed-spec S0-06, slides 39-41).

x+ = [[0, -0.8], [0.8, 1.8]] x + [0, -1]^T u, Q = I, R = 1; 15-term even critic, 12-term odd
actor, alpha_c = 1e-6, alpha_a = 0.1, actor starting at u0 = [0.5, 1.4] x. Learned weights are
compared with the DARE (Tier B1/B2).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from adpkit.learners.online_regulator import (
    OnlineRegulatorOptions,
    initial_actor_weights,
)
from adpkit.oracles import dare
from adpkit.reproductions.base import Check, Experiment, Result, register
from adpkit.reproductions.paper_factories import example1_learner
from adpkit.systems.linear import as_linear_dt

SLIDE_WC = (1.5071, 2.0097, 3.7886)
SLIDE_WA = (0.6208, 1.2586)


@dataclass(frozen=True)
class Config:
    """Parameters. j, x0, run length and excitation are UNKNOWN in the source (S0-06); the
    defaults are the spec's recommendations (III notes 1-2), not the paper's: ``regulator``
    holds the learner's options (alpha_c = 1e-6, alpha_a = 0.1, j = L = 15 set explicitly,
    rcond = 1e-7, state resets every 10 steps uniformly in [-1, 1]^2; ``--set
    regulator.alpha_a=0.2``), and x0 is drawn uniformly in the reset box. ``cond_warn`` is
    inf: X_k's condition number reaches 1e15 on this example by design (the high-order
    differences of phi are tiny) and the truncation ``rcond`` handles it (module docstring of
    :mod:`adpkit.learners.online_regulator`)."""

    n_steps: int = 3000
    regulator: OnlineRegulatorOptions = OnlineRegulatorOptions(j=15, cond_warn=math.inf)
    u0: tuple[float, float] = (0.5, 1.4)


def run(config: Config, rng: np.random.Generator) -> Result:
    opt = config.regulator
    reg = example1_learner(opt)
    x0 = rng.uniform(opt.reset_low, opt.reset_high, 2)
    res = reg.run(x0, config.n_steps, rng, W_A0=initial_actor_weights(config.u0, 12))
    plant = as_linear_dt(reg.system)
    sol = dare(plant.A, plant.B, reg.cost.Q, reg.cost.R)
    Wc_star = np.array([sol.P[0, 0], 2 * sol.P[0, 1], sol.P[1, 1]])
    WA_star = -sol.K[0]
    states, inputs, W_c_hist, W_A_hist = res.require_history()
    Wc, WA = res.W_c, res.W_A[:, 0]
    metrics = {
        "Wc_1": float(Wc[0]), "Wc_2": float(Wc[1]), "Wc_3": float(Wc[2]),
        "WA_1": float(WA[0]), "WA_2": float(WA[1]),
        "critic_error_vs_dare": float(np.max(np.abs(Wc[:3] - Wc_star))),
        "critic_higher_max_abs": float(np.max(np.abs(Wc[3:]))),
        "actor_error_vs_dare": float(np.max(np.abs(WA[:2] - WA_star))),
        "actor_higher_max_abs": float(np.max(np.abs(WA[2:]))),
        "critic_error_vs_slide": float(np.max(np.abs(Wc[:3] - SLIDE_WC))),
        "actor_error_vs_slide": float(np.max(np.abs(WA[:2] - SLIDE_WA))),
    }
    return Result(
        metrics=metrics,
        arrays={"k": np.arange(config.n_steps + 1), "W_c": W_c_hist,
                "W_A": W_A_hist[..., 0], "x": states, "u": inputs[:, 0],
                "Wc_star": Wc_star, "WA_star": WA_star},
        notes=[
            "x0, j, run length and excitation are UNKNOWN in the source; defaults: x0 uniform "
            "in the reset box, j = L = 15, 3000 steps, state resets every 10 steps uniformly "
            "in [-1, 1]^2 (an addition, not in the source; III note 2)",
            "pseudo-inverse cutoff rcond = 1e-7 (not in the source); `adpkit sweep "
            "dierks2012_online_regulation_linear --seeds 0-29` passed all checks for 28 of 30 "
            "seeds (seeds 23 and 27 miss B1's high-order bound: 0.023 and 0.090)",
            "the slide prints 0.6239 for the first DARE gain, a typo for 0.6329 (A2)",
            "probing noise alone ('noise') diverges with j = L, as in the trials of III note 2",
        ],
    )


def plot(result: Result) -> dict:
    from adpkit.plots import pyplot, weight_history

    plt = pyplot()
    a = result.arrays
    k = a["k"]
    figs = {}
    figs["critic_weights"] = weight_history(
        k, a["W_c"], ["W_c x1^2", "W_c x1x2", "W_c x2^2"], a["Wc_star"],
        title="Critic weights (dashed: DARE)")
    figs["actor_weights"] = weight_history(
        k, a["W_A"], ["W_A x1", "W_A x2"], a["WA_star"], title="Actor weights (dashed: DARE gain)")
    fig, axs = plt.subplots(2, 1, figsize=(6, 5), sharex=True)
    axs[0].plot(k, a["x"])
    axs[0].set(ylabel="x", title="States (resets every 10 steps) and control")
    axs[1].plot(k[:-1], a["u"])
    axs[1].set(xlabel="k", ylabel="u")
    figs["states_control"] = fig
    return figs


def checks(config: Config) -> list[Check]:
    # the full run takes about 1.5 s, so quick mode is the full run with the spec's tolerances
    out = [
        Check("critic_error_vs_dare", 0.0, 0.01, "abs", source="seed-spec B1"),
        Check("critic_higher_max_abs", 0.02, 0.0, "le", source="seed-spec B1"),
        Check("actor_error_vs_dare", 0.0, 0.015, "abs", source="seed-spec B2"),
        Check("actor_higher_max_abs", 0.06, 0.0, "le", source="seed-spec B2"),
    ]
    return out


EXPERIMENT = register(Experiment(
    name="dierks2012_online_regulation_linear",
    description="Online regulator without PI/VI on example 1 vs the DARE (S0-06, B1/B2)",
    config_type=Config, run=run, plot=plot, checks=checks, quick={}))
