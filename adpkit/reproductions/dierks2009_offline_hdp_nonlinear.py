"""Offline HDP on an identified NN model next to HDP with known dynamics, nonlinear example 2
(S0-05b; Dierks, Thumati & Jagannathan, Neural Networks 22 (2009) 851-860; Al-Tamimi, Lewis &
Abu-Khalaf, IEEE TSMC-B 38(4), 2008).

x1+ = -sin(0.5 x2), x2+ = -cos(1.4 x2) sin(0.9 x1) + u, g = [0, 1]^T, Q = I, R = 1.
Identification (S0-03) from exploratory episodes, then HDP (eqs. 13-19) on the identifier only;
the same HDP with the true f, g as reference. Reported: both policies' accumulated cost from a set
of initial states and their ratio, and the quadratic critic / linear actor weights against the
DARE of the linearization A = [[0, -0.5], [-0.9, 0]] (P = diag(1.4678, 1.3669), u = 0.5198 x1),
the exact local reference of S0-05b. Figs. 4-7 of the paper are not described in the spec, so
the figures here (trajectories, control, value weights) are this library's own.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from adpkit.bases import QuadraticBasis
from adpkit.costs.quadratic import QuadraticCost
from adpkit.oracles.riccati import dare
from adpkit.reproductions.base import Check, Experiment, Result, register
from adpkit.reproductions.dierks2009_offline_hdp_linear import Config as LinearConfig
from adpkit.reproductions.dierks2009_offline_hdp_linear import hdp_on_both_models
from adpkit.simulate import simulate
from adpkit.systems.jagannathan import DierksOfflineNonlinear

A_LIN = np.array([[0.0, -0.5], [-0.9, 0.0]])


@dataclass(frozen=True)
class Config(LinearConfig):
    """Parameters; as in dierks2009_offline_hdp_linear (the spec: "bases, identifier and
    training set are as in example 1"). UNKNOWN (defaults not in the source): identifier size,
    activation, input scale, C_s, lambda_0, exploration data (open loop is bounded here, so
    u = noise only), passes, mesh density, minimization box, x0 of the trajectory figure.
    explore_u_noise = 0.5 (not 1 as for example 1): with U[-1, 1] the open-loop x2 reaches
    +-1.5, where cos(1.4 x2) changes sign, so the identifier spends its capacity far outside the
    training region (cost_ratio 1.016 with 1.0, 1.002 with 0.5, seed 0 quick)."""

    explore_gain: tuple[float, float] = (0.0, 0.0)
    explore_u_noise: float = 0.5
    x0: tuple[float, float] = (0.5, -0.5)


def run(config: Config, rng: np.random.Generator) -> Result:
    c = config
    system = DierksOfflineNonlinear()
    cost = QuadraticCost(np.eye(2), 1.0)
    lin = dare(A_LIN, [[0.0], [1.0]], cost.Q, cost.R)
    p_lin, K_lin = QuadraticBasis(2).weights_from_P(lin.P), -lin.K[0]
    b = hdp_on_both_models(system, cost, c, rng)
    Xm, fit, T, g_hat, res_id, res_kn, x0s = (b.mesh, b.fit, b.n_samples, b.g_hat,
                                              b.identified, b.known, b.cost_states)
    J_id = simulate(system, res_id.policy, x0s, c.cost_horizon, cost)
    J_kn = simulate(system, res_kn.policy, x0s, c.cost_horizon, cost)
    x0 = np.asarray(c.x0, float)
    tr_id = simulate(system, res_id.policy, x0, c.n_steps, cost)
    tr_kn = simulate(system, res_kn.policy, x0, c.n_steps, cost)
    cost_id = float(J_id.require_costs()[1].mean())
    cost_kn = float(J_kn.require_costs()[1].mean())
    metrics = {
        "ident_error_final": float(fit.error_norm[-T:].mean()),
        "ident_error_ratio": float(fit.error_norm[-T:].mean() / fit.error_norm[:100].mean()),
        "g_hat_error": float(np.max(np.abs(g_hat - system.g(Xm)))),
        "cost_identified": cost_id,
        "cost_known": cost_kn,
        "cost_ratio": cost_id / cost_kn,
        "known_p_lin_error": float(np.max(np.abs(res_kn.W_V[:3] - p_lin))),
        "known_K_lin_error": float(np.max(np.abs(res_kn.W_A[:2, 0] - K_lin))),
        "identified_p_lin_error": float(np.max(np.abs(res_id.W_V[:3] - p_lin))),
        "identified_K_lin_error": float(np.max(np.abs(res_id.W_A[:2, 0] - K_lin))),
        "known_bellman_residual": res_kn.stats["bellman_residual"],
        "known_converged": float(res_kn.converged),
        "identified_converged": float(res_id.converged),
    }
    notes = [
        "Identifier and training set as in dierks2009_offline_hdp_linear (sizes UNKNOWN, "
        f"defaults not in the source); exploration u = U[-{c.explore_u_noise}, "
        f"{c.explore_u_noise}] noise (example 2 is bounded in open loop).",
        f"Reference: DARE of the linearization, p = {np.round(p_lin, 4).tolist()}, "
        f"u = {np.round(K_lin, 4).tolist()} x (S0-05b); an approximation for the nonlinear "
        "problem, exact only at the origin.",
        f"Known dynamics: {res_kn.message}; identified model: {res_id.message}.",
        "identified_K_lin_error is reported, not checked: the identifier is an L2 fit over the "
        "explored region, not a local model, so its Jacobian at the origin differs from the "
        "linearization by a few percent (the curvature of f is only partly representable by "
        "small-scale tanh units), which moves the linear actor weights "
        f"(measured {np.max(np.abs(res_id.W_A[:2, 0] - K_lin)):.3g}) although the cost stays "
        f"within {100 * (cost_id / cost_kn - 1):.2g}% of the known-dynamics policy.",
        f"Trajectory figure x0 = {list(c.x0)} is not from the source (Figs. 4-7 undescribed).",
    ]
    arrays = {
        "traj_identified": tr_id.states, "traj_known": tr_kn.states,
        "u_identified": tr_id.inputs[:, 0], "u_known": tr_kn.inputs[:, 0],
        "W_V_history_identified": res_id.W_V_history, "W_V_history_known": res_kn.W_V_history,
        "W_A_identified": res_id.W_A[:, 0], "W_A_known": res_kn.W_A[:, 0],
    }
    return Result(metrics=metrics, arrays=arrays, notes=notes)


def plot(result: Result) -> dict:
    from adpkit.plots import pyplot

    plt = pyplot()
    a = result.arrays
    fig_x, axs = plt.subplots(1, 2, figsize=(10, 4))
    for j, ax in enumerate(axs):
        ax.plot(a["traj_known"][:, j], label="HDP, known dynamics")
        ax.plot(a["traj_identified"][:, j], "--", label="HDP, identified model")
        ax.set_xlabel("k")
        ax.set_ylabel(f"x{j + 1}")
        ax.grid(alpha=0.3)
        ax.legend(fontsize=8)
    fig_x.suptitle("Example 2: closed-loop states")
    fig_u, ax = plt.subplots(figsize=(6, 4))
    ax.plot(a["u_known"], label="known dynamics")
    ax.plot(a["u_identified"], "--", label="identified model")
    ax.set_xlabel("k")
    ax.set_ylabel("u")
    ax.set_title("Example 2: control")
    ax.legend()
    ax.grid(alpha=0.3)
    fig_w, axs = plt.subplots(1, 2, figsize=(10, 4), sharey=True)
    for ax, key, title in zip(axs, ("W_V_history_known", "W_V_history_identified"),
                              ("known dynamics", "identified model"), strict=True):
        ax.plot(a[key])
        ax.set_xlabel("HDP iteration i")
        ax.set_title(f"critic weights W_V, {title}")
        ax.grid(alpha=0.3)
    return {"states": fig_x, "control": fig_u, "value_weights": fig_w}


def checks(config: Config) -> list[Check]:
    return [
        Check("known_p_lin_error", 0.0, 5e-3, "abs",
              source="S0-05b: quadratic critic near the linearized DARE (higher-order terms of f)"),
        Check("known_K_lin_error", 0.0, 5e-3, "abs", source="S0-05b, linearized DARE gain"),
        Check("cost_ratio", 1.05, 0.0, "le",
              source="identified-model policy within 5% of the known-dynamics cost (chosen)"),
        Check("ident_error_ratio", 0.2, 0.0, "le", source="identification error decreases"),
        Check("g_hat_error", 0.1, 0.0, "le", source="S0-04, g_hat ~ g (chosen bound)"),
    ]


EXPERIMENT = register(Experiment(
    name="dierks2009_offline_hdp_nonlinear",
    description="Offline HDP on an NN-identified model vs known dynamics, example 2 (S0-05b)",
    config_type=Config, run=run, plot=plot, checks=checks,
    quick={"n_epochs": 40, "mesh_per_axis": 15},
))
