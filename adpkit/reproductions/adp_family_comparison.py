"""Every discrete-time ADP method of adpkit on three problems: cost gap, iterations, samples,
wall time (issue 13).

Methods: value iteration, policy iteration (both from data, :mod:`adpkit.solvers.lqr`),
Q-learning (Bradtke et al. 1994), HDP (:func:`adpkit.hdp`, Al-Tamimi et al. 2008), DHP and GDHP
(:mod:`adpkit.solvers.dhp`, offline on a mesh and online on measured transitions; Werbos
1992, Prokhorov & Wunsch 1997), ADHDP batch and online
(:mod:`adpkit.solvers.adhdp`; Si & Wang 2001), and the online regulator of Dierks & Jagannathan
2012 (:class:`adpkit.OnlineRegulator`). The LQR solvers of :mod:`adpkit.solvers.lqr` fit a
quadratic V and a linear policy, also on the nonlinear plants (their data forms need only a
constant g, which all three plants have).

Problems and references:

1. Online example 1 (S0-06): x+ = [[0, -0.8], [0.8, 1.8]] x + [0, -1]^T u, Q = I, R = 1, linear:
   reference the DARE (:func:`adpkit.oracles.dare`): gap = J / mean x0^T P* x0 - 1, and for the
   LQR-form results the relative error |P - P*|_F / |P*|_F.
2. Offline example 2 (S0-05b, Dierks et al. 2009): x1+ = -sin(0.5 x2),
   x2+ = -cos(1.4 x2) sin(0.9 x1) + u, region [-0.5, 0.5]^2: reference HDP with the known f, g
   (as the issue asks); HDP's own distance to the exact DT optimum is reported too (a direct NLP,
   :func:`adpkit.reproductions.dierks2009_offline_hdp_nonlinear.dt_optimal_costs`).
3. A damped pendulum written here (Euler-sampled, dt = 0.5: x1+ = x1 + dt x2,
   x2+ = x2 + dt (-a sin x1 - b x2 + u), a = 1, b = 1), region [-1, 1]^2: reference the exact
   DT optimum from the same initial states by the direct NLP (not a fine-mesh HDP).

J is the accumulated cost sum_{k < H} r(x_k, u_k) (H = ``cost_horizon``) of ``adpkit.simulate``
from ``n_cost_states`` initial states drawn uniformly in the region. Samples: transitions the
method measured from the plant (0 for the model-based mesh methods, which report the model
evaluations as ``model_points``; online DHP reports both). Bases (chosen, not from a source):
HDP/GDHP even critic of degrees 2, 4, 6 and odd actor 1, 3, 5 (as S0-05); DHP the odd costate
critic 1, 3, 5 (the gradient of the even critic); ADHDP the monomials of z = [x; u] of degrees
2, 4 with u to the power <= 2 (so dQ/du = 0 has one root); the LQR forms on example 1 quadratic
critics and linear actors (ADHDP QuadraticBasis(3)); the online regulator the S0-06 bases.
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

import numpy as np

from adpkit.bases import PolynomialBasis, QuadraticBasis
from adpkit.bases.polynomial import monomial_exponents
from adpkit.costs.quadratic import QuadraticCost
from adpkit.errors import AdpkitError
from adpkit.learners.online_regulator import (
    OnlineRegulator,
    OnlineRegulatorOptions,
    initial_actor_weights,
)
from adpkit.mesh import grid_mesh
from adpkit.oracles.riccati import dare
from adpkit.reproductions.base import Check, Experiment, Gap, Result, register
from adpkit.reproductions.dierks2009_offline_hdp_nonlinear import dt_optimal_costs
from adpkit.simulate import simulate
from adpkit.solution import Solution
from adpkit.solvers.adhdp import adhdp
from adpkit.solvers.dhp import dhp, dhp_online, gdhp, quadratic_P
from adpkit.solvers.hdp import HDPSolution, hdp
from adpkit.solvers.lqr import Exploration, policy_iteration, q_learning, value_iteration
from adpkit.systems.base import DiscreteTimeSystem, as_state
from adpkit.systems.jagannathan import DierksOfflineNonlinear, online_example1

PROBLEMS = ("ex1", "ex2", "pend")
PROBLEM_TITLES = {"ex1": "online example 1 (linear; ref. DARE)",
                  "ex2": "offline example 2 (ref. HDP, known f, g)",
                  "pend": "damped pendulum (ref. direct NLP)"}
METHODS = ("value_iteration", "policy_iteration", "q_learning", "hdp", "dhp", "dhp_online",
           "gdhp", "adhdp", "adhdp_online", "online_regulator")
#: methods whose example-1 result is an LQR form (P) checked against the DARE
LQR_FORMS = ("value_iteration", "policy_iteration", "q_learning", "hdp", "dhp", "dhp_online",
             "gdhp", "adhdp", "adhdp_online")
#: the issue's bounds: LQR forms to the DARE (relative) and DHP/ADHDP to HDP's cost on ex. 2
DARE_TOL = 1e-6
NONLINEAR_TOL = 0.01


@dataclass(frozen=True)
class DampedPendulum(DiscreteTimeSystem):
    """Euler-sampled damped pendulum: x1+ = x1 + dt x2, x2+ = x2 + dt (-a sin x1 - b x2 + u)."""

    dt: float = 0.5
    a: float = 1.0
    b: float = 1.0
    n_states: int = 2
    n_inputs: int = 1

    def f(self, x: np.ndarray) -> np.ndarray:
        x = as_state(x)
        x1, x2 = x[..., 0], x[..., 1]
        return np.stack([x1 + self.dt * x2,
                         x2 + self.dt * (-self.a * np.sin(x1) - self.b * x2)], axis=-1)

    def g(self, x: np.ndarray) -> np.ndarray:
        x = as_state(x)
        return np.broadcast_to(np.array([[0.0], [self.dt]]), x.shape[:-1] + (2, 1))

    def f_jacobian(self, x: np.ndarray) -> np.ndarray:
        x = np.asarray(x, dtype=float)
        J = np.zeros(x.shape[:-1] + (2, 2))
        J[..., 0, 0] = 1.0
        J[..., 0, 1] = self.dt
        J[..., 1, 0] = -self.dt * self.a * np.cos(x[..., 0])
        J[..., 1, 1] = 1.0 - self.dt * self.b
        return J

    def g_jacobian(self, x: np.ndarray) -> np.ndarray:
        x = np.asarray(x, dtype=float)
        return np.zeros(x.shape[:-1] + (2, 1, 2))  # g is constant


@dataclass(frozen=True)
class Config:
    """Parameters (all chosen; none is from a source). ``mesh_per_axis``: training mesh of the
    mesh methods; ``adhdp_samples`` / ``adhdp_probe_std``: the ADHDP batch (states uniform in
    the region, Gaussian probing of u; a probing much larger than the control scale sends
    x+ far outside the region, where the polynomial Q extrapolates, and the batch value
    iteration diverged in trials with std 0.5 on example 2); ``regulator_steps``: online
    regulator run length (resets every 10 steps in the region, j = L = 15); ``lqr_max_iter``:
    iteration cap of VI, PI and Q-learning on the nonlinear plants (each iteration fits a fresh
    batch, so the weights fluctuate at the fit's error and the 1e-11 tolerance is never met);
    ``online_periods``: the same cap for online DHP and ADHDP on the nonlinear plants;
    ``n_grid``: HDP's/GDHP's grid seed of the pointwise minimization (HDPOptions; 0 in the quick
    mode: Newton from the previous actor output only)."""

    mesh_per_axis: int = 11
    n_cost_states: int = 20
    cost_horizon: int = 100
    gdhp_beta: float = 0.5
    adhdp_samples: int = 500
    adhdp_probe_std: float = 0.2
    regulator_steps: int = 3000
    lqr_max_iter: int = 50
    online_periods: int = 8
    n_grid: int = 41
    ex2_half_width: float = 0.5
    pendulum_half_width: float = 1.0
    pendulum: DampedPendulum = DampedPendulum()


def u_quadratic_basis(degrees: tuple[int, ...], n: int, m: int) -> PolynomialBasis:
    """Monomials of z = [x; u] of the given total degrees with u to the power <= 2."""
    E = [e for d in degrees for e in monomial_exponents(n + m, d) if sum(e[n:]) <= 2]
    return PolynomialBasis(n + m, exponents=np.array(E))


@dataclass
class _Entry:
    """One method on one problem."""

    solution: Solution | None
    wall: float
    samples: int
    model_points: int
    status: str


def _timed(fn: Callable[[], Solution], samples: Callable[[Solution], int]) -> _Entry:
    t0 = time.perf_counter()
    try:
        sol = fn()
    except AdpkitError as exc:  # a refusal is reported as a result of the comparison
        return _Entry(None, time.perf_counter() - t0, 0, 0, f"error: {type(exc).__name__}")
    wall = time.perf_counter() - t0
    points = int(sol.stats.get("model_points", 0))
    return _Entry(sol, wall, samples(sol), points, sol.status.name)


def _methods(problem: str, system: DiscreteTimeSystem, cost: QuadraticCost, half: float,
             c: Config, rng: np.random.Generator) -> dict[str, _Entry]:
    """Run every method on one problem (model-free ones draw from ``rng``)."""
    n, m = system.n_states, system.n_inputs
    X = grid_mesh(-half, half, c.mesh_per_axis, n)
    linear = problem == "ex1"
    lin = PolynomialBasis(n, (1,))
    V_basis, A_basis = ((QuadraticBasis(n), lin) if linear
                        else (PolynomialBasis.even(n, 6), PolynomialBasis.odd(n, 5)))
    L_basis = lin if linear else PolynomialBasis.odd(n, 5)
    Q_basis = QuadraticBasis(n + m) if linear else u_quadratic_basis((2, 4), n, m)
    K0 = np.array([[-0.5, -1.4]]) if linear else np.zeros((m, n))  # u0 = [0.5, 1.4] x (S0-06)
    W_A0 = np.zeros((A_basis.n_features, m))
    W_A0[:n] = -K0.T
    # the box of the pointwise actor solves: +-3 x the region on the nonlinear plants (the
    # degree-6 critics are unbounded below outside it, HDPOptions.u_bounds); the default
    # (+-4 max |x| of the states solved at) on the linear one, whose data leave [-1, 1]^2
    ub = None if linear else (-3.0 * half, 3.0 * half)
    data: dict[str, Any] = {"rng": rng, "exploration": Exploration(state_scale=half),
                            "throw": False}
    if not linear:
        data["max_iter"] = c.lqr_max_iter
    probe = Exploration(state_scale=half, probe_std=c.adhdp_probe_std if not linear else 1.0)
    online_probe = Exploration(state_scale=half, probe_std=c.adhdp_probe_std if not linear
                               else 1.0, reset_every=10)

    def n_samples(sol: Solution) -> int:
        return int(getattr(sol, "n_samples", sol.stats.get("n_samples", 0)))

    def regulator() -> Solution:
        reg = OnlineRegulator(system, cost, PolynomialBasis.even(n, 6), PolynomialBasis.odd(n, 5),
                              options=OnlineRegulatorOptions(
                                  j=15, cond_warn=math.inf, reset_low=-half, reset_high=half,
                                  on_divergence="freeze"))
        x0 = rng.uniform(-half, half, n)
        return reg.run(x0, c.regulator_steps, rng, W_A0=initial_actor_weights(-K0[0], 12),
                       record=False, throw=False)

    q_data: dict[str, Any] = data | {"exploration": Exploration(state_scale=half, probe_std=1.0)}
    runs: dict[str, tuple[Callable[[], Solution], Callable[[Solution], int]]] = {
        "value_iteration": (lambda: value_iteration(system, cost, method="data", **data),
                            n_samples),
        "policy_iteration": (lambda: policy_iteration(system, cost, K0, method="data", **data),
                             n_samples),
        "q_learning": (lambda: q_learning(system, cost, K0, **q_data), n_samples),
        "hdp": (lambda: hdp(system, cost, V_basis, A_basis, X, u_bounds=ub, n_grid=c.n_grid,
                            throw=False),
                n_samples),
        "dhp": (lambda: dhp(system, cost, L_basis, A_basis, X, u_bounds=ub, throw=False),
                n_samples),
        "dhp_online": (lambda: dhp_online(system, cost, L_basis, A_basis, rng=rng,
                                          state_scale=half, u_bounds=ub, throw=False,
                                          max_iter=1000 if linear else c.online_periods),
                       n_samples),
        "gdhp": (lambda: gdhp(system, cost, V_basis, A_basis, X, beta=c.gdhp_beta, u_bounds=ub,
                              n_grid=c.n_grid, throw=False), n_samples),
        "adhdp": (lambda: adhdp(system, cost, Q_basis, A_basis, rng=rng, throw=False,
                                n_samples=c.adhdp_samples if not linear else None,
                                exploration=probe, u_bounds=ub, n_grid=0), n_samples),
        "adhdp_online": (lambda: adhdp(system, cost, Q_basis, A_basis, mode="online", rng=rng,
                                       W_A0=W_A0, exploration=online_probe, u_bounds=ub,
                                       n_grid=0, throw=False,
                                       max_iter=30 if linear else c.online_periods),
                         n_samples),
        "online_regulator": (regulator, lambda sol: int(sol.n_iter)),
    }
    return {name: _timed(*runs[name]) for name in METHODS}


def _cost(system: DiscreteTimeSystem, entry: _Entry, x0s: np.ndarray, c: Config,
          cost: QuadraticCost) -> float:
    """Mean accumulated cost of the entry's policy (inf if it has none or diverges)."""
    if entry.solution is None:
        return math.inf
    try:
        tr = simulate(system, entry.solution.policy, x0s, c.cost_horizon, cost)
    except AdpkitError:
        return math.inf
    J = float(tr.require_costs()[1].mean())
    return J if math.isfinite(J) else math.inf


def _P_error(entry: _Entry, P_ref: np.ndarray) -> float:
    sol = entry.solution
    if sol is None:
        return math.inf
    P = getattr(sol, "P", None)
    if P is None and isinstance(sol, HDPSolution):
        P = quadratic_P(sol.critic_basis, sol.W_V)  # HDP with a quadratic critic
    if P is None:
        return math.nan
    return float(np.linalg.norm(P - P_ref) / np.linalg.norm(P_ref))


def run(config: Config, rng: np.random.Generator) -> Result:
    c = config
    cost = QuadraticCost(np.eye(2), 1.0)
    plants = {"ex1": (online_example1(), 1.0), "ex2": (DierksOfflineNonlinear(),
                                                      c.ex2_half_width),
              "pend": (c.pendulum, c.pendulum_half_width)}
    metrics: dict[str, float] = {}
    arrays: dict[str, np.ndarray] = {}
    notes: list[str] = []
    for prob, (system, half) in plants.items():
        entries = _methods(prob, system, cost, half, c, rng)
        x0s = rng.uniform(-half, half, (c.n_cost_states, 2))
        J = {name: _cost(system, e, x0s, c, cost) for name, e in entries.items()}
        if prob == "ex1":
            sol = dare(system.A, system.B, cost.Q, cost.R)  # type: ignore[attr-defined]
            J_ref = float(np.einsum("bi,ij,bj->b", x0s, sol.P, x0s).mean())
            for name in LQR_FORMS:
                metrics[f"ex1_{name}_P_error"] = _P_error(entries[name], sol.P)
            notes.append(f"ex1 reference: DARE, mean x0^T P* x0 = {J_ref:.6g} over "
                         f"{c.n_cost_states} states in [-1, 1]^2.")
        else:
            hdp_sol = entries["hdp"].solution
            U0 = (simulate(system, hdp_sol.policy, x0s, c.cost_horizon).inputs
                  if hdp_sol is not None else np.zeros((c.cost_horizon, len(x0s), 1)))
            J_opt_each, grad = dt_optimal_costs(system, cost, x0s, c.cost_horizon, U0)
            J_opt = float(J_opt_each.mean())
            metrics[f"{prob}_nlp_max_gradient"] = grad
            metrics[f"{prob}_hdp_gap_to_nlp"] = J["hdp"] / J_opt - 1.0
            J_ref = J["hdp"] if prob == "ex2" else J_opt
            metrics[f"{prob}_min_gap_to_nlp"] = min(
                (v / J_opt - 1.0 for v in J.values() if math.isfinite(v)), default=math.nan)
        gaps = []
        for name, e in entries.items():
            gap = J[name] / J_ref - 1.0 if math.isfinite(J[name]) else math.inf
            gaps.append(gap)
            metrics[f"{prob}_{name}_gap"] = gap
            metrics[f"{prob}_{name}_iterations"] = float(
                e.solution.n_iter if e.solution is not None else 0)
            metrics[f"{prob}_{name}_samples"] = float(e.samples)
            metrics[f"{prob}_{name}_model_points"] = float(e.model_points)
            metrics[f"{prob}_{name}_wall_s"] = e.wall
            metrics[f"{prob}_{name}_success"] = float(e.status == "SUCCESS")
            if e.status != "SUCCESS":
                msg = e.solution.message[:160] if e.solution is not None else ""
                notes.append(f"{prob} {name}: status {e.status}. {msg}")
        arrays[f"{prob}_gaps"] = np.array(gaps)
        arrays[f"{prob}_wall_s"] = np.array([entries[nm].wall for nm in METHODS])
        arrays[f"{prob}_samples"] = np.array([entries[nm].samples for nm in METHODS], float)
        arrays[f"{prob}_model_points"] = np.array([entries[nm].model_points for nm in METHODS],
                                                  float)
    notes += [
        "Gaps: ex1 J / (mean x0^T P* x0) - 1 (DARE); ex2 J / J_HDP - 1 (HDP with the known f, g, "
        "as issue 13 asks; its own distance to the direct-NLP optimum is ex2_hdp_gap_to_nlp); "
        "pend J / J_NLP - 1 (the direct NLP over the same states and horizon). A gap below 0 "
        "means cheaper than the reference (possible for ex2 only, where it is not an optimum).",
        "value_iteration, policy_iteration and q_learning fit a quadratic V (or Q) and a linear "
        "policy from data; on the nonlinear plants that is the best such fit, not the optimum.",
        "Wall times are measured on the machine that ran the experiment (loaded or not) and are "
        "not checked.",
        f"dhp_online and adhdp_online (per-sample critics) on the nonlinear plants are stopped "
        f"at {c.online_periods} periods: their weights fluctuate with each period's data at the "
        "approximation error's level, so the relative tolerance 1e-11 is never met (MAX_ITER). "
        "dhp_online measures the plant and evaluates the model (Jacobians, the actor's (D2)), "
        "so it reports both counts.",
    ]
    return Result(metrics=metrics, arrays=arrays, notes=notes)


def plot(result: Result) -> dict:
    from adpkit.plots import pyplot

    plt = pyplot()
    a = result.arrays
    x = np.arange(len(METHODS))
    w = 0.27
    colors = ("tab:blue", "tab:orange", "tab:green")
    fig, ax = plt.subplots(figsize=(11, 4.8), layout="constrained")
    for j, prob in enumerate(PROBLEMS):
        g = a[f"{prob}_gaps"]
        shown = np.where(np.isfinite(g), np.maximum(np.abs(g), 1e-16), 0.0)
        ax.bar(x + (j - 1) * w, shown, w, color=colors[j], label=PROBLEM_TITLES[prob])
        below = np.isfinite(g) & (g < -1e-9)  # beyond rounding (ex. 2's reference is HDP)
        ax.plot(x[below] + (j - 1) * w, shown[below], "v", color="k", ms=4,
                label="below the reference (< -1e-9)" if j == 0 else None)
        for i in np.flatnonzero(g == 0.0):
            ax.text(x[i] + (j - 1) * w, 2e-16, "reference", rotation=90, ha="center",
                    va="bottom", fontsize=7)
        for i in np.flatnonzero(~np.isfinite(g)):
            ax.text(x[i] + (j - 1) * w, 2e-16, "failed", rotation=90, ha="center",
                    va="bottom", fontsize=7)
    ax.set_yscale("log")
    ax.set_ylim(1e-16, 10.0)
    ax.set_xticks(x, METHODS, rotation=30, ha="right", fontsize=8)
    ax.set_xlabel("method [-]")
    ax.set_ylabel("|J / J_ref - 1| [-]")
    ax.grid(alpha=0.3, axis="y")
    ax.legend(fontsize=7, loc="upper left")
    ax.set_title("Cost gap of every DT method (floor 1e-16: rounding)")
    figs = {"cost_gaps": fig}
    fig, (a0, a1) = plt.subplots(2, 1, figsize=(11, 7), sharex=True, layout="constrained")
    for j, prob in enumerate(PROBLEMS):
        a0.bar(x + (j - 1) * w, a[f"{prob}_wall_s"], w, color=colors[j],
               label=PROBLEM_TITLES[prob])
        work = np.maximum(a[f"{prob}_samples"], a[f"{prob}_model_points"])
        a1.bar(x + (j - 1) * w, np.maximum(work, 0.5), w, color=colors[j])
    a0.set_yscale("log")
    a0.set_ylabel("wall time [s]")
    a0.legend(fontsize=8)
    a1.set_yscale("log")
    a1.set_ylabel("transitions or model evaluations [-]")
    a1.set_xticks(x, METHODS, rotation=30, ha="right", fontsize=8)
    a1.set_xlabel("method [-]")
    for ax in (a0, a1):
        ax.grid(alpha=0.3, axis="y")
    fig.suptitle("Work of every DT method: wall time on the machine that ran it;\nplant "
                 "transitions measured (data methods) or model evaluations (mesh methods)")
    figs["work"] = fig
    return figs


def checks(config: Config) -> list[Check]:
    out = [
        Check(f"ex1_{name}_P_error", 0.0, DARE_TOL, "le", basis="oracle",
              source="DARE (adpkit.oracles.dare); issue 13: the quadratic-critic forms reach "
              "the DARE to 1e-6 (noise-free data and an exactly representable V/Q make every "
              "method's iteration the Riccati value or policy iteration, which converges to the "
              "DARE solution; the stopping rule is 1e-11 relative, far below)")
        for name in LQR_FORMS
    ]
    out += [
        Check(f"ex2_{name}_gap", 0.0, NONLINEAR_TOL, "abs", basis="baseline",
              source="baseline: HDP with the known f, g on the same mesh (Al-Tamimi et al. "
              "2008); issue 13: DHP and ADHDP reach HDP's closed-loop cost on offline example 2 "
              "to 1 % (GDHP, which interpolates between the two, to the same bound)")
        for name in ("dhp", "gdhp", "adhdp")
    ]
    for prob in ("ex2", "pend"):
        out += [
            Check(f"{prob}_nlp_max_gradient", 0.0, 1e-6, "le", basis="oracle",
                  source="the NLP oracle's own convergence (as dierks2009_offline_hdp_nonlinear):"
                  " max |dJ/du| <= 1e-6 bounds its cost error by |grad|^2 / (2 lambda_min), "
                  "lambda_min >= 2 R near the optimum: <= 1e-9"),
            Check(f"{prob}_min_gap_to_nlp", 0.0, 1e-8, "ge", basis="oracle",
                  source="the direct NLP is the exact optimum of the same finite-horizon "
                  "problem, so no policy may cost less (1e-8: above the NLP's cost error "
                  "bound 1e-9 from its gradient check)"),
        ]
    out += [
        Check(f"pend_{name}_gap", 0.0, NONLINEAR_TOL, "abs", basis="oracle",
              source="direct NLP optimum (dt_optimal_costs); the 1 % of issue 13's nonlinear "
              "criterion carried over to the pendulum for the mesh methods with the known model")
        for name in ("hdp", "dhp", "gdhp")
    ]
    return out


EXPERIMENT = register(Experiment(
    name="adp_family_comparison",
    description="Every DT ADP method (VI, PI, Q-learning, HDP, DHP, GDHP, ADHDP, online "
    "regulator) on example 1, example 2 and a damped pendulum: cost gap, iterations, samples, "
    "wall time",
    config_type=Config, run=run, plot=plot, checks=checks,
    quick={"mesh_per_axis": 7, "n_cost_states": 8, "adhdp_samples": 150,
           "regulator_steps": 100, "cost_horizon": 30, "lqr_max_iter": 10,
           "online_periods": 3, "n_grid": 0},
    source="adpkit issue 13 (comparison of the DT ADP family); methods: Bradtke, Ydstie & Barto "
    "1994; Al-Tamimi, Lewis & Abu-Khalaf, IEEE TSMC-B 38(4) 2008; Werbos 1992; Prokhorov & "
    "Wunsch, IEEE TNN 8(5) 1997; Si & Wang, IEEE TNN 12(2) 2001; Dierks & Jagannathan, IEEE "
    "TNNLS 23(7) 2012; plants: seed-spec S0-06 example 1, S0-05b example 2",
    published=(),
    gaps=tuple(
        Gap(f"{prob}_{name}_gap", {"ex1": "DARE (adpkit.oracles.dare): J / x0^T P* x0 - 1",
                                   "ex2": "HDP with the known f, g (the issue's reference; "
                                          "its distance to the direct NLP is "
                                          "ex2_hdp_gap_to_nlp)",
                                   "pend": "direct NLP (scipy L-BFGS, adjoint gradient) over "
                                           "the same states and horizon"}[prob])
        for prob in PROBLEMS for name in METHODS
    ) + (Gap("ex2_hdp_gap_to_nlp", "direct NLP (scipy L-BFGS, adjoint gradient)"),),
))
