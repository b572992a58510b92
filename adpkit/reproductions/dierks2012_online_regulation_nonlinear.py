"""Dierks & Jagannathan 2012, online regulation example 2 (seed-spec S0-06, slides 42-43).

x1+ = x1 x2, x2+ = x1^2 + 1.8 x2 - u (g = [0, -1]^T, the spec's sign convention), Q = I, R = 1,
initial stabilizing control u0 = [0.4, 1.24] x; "tuning parameters and activation functions same
as example 1": 15-term even critic, 12-term odd actor, alpha_c = 1e-6, alpha_a = 0.1, j = L = 15.

The online regulator (time-based policy update, eqs. (23)-(31); no f, no iterations) is run for
a batch of independent learners (seeds, initial states) and compared with

* the offline HDP of S0-05b (Al-Tamimi, Lewis & Abu-Khalaf 2008: value iteration with the TRUE
  f, g, the same bases, on a grid of the training box; :func:`adpkit.solvers.hdp.hdp`),
  by the accumulated cost sum_{k<T} x_k^T x_k + u_k^2 of each policy from a common set of initial
  states (:func:`adpkit.simulate.simulate`); the initial controller u0 and the DARE gain of the
  linearization are reported alongside;
* the DARE of the linearization A = [[0, 0], [0, 1.8]], B = [0, -1]^T: [P11, 2 P12, P22] =
  [1, 0, 3.5238], u = [0, 1.4021] x. This is exact only at the origin; the quadratic part of a
  polynomial fit of the nonlinear value on the box differs from it through the x1 x2 and x1^2
  terms of f (HDP with known dynamics: P11 ~ 1.005), and the online critic sees the x1
  direction only briefly (x1+ = x1 x2 collapses x1 in a step or two after each reset), so its
  x1^2 weight is poorly determined (spec S0-06, "lesson from trials"). The checks on the weights
  are therefore loose and the accumulated cost is the main comparison.

The paper compares with Chen & Jagannathan 2008 (offline GHJB); Figs. 13-16 are not described in
the spec, so that baseline is substituted by the HDP above and the figures are this library's.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from adpkit.bases import PolynomialBasis, QuadraticBasis
from adpkit.costs.quadratic import QuadraticCost
from adpkit.errors import DivergenceError
from adpkit.learners.online_regulator import (
    OnlineRegulator,
    OnlineRegulatorOptions,
    initial_actor_weights,
)
from adpkit.mesh import grid_mesh
from adpkit.oracles.riccati import dare
from adpkit.reproductions.base import Check, Experiment, Result, register
from adpkit.reproductions.dierks2012_online_regulation_linear import Config as LinearConfig
from adpkit.simulate import linear_policy, simulate
from adpkit.solvers.hdp import hdp
from adpkit.systems.jagannathan import DierksOnlineNonlinear

A_LIN = np.array([[0.0, 0.0], [0.0, 1.8]])
B_LIN = np.array([[0.0], [-1.0]])


@dataclass(frozen=True)
class Config(LinearConfig):
    """Parameters. UNKNOWN in the source (S0-06): x0, j, run length, excitation; the defaults
    are example 1's recommended settings (III notes 1-2) with the reset box [-0.5, 0.5]^2
    (the spec's example-2 trials; with [-1, 1]^2 every learner tried diverged: x1+ = x1 x2
    and x2+ = x1^2 + ... leave the region where u0 stabilizes), nested in ``regulator``.
    ``n_learners`` independent learners (own seeds and x0 uniform in the reset box) run
    batched with on_divergence = "freeze", so a diverging one is reported, not fatal. HDP
    mesh, box of its bounded actor minimization, cost horizon and the cost initial states are
    this library's choices (S0-05b leaves them UNKNOWN). j = L = 15 and cond_warn = inf as in
    example 1 (:class:`~adpkit.reproductions.dierks2012_online_regulation_linear.Config`)."""

    regulator: OnlineRegulatorOptions = OnlineRegulatorOptions(
        j=15, reset_low=-0.5, reset_high=0.5, cond_warn=math.inf, on_divergence="freeze")
    n_learners: int = 16
    u0: tuple[float, float] = (0.4, 1.24)
    hdp_mesh_per_axis: int = 21
    hdp_half_width: float = 0.5
    hdp_u_bound: float = 1.5
    hdp_max_iter: int = 300
    n_cost_states: int = 100
    cost_box: float = 0.5
    cost_horizon: int = 100
    x0_plot: tuple[float, float] = (0.5, -0.5)
    plot_steps: int = 25


def _accumulated_cost(system, cost, policy, x0s, T) -> np.ndarray:  # type: ignore[no-untyped-def]
    """Accumulated cost of the feedback ``policy(x, k)`` from each x0 (N,), +inf where it
    diverges."""
    try:
        return simulate(system, policy, x0s, T, cost).require_costs()[1]
    except DivergenceError:
        return np.full(len(x0s), np.inf)


def run(config: Config, rng: np.random.Generator) -> Result:
    c = config
    system = DierksOnlineNonlinear()
    cost = QuadraticCost(np.eye(2), 1.0)
    phi, sigma = PolynomialBasis.even(2, 6), PolynomialBasis.odd(2, 5)
    lin = dare(A_LIN, B_LIN, cost.Q, cost.R)
    p_lin, K_lin = QuadraticBasis(2).weights_from_P(lin.P), -lin.K[0]

    # online regulator: B learners, each with its own generator (excitation) and x0
    opt = c.regulator
    reg = OnlineRegulator(system, cost, phi, sigma, options=opt)
    rngs = rng.spawn(c.n_learners)
    x0 = np.stack([r.uniform(opt.reset_low, opt.reset_high, 2) for r in rngs])
    W_A0 = initial_actor_weights(c.u0, sigma.n_features)
    # raises DivergenceError (status DIVERGED) only if every learner diverged
    res = reg.run(x0, c.n_steps, rngs, W_A0=W_A0)
    diverged, diverged_step = res.diverged, res.diverged_step
    states, inputs, W_c_hist, W_A_hist = res.require_history()
    ok = np.flatnonzero(~diverged)
    rep = int(ok[0])  # the learner drawn in the figures

    # offline HDP with the true dynamics on a grid of the training box (S0-05b)
    Xm = grid_mesh(-c.hdp_half_width, c.hdp_half_width, c.hdp_mesh_per_axis, 2)
    H = hdp(system, cost, phi, sigma, Xm, u_bounds=(-c.hdp_u_bound, c.hdp_u_bound),
            max_iter=c.hdp_max_iter)

    # accumulated cost from a common set of initial states
    x0s = rng.uniform(-c.cost_box, c.cost_box, (c.n_cost_states, 2))
    T = c.cost_horizon
    J_hdp = simulate(system, lambda x, k: H.policy(x), x0s, T, cost).require_costs()[1]
    J_u0 = _accumulated_cost(system, cost, lambda x, k: sigma(x) @ W_A0, x0s, T)
    J_lin = simulate(system, linear_policy(lin.K), x0s, T, cost).require_costs()[1]
    J_on = np.stack([_accumulated_cost(system, cost, res.learner(b).policy, x0s, T)
                     for b in ok])
    ratio = J_on.mean(axis=1) / J_hdp.mean()  # per healthy learner

    Wc, WA = res.W_c[ok], res.W_A[ok, :, 0]
    err_c = np.abs(Wc[:, :3] - p_lin)  # (B_ok, 3)
    err_a = np.max(np.abs(WA[:, :2] - K_lin), axis=1)
    metrics = {
        "n_learners": float(c.n_learners),
        "n_diverged": float(res.n_diverged),
        "fraction_diverged": res.n_diverged / c.n_learners,
        "cost_hdp": float(J_hdp.mean()),
        "cost_u0": float(J_u0.mean()),
        "cost_linear_dare_gain": float(J_lin.mean()),
        "cost_online_median": float(np.median(J_on.mean(axis=1))),
        "cost_ratio_online_hdp_median": float(np.median(ratio)),
        "cost_ratio_online_hdp_worst": float(np.max(ratio)),
        "cost_ratio_online_u0_worst": float(np.max(J_on.mean(axis=1)) / J_u0.mean()),
        "online_P11_error_median": float(np.median(err_c[:, 0])),
        "online_2P12_error_median": float(np.median(err_c[:, 1])),
        "online_P22_error_median": float(np.median(err_c[:, 2])),
        "online_P22_error_worst": float(np.max(err_c[:, 2])),
        "online_critic_higher_max_abs_median": float(np.median(np.abs(Wc[:, 3:]).max(axis=1))),
        "online_K_lin_error_median": float(np.median(err_a)),
        "online_K_lin_error_worst": float(np.max(err_a)),
        "Wc_1": float(Wc[0, 0]), "Wc_2": float(Wc[0, 1]), "Wc_3": float(Wc[0, 2]),
        "WA_1": float(WA[0, 0]), "WA_2": float(WA[0, 1]),
        "hdp_p_lin_error": float(np.max(np.abs(H.W_V[:3] - p_lin))),
        "hdp_K_lin_error": float(np.max(np.abs(H.W_A[:2, 0] - K_lin))),
        "hdp_converged": float(H.converged),
    }

    xp = np.asarray(c.x0_plot, float)
    tr = {name: simulate(system, pol, xp, c.plot_steps, cost) for name, pol in (
        ("online", res.learner(rep).policy), ("hdp", lambda x, k: H.policy(x)),
        ("u0", lambda x, k: sigma(x) @ W_A0))}
    notes = [
        "x0, j, run length and excitation are UNKNOWN in the source; defaults: example 1's "
        f"(j = L = 15, {c.n_steps} steps, W_c(0) = 0, W_A(0) = u0) with state resets every "
        f"{opt.reset_every} steps uniformly in [{opt.reset_low}, {opt.reset_high}]^2 (an addition, "
        "not in the source; III note 2)",
        f"{res.n_diverged} of {c.n_learners} online learners diverged and were frozen "
        "(on_divergence='freeze'); the statistics are over the others"
        + (": " + "; ".join(res.diagnostics) if res.diagnostics else ""),
        "baseline substituted: the paper compares with Chen & Jagannathan 2008 (offline GHJB); "
        "here the offline HDP of S0-05b with the true f, g on a "
        f"{c.hdp_mesh_per_axis}x{c.hdp_mesh_per_axis} grid of [-{c.hdp_half_width}, "
        f"{c.hdp_half_width}]^2, bounded actor minimization |u| <= {c.hdp_u_bound} "
        f"(mesh and bound not in the source; {H.message})",
        f"accumulated cost over {T} steps from {c.n_cost_states} initial states uniform in "
        f"[-{c.cost_box}, {c.cost_box}]^2 (not in the source; Figs. 13-16 undescribed)",
        f"weights compared with the DARE of the linearization, p = {np.round(p_lin, 4).tolist()},"
        f" u = {np.round(K_lin, 4).tolist()} x: exact only at the origin, and the online critic "
        "sees the x1 direction only briefly (x1+ = x1 x2), so its x1^2 weight is loose "
        "(S0-06 lesson from trials); checks on the weights use loose tolerances",
        f"figures show learner {rep} (the first that did not diverge); trajectory figure "
        f"x0 = {list(c.x0_plot)} is not from the source",
    ]
    arrays = {
        "k": np.arange(c.n_steps + 1), "W_c": W_c_hist[:, rep],
        "W_A": W_A_hist[:, rep, :, 0], "x": states[:, rep], "u": inputs[:, rep, 0],
        "p_lin": p_lin, "K_lin": K_lin, "W_V_hdp": H.W_V, "W_A_hdp": H.W_A[:, 0],
        "W_c_final": res.W_c, "W_A_final": res.W_A[..., 0], "cost_states": x0s,
        "diverged": diverged, "diverged_step": diverged_step,
        "cost_online_per_learner": J_on.mean(axis=1), "cost_hdp_per_state": J_hdp,
        **{f"traj_{n}": t.states for n, t in tr.items()},
        **{f"u_{n}": t.inputs[:, 0] for n, t in tr.items()},
    }
    return Result(metrics=metrics, arrays=arrays, notes=notes)


def plot(result: Result) -> dict:
    from adpkit.plots import pyplot, weight_history

    plt = pyplot()
    a = result.arrays
    k = a["k"]
    figs = {}
    for key, ref, hdp_w, names, title, fname in (
        ("W_c", a["p_lin"], a["W_V_hdp"], ["x1^2", "x1x2", "x2^2"], "Critic weights",
         "critic_weights"),
        ("W_A", a["K_lin"], a["W_A_hdp"], ["x1", "x2"], "Actor weights", "actor_weights"),
    ):
        figs[fname] = weight_history(
            k, a[key], [f"{key} {name}" for name in names], ref, other_references=hdp_w,
            title=f"{title} (dashed: linearized DARE, dotted: HDP known f, g)")
    fig, axs = plt.subplots(2, 1, figsize=(6, 5), sharex=True)
    axs[0].plot(k, a["x"])
    axs[0].set(ylabel="x", title="Online learning run: states (resets) and control")
    axs[1].plot(k[:-1], a["u"])
    axs[1].set(xlabel="k", ylabel="u")
    figs["states_control"] = fig
    fig, axs = plt.subplots(3, 1, figsize=(6, 7), sharex=True)
    for name, ls in (("online", "-"), ("hdp", "--"), ("u0", ":")):
        kk = np.arange(len(a[f"traj_{name}"]))
        for i in range(2):
            axs[i].plot(kk, a[f"traj_{name}"][:, i], ls, label=name)
        axs[2].plot(kk[:-1], a[f"u_{name}"], ls, label=name)
    for i, lab in enumerate(["x1", "x2", "u"]):
        axs[i].set(ylabel=lab)
        axs[i].legend(fontsize=8)
    axs[0].set(title="Closed loop: online actor vs HDP vs u0")
    axs[2].set(xlabel="k")
    figs["closed_loop"] = fig
    return figs


def checks(config: Config) -> list[Check]:
    return [
        Check("cost_ratio_online_hdp_median", 1.03, 0.0, "le",
              source="online policy within 3% of the offline HDP cost (chosen; trials: 0.98-1.02)"),
        Check("cost_ratio_online_hdp_worst", 1.10, 0.0, "le",
              source="every healthy learner within 10% of HDP (chosen)"),
        Check("cost_ratio_online_u0_worst", 1.0, 0.0, "le",
              source="learning does not make the initial controller u0 worse"),
        Check("online_P22_error_median", 0.0, 0.05, "abs",
              source="S0-06 ex. 2: loose vs linearized DARE (x2 well excited)"),
        Check("online_P11_error_median", 0.0, 0.6, "abs",
              source="S0-06 ex. 2: very loose, x1 seen only briefly after resets"),
        Check("online_K_lin_error_median", 0.0, 0.1, "abs",
              source="S0-06 ex. 2: loose vs linearized DARE gain"),
        Check("fraction_diverged", 0.5, 0.0, "le",
              source="most learners converge (chosen; a diverging one is frozen and reported)"),
        Check("hdp_p_lin_error", 0.0, 0.01, "abs",
              source="S0-05b reference: HDP quadratic part near the linearized DARE"),
        Check("hdp_converged", 1.0, 0.0, "true", source="HDP stopping rule met"),
    ]


EXPERIMENT = register(Experiment(
    name="dierks2012_online_regulation_nonlinear",
    description="Online regulator on example 2 vs offline HDP (known f, g) and the linearized DARE "
                "(S0-06)",
    config_type=Config, run=run, plot=plot, checks=checks,
    quick={"n_learners": 6, "n_cost_states": 40, "hdp_mesh_per_axis": 15}))
