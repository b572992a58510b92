"""Cheng-Lewis chained (nonholonomic) system, fixed-final-time HJB by NN least squares (S1-05).

xdot1 = u1, xdot2 = u2, xdot3 = x1 u2 (eq. 20, decoded with rule R5), f = 0,
g(x) = [[1, 0], [0, 1], [0, x1]], and the 21-term basis of eq. (21) (all monomials of degrees 2
and 4, in the decoded slide order). Figs. 4-6: weights, states and controls against t.

tf, x0, Q, R, phi and the mesh are UNKNOWN in the spec. With Q = I, R = I, phi = 0 and a 9^3
grid the weight ODE integrates over tf = 3 (the time axis of Fig. 6) and escapes
in backward time over tf = 30 (seed-spec S1-05 "lesson from trials"); both are reported. The
NN feedback is validated against a direct NLP optimum (CasADi/IPOPT, adpkit.oracles.nlp) from
several initial states, not against the slide plots.

How the checks are judged (issue 10):

- the HJB residual of the NN value on held-out states is compared with that of the strongest
  fair baseline in the same basis: the Riccati value x^T P(t) x of the linearization at 0
  (its quadratic monomials are in eq. 21);
- the NN-vs-NLP gap of every initial state is bounded by the NN's own HJB residual (the
  verification theorem, :func:`verification_bound`): for any admissible trajectory
  J >= V(x0, t0) + int e_L dt, so J_nn - J_nlp <= J_nn - V(x0, t0) - int e_L along the NLP's
  path. That is the tolerance of the gap, state by state, with a reason; the old fixed "max gap
  <= 10 %" (measured 6.98 %) is gone;
- the median gap is compared with the linearized (saturated, when bounded) finite-horizon LQ
  feedback on the same states (baseline).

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

from collections.abc import Callable
from dataclasses import dataclass
from typing import Any, Literal

import numpy as np

from adpkit._typing import FloatArray
from adpkit._validation import check_option
from adpkit.bases import PolynomialBasis
from adpkit.costs import QuadraticCost, TanhSaturatedCost
from adpkit.errors import MissingDependencyError
from adpkit.hamiltonian import optimal_hamiltonian
from adpkit.mesh import grid_mesh, halton_points
from adpkit.oracles.finite_horizon import riccati_de, riccati_de_rhs
from adpkit.reproductions.base import Check, Experiment, Gap, Published, Result, register
from adpkit.reproductions.paper_factories import CHAINED_EXPONENTS, chained_basis
from adpkit.simulate import simulate_ct
from adpkit.solution import Status
from adpkit.solvers.finite_horizon import (
    FiniteHorizonOptions,
    FiniteHorizonResult,
    solve_finite_horizon,
)
from adpkit.systems.chained import ChainedSystem

#: the pip extra that installs CasADi (pyproject.toml: bench = ["control", "casadi"])
CASADI_EXTRA = "bench"


def casadi_missing() -> str:
    """'' when CasADi imports, else why the NLP checks are skipped and how to install it."""
    try:
        import casadi  # noqa: F401
    except ImportError:
        return ("CasADi is not installed, so the direct-NLP optimum (adpkit.oracles.nlp) cannot "
                f"be computed; install it with `pip install 'adpkit[{CASADI_EXTRA}]'` "
                "(or `pip install casadi`)")
    return ""


def nlp_solutions(
    system: Any,
    cost: QuadraticCost | TanhSaturatedCost,
    X0: FloatArray,
    t_final: float,
    terminal_weight: FloatArray | None,
    n_intervals: int,
) -> tuple[list[Any] | None, str]:
    """Direct-NLP optima (CasADi/IPOPT, Radau collocation) from each row of X0.

    Returns (the :class:`adpkit.oracles.nlp.NLPResult` of each state, "") or (None, reason)
    when CasADi / adpkit.oracles.nlp is not available.
    """
    reason = casadi_missing()
    if reason:
        return None, f"NLP comparison skipped: {reason}"
    try:
        from adpkit.oracles.nlp import solve_ocp_nlp
    except (ImportError, MissingDependencyError) as exc:
        return None, f"NLP comparison skipped: {exc}"
    return [solve_ocp_nlp(system, cost, x0, t_final, terminal_weight=terminal_weight,
                          n_intervals=n_intervals) for x0 in X0], ""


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
    sols, reason = nlp_solutions(system, cost, X0, t_final, terminal_weight, n_intervals)
    if sols is None:
        return None, reason
    return (np.array([s.cost for s in sols]), np.array([s.solve_time for s in sols])), ""


def verification_bound(
    result: FiniteHorizonResult, solutions: list[Any], J_nn: FloatArray
) -> dict[str, np.ndarray]:
    """Upper bound on the NN's cost above the NLP optimum from the NN's own HJB residual.

    For any admissible trajectory (x, u) on [t0, tf] the approximate value V = w(t)^T sigma(x)
    satisfies dV/dt = dV/dt|_x + dV/dx^T (f + g u) >= e_L(x, t) - L(x, u), because the NN's
    greedy control minimizes dV/dx^T g u + W(u) (also under the tanh bounds, eq. 23) and e_L is
    the residual at that minimum. Integrating (verification theorem):

        J(x0; u) >= V(x0, t0) + int_{t0}^{tf} e_L(x(t), t) dt + [phi - V(., tf)](x(tf)).

    Applied to the NLP's own trajectory (its states at the collocation mesh times), this gives
    J_nn - J_nlp <= bound = J_nn - lower_bound. The integral is Simpson's rule on the NLP
    mesh; its error is bounded by |Simpson - trapezoid| (the trapezoid's own error, far larger
    than Simpson's), which is added to the bound. Equality holds when the NLP's input is the
    NN's greedy control along the NLP's path, so the bound is tight where V is accurate.

    Returns per state (B,): ``lower_bound`` (of J_nlp), ``quadrature_error``, ``bound_pct``
    (100 (J_nn - lower_bound + quadrature_error) / J_nlp) and ``over_bound_pct``
    (gap - bound, in % of J_nlp; <= 0 when the inequality holds).
    """
    from scipy.integrate import simpson, trapezoid

    t = np.asarray(solutions[0].t, dtype=float)
    X = np.stack([np.asarray(s.states, dtype=float) for s in solutions], axis=1)  # (N+1, B, n)
    if any(s.t.shape != t.shape or not np.allclose(s.t, t) for s in solutions):
        raise ValueError("the NLP solutions must share their mesh times")
    e = np.stack([result.hjb_residual(X[k], float(tk)) for k, tk in enumerate(t)])  # (N+1, B)
    integral = simpson(e, x=t, axis=0)
    quad_err = np.abs(integral - trapezoid(e, x=t, axis=0))
    xf = X[-1]
    terminal = _terminal_values(result.terminal_cost, xf) - result.value(xf, result.t_final)
    lower = result.value(X[0], result.t0) + integral + terminal
    J_nlp = np.array([s.cost for s in solutions])
    J_nn = np.asarray(J_nn, dtype=float)
    gap = 100.0 * (J_nn - J_nlp) / J_nlp
    bound = 100.0 * (J_nn - lower + quad_err) / J_nlp
    return {"lower_bound": lower, "quadrature_error": quad_err, "bound_pct": bound,
            "over_bound_pct": gap - bound}


def closed_loop_identity(result: FiniteHorizonResult, trajectory: Any, J_nn: FloatArray
                         ) -> np.ndarray:
    """How far the NN's closed-loop cost is from V(x0, t0) + int e_L dt along its own path.

    Along the NN's own closed loop, dV/dt = e_L - L exactly (its input is the greedy control
    of V), so J_nn = V(x0, t0) + int e_L dt + [phi - V(., tf)](x(tf)): an identity between the
    simulated cost and the value and residual of the weight ODE, which fails when the simulated
    feedback is not the greedy control of V. Returns, per state, 100 |J_nn - identity| / J_nn
    minus the Simpson error bound |Simpson - trapezoid| (in % of J_nn): <= the simulation
    tolerance when the identity holds.
    """
    from scipy.integrate import simpson, trapezoid

    t = np.asarray(trajectory.t, dtype=float)
    X = np.asarray(trajectory.states, dtype=float)
    X = X.reshape(len(t), -1, X.shape[-1])  # (T, B, n)
    e = np.stack([result.hjb_residual(X[k], float(tk)) for k, tk in enumerate(t)])
    integral = simpson(e, x=t, axis=0)
    quad_err = np.abs(integral - trapezoid(e, x=t, axis=0))
    xf = X[-1]
    terminal = _terminal_values(result.terminal_cost, xf) - result.value(xf, result.t_final)
    J = np.asarray(J_nn, dtype=float).reshape(-1)
    identity = result.value(X[0], result.t0) + integral + terminal
    return 100.0 * (np.abs(J - identity) - quad_err) / np.abs(J)


def identity_check() -> Check:
    """The closed-loop identity of :func:`closed_loop_identity` (independent of the NLP)."""
    return Check(
        "closed_loop_identity_excess_pct_max", 0.0, 1e-4, "le", basis="theory",
        source="along the NN's own closed loop dV/dt = e_L - L, so J_nn = V(x0, t0) + int e_L "
               "dt (+ phi - V at tf); the Simpson error bound is subtracted, 1e-4 % is the "
               "simulation's rtol 1e-8 on the accumulated cost with margin")


def _terminal_values(terminal_cost: Any, X: FloatArray) -> FloatArray:
    """phi(X) for a terminal cost given as None, a matrix S (x^T S x) or a callable."""
    if terminal_cost is None:
        return np.zeros(X.shape[0])
    if callable(terminal_cost):
        return np.asarray(terminal_cost(X), dtype=float).reshape(X.shape[0])
    S = np.asarray(terminal_cost, dtype=float)
    return np.einsum("bi,ij,bj->b", X, S, X)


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

    Returns ({"nn_cost", "nlp_cost", "gap_pct", "nlp_seconds", "bound_pct",
    "over_bound_pct"}, "") or (None, reason) when CasADi / adpkit.oracles.nlp is not
    available (bound_pct, over_bound_pct: :func:`verification_bound`). ``fast``: simulate
    with ``result.fast_feedback`` (same feedback to rounding).
    """
    sols, reason = nlp_solutions(system, cost, X0, result.t_final, terminal_weight, n_intervals)
    if sols is None:
        return None, reason
    J_nlp_a = np.array([s.cost for s in sols])
    secs = np.array([s.solve_time for s in sols])
    J_nn, _ = result.closed_loop_cost(X0, fast=fast)
    gap = 100.0 * (np.asarray(J_nn) - J_nlp_a) / J_nlp_a
    vb = verification_bound(result, sols, np.asarray(J_nn))
    return {"nn_cost": np.asarray(J_nn), "nlp_cost": J_nlp_a, "gap_pct": gap,
            "nlp_seconds": secs, "bound_pct": vb["bound_pct"],
            "over_bound_pct": vb["over_bound_pct"]}, ""


def initial_states(rng: np.random.Generator, n: int, half_width: float, dim: int) -> FloatArray:
    """n uniform random initial states in the box [-half_width, half_width]^dim."""
    return rng.uniform(-half_width, half_width, size=(n, dim))


# ----------------------------------------------------------------------------- HJB residuals
def relative_residual(
    residual: Callable[[FloatArray, float], FloatArray],
    cost: QuadraticCost | TanhSaturatedCost,
    states: FloatArray,
    times: FloatArray,
) -> float:
    """rms of residual(x, t) over ``states`` and ``times`` divided by the rms of Q(x) on the
    states: the definition of the solver's ``stats["hjb_residual_relative"]``."""
    E = np.stack([np.asarray(residual(states, float(t)), dtype=float) for t in times])
    qrms = float(np.sqrt(np.mean(np.asarray(cost.state_cost(states)) ** 2)))
    rms = float(np.sqrt(np.mean(E**2)))
    return rms / qrms if qrms > 0 else rms


def held_out_states(result: FiniteHorizonResult, options: FiniteHorizonOptions
                    ) -> tuple[FloatArray, FloatArray]:
    """The held-out states and times of the solver's residual (Halton points in the mesh box,
    ``n_validation_times`` times in [t0, tf]), so a baseline is judged on the same points."""
    X = result.mesh
    V = halton_points(X.min(axis=0), X.max(axis=0), options.n_validation)
    ts = np.linspace(result.t0, result.t_final, max(int(options.n_validation_times), 1))
    return V, ts


def riccati_value_residual(
    system: Any,
    cost: QuadraticCost | TanhSaturatedCost,
    A: FloatArray,
    B: FloatArray,
    oracle: Any,
    *,
    E: FloatArray | None = None,
    gamma: float | None = None,
) -> Callable[[FloatArray, float], FloatArray]:
    """e(x, t) of the Riccati value V = x^T P(t) x of the linearization (A, B[, E, gamma]) on
    the (nonlinear) ``system`` with ``cost``: x^T Pdot x + H(x, 2 P x, u*, d*), Pdot from the
    (game) Riccati DE that P solves (:func:`adpkit.oracles.finite_horizon.riccati_de_rhs`).
    The quadratic monomials are in every basis used here, so this is the residual of a value
    the NN could represent: the baseline for the NN's own residual."""
    Q, R = np.asarray(cost.Q, float), np.asarray(cost.R, float)
    S_u = B @ np.linalg.solve(R, B.T)
    if gamma is not None and E is not None:
        S_u = S_u - (E @ E.T) / gamma**2

    def residual(x: FloatArray, t: float) -> FloatArray:
        P = np.asarray(oracle(float(t)), dtype=float)
        Pdot = riccati_de_rhs(P, A, Q, S_u)
        H, _, _ = optimal_hamiltonian(system, cost, x, 2.0 * x @ P, gamma)
        return np.einsum("...i,ij,...j->...", x, Pdot, x) + H

    return residual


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
    max_gap_pct, max_gap_pct_extended, median_gap_pct: no longer used by the checks (kept so
    that ``--set`` keys of earlier runs still parse): the gap of each state is now judged
    against its verification bound (:func:`verification_bound`) and the median against the
    LQ baseline. solver: the weight-ODE options (the escape and extended-basis runs skip the
    validation).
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


def _bound_metrics(prefix: str, vb: dict[str, np.ndarray]) -> dict[str, float]:
    """``<prefix>_bound_pct_max`` (largest verification bound) and
    ``<prefix>_over_bound_pct_max`` (largest gap - bound: <= 0 when every state obeys it)."""
    return {f"{prefix}_bound_pct_max": float(np.max(vb["bound_pct"])),
            f"{prefix}_over_bound_pct_max": float(np.max(vb["over_bound_pct"]))}


#: the NLP metrics of the gaps (NaN without CasADi, so the report always lists them)
GAP_METRICS = ("nlp_gap_pct_median", "nlp_gap_pct_max")


def lq_feedback(lq: Any, bounds: tuple[float, ...] | None) -> Callable[[FloatArray, float],
                                                                         FloatArray]:
    """The finite-horizon LQ feedback u = -K(t) x of the linearization, saturated through the
    same tanh as eq. (23), u = -A tanh(K(t) x / A), when the inputs are bounded."""
    if bounds is None:
        return lambda x, t: -x @ lq.gain(t).T
    a = np.asarray(bounds, dtype=float)
    return lambda x, t: -a * np.tanh((x @ lq.gain(t).T) / a)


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
    # baseline of the residual: the Riccati value of the linearization at 0 (A = 0, B = g(0)),
    # in the span of the basis, on the solver's own held-out states and times
    A0, B0 = np.zeros((3, 3)), np.asarray(system.g(np.zeros(3)), dtype=float)
    lq = riccati_de(A0, B0, cost.Q, cost.R, config.t_final, terminal_weight=S)
    V_held, t_held = held_out_states(res, config.solver)
    lq_rel = relative_residual(riccati_value_residual(system, cost, A0, B0, lq), cost, V_held,
                               t_held)
    metrics["hjb_residual_relative_lq"] = lq_rel
    metrics["hjb_residual_ratio_to_lq"] = float(res.stats["hjb_residual_relative"] / lq_rel)
    notes = [
        "tf, x0, Q, R, phi and the mesh are UNKNOWN in the spec (S1-05); the defaults "
        f"(tf = {config.t_final}, x0 = {config.x0}, Q = {config.q} I, R = {config.r} I, "
        f"phi = {config.terminal_weight} x^T x, {config.mesh_per_axis}^3 grid on "
        f"[-{config.mesh_half_width}, {config.mesh_half_width}]^3) are not in the source; "
        "the figures are not reproduced, the NN is validated against the NLP optimum instead",
        f"basis: {config.basis!r} ({basis.n_features} terms"
        + ("; eq. 21, the paper's)" if config.basis == "paper" else
           "; eq. 21 + x1 x2 x3, NOT the paper's basis)"),
        f"HJB residual on the solver's {len(V_held)} held-out states x {len(t_held)} times: "
        f"{res.stats['hjb_residual_relative']:.3g} of rms Q for the NN, {lq_rel:.3g} for the "
        "Riccati value x^T P(t) x of the linearization at 0 (the baseline: its monomials are in "
        "the basis)",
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
    J_nn, traj_nn = res.closed_loop_cost(X0, fast=True)
    metrics["closed_loop_identity_excess_pct_max"] = float(np.max(
        closed_loop_identity(res, traj_nn, J_nn)))
    sols, reason = nlp_solutions(system, cost, X0, config.t_final, S, config.nlp_intervals)
    arrays: dict[str, np.ndarray] = {
        "t": res.t, "weights": res.weights, "traj_t": traj.t, "states": traj.states,
        "inputs": traj.inputs, "X0": X0,
    }
    if bounds is not None:
        arrays["bounds"] = np.asarray(bounds, dtype=float)
    if sols is None:
        notes.append(reason)
        metrics.update({k: float("nan") for k in GAP_METRICS})
        return Result(metrics=metrics, arrays=arrays, notes=notes)
    J_nlp = np.array([s.cost for s in sols])
    secs = np.array([s.solve_time for s in sols])
    gap = 100.0 * (J_nn - J_nlp) / J_nlp
    metrics.update(_gap_metrics("nlp_gap_pct", gap))
    metrics["nlp_seconds_median"] = float(np.median(secs))
    vb = verification_bound(res, sols, J_nn)
    metrics.update(_bound_metrics("nlp_gap", vb))
    arrays.update({"nn_cost": J_nn, "nlp_cost": J_nlp, "gap_pct": gap, "nlp_seconds": secs,
                   "bound_pct": vb["bound_pct"]})
    notes.append(
        f"NN closed-loop cost vs the CasADi NLP optimum ({config.nlp_intervals} Radau "
        f"intervals) from {len(X0)} initial states in [-{config.x0_half_width}, "
        f"{config.x0_half_width}]^3: gap median {np.median(gap):.3f}%, max {np.max(gap):.3f}%; "
        "the verification bound of each state (from the NN's HJB residual along the NLP's "
        f"path) is at most {np.max(vb['bound_pct']):.3f}%, and the gap exceeds it nowhere "
        f"(largest gap - bound {np.max(vb['over_bound_pct']):.3g}%)"
    )
    other = "paper_x1x2x3" if config.basis == "paper" else "paper"
    if config.compare_extended:
        res2 = solve_finite_horizon(system, cost, make_basis(other), mesh, config.t_final,
                                    terminal_cost=S, options=config.solver.replace(n_validation=0))
        J2, _ = res2.closed_loop_cost(X0, fast=True)
        gap2 = 100.0 * (J2 - J_nlp) / J_nlp
        key = "ext_gap_pct" if other == "paper_x1x2x3" else "paper_gap_pct"
        metrics.update(_gap_metrics(key, gap2))
        metrics.update(_bound_metrics(key.removesuffix("_pct"), verification_bound(res2, sols,
                                                                                   J2)))
        arrays[f"{key}"] = gap2
        notes.append(f"with basis {other!r} on the same mesh and states: gap median "
                     f"{np.median(gap2):.3f}%, max {np.max(gap2):.3f}%")
    # baseline: the finite-horizon LQ feedback of the linearization at 0 (x3 not steered),
    # saturated through the tanh of eq. (23) when the inputs are bounded
    tr = simulate_ct(system, lq_feedback(lq, bounds), X0, config.t_final, cost)
    J_lq = tr.accumulated_cost + np.einsum("bi,ij,bj->b", tr.states[-1], S, tr.states[-1])
    lq_gap = 100.0 * (J_lq - J_nlp) / J_nlp
    metrics.update(_gap_metrics("lq_gap_pct", lq_gap))
    metrics["nlp_gap_median_minus_lq_pct"] = float(np.median(gap) - np.median(lq_gap))
    arrays["lq_gap_pct"] = lq_gap
    what = "LQ" if bounds is None else "saturated LQ (u = -A tanh(K(t) x / A))"
    notes.append(
        "where the gap comes from (measured over 20 states): not the NLP (40 vs 160 "
        "intervals: 2e-6 %; shooting 320: 4e-4 %), not the closed-loop simulation (rtol 1e-8 "
        "vs 1e-11: same to 1e-3 %), not the weight ODE tolerance, not the mesh box (it "
        "contains the trajectories); it is the basis: eq. (21) lacks x1 x2 x3, the one "
        "cubic allowed by the symmetries; with it the gap drops below 0.07 %. For scale, the "
        f"linearized {what} feedback is {np.median(lq_gap):.2f}% (median) above the NLP"
    )
    return Result(metrics=metrics, arrays=arrays, notes=notes)


def run(config: Config, rng: np.random.Generator) -> Result:
    return run_chained(config, rng, None)


def _feature_names(n_features: int) -> list[str]:
    """The basis names of a weight history with 21 (eq. 21) or 22 (eq. 21 + x1 x2 x3) columns."""
    return make_basis("paper" if n_features == 21 else "paper_x1x2x3").feature_names


def weights_figure(t: FloatArray, W: FloatArray, title: str) -> Any:
    """The 21 (22) weights against t: the quadratic ones on top, the quartic (and cubic) below,
    every line with its monomial's name and its own (colour, dash) pair."""
    from adpkit.plots import line_styles, pyplot

    plt = pyplot()
    names = _feature_names(W.shape[1])
    styles = line_styles(W.shape[1])
    fig, (top, low) = plt.subplots(2, 1, figsize=(7.5, 7.0), sharex=True)
    for j in range(W.shape[1]):
        ax = top if j < 6 else low
        ax.plot(t, W[:, j], label=f"w{j + 1}: {names[j]}", lw=1.1, **styles[j])
    top.set(title=title, ylabel="quadratic weights [-]")
    low.set(xlabel="t [s]", ylabel="quartic weights [-]")
    top.legend(fontsize=7, ncol=3, loc="best")
    low.legend(fontsize=6, ncol=4, loc="best")
    for ax in (top, low):
        ax.grid(alpha=0.3)
    fig.tight_layout()
    return fig


def gaps_figure(result: Result, title: str) -> Any:
    """Cost above the NLP optimum for each initial state: the NN (paper basis), its
    verification bound, the extended basis and the LQ baseline."""
    from adpkit.plots import pyplot

    plt = pyplot()
    a = result.arrays
    fig, ax = plt.subplots(figsize=(7.0, 4.0))
    i = np.arange(1, len(a["gap_pct"]) + 1)
    ax.plot(i, a["bound_pct"], "k_", ms=14, mew=1.5, label="verification bound (NN residual)")
    ax.plot(i, a["gap_pct"], "o", label="NN, basis of the run")
    for key, label, marker in (("ext_gap_pct", "NN, eq. (21) + x1 x2 x3", "s"),
                               ("paper_gap_pct", "NN, eq. (21)", "s"),
                               ("lq_gap_pct", "linearized LQ feedback (baseline)", "^")):
        if key in a:
            ax.plot(i, a[key], marker, ls="", ms=5, label=label)
    ax.set_yscale("symlog", linthresh=1e-3)
    ax.set(xlabel="initial state # [-]", ylabel="cost above the NLP optimum [%]", title=title)
    ax.legend(fontsize=7)
    ax.grid(alpha=0.3, which="both")
    fig.tight_layout()
    return fig


def plot_chained(result: Result, fig_numbers: tuple[int, int, int]) -> dict:
    from adpkit.plots import REFERENCE_STYLE, line_styles, pyplot

    plt = pyplot()
    a = result.arrays
    figs = {f"fig{fig_numbers[0]}_weights": weights_figure(
        a["t"], a["weights"], f"Fig. {fig_numbers[0]}: NN weights w(t) of V = w^T sigma(x)")}
    for key, (data, names, what) in {
        f"fig{fig_numbers[1]}_states": (a["states"], ["x1", "x2", "x3"], "states"),
        f"fig{fig_numbers[2]}_controls": (a["inputs"], ["u1", "u2"], "controls"),
    }.items():
        fig, ax = plt.subplots(figsize=(6, 4))
        for j, st in enumerate(line_styles(data.shape[1])):
            ax.plot(a["traj_t"], data[:, j], label=names[j], **st)
        if what == "controls" and "bounds" in a:
            for j, b in enumerate(a["bounds"]):
                for sgn in (1.0, -1.0):
                    ax.axhline(sgn * b, **(REFERENCE_STYLE | {"color": f"C{j}", "label": (
                        f"|u{j + 1}| <= {b:g}" if sgn > 0 else None)}))
        n = fig_numbers[1] if what == "states" else fig_numbers[2]
        ax.set(title=f"Fig. {n}: {what} of the NN feedback from x0", xlabel="t [s]",
               ylabel=f"{what[:-1]} [-]")
        ax.legend(fontsize=8)
        ax.grid(alpha=0.3)
        fig.tight_layout()
        figs[key] = fig
    if "gap_pct" in a:
        figs["nlp_gaps"] = gaps_figure(result, "NN feedback vs the direct-NLP optimum")
    return figs


def plot(result: Result) -> dict:
    return plot_chained(result, (4, 5, 6))


def gap_checks(config: Any) -> list[Check]:
    """NLP checks shared with the constrained experiment (``skipped`` rows without CasADi)."""
    paper = "nlp_gap" if config.basis == "paper" else "paper_gap"
    ext = "ext_gap" if config.basis == "paper" else "nlp_gap"
    theorem = ("verification theorem: for any admissible trajectory J >= V(x0, t0) + int e_L dt "
               "(+ phi - V at tf), so each state's gap J_nn - J_nlp is at most J_nn - V(x0) - "
               "int e_L along the NLP's path; the Simpson error bound |Simpson - trapezoid| is "
               "included and the NLP's transcription error (2e-6 % at 40 vs 160 intervals) is "
               "far below it")
    out = [
        # the NLP is the optimum to its discretisation (40 vs 160 intervals: 2e-6 %), so the NN
        # cannot beat it by more than that; 0.01 % leaves room for the simulation tolerance
        Check("nlp_gap_pct_min", -0.01, 0.0, "ge", basis="oracle",
              source="the NLP is the optimum up to its own error: transcription 2e-6 % (40 vs "
                     "160 Radau intervals) and the closed-loop simulation (rtol 1e-8, 1e-3 %); "
                     "0.01 % covers both"),
        Check("nlp_gap_over_bound_pct_max", 0.0, 0.0, "le", basis="theory",
              source=f"{theorem} (the run's basis)"),
    ]
    if config.basis == "paper":
        out.append(Check(
            "nlp_gap_median_minus_lq_pct", 0.0, 0.0, "le", basis="baseline",
            source="median gap of the NN (eq. 21) no larger than that of the linearized "
                   "finite-horizon LQ feedback (saturated by eq. 23's tanh when bounded) on the "
                   "same states, computed in the run"))
    if config.compare_extended or config.basis != "paper":
        other = ext if config.basis == "paper" else paper
        out.append(Check(f"{other}_over_bound_pct_max", 0.0, 0.0, "le", basis="theory",
                         source=f"{theorem} (the other basis)"))
    reason = casadi_missing()
    if reason:
        return [Check.skipped(c.metric, reason, source=c.source, basis=c.basis) for c in out]
    return out


def residual_check(what: str) -> Check:
    """The NN's HJB residual no larger than the Riccati value's (baseline)."""
    return Check("hjb_residual_ratio_to_lq", 1.0, 0.0, "le", basis="baseline",
                 source=f"{what} residual e_L on the solver's held-out states and times, "
                        "relative to rms Q(x), no larger than that of the Riccati value "
                        "x^T P(t) x of the linearization at 0 (in the basis's span), computed on "
                        "the same states in the run")


def escape_checks(config: Any) -> list[Check]:
    """The S1-05 lesson: the weight ODE escapes in backward time over the long horizon."""
    if config.escape_horizon <= config.t_final:
        return []
    return [Check(
        "escape_time", config.escape_horizon - config.t_final, 0.0, "le", basis="theory",
        source="S1-05 lesson from trials: the ODE escapes over the long horizon (NaN, no "
               "escape, fails); the weight ODE is autonomous and integrates over t_final, so "
               "the escape lies at least t_final before escape_horizon")]


def checks(config: Config) -> list[Check]:
    return ([residual_check("S1-03"), identity_check()] + escape_checks(config)
            + gap_checks(config))


EXPERIMENT = register(Experiment(
    name="cheng2007_chained",
    description="S1-05 chained system: 21-weight fixed-final-time HJB ODE vs NLP optimum",
    config_type=Config, run=run, plot=plot, checks=checks,
    quick={"n_initial_states": 10, "nlp_intervals": 40},
    source="Cheng & Lewis, fixed-final-time HJB by NN least squares, deck 001 slides 27-28 "
           "(S1-05, eqs. 20-21, Figs. 4-6)",
    published=(
        Published("weights w1..w21 over t in [0, 30] (tf, Q, R, phi, mesh UNKNOWN)",
                  "range [-4, 10]", "S1-05 Fig. 4"),
        Published("states over t in [0, 25] (x0 UNKNOWN)", "range [-0.2, 1.2]", "S1-05 Fig. 5"),
        Published("controls over t in [0, 3] (x0 UNKNOWN)", "range [-120, 20]",
                  "S1-05 Fig. 6"),
        Published("the 21-weight ODE escapes in backward time over tf = 30 (spec's trials)",
                  "escapes", "seed-spec S1-05 lesson", "escape_time"),
    ),
    gaps=(
        Gap("nlp_gap_pct_median", "direct NLP (CasADi/IPOPT, Radau collocation), median over "
            "the initial states [%]"),
        Gap("nlp_gap_pct_max", "direct NLP (CasADi/IPOPT, Radau collocation), largest over the "
            "initial states [%]"),
    ),
))
