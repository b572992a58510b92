"""Cheng-Lewis chained (nonholonomic) system, fixed-final-time HJB by NN least squares (S1-05).

xdot1 = u1, xdot2 = u2, xdot3 = x1 u2 (eq. 20, decoded with rule R5), f = 0,
g(x) = [[1, 0], [0, 1], [0, x1]], and the 21-term basis of eq. (21) (all monomials of degrees 2
and 4, in the decoded slide order). Figs. 4-6: weights, states and controls against t.

tf, x0, Q, R, phi and the mesh are UNKNOWN in the spec. With Q = I, R = I, phi = 0 and a 9^3
grid the weight ODE integrates over tf = 3 (the time axis of Fig. 6) and escapes
in backward time over tf = 30 (seed-spec S1-05 "lesson from trials"); both are reported. The
NN feedback is validated against a direct NLP optimum (CasADi/IPOPT, adpkit.oracles.nlp) from
several initial states, not against the slide plots.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np

from adpkit._typing import FloatArray
from adpkit.costs import QuadraticCost, TanhSaturatedCost
from adpkit.errors import BackwardEscapeError, MissingDependencyError
from adpkit.experiments.base import Check, Experiment, Result, register
from adpkit.mesh import grid_mesh
from adpkit.solvers.finite_horizon import (
    FiniteHorizonOptions,
    FiniteHorizonResult,
    solve_finite_horizon,
)
from adpkit.systems.chained import ChainedSystem, chained_basis


def nlp_comparison(
    result: FiniteHorizonResult,
    system: Any,
    cost: QuadraticCost | TanhSaturatedCost,
    X0: FloatArray,
    terminal_weight: FloatArray | None,
    n_intervals: int,
) -> tuple[dict[str, np.ndarray] | None, str]:
    """Closed-loop cost of the NN feedback vs the direct-NLP optimum from each row of X0.

    Returns ({"nn_cost", "nlp_cost", "gap_pct", "nlp_seconds"}, "") or (None, reason) when
    CasADi / adpkit.oracles.nlp is not available.
    """
    try:
        import casadi  # noqa: F401

        from adpkit.oracles.nlp import solve_ocp_nlp
    except (ImportError, MissingDependencyError) as exc:
        return None, f"NLP comparison skipped: {exc}"
    J_nn, _ = result.closed_loop_cost(X0)
    J_nlp, secs = [], []
    for x0 in X0:
        sol = solve_ocp_nlp(system, cost, x0, result.t_final, terminal_weight=terminal_weight,
                            n_intervals=n_intervals)
        J_nlp.append(sol.cost)
        secs.append(sol.solve_time)
    J_nlp_a = np.array(J_nlp)
    gap = 100.0 * (np.asarray(J_nn) - J_nlp_a) / J_nlp_a
    return {"nn_cost": np.asarray(J_nn), "nlp_cost": J_nlp_a, "gap_pct": gap,
            "nlp_seconds": np.array(secs)}, ""


def initial_states(rng: np.random.Generator, n: int, half_width: float, dim: int) -> FloatArray:
    """n uniform random initial states in the box [-half_width, half_width]^dim."""
    return rng.uniform(-half_width, half_width, size=(n, dim))


@dataclass(frozen=True)
class Config:
    """Settings; every one is UNKNOWN in the spec (S1-05) unless said otherwise.

    t_final: 3 (Fig. 6's time axis; tf = 30 escapes with these Q, R, mesh). x0: (0.5, 0.5, 0.5)
    (states of Fig. 5 lie in [-0.2, 1.2]). q, r: Q = q I, R = r I. terminal_weight: phi = s x^T x
    (0). mesh: grid of mesh_per_axis^3 points on [-mesh_half_width, mesh_half_width]^3; 0.6
    (just around the initial states) gives a median NLP gap of about 1%, [-1, 1]^3 about 7%.
    escape_horizon: the longer horizon at which the escape of S1-05 is demonstrated (0: skip).
    n_initial_states: NN-vs-NLP comparison states, uniform in [-x0_half_width, x0_half_width]^3.
    """

    t_final: float = 3.0
    x0: tuple[float, float, float] = (0.5, 0.5, 0.5)
    q: float = 1.0
    r: float = 1.0
    terminal_weight: float = 0.0
    mesh_half_width: float = 0.6
    mesh_per_axis: int = 9
    escape_horizon: float = 30.0
    n_initial_states: int = 10
    x0_half_width: float = 0.5
    nlp_intervals: int = 60
    max_gap_pct: float = 10.0


def make_cost(config: Any, bounds: tuple[float, ...] | None) -> QuadraticCost | TanhSaturatedCost:
    Q, R = config.q * np.eye(3), config.r * np.eye(2)
    return QuadraticCost(Q, R) if bounds is None else TanhSaturatedCost(Q, R, np.array(bounds))


def run_chained(config: Any, rng: np.random.Generator, bounds: tuple[float, ...] | None) -> Result:
    """Shared by the unconstrained (S1-05) and constrained (S1-09b) chained experiments."""
    system, basis = ChainedSystem(), chained_basis()
    cost = make_cost(config, bounds)
    mesh = grid_mesh(-config.mesh_half_width, config.mesh_half_width, config.mesh_per_axis, 3)
    S = config.terminal_weight * np.eye(3)
    res = solve_finite_horizon(system, cost, basis, mesh, config.t_final, terminal_cost=S,
                               options=FiniteHorizonOptions())
    x0 = np.array(config.x0, dtype=float)
    J, traj = res.closed_loop_cost(x0)
    metrics: dict[str, float] = {
        "closed_loop_cost": float(J),
        "predicted_cost": float(res.value(x0, res.t0)),
        "hjb_residual_relative": res.hjb_residual_relative,
        "hjb_residual_max": res.hjb_residual_max,
        "solve_seconds": res.solve_seconds,
        "max_abs_u1": float(np.max(np.abs(traj.inputs[:, 0]))),
        "max_abs_u2": float(np.max(np.abs(traj.inputs[:, 1]))),
        "final_state_norm": float(np.linalg.norm(traj.states[-1])),
    }
    notes = [
        "tf, x0, Q, R, phi and the mesh are UNKNOWN in the spec (S1-05); the defaults "
        f"(tf = {config.t_final}, x0 = {config.x0}, Q = {config.q} I, R = {config.r} I, "
        f"phi = {config.terminal_weight} x^T x, {config.mesh_per_axis}^3 grid on "
        f"[-{config.mesh_half_width}, {config.mesh_half_width}]^3) are not in the source; "
        "the figures are not reproduced, the NN is validated against the NLP optimum instead",
    ]
    if config.escape_horizon > config.t_final:
        try:
            solve_finite_horizon(system, cost, basis, mesh, config.escape_horizon,
                                 terminal_cost=S, options=FiniteHorizonOptions(n_validation=0))
            metrics["escape_time"] = float("nan")
            notes.append(f"no backward escape over tf = {config.escape_horizon}")
        except BackwardEscapeError as exc:
            t_esc = float(str(exc).split("at t = ")[1].split()[0])
            metrics["escape_time"] = t_esc
            notes.append(f"over tf = {config.escape_horizon} the weight ODE escapes in backward "
                         f"time at t = {t_esc:.4g} (seed-spec S1-05 lesson reproduced)")
    X0 = initial_states(rng, config.n_initial_states, config.x0_half_width, 3)
    cmp, reason = nlp_comparison(res, system, cost, X0, S, config.nlp_intervals)
    arrays: dict[str, np.ndarray] = {
        "t": res.t, "weights": res.weights, "traj_t": traj.t, "states": traj.states,
        "inputs": traj.inputs, "X0": X0,
    }
    if cmp is None:
        notes.append(reason)
    else:
        metrics.update({
            "nlp_gap_pct_max": float(np.max(cmp["gap_pct"])),
            "nlp_gap_pct_median": float(np.median(cmp["gap_pct"])),
            "nlp_gap_pct_min": float(np.min(cmp["gap_pct"])),
            "nlp_seconds_median": float(np.median(cmp["nlp_seconds"])),
        })
        arrays.update({k: v for k, v in cmp.items()})
        notes.append(
            f"NN closed-loop cost vs the CasADi NLP optimum ({config.nlp_intervals} Radau "
            f"intervals) from {len(X0)} initial states in [-{config.x0_half_width}, "
            f"{config.x0_half_width}]^3: gap median {np.median(cmp['gap_pct']):.2f}%, max "
            f"{np.max(cmp['gap_pct']):.2f}%. The degree-2/4 basis cannot represent the "
            "non-smooth value of this non-holonomic system, so the gap does not vanish"
        )
    return Result(metrics=metrics, arrays=arrays, notes=notes)


def run(config: Config, rng: np.random.Generator) -> Result:
    return run_chained(config, rng, None)


def plot_chained(result: Result, fig_numbers: tuple[int, int, int]) -> dict:
    from adpkit.plots import lines_with_references

    a = result.arrays
    names = [f"w{i + 1}" for i in range(a["weights"].shape[1])]
    f1 = lines_with_references(a["t"], a["weights"], names[:6] + [""] * 15,
                               title=f"Fig. {fig_numbers[0]}: NN weights", xlabel="t",
                               ylabel="w")
    f2 = lines_with_references(a["traj_t"], a["states"], ["x1", "x2", "x3"],
                               title=f"Fig. {fig_numbers[1]}: states", xlabel="t")
    f3 = lines_with_references(a["traj_t"], a["inputs"], ["u1", "u2"],
                               title=f"Fig. {fig_numbers[2]}: controls", xlabel="t")
    return {f"fig{fig_numbers[0]}_weights": f1, f"fig{fig_numbers[1]}_states": f2,
            f"fig{fig_numbers[2]}_controls": f3}


def plot(result: Result) -> dict:
    return plot_chained(result, (4, 5, 6))


def checks(config: Config) -> list[Check]:
    out = [
        # the ODE is an approximation: the HJB residual on held-out states stays a fraction of Q
        Check("hjb_residual_relative", 0.0, 1.0, "le",
              source="S1-03 residual e_L on held-out states, relative to rms Q(x)"),
    ]
    if config.escape_horizon > config.t_final:
        out.append(Check("escape_time", config.t_final, 0.0, "ge",
                         source="S1-05 lesson: escape before t0 over the long horizon"))
    try:
        import casadi  # noqa: F401
    except ImportError:
        return out
    out += [
        # the NLP is the optimum (to its discretisation): the NN cannot beat it by more than that
        Check("nlp_gap_pct_min", -0.5, 0.0, "ge", source="NLP optimum (0.5% transcription slack)"),
        Check("nlp_gap_pct_max", config.max_gap_pct, 0.0, "le",
              source="measured: degree-2/4 basis, stated tolerance max_gap_pct"),
    ]
    return out


EXPERIMENT = register(Experiment(
    name="cheng2007_chained",
    description="S1-05 chained system: 21-weight fixed-final-time HJB ODE vs NLP optimum",
    config_type=Config, run=run, plot=plot, checks=checks,
    quick={"n_initial_states": 10, "nlp_intervals": 40},
))
