"""Cheng-Lewis chained (nonholonomic) system, fixed-final-time HJB by NN least squares (S1-05).

xdot1 = u1, xdot2 = u2, xdot3 = x1 u2 (eq. 20, decoded with rule R5), f = 0,
g(x) = [[1, 0], [0, 1], [0, x1]], and the 21-term basis of eq. (21) (all monomials of degrees 2
and 4, in the decoded slide order). Figs. 4-6: weights, states and controls against t.

tf, x0, Q, R, phi and the mesh are UNKNOWN in the spec. With Q = I, R = I, phi = 0 and a 9^3
grid the weight ODE integrates over tf = 3 (the time axis of Fig. 6) and escapes
in backward time over tf = 30 (seed-spec S1-05 "lesson from trials"); both are reported. The
NN feedback is validated against a direct NLP optimum (CasADi/IPOPT, adpkit.oracles.nlp) from
several initial states, not against the slide plots.

Where the NN-vs-NLP cost gap (about 1 % median with eq. 21) comes from, measured on 20 states:
the NLP transcription (40 vs 160 Radau intervals: 2e-6 %), the closed-loop simulation tolerance
and the weight-ODE tolerance contribute nothing visible; the mesh box matters a little (0.87 %
on [-0.5, 0.5]^3, which holds the trajectories, 3.6 % on [-1, 1]^3); the horizon and R matter
through how much the optimal control steers x3 (tf = 1 or R = 10 I: 0.02 %, but there even the
linearized LQ feedback is within 0.1 %). The basis is the cause: eq. (21) lacks x1 x2 x3, the
only cubic compatible with the system's symmetries (see EXTENDED_EXPONENTS); with it the gap is
0.01 % median, 0.05 % max. The default keeps the paper's basis and also reports the extended
one (``compare_extended``).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any, Literal

import numpy as np

from adpkit._typing import FloatArray
from adpkit._validation import check_option
from adpkit.bases import PolynomialBasis
from adpkit.costs import QuadraticCost, TanhSaturatedCost
from adpkit.errors import MissingDependencyError
from adpkit.mesh import grid_mesh
from adpkit.oracles.finite_horizon import riccati_de
from adpkit.reproductions.base import Check, Experiment, Result, register
from adpkit.reproductions.paper_factories import CHAINED_EXPONENTS, chained_basis
from adpkit.simulate import simulate_ct
from adpkit.solution import Status
from adpkit.solvers.finite_horizon import (
    FiniteHorizonOptions,
    FiniteHorizonResult,
    solve_finite_horizon,
)
from adpkit.systems.chained import ChainedSystem


def nlp_reference(
    system: Any,
    cost: QuadraticCost | TanhSaturatedCost,
    X0: FloatArray,
    t_final: float,
    terminal_weight: FloatArray | None,
    n_intervals: int,
) -> tuple[tuple[np.ndarray, np.ndarray] | None, str]:
    """Direct-NLP optimum (CasADi/IPOPT, Radau collocation) from each row of X0.

    Returns ((costs (B,), IPOPT solve seconds (B,)), "") or (None, reason) when CasADi /
    adpkit.oracles.nlp is not available.
    """
    try:
        import casadi  # noqa: F401

        from adpkit.oracles.nlp import solve_ocp_nlp
    except (ImportError, MissingDependencyError) as exc:
        return None, f"NLP comparison skipped: {exc}"
    J_nlp, secs = [], []
    for x0 in X0:
        sol = solve_ocp_nlp(system, cost, x0, t_final, terminal_weight=terminal_weight,
                            n_intervals=n_intervals)
        J_nlp.append(sol.cost)
        secs.append(sol.solve_time)
    return (np.array(J_nlp), np.array(secs)), ""


def nlp_comparison(
    result: FiniteHorizonResult,
    system: Any,
    cost: QuadraticCost | TanhSaturatedCost,
    X0: FloatArray,
    terminal_weight: FloatArray | None,
    n_intervals: int,
    *,
    fast: bool = False,
) -> tuple[dict[str, np.ndarray] | None, str]:
    """Closed-loop cost of the NN feedback vs the direct-NLP optimum from each row of X0.

    Returns ({"nn_cost", "nlp_cost", "gap_pct", "nlp_seconds"}, "") or (None, reason) when
    CasADi / adpkit.oracles.nlp is not available. ``fast``: simulate with
    ``result.fast_feedback`` (same feedback to rounding).
    """
    ref, reason = nlp_reference(system, cost, X0, result.t_final, terminal_weight, n_intervals)
    if ref is None:
        return None, reason
    J_nlp_a, secs = ref
    J_nn, _ = result.closed_loop_cost(X0, fast=fast)
    gap = 100.0 * (np.asarray(J_nn) - J_nlp_a) / J_nlp_a
    return {"nn_cost": np.asarray(J_nn), "nlp_cost": J_nlp_a, "gap_pct": gap,
            "nlp_seconds": secs}, ""


def initial_states(rng: np.random.Generator, n: int, half_width: float, dim: int) -> FloatArray:
    """n uniform random initial states in the box [-half_width, half_width]^dim."""
    return rng.uniform(-half_width, half_width, size=(n, dim))


#: eq. (21) plus x1 x2 x3 (documented richer option, not the paper's basis). The chained system
#: is invariant under (x1, x2, x3, u1, u2) -> (-x1, -x2, x3, -u1, -u2), (x1, -x2, -x3, u1, -u2)
#: and (-x1, x2, -x3, -u1, u2), so V(x, t) contains only monomials whose three exponents have the
#: same parity. Of eq. (21) only x1^2, x2^2, x3^2 and the six even quartics qualify, and the one
#: admissible cubic, x1 x2 x3 (the coupling of x3 to the x1-x2 motion), is missing.
EXTENDED_EXPONENTS = np.vstack([CHAINED_EXPONENTS, [[1, 1, 1]]])

BasisName = Literal["paper", "paper_x1x2x3"]


def make_basis(name: str) -> PolynomialBasis:
    """The 21-term basis of eq. (21) ("paper") or eq. (21) + x1 x2 x3 ("paper_x1x2x3")."""
    check_option("basis", name, ("paper", "paper_x1x2x3"))
    return chained_basis() if name == "paper" else PolynomialBasis(3, exponents=EXTENDED_EXPONENTS)


@dataclass(frozen=True)
class Config:
    """Settings; tf, x0, Q, R, phi and the mesh are UNKNOWN in the spec (S1-05).

    t_final: 3 (Fig. 6's time axis; tf = 30 escapes with these Q, R, mesh). x0: (0.5, 0.5, 0.5)
    (states of Fig. 5 lie in [-0.2, 1.2]). q, r: Q = q I, R = r I (1, 1: the spec's guessed
    setting). terminal_weight: phi = s x^T x (0). mesh: grid of mesh_per_axis^3 points on
    [-mesh_half_width, mesh_half_width]^3; 0.5 is the box of the initial states, which the
    optimal trajectories do not leave (NLP max |x_i| = 0.48 over 20 states). Measured median /
    max gap to the NLP, paper basis, 20 states: box 0.5: 0.87 / 3.2 %, 0.6: 0.94 / 3.5 %,
    1.0: 3.6 / 11 %. basis: "paper" (eq. 21, default) or "paper_x1x2x3" (see
    EXTENDED_EXPONENTS). compare_extended: also solve with the other basis and report its gap.
    escape_horizon: the longer horizon at which the escape of S1-05 is demonstrated (0: skip).
    n_initial_states: NN-vs-NLP comparison states, uniform in [-x0_half_width, x0_half_width]^3.
    nlp_intervals: Radau collocation intervals (degree 3); 40 and 160 agree to 2e-6 %.
    max_gap_pct: tolerance on the paper basis's largest gap (measured over 200 states in
    [-0.5, 0.5]^3: median 1.1 %, p99 6.0 %, max 6.9 %; constrained 1.1 / 5.6 / 6.6 %);
    max_gap_pct_extended: on the extended basis's (issue 5's goal, 0.5 %; measured max 0.048 %,
    constrained 0.042 %). median_gap_pct: on the paper basis's median gap (measured 1.1 %).
    solver: the weight-ODE options (the escape and extended-basis runs skip the validation).
    """

    t_final: float = 3.0
    x0: tuple[float, float, float] = (0.5, 0.5, 0.5)
    q: float = 1.0
    r: float = 1.0
    terminal_weight: float = 0.0
    mesh_half_width: float = 0.5
    mesh_per_axis: int = 9
    basis: BasisName = "paper"
    compare_extended: bool = True
    escape_horizon: float = 30.0
    n_initial_states: int = 10
    x0_half_width: float = 0.5
    nlp_intervals: int = 60
    max_gap_pct: float = 10.0
    max_gap_pct_extended: float = 0.5
    median_gap_pct: float = 2.0
    solver: FiniteHorizonOptions = FiniteHorizonOptions()


def make_cost(config: Any, bounds: tuple[float, ...] | None) -> QuadraticCost | TanhSaturatedCost:
    Q, R = config.q * np.eye(3), config.r * np.eye(2)
    return QuadraticCost(Q, R) if bounds is None else TanhSaturatedCost(Q, R, np.array(bounds))


def _gap_metrics(prefix: str, gap: np.ndarray) -> dict[str, float]:
    return {f"{prefix}_max": float(np.max(gap)), f"{prefix}_median": float(np.median(gap)),
            f"{prefix}_min": float(np.min(gap))}


def run_chained(config: Any, rng: np.random.Generator, bounds: tuple[float, ...] | None) -> Result:
    """Shared by the unconstrained (S1-05) and constrained (S1-09b) chained experiments."""
    system, basis = ChainedSystem(), make_basis(config.basis)
    cost = make_cost(config, bounds)
    mesh = grid_mesh(-config.mesh_half_width, config.mesh_half_width, config.mesh_per_axis, 3)
    S = config.terminal_weight * np.eye(3)
    res = solve_finite_horizon(system, cost, basis, mesh, config.t_final, terminal_cost=S,
                               options=config.solver)
    x0 = np.array(config.x0, dtype=float)
    J, traj = res.closed_loop_cost(x0, fast=True)
    metrics: dict[str, float] = {
        "closed_loop_cost": float(J),
        "predicted_cost": float(res.value(x0, res.t0)),
        "hjb_residual_relative": res.stats["hjb_residual_relative"],
        "hjb_residual_max": res.stats["hjb_residual_max"],
        "solve_seconds": res.stats["solve_seconds"],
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
        f"basis: {config.basis!r} ({basis.n_features} terms"
        + ("; eq. 21, the paper's)" if config.basis == "paper" else
           "; eq. 21 + x1 x2 x3, NOT the paper's basis)"),
    ]
    if config.escape_horizon > config.t_final:
        long = solve_finite_horizon(system, cost, basis, mesh, config.escape_horizon,
                                    terminal_cost=S, options=config.solver.replace(n_validation=0),
                                    throw=False)
        if long.status is not Status.ESCAPED:
            metrics["escape_time"] = float("nan")
            notes.append(f"no backward escape over tf = {config.escape_horizon}")
        else:
            t_esc = float(f"{long.stats['escape_time']:.6g}")  # 6 digits, as in its message
            metrics["escape_time"] = t_esc
            notes.append(f"over tf = {config.escape_horizon} the weight ODE escapes in backward "
                         f"time at t = {t_esc:.4g} (seed-spec S1-05 lesson reproduced)")
    X0 = initial_states(rng, config.n_initial_states, config.x0_half_width, 3)
    ref, reason = nlp_reference(system, cost, X0, config.t_final, S, config.nlp_intervals)
    arrays: dict[str, np.ndarray] = {
        "t": res.t, "weights": res.weights, "traj_t": traj.t, "states": traj.states,
        "inputs": traj.inputs, "X0": X0,
    }
    if ref is None:
        notes.append(reason)
        return Result(metrics=metrics, arrays=arrays, notes=notes)
    J_nlp, secs = ref
    J_nn, _ = res.closed_loop_cost(X0, fast=True)
    gap = 100.0 * (J_nn - J_nlp) / J_nlp
    metrics.update(_gap_metrics("nlp_gap_pct", gap))
    metrics["nlp_seconds_median"] = float(np.median(secs))
    arrays.update({"nn_cost": J_nn, "nlp_cost": J_nlp, "gap_pct": gap, "nlp_seconds": secs})
    notes.append(
        f"NN closed-loop cost vs the CasADi NLP optimum ({config.nlp_intervals} Radau "
        f"intervals) from {len(X0)} initial states in [-{config.x0_half_width}, "
        f"{config.x0_half_width}]^3: gap median {np.median(gap):.3f}%, max {np.max(gap):.3f}%"
    )
    other = "paper_x1x2x3" if config.basis == "paper" else "paper"
    if config.compare_extended:
        res2 = solve_finite_horizon(system, cost, make_basis(other), mesh, config.t_final,
                                    terminal_cost=S, options=config.solver.replace(n_validation=0))
        J2, _ = res2.closed_loop_cost(X0, fast=True)
        gap2 = 100.0 * (J2 - J_nlp) / J_nlp
        key = "ext_gap_pct" if other == "paper_x1x2x3" else "paper_gap_pct"
        metrics.update(_gap_metrics(key, gap2))
        arrays[f"{key}"] = gap2
        notes.append(f"with basis {other!r} on the same mesh and states: gap median "
                     f"{np.median(gap2):.3f}%, max {np.max(gap2):.3f}%")
    if bounds is None:
        # context: the finite-horizon LQ feedback of the linearization at 0 (x3 not steered)
        lq = riccati_de(np.zeros((3, 3)), system.g(np.zeros(3)), cost.Q, cost.R, config.t_final,
                        terminal_weight=S)
        tr = simulate_ct(system, lambda x, t: -x @ lq.gain(t).T, X0, config.t_final, cost)
        J_lq = tr.accumulated_cost + np.einsum("bi,ij,bj->b", tr.states[-1], S, tr.states[-1])
        metrics.update(_gap_metrics("lq_gap_pct", 100.0 * (J_lq - J_nlp) / J_nlp))
        notes.append(
            "where the gap comes from (measured over 20 states): not the NLP (40 vs 160 "
            "intervals: 2e-6 %; shooting 320: 4e-4 %), not the closed-loop simulation (rtol 1e-8 "
            "vs 1e-11: same to 1e-3 %), not the weight ODE tolerance, not the mesh box (it "
            "contains the trajectories); it is the basis: eq. (21) lacks x1 x2 x3, the one "
            "cubic allowed by the symmetries; with it the gap drops below 0.07 %. For scale, the "
            f"linearized LQ feedback is {np.median(100.0 * (J_lq - J_nlp) / J_nlp):.2f}% "
            "(median) above the NLP"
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


def gap_checks(config: Any) -> list[Check]:
    """NLP checks shared with the constrained experiment (empty without CasADi)."""
    try:
        import casadi  # noqa: F401
    except ImportError:
        return []
    paper = "nlp_gap_pct" if config.basis == "paper" else "paper_gap_pct"
    ext = "ext_gap_pct" if config.basis == "paper" else "nlp_gap_pct"
    out = [
        # the NLP is the optimum to its discretisation (40 vs 160 intervals: 2e-6 %), so the NN
        # cannot beat it by more than that; 0.01 % leaves room for the simulation tolerance
        Check("nlp_gap_pct_min", -0.01, 0.0, "ge", source="NLP optimum (transcription slack)"),
        Check(f"{paper}_max", config.max_gap_pct, 0.0, "le",
              source="eq. (21) lacks x1 x2 x3: measured max 6.9 % over 200 states"),
        Check(f"{paper}_median", config.median_gap_pct, 0.0, "le",
              source="eq. (21) lacks x1 x2 x3: measured median 1.1 % over 200 states"),
    ]
    if config.compare_extended or config.basis != "paper":
        out.append(Check(f"{ext}_max", config.max_gap_pct_extended, 0.0, "le",
                         source="issue 5 goal 0.5 %: eq. (21) + x1 x2 x3 (measured 0.048 %)"))
    return out


def checks(config: Config) -> list[Check]:
    out = [
        # the ODE is an approximation: the HJB residual on held-out states stays a fraction of Q
        Check("hjb_residual_relative", 0.0, 1.0, "le",
              source="S1-03 residual e_L on held-out states, relative to rms Q(x)"),
    ]
    if config.escape_horizon > config.t_final:
        out.append(Check("escape_time", config.t_final, 0.0, "ge",
                         source="S1-05 lesson: escape before t0 over the long horizon"))
    return out + gap_checks(config)


EXPERIMENT = register(Experiment(
    name="cheng2007_chained",
    description="S1-05 chained system: 21-weight fixed-final-time HJB ODE vs NLP optimum",
    config_type=Config, run=run, plot=plot, checks=checks,
    quick={"n_initial_states": 10, "nlp_intervals": 40},
))
