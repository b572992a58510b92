"""Cheng-Lewis linear example (S1-04): NN weight ODE with the quadratic basis vs the Riccati DE.

xdot1 = 2 x1 + 3 x2 + u1, xdot2 = 5 x1 + 6 x2 + 2 u2 (eq. 18), V = w1 x1^2 + w2 x1 x2 + w3 x2^2
(eq. 19), Q = R = I, tf = 10, x0 = [2, 2]. With this basis the ODE (17) is the Riccati DE, so
w(t) = [P11, 2 P12, P22](t) (tier C2; values at t = 0, 9.5, 9.9 printed in S1-03).
Figs. 1-3: weights (Riccati DE dashed on top, with an |error| panel: they agree to 1e-10),
states and controls against t.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from adpkit.bases import QuadraticBasis
from adpkit.costs import QuadraticCost
from adpkit.mesh import grid_mesh
from adpkit.oracles.finite_horizon import riccati_de
from adpkit.reproductions.base import Check, Experiment, Gap, Published, Result, register
from adpkit.solvers.finite_horizon import FiniteHorizonOptions, solve_finite_horizon
from adpkit.systems.linear import ContinuousLinearSystem

A18 = np.array([[2.0, 3.0], [5.0, 6.0]])
B18 = np.diag([1.0, 2.0])
PRINTED = {0.0: (3.1610, 5.6467, 3.6777), 9.5: (2.6733, 5.4665, 3.6106),
           9.9: (0.1453, 0.1492, 0.2053)}  # S1-03, phi = 0
FEATURES = QuadraticBasis(2).feature_names  # x1^2, x1*x2, x2^2


@dataclass(frozen=True)
class Config:
    """terminal_weight s (phi = s x^T x) is UNKNOWN: 0 (the S1-03 check values need it); the
    spec's guess from the Fig. 1 axis is 10. x0 = [2, 2] is inferred from the figures; Q = R = I
    assumed; tf = 10 from the time axes. mesh: grid on [-1, 1]^2 (any mesh of rank 3 is exact).
    solver: the weight-ODE options (DOP853 at rtol = atol = 1e-12 for the 1e-8 C2 check)."""

    t_final: float = 10.0
    x0: tuple[float, float] = (2.0, 2.0)
    terminal_weight: float = 0.0
    mesh_per_axis: int = 5
    solver: FiniteHorizonOptions = FiniteHorizonOptions(method="DOP853", rtol=1e-12, atol=1e-12)


def run(config: Config, rng: np.random.Generator) -> Result:
    system = ContinuousLinearSystem(A18, B18)
    cost = QuadraticCost(np.eye(2), np.eye(2))
    basis = QuadraticBasis(2)
    S = config.terminal_weight * np.eye(2)
    res = solve_finite_horizon(system, cost, basis, grid_mesh(-1, 1, config.mesh_per_axis, 2),
                               config.t_final, terminal_cost=S, options=config.solver)
    oracle = riccati_de(A18, B18, np.eye(2), np.eye(2), config.t_final, terminal_weight=S)
    w_ric = np.stack([basis.weights_from_P(P) for P in oracle(res.t)])
    x0 = np.array(config.x0)
    J, traj = res.closed_loop_cost(x0, n_samples=501, rtol=1e-10, atol=1e-12)
    metrics = {
        "weight_error_max": float(np.max(np.abs(res.weights - w_ric))),
        "hjb_residual_max": res.stats["hjb_residual_max"],
        "closed_loop_cost": float(J),
        "riccati_cost": float(oracle.cost(x0)),
        "cost_rel_error": float(abs(J - oracle.cost(x0)) / oracle.cost(x0)),
        "state_min": float(traj.states.min()), "state_max": float(traj.states.max()),
        "control_min": float(traj.inputs.min()), "control_max": float(traj.inputs.max()),
    }
    notes = [f"phi = {config.terminal_weight} x^T x (terminal cost UNKNOWN in the spec; the "
             "S1-03 printed values assume phi = 0); x0 = (2, 2) inferred from the figures"]
    if config.terminal_weight == 0.0 and config.t_final == 10.0:
        for t, ref in PRINTED.items():
            metrics[f"printed_error_t{t:g}"] = float(np.max(np.abs(res.weights_at(t) - ref)))
            for j, w in enumerate(res.weights_at(t)):
                metrics[f"w{j + 1}_t{t:g}"] = float(w)
    return Result(metrics=metrics, notes=notes, arrays={
        "t": res.t, "weights": res.weights, "weights_riccati": w_ric, "traj_t": traj.t,
        "states": traj.states, "inputs": traj.inputs})


def plot(result: Result) -> dict:
    from adpkit.plots import line_styles, match_with_error, pyplot

    a = result.arrays
    plt = pyplot()
    f1 = match_with_error(a["t"], a["weights"], a["weights_riccati"],
                          [f"w{j + 1}: {name} (NN ODE)" for j, name in enumerate(FEATURES)],
                          xlabel="t [s]", ylabel="weight [-]", reference_label="Riccati DE",
                          title="Fig. 1: NN weights vs the Riccati DE [P11, 2 P12, P22]")
    f1.axes[1].set_ylim(bottom=1e-16)  # both are exactly 0 at tf: keep the panel readable
    figs = {"fig1_weights": f1}
    for key, data, names, what, n in (("fig2_states", a["states"], ["x1", "x2"], "state", 2),
                                      ("fig3_controls", a["inputs"], ["u1", "u2"], "control", 3)):
        fig, ax = plt.subplots(figsize=(6, 4))
        for j, st in enumerate(line_styles(2)):
            ax.plot(a["traj_t"], data[:, j], label=names[j], **st)
        ax.set(title=f"Fig. {n}: {what}s of the NN feedback from x0 = (2, 2)", xlabel="t [s]",
               ylabel=f"{what} [-]")
        ax.legend(fontsize=8)
        ax.grid(alpha=0.3)
        fig.tight_layout()
        figs[key] = fig
    return figs


def checks(config: Config) -> list[Check]:
    out = [
        Check("weight_error_max", 0.0, 1e-8, "abs", basis="oracle",
              source="tier C2: with the quadratic basis the weight ODE is the Riccati DE; both "
                     "integrated by DOP853 at rtol = atol = 1e-12, tolerance 1e-8"),
        Check("cost_rel_error", 0.0, 1e-6, "abs", basis="oracle",
              source="closed-loop cost = x0^T P(0) x0 (Riccati DE), simulation at rtol 1e-10: "
                     "1e-6 leaves room for the sampled feedback"),
        # figure axes of S1-04: x in [-1, 2], u in [-30, 5]
        Check("state_min", -1.0, 0.0, "ge", basis="precision",
              source="S1-04 Fig. 2 axis [-1, 2] (the figure's printed range)"),
        Check("state_max", 2.0, 1e-9, "le", basis="precision",
              source="S1-04 Fig. 2 axis [-1, 2] (x0 = (2, 2) sits on it: an overshoot fails)"),
        Check("control_min", -30.0, 0.0, "ge", basis="precision",
              source="S1-04 Fig. 3 axis [-30, 5] (the figure's printed range)"),
        Check("control_max", 5.0, 0.0, "le", basis="precision",
              source="S1-04 Fig. 3 axis [-30, 5] (the figure's printed range)"),
    ]
    if config.terminal_weight == 0.0 and config.t_final == 10.0:
        out += [Check(f"printed_error_t{t:g}", 0.0, 5e-5 + 1e-8, "abs", basis="precision",
                      source="S1-03 prints the weights to 4 decimals: half a unit, 5e-5, plus "
                             "the C2 tolerance 1e-8") for t in PRINTED]
    return out


EXPERIMENT = register(Experiment(
    name="cheng2007_linear",
    description="S1-04 linear example: NN-LS weight ODE equals the Riccati DE (Figs. 1-3)",
    config_type=Config, run=run, plot=plot, checks=checks, quick={},
    source="Cheng, Lewis & Abu-Khalaf, Automatica 43(3) 2007; deck 001 slides 25-26 (S1-04, "
           "eqs. 18-19, Figs. 1-3) and the S1-03 check values",
    published=tuple(
        Published(f"w{j + 1} ({FEATURES[j]}) at t = {t:g}, phi = 0", f"{v:.4f}",
                  "seed-spec S1-03", f"w{j + 1}_t{t:g}")
        for t, ref in PRINTED.items() for j, v in enumerate(ref)
    ) + (
        Published("state range", "axis [-1, 2]", "S1-04 Fig. 2", "state_min"),
        Published("control range", "axis [-30, 5]", "S1-04 Fig. 3", "control_min"),
    ),
    gaps=(
        Gap("weight_error_max", "Riccati DE (adpkit.oracles.finite_horizon.riccati_de, DOP853 "
            "rtol 1e-12)"),
        Gap("cost_rel_error", "x0^T P(0) x0 of the Riccati DE (relative)"),
    ),
))
