"""Constrained three-state linear example, |u1| <= 5, |u2| <= 20 (S1-09a, eqs. 28-29).

xdot1 = 2 x1 + x2 + x3, xdot2 = x1 - x2 + u2, xdot3 = x3 + u1 (R5 decode), open-loop unstable
(eigenvalues 2.303, -1.303, 1). V = w1 x1^2 + w2 x2^2 + w3 x3^2 + w4 x1 x2 + w5 x1 x3 + w6 x2 x3,
the tanh cost W(u) of eq. (22) and the constrained weight ODE (25)-(27), integrated backward
over tf = 30. Figs. 15-17 (weights, states, controls). x0, Q, R, phi and the mesh are UNKNOWN;
the NN feedback is compared with the CasADi NLP optimum under the same W(u) and bounds.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from adpkit.bases import QuadraticBasis
from adpkit.costs import TanhSaturatedCost
from adpkit.mesh import grid_mesh
from adpkit.oracles import care
from adpkit.reproductions.base import Check, Experiment, Result, register
from adpkit.reproductions.cheng2007_chained import initial_states, nlp_comparison
from adpkit.solvers.finite_horizon import FiniteHorizonOptions, solve_finite_horizon
from adpkit.systems.linear import ContinuousLinearSystem

A28 = np.array([[2.0, 1.0, 1.0], [1.0, -1.0, 0.0], [0.0, 0.0, 1.0]])
B28 = np.array([[0.0, 0.0], [0.0, 1.0], [1.0, 0.0]])
BOUNDS = (5.0, 20.0)  # DECODED


@dataclass(frozen=True)
class Config:
    """UNKNOWN in the spec (defaults not in the source): x0 = (2, 1, -2) (its states stay in
    the Fig. 16 axis [-4, 3]); Q = q I, R = r I with q = r = 1; phi = 0; mesh 5^3 grid on
    [-0.2, 0.2]^3. (S1-09a lesson: [-0.5, 0.5]^3 integrates over 30 s, [-1, 1]^3 escapes; but
    on [-0.5, 0.5]^3 the quadratic basis fits the saturated value poorly, NLP gap about 8%
    median / 21% max, while [-0.2, 0.2]^3 gives 0.2% / 0.45%.) tf = 30 from the axes. NLP
    comparison from n_initial_states uniform in [-x0_half_width, x0_half_width]^3. solver: the
    weight-ODE options."""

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


def run(config: Config, rng: np.random.Generator) -> Result:
    system, cost, res = _solve(config, config.t_final)
    x0 = np.array(config.x0, dtype=float)
    J, traj = res.closed_loop_cost(x0, n_samples=601)
    w_care = QuadraticBasis(3, "squares_first").weights_from_P(
        care(A28, B28, config.q * np.eye(3), config.r * np.eye(2)).P)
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
    notes = [
        "x0, Q, R, phi and the mesh are UNKNOWN (S1-09a); defaults x0 = (2, 1, -2), Q = R = I, "
        "phi = 0, 5^3 grid on [-0.2, 0.2]^3 are not in the source",
        "the unconstrained CARE weights [31.07, 2.73, 4.66, 17.14, 16.61, 4.57] are the spec's "
        "reference; the constrained weights differ because saturation is active on the mesh",
    ]
    # NLP comparison on a shorter horizon (the 30 s NLP is slow and the states settle well
    # before): the NN of that horizon against the NLP of the same horizon
    _, _, res_short = _solve(config, config.nlp_horizon)
    X0 = initial_states(rng, config.n_initial_states, config.x0_half_width, 3)
    cmp, reason = nlp_comparison(res_short, system, cost, X0,
                                 config.terminal_weight * np.eye(3), config.nlp_intervals)
    arrays = {"t": res.t, "weights": res.weights, "traj_t": traj.t, "states": traj.states,
              "inputs": traj.inputs, "X0": X0}
    if cmp is None:
        notes.append(reason)
    else:
        metrics.update({
            "nlp_gap_pct_max": float(np.max(cmp["gap_pct"])),
            "nlp_gap_pct_median": float(np.median(cmp["gap_pct"])),
            "nlp_gap_pct_min": float(np.min(cmp["gap_pct"])),
        })
        arrays.update(cmp)
        notes.append(
            f"NN vs CasADi NLP over tf = {config.nlp_horizon} from {len(X0)} initial states in "
            f"[-{config.x0_half_width}, {config.x0_half_width}]^3: gap median "
            f"{np.median(cmp['gap_pct']):.2f}%, max {np.max(cmp['gap_pct']):.2f}%")
    return Result(metrics=metrics, arrays=arrays, notes=notes)


def plot(result: Result) -> dict:
    from adpkit.plots import lines_with_references

    a = result.arrays
    return {
        "fig15_weights": lines_with_references(a["t"], a["weights"],
                                               [f"w{i + 1}" for i in range(6)],
                                               title="Fig. 15: NN weights", xlabel="t"),
        "fig16_states": lines_with_references(a["traj_t"], a["states"], ["x1", "x2", "x3"],
                                              title="Fig. 16: states", xlabel="t"),
        "fig17_controls": lines_with_references(a["traj_t"], a["inputs"], ["u1", "u2"],
                                                references=[5.0, 20.0],
                                                title="Fig. 17: controls (bounds dashed)",
                                                xlabel="t"),
    }


def checks(config: Config) -> list[Check]:
    out = [
        Check("u1_bound_margin", 0.0, 0.0, "ge", source="S1-09 eq. (23), |u1| <= 5 (tier C4)"),
        Check("u2_bound_margin", 0.0, 0.0, "ge", source="S1-09 eq. (23), |u2| <= 20 (tier C4)"),
        Check("final_state_norm", 0.0, 1e-3, "abs", source="closed loop regulates over 30 s"),
        Check("state_min", -4.0, 0.0, "ge", source="S1-09a Fig. 16 axis [-4, 3]"),
        Check("state_max", 3.0, 0.0, "le", source="S1-09a Fig. 16 axis [-4, 3]"),
    ]
    try:
        import casadi  # noqa: F401
    except ImportError:
        return out
    return out + [
        Check("nlp_gap_pct_min", -0.5, 0.0, "ge", source="NLP optimum (0.5% transcription slack)"),
        Check("nlp_gap_pct_max", config.max_gap_pct, 0.0, "le",
              source="measured, stated tolerance max_gap_pct"),
    ]


EXPERIMENT = register(Experiment(
    name="cheng2007_constrained_linear3",
    description="S1-09a 3-state linear system, |u1| <= 5, |u2| <= 20: tanh-cost HJB ODE vs NLP",
    config_type=Config, run=run, plot=plot, checks=checks,
    quick={"nlp_intervals": 80},
))
