"""Constrained three-state linear example, |u1| <= 5, |u2| <= 20 (S1-09a, eqs. 28-29).

xdot1 = 2 x1 + x2 + x3, xdot2 = x1 - x2 + u2, xdot3 = x3 + u1 (R5 decode), open-loop unstable
(eigenvalues 2.303, -1.303, 1). V = w1 x1^2 + w2 x2^2 + w3 x3^2 + w4 x1 x2 + w5 x1 x3 + w6 x2 x3,
the tanh cost W(u) of eq. (22) and the constrained weight ODE (25)-(27), integrated backward
over tf = 30. Figs. 15-17 (weights, states, controls). x0, Q, R, phi and the mesh are UNKNOWN;
the NN feedback is compared with the CasADi NLP optimum under the same W(u) and bounds.

Checks (issue 10): the bound margins (by construction of the tanh feedback) and the final state
norm are metrics, not checks. What can fail: the HJB residual against the Riccati value's, the
closed-loop identity J = V(x0) + int e_L, the NN's cost from x0 (where the unconstrained CARE
input (-9.6, -15.3) exceeds |u1| <= 5, so the bound is active) against the saturated LQ
feedback u = -A tanh(K(t) x / A), and each NLP gap against its verification bound.

What was found: from the small NLP states in [-0.3, 0.3]^3 the saturation is inactive and the
saturated LQ feedback is within 0.01 % of the NLP, better than the NN (0.2 % median): the
quadratic basis fitted to the non-quadratic W(u) on the mesh compromises there. From x0 the NN
beats the saturated LQ feedback by 12 %, but it is still about 30 % above the NLP (over the
10 s NLP horizon): x0's trajectory leaves the [-0.2, 0.2]^3 mesh box by a factor 10, where the
quadratic value cannot represent the saturated optimum.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np

from adpkit.bases import QuadraticBasis
from adpkit.costs import TanhSaturatedCost
from adpkit.errors import NotAvailableError
from adpkit.mesh import grid_mesh
from adpkit.oracles import care
from adpkit.oracles.finite_horizon import riccati_de
from adpkit.reproductions.base import Check, Experiment, Gap, Published, Result, register
from adpkit.reproductions.cheng2007_chained import (
    casadi_missing,
    closed_loop_identity,
    held_out_states,
    initial_states,
    lq_feedback,
    nlp_comparison,
    relative_residual,
    riccati_value_residual,
)
from adpkit.simulate import simulate_ct
from adpkit.solvers.finite_horizon import FiniteHorizonOptions, solve_finite_horizon
from adpkit.systems.linear import ContinuousLinearSystem

A28 = np.array([[2.0, 1.0, 1.0], [1.0, -1.0, 0.0], [0.0, 0.0, 1.0]])
B28 = np.array([[0.0, 0.0], [0.0, 1.0], [1.0, 0.0]])
BOUNDS = (5.0, 20.0)  # DECODED
#: the spec's unconstrained CARE weights (Q = R = I assumed), S1-09a
PRINTED_CARE = (31.07, 2.73, 4.66, 17.14, 16.61, 4.57)
FEATURES = QuadraticBasis(3, "squares_first").feature_names


@dataclass(frozen=True)
class Config:
    """UNKNOWN in the spec (defaults not in the source): x0 = (2, 1, -2) (its states stay in
    the Fig. 16 axis [-4, 3]); Q = q I, R = r I with q = r = 1; phi = 0; mesh 5^3 grid on
    [-0.2, 0.2]^3. (S1-09a lesson: [-0.5, 0.5]^3 integrates over 30 s, [-1, 1]^3 escapes; but
    on [-0.5, 0.5]^3 the quadratic basis fits the saturated value poorly, NLP gap about 8%
    median / 21% max, while [-0.2, 0.2]^3 gives 0.2% / 0.45%.) tf = 30 from the axes. NLP
    comparison from n_initial_states uniform in [-x0_half_width, x0_half_width]^3, and from x0,
    over nlp_horizon (the 30 s NLP is slow and the states settle well before). max_gap_pct: no
    longer used by the checks (each gap is judged against its verification bound); kept so
    that earlier ``--set`` keys parse. solver: the weight-ODE options."""

    t_final: float = 30.0
    x0: tuple[float, float, float] = (2.0, 1.0, -2.0)
    q: float = 1.0
    r: float = 1.0
    terminal_weight: float = 0.0
    mesh_half_width: float = 0.2
    mesh_per_axis: int = 5
    n_initial_states: int = 10
    x0_half_width: float = 0.3
    nlp_intervals: int = 150
    nlp_horizon: float = 10.0
    max_gap_pct: float = 1.0
    u1_bound: float = BOUNDS[0]
    u2_bound: float = BOUNDS[1]
    solver: FiniteHorizonOptions = FiniteHorizonOptions()


def _solve(config: Config, t_final: float):  # type: ignore[no-untyped-def]
    system = ContinuousLinearSystem(A28, B28)
    cost = TanhSaturatedCost(config.q * np.eye(3), config.r * np.eye(2),
                             np.array([config.u1_bound, config.u2_bound]))
    mesh = grid_mesh(-config.mesh_half_width, config.mesh_half_width, config.mesh_per_axis, 3)
    res = solve_finite_horizon(system, cost, QuadraticBasis(3, "squares_first"), mesh, t_final,
                               terminal_cost=config.terminal_weight * np.eye(3),
                               options=config.solver)
    return system, cost, res


def _saturated_lq_cost(system: Any, cost: Any, config: Config, X0: np.ndarray, t_final: float,
                       n_samples: int = 201) -> tuple[np.ndarray, Any]:
    """Cost of the saturated finite-horizon LQ feedback u = -A tanh(K(t) x / A) (the Riccati
    DE of the unconstrained problem over ``t_final``) from X0, and its trajectory."""
    S = config.terminal_weight * np.eye(3)
    lq = riccati_de(A28, B28, cost.Q, cost.R, t_final, terminal_weight=S)
    tr = simulate_ct(system, lq_feedback(lq, (config.u1_bound, config.u2_bound)), X0, t_final,
                     cost, n_samples=n_samples)
    xf = tr.states[-1]
    return tr.accumulated_cost + np.einsum("...i,ij,...j->...", xf, S, xf), tr


def run(config: Config, rng: np.random.Generator) -> Result:
    system, cost, res = _solve(config, config.t_final)
    x0 = np.array(config.x0, dtype=float)
    J, traj = res.closed_loop_cost(x0, n_samples=601)
    P_care = care(A28, B28, config.q * np.eye(3), config.r * np.eye(2)).P
    w_care = QuadraticBasis(3, "squares_first").weights_from_P(P_care)
    metrics = {
        "closed_loop_cost": float(J),
        "hjb_residual_relative": res.stats["hjb_residual_relative"],
        "u1_bound_margin": float(config.u1_bound - np.max(np.abs(traj.inputs[:, 0]))),
        "u2_bound_margin": float(config.u2_bound - np.max(np.abs(traj.inputs[:, 1]))),
        "state_min": float(traj.states.min()), "state_max": float(traj.states.max()),
        "final_state_norm": float(np.linalg.norm(traj.states[-1])),
        "w0_rel_diff_from_unconstrained_care": float(
            np.linalg.norm(res.weights[0] - w_care) / np.linalg.norm(w_care)),
    }
    metrics.update({f"care_w{i + 1}": float(w) for i, w in enumerate(w_care)})
    metrics.update({
        "weight_min": float(res.weights.min()), "weight_max": float(res.weights.max()),
        "control_min": float(traj.inputs.min()), "control_max": float(traj.inputs.max()),
    })
    # baseline of the residual: the Riccati value x^T P(t) x of the unconstrained problem
    lq = riccati_de(A28, B28, cost.Q, cost.R, config.t_final,
                    terminal_weight=config.terminal_weight * np.eye(3))
    V_held, t_held = held_out_states(res, config.solver)
    lq_rel = relative_residual(riccati_value_residual(system, cost, A28, B28, lq), cost, V_held,
                               t_held)
    metrics["hjb_residual_relative_lq"] = lq_rel
    metrics["hjb_residual_ratio_to_lq"] = float(res.stats["hjb_residual_relative"] / lq_rel)
    metrics["closed_loop_identity_excess_pct_max"] = float(np.max(
        closed_loop_identity(res, traj, J)))
    # baseline from x0 (the bound is active there): the saturated Riccati-DE feedback
    J_sat, traj_sat = _saturated_lq_cost(system, cost, config, x0, config.t_final, 601)
    metrics["saturated_lq_cost"] = float(J_sat)
    metrics["cost_ratio_to_saturated_lq"] = float(J / J_sat)
    u_care0 = -care(A28, B28, cost.Q, cost.R).K @ x0
    notes = [
        "x0, Q, R, phi and the mesh are UNKNOWN (S1-09a); defaults x0 = (2, 1, -2), Q = R = I, "
        "phi = 0, 5^3 grid on [-0.2, 0.2]^3 are not in the source",
        "the unconstrained CARE weights [31.07, 2.73, 4.66, 17.14, 16.61, 4.57] are the spec's "
        "reference; the constrained weights differ because saturation is active on the mesh",
        f"from x0 the unconstrained CARE input would be {np.round(u_care0, 2).tolist()} (beyond "
        f"|u1| <= {config.u1_bound:g}); the NN's cost over {config.t_final:g} s is "
        f"{float(J):.4g}, the saturated LQ feedback's {float(J_sat):.4g} (baseline)",
        f"HJB residual on the solver's held-out states: {res.stats['hjb_residual_relative']:.3g} "
        f"of rms Q for the NN, {lq_rel:.3g} for the unconstrained Riccati value (baseline)",
    ]
    # NLP comparison on a shorter horizon (the 30 s NLP is slow and the states settle well
    # before): the NN of that horizon against the NLP of the same horizon
    _, _, res_short = _solve(config, config.nlp_horizon)
    X0 = initial_states(rng, config.n_initial_states, config.x0_half_width, 3)
    S = config.terminal_weight * np.eye(3)
    cmp, reason = nlp_comparison(res_short, system, cost, X0, S, config.nlp_intervals)
    arrays = {"t": res.t, "weights": res.weights, "traj_t": traj.t, "states": traj.states,
              "inputs": traj.inputs, "X0": X0, "care_weights": w_care,
              "saturated_lq_inputs": traj_sat.inputs, "saturated_lq_states": traj_sat.states,
              "bounds": np.array([config.u1_bound, config.u2_bound])}
    if cmp is None:
        notes.append(reason)
        metrics.update({"nlp_gap_pct_max": float("nan"), "nlp_gap_pct_median": float("nan"),
                        "x0_nlp_gap_pct": float("nan")})
        return Result(metrics=metrics, arrays=arrays, notes=notes)
    metrics.update({
        "nlp_gap_pct_max": float(np.max(cmp["gap_pct"])),
        "nlp_gap_pct_median": float(np.median(cmp["gap_pct"])),
        "nlp_gap_pct_min": float(np.min(cmp["gap_pct"])),
        "nlp_gap_bound_pct_max": float(np.max(cmp["bound_pct"])),
        "nlp_gap_over_bound_pct_max": float(np.max(cmp["over_bound_pct"])),
    })
    arrays.update(cmp)
    J_lq, _ = _saturated_lq_cost(system, cost, config, X0, config.nlp_horizon)
    lq_gap = 100.0 * (J_lq - cmp["nlp_cost"]) / cmp["nlp_cost"]
    metrics["lq_gap_pct_median"] = float(np.median(lq_gap))
    metrics["lq_gap_pct_max"] = float(np.max(lq_gap))
    arrays["lq_gap_pct"] = lq_gap
    notes.append(
        f"NN vs CasADi NLP over tf = {config.nlp_horizon} from {len(X0)} initial states in "
        f"[-{config.x0_half_width}, {config.x0_half_width}]^3: gap median "
        f"{np.median(cmp['gap_pct']):.2f}%, max {np.max(cmp['gap_pct']):.2f}% (within each "
        f"state's verification bound, at most {np.max(cmp['bound_pct']):.2f}%); there the "
        f"bound is inactive and the saturated LQ feedback is {np.median(lq_gap):.3g}% (median) "
        "above the NLP, better than the NN: the quadratic basis fitted to the non-quadratic "
        "W(u) on the mesh compromises where the optimum is nearly LQ")
    # and from x0, where the bound is active
    c0, why = nlp_comparison(res_short, system, cost, x0[None, :], S, config.nlp_intervals)
    if c0 is None:  # the comparison from the random states ran, so this one should too
        raise NotAvailableError(f"the NLP comparison from x0 could not run: {why}")
    J_lq0, _ = _saturated_lq_cost(system, cost, config, x0[None, :], config.nlp_horizon)
    metrics.update({
        "x0_nlp_gap_pct": float(c0["gap_pct"][0]),
        "x0_nlp_gap_bound_pct": float(c0["bound_pct"][0]),
        "x0_nlp_gap_over_bound_pct": float(c0["over_bound_pct"][0]),
        "x0_lq_gap_pct": float(100.0 * (J_lq0[0] - c0["nlp_cost"][0]) / c0["nlp_cost"][0]),
    })
    notes.append(
        f"from x0 over {config.nlp_horizon:g} s: the NN is {c0['gap_pct'][0]:.3g}% above the "
        f"NLP (bound {c0['bound_pct'][0]:.3g}%), the saturated LQ feedback "
        f"{metrics['x0_lq_gap_pct']:.3g}%: x0's trajectory leaves the mesh box "
        f"[-{config.mesh_half_width}, {config.mesh_half_width}]^3 by a factor "
        f"{np.max(np.abs(traj.states)) / config.mesh_half_width:.3g}, where the quadratic "
        "value cannot represent the saturated optimum")
    return Result(metrics=metrics, arrays=arrays, notes=notes)


def plot(result: Result) -> dict:
    from adpkit.plots import REFERENCE_STYLE, line_styles, pyplot

    plt = pyplot()
    a = result.arrays
    figs = {}
    fig, ax = plt.subplots(figsize=(6.4, 4.2))
    for j, st in enumerate(line_styles(6)):
        (ln,) = ax.plot(a["t"], a["weights"][:, j], label=f"w{j + 1}: {FEATURES[j]}", **st)
        ax.axhline(a["care_weights"][j], **(REFERENCE_STYLE | {
            "color": ln.get_color(), "lw": 0.9,
            "label": "unconstrained CARE (dashed)" if j == 0 else None}))
    ax.set(title="Fig. 15: NN weights (constrained) and the unconstrained CARE weights",
           xlabel="t [s]", ylabel="weight [-]")
    ax.legend(fontsize=7, ncol=2, loc="center right")
    ax.grid(alpha=0.3)
    fig.tight_layout()
    figs["fig15_weights"] = fig

    fig, ax = plt.subplots(figsize=(6.4, 4.2))
    for j, st in enumerate(line_styles(3)):
        ax.plot(a["traj_t"], a["states"][:, j], label=f"x{j + 1} (NN)", **st)
        ax.plot(a["traj_t"], a["saturated_lq_states"][:, j], color=st["color"], ls=":", lw=0.9,
                label=f"x{j + 1} (saturated LQ)")
    ax.set(title="Fig. 16: states from x0", xlabel="t [s]", ylabel="state [-]")
    ax.legend(fontsize=7, ncol=2)
    ax.grid(alpha=0.3)
    fig.tight_layout()
    figs["fig16_states"] = fig

    fig, ax = plt.subplots(figsize=(6.4, 4.2))
    for j, st in enumerate(line_styles(2)):
        ax.plot(a["traj_t"], a["inputs"][:, j], label=f"u{j + 1} (NN)", **st)
        ax.plot(a["traj_t"], a["saturated_lq_inputs"][:, j], color=st["color"], ls=":", lw=0.9,
                label=f"u{j + 1} (saturated LQ)")
        for sgn in (1.0, -1.0):
            ax.axhline(sgn * a["bounds"][j], **(REFERENCE_STYLE | {
                "color": st["color"],
                "label": f"|u{j + 1}| <= {a['bounds'][j]:g}" if sgn > 0 else None}))
    ax.set(title="Fig. 17: controls (bounds dashed)", xlabel="t [s]", ylabel="control [-]")
    ax.legend(fontsize=7, ncol=2)
    ax.grid(alpha=0.3)
    fig.tight_layout()
    figs["fig17_controls"] = fig

    if "gap_pct" in a:
        fig, ax = plt.subplots(figsize=(6.4, 4.0))
        i = np.arange(1, len(a["gap_pct"]) + 1)
        ax.plot(i, a["bound_pct"], "k_", ms=14, mew=1.5, label="verification bound")
        ax.plot(i, a["gap_pct"], "o", label="NN (quadratic basis)")
        ax.plot(i, a["lq_gap_pct"], "^", label="saturated LQ feedback (baseline)")
        ax.set_yscale("symlog", linthresh=1e-3)
        ax.set(title=f"cost above the NLP optimum, {len(i)} small initial states",
               xlabel="initial state # [-]", ylabel="cost above the NLP optimum [%]")
        ax.legend(fontsize=7)
        ax.grid(alpha=0.3, which="both")
        fig.tight_layout()
        figs["nlp_gaps"] = fig
    return figs


def checks(config: Config) -> list[Check]:
    theorem = ("verification theorem: J >= V(x0, t0) + int e_L dt for any admissible "
               "trajectory, so J_nn - J_nlp <= J_nn - V(x0) - int e_L along the NLP's path "
               "(Simpson, its error bound included)")
    out = [
        Check("hjb_residual_ratio_to_lq", 1.0, 0.0, "le", basis="baseline",
              source="S1-09 residual on the solver's held-out states, relative to rms Q, no "
                     "larger than that of the unconstrained Riccati value x^T P(t) x (same "
                     "basis span, computed in the run)"),
        Check("closed_loop_identity_excess_pct_max", 0.0, 1e-4, "le", basis="theory",
              source="along the NN's closed loop from x0, J = V(x0, t0) + int e_L dt (its input "
                     "is the greedy control of V); Simpson error bound subtracted; 1e-4 % is "
                     "the simulation's rtol 1e-8 with margin"),
        Check("cost_ratio_to_saturated_lq", 1.0, 0.0, "le", basis="baseline",
              source="from x0 (unconstrained CARE input beyond |u1| <= 5) the NN's cost over "
                     "tf is no larger than that of the saturated Riccati-DE feedback "
                     "u = -A tanh(K(t) x / A), computed in the run"),
        Check("state_min", -4.0, 0.0, "ge", basis="precision",
              source="S1-09a Fig. 16 axis [-4, 3] (the figure's printed range; x0 is UNKNOWN "
                     "and was chosen to fit it, an overshoot fails)"),
        Check("state_max", 3.0, 0.0, "le", basis="precision",
              source="S1-09a Fig. 16 axis [-4, 3] (the figure's printed range)"),
    ]
    nlp = [
        Check("nlp_gap_pct_min", -0.01, 0.0, "ge", basis="oracle",
              source="the NLP is the optimum up to its transcription error (80 vs 150 "
                     "intervals agree to 1e-3 %); 0.01 % covers it and the simulation"),
        Check("nlp_gap_over_bound_pct_max", 0.0, 0.0, "le", basis="theory",
              source=f"{theorem}; the small initial states"),
        Check("x0_nlp_gap_over_bound_pct", 0.0, 0.0, "le", basis="theory",
              source=f"{theorem}; from x0, where the bound is active"),
    ]
    reason = casadi_missing()
    if reason:
        nlp = [Check.skipped(c.metric, reason, source=c.source, basis=c.basis) for c in nlp]
    return out + nlp


EXPERIMENT = register(Experiment(
    name="cheng2007_constrained_linear3",
    description="S1-09a 3-state linear system, |u1| <= 5, |u2| <= 20: tanh-cost HJB ODE vs NLP",
    config_type=Config, run=run, plot=plot, checks=checks,
    quick={"nlp_intervals": 80},
    source="Cheng, Lewis & Abu-Khalaf, IEEE TNN 18(6) 2007; deck 001 slides 51-60 (S1-09a, "
           "eqs. 28-29, Figs. 15-17)",
    published=tuple(
        Published(f"unconstrained CARE weight w{i + 1} ({FEATURES[i]}), Q = R = I assumed",
                  f"{v:g}", "seed-spec S1-09a", f"care_w{i + 1}")
        for i, v in enumerate(PRINTED_CARE)
    ) + (
        Published("NN weights over t in [0, 30] (Q, R, mesh UNKNOWN)", "within [0, 80]",
                  "S1-09a Fig. 15", "weight_max"),
        Published("states (x0 UNKNOWN)", "within [-4, 3]", "S1-09a Fig. 16", "state_min"),
        Published("controls (x0 UNKNOWN), u2 reaching its bound 20", "within [-10, 20]",
                  "S1-09a Fig. 17", "control_max"),
    ),
    gaps=(
        Gap("nlp_gap_pct_median", "direct NLP under the same W(u) and bounds (CasADi/IPOPT), "
            "median over the small initial states, over nlp_horizon [%]"),
        Gap("nlp_gap_pct_max", "direct NLP, largest over the small initial states [%]"),
        Gap("x0_nlp_gap_pct", "direct NLP from x0 (bound active), over nlp_horizon [%]"),
    ),
))
