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
from typing import Any

import numpy as np

from adpkit.bases import PolynomialBasis, QuadraticBasis
from adpkit.costs.quadratic import QuadraticCost
from adpkit.oracles.riccati import dare
from adpkit.reproductions.base import Check, Experiment, Gap, Published, Result, register
from adpkit.reproductions.dierks2009_offline_hdp_linear import (
    PASS_RATE,
    gain_box_cost_bound,
    hdp_on_both_models,
    identification_figure,
    input_matrix_tolerance,
    mesh,
    trajectory_figure,
    weights_figure,
)
from adpkit.reproductions.dierks2009_offline_hdp_linear import Config as LinearConfig
from adpkit.simulate import linear_policy, simulate
from adpkit.solvers.hdp import hdp
from adpkit.systems.base import DiscreteTimeSystem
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


def dt_optimal_costs(system: DiscreteTimeSystem, cost: QuadraticCost, x0s: np.ndarray,
                     horizon: int, U0: np.ndarray) -> tuple[np.ndarray, float]:
    """The exact optimal costs sum_{k < horizon} x^T Q x + u^T R u from each initial state
    (no terminal cost, as :func:`adpkit.simulate.simulate` accumulates them): a direct NLP by
    single shooting over the controls of all states at once (the problems are separable),
    L-BFGS with the exact gradient by the adjoint recursion, started from ``U0`` (horizon, B,
    m). Returns (costs (B,), max |gradient| at the answer)."""
    from scipy.optimize import minimize

    Bn, n = x0s.shape
    m = U0.shape[-1]
    Q, R = cost.Q, cost.R

    def rollout(z: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        U = z.reshape(horizon, Bn, m)
        X = np.empty((horizon + 1, Bn, n))
        X[0] = x0s
        for k in range(horizon):
            X[k + 1] = system.step(X[k], U[k])
        return X, U

    def objective(z: np.ndarray) -> tuple[float, np.ndarray]:
        X, U = rollout(z)
        J = float(np.einsum("kbi,ij,kbj->", X[:-1], Q, X[:-1])
                  + np.einsum("kbi,ij,kbj->", U, R, U))
        lam, G = np.zeros((Bn, n)), np.empty_like(U)
        for k in range(horizon - 1, -1, -1):
            Fx, Fu = system.dynamics_jacobian(X[k], U[k])
            G[k] = 2.0 * U[k] @ R + np.einsum("bi,bij->bj", lam, Fu)
            lam = 2.0 * X[k] @ Q + np.einsum("bi,bij->bj", lam, Fx)
        return J, G.ravel()

    res = minimize(objective, np.asarray(U0, float).ravel(), jac=True, method="L-BFGS-B",
                   options={"maxiter": 5000, "gtol": 1e-12, "ftol": 1e-16, "maxcor": 30})
    X, U = rollout(res.x)
    costs = (np.einsum("kbi,ij,kbj->b", X[:-1], Q, X[:-1])
             + np.einsum("kbi,ij,kbj->b", U, R, U))
    return costs, float(np.max(np.abs(objective(res.x)[1])))


def least_squares_linear_model(X: np.ndarray, U: np.ndarray, Xn: np.ndarray
                               ) -> tuple[np.ndarray, np.ndarray]:
    """x+ ~ A x + B u fitted by least squares to the exploration data (the fair linear
    baseline: the same data the NN identifier is trained on)."""
    theta = np.linalg.lstsq(np.hstack([X, U]), Xn, rcond=None)[0]
    n = X.shape[1]
    return theta[:n].T, theta[n:].T


def central_difference_linearization(system: DierksOfflineNonlinear, h: float = 1e-5
                                     ) -> tuple[np.ndarray, np.ndarray]:
    """dF/dx and dF/du at (0, 0) by central differences of ``system.step`` (independent of
    the hand-written A_LIN and of the system's analytic Jacobian)."""
    x0, u0 = np.zeros(2), np.zeros(1)
    A = np.column_stack([(system.step(x0 + h * e, u0) - system.step(x0 - h * e, u0)) / (2 * h)
                         for e in np.eye(2)])
    B = ((system.step(x0, u0 + h) - system.step(x0, u0 - h)) / (2 * h))[:, None]
    return A, B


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
    # added for issue 10 (no random numbers are drawn below, so the metrics above stay):
    # the same known-dynamics HDP on half the region (the order of the quadratic part's
    # deviation from the linearization), the exact DT optimum from the same initial states
    # (direct NLP), the baselines (LQR of the true linearization; least-squares linear model
    # from the same exploration data + DARE) and the linearization by central differences
    half = hdp(system, cost, PolynomialBasis.even(2, 6), PolynomialBasis.odd(2, 5),
               mesh(c.region_half_width / 2, c.mesh_per_axis), options=c.hdp)
    J_opt, nlp_grad = dt_optimal_costs(system, cost, x0s, c.cost_horizon, J_kn.inputs)
    A_ls, B_ls = least_squares_linear_model(*b.data)
    ls = dare(A_ls, B_ls, cost.Q, cost.R)
    J_ls = simulate(system, linear_policy(ls.K), x0s, c.cost_horizon, cost)
    J_lq = simulate(system, linear_policy(lin.K), x0s, c.cost_horizon, cost)
    cost_opt = float(J_opt.mean())
    cost_ls = float(J_ls.require_costs()[1].mean())
    cost_lq = float(J_lq.require_costs()[1].mean())
    A_fd, B_fd = central_difference_linearization(system)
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
        "known_p_lin_error_half": float(np.max(np.abs(half.W_V[:3] - p_lin))),
        "known_K_lin_error_half": float(np.max(np.abs(half.W_A[:2, 0] - K_lin))),
        "cost_optimal": cost_opt,
        "nlp_max_gradient": nlp_grad,
        "cost_gap_known": cost_kn / cost_opt - 1.0,
        "cost_gap_identified": cost_id / cost_opt - 1.0,
        "cost_lqr_linearization": cost_lq,
        "cost_ls_model_lqr": cost_ls,
        "cost_identified_vs_ls_baseline": cost_id / cost_ls,
        "cost_known_vs_lqr_linearization": cost_kn / cost_lq,
        "lin_P11": float(lin.P[0, 0]),
        "lin_P12": float(lin.P[0, 1]),
        "lin_P22": float(lin.P[1, 1]),
        "lin_K1": float(K_lin[0]),
        "lin_K2": float(K_lin[1]),
        "a_lin_fd_error": float(max(np.max(np.abs(A_fd - A_LIN)),
                                    np.max(np.abs(B_fd - np.array([[0.0], [1.0]]))))),
    }
    metrics["known_p_lin_order"] = float(np.log2(
        metrics["known_p_lin_error"] / metrics["known_p_lin_error_half"]))
    metrics["known_K_lin_order"] = float(np.log2(
        metrics["known_K_lin_error"] / metrics["known_K_lin_error_half"]))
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
        "Exact optimum: a direct NLP over the same 20 initial states and "
        f"{c.cost_horizon} steps (single shooting, L-BFGS with the adjoint gradient, started "
        f"from the known-dynamics HDP controls; max |gradient| {nlp_grad:.1e}). Known-dynamics "
        f"HDP is {metrics['cost_gap_known']:.1e} above it, the identified-model policy "
        f"{metrics['cost_gap_identified']:.2e}.",
        "Fair baseline from the same exploration data: a least-squares linear model "
        f"[A B] + DARE costs {cost_ls / cost_id:.6f} times the identified-model HDP (the "
        f"identifier's {c.n_hidden} {c.activation} units at input scale {c.input_scale:g} are "
        "nearly linear on the data, so "
        "the NN model brings no gain over a linear fit here; its policy is limited by the "
        "information in the model, not by HDP, which is within "
        f"{metrics['cost_gap_known']:.0e} of the optimum with the true f, g).",
        f"The LQR of the true linearization costs {cost_lq / cost_kn - 1:.2e} more than the "
        "known-dynamics HDP; the deviation of the HDP's quadratic weights from the "
        f"linearized DARE shrinks with the region at order {metrics['known_p_lin_order']:.2f} "
        "(theory 6: the eighth-order terms of V* projected on the degree <= 6 basis).",
    ]
    arrays = {
        "traj_identified": tr_id.states, "traj_known": tr_kn.states,
        "u_identified": tr_id.inputs[:, 0], "u_known": tr_kn.inputs[:, 0],
        "W_V_history_identified": res_id.W_V_history, "W_V_history_known": res_kn.W_V_history,
        "W_A_identified": res_id.W_A[:, 0], "W_A_known": res_kn.W_A[:, 0],
        "W_A_history_identified": res_id.W_A_history[:, :, 0],
        "W_A_history_known": res_kn.W_A_history[:, :, 0],
        "p_lin": p_lin, "K_lin": K_lin,
        "x_tilde": fit.x_tilde[: min(T, 300)],
        "epoch_error": fit.error_norm[: len(fit.error_norm) // T * T].reshape(-1, T).mean(1),
        "traj_lqr_linearization": simulate(system, linear_policy(lin.K), x0,
                                           c.n_steps).states,
    }
    return Result(metrics=metrics, arrays=arrays, notes=notes)


def _series_figure(result: Result, keys: tuple[str, ...], labels: tuple[str, ...],
                   ylabels: tuple[str, ...], title: str) -> Any:
    """Closed-loop DT series of the policies (markers: DT samples)."""
    from adpkit.plots import line_styles, plot_dt, pyplot

    plt = pyplot()
    a = result.arrays
    columns = len(ylabels)
    fig, axs = plt.subplots(1, columns, figsize=(5 * columns, 4), squeeze=False)
    markers = ("o", "x", "s")
    styles = line_styles(len(keys))
    for j, ax in enumerate(axs[0]):
        for key, lab, mk, st in zip(keys, labels, markers, styles, strict=False):
            y = a[key] if a[key].ndim == 1 else a[key][:, j]
            plot_dt(ax, np.arange(len(y)), y, label=lab, marker=mk, mfc="none",
                    color=st["color"])
        ax.set_xlabel("k [step]")
        ax.set_ylabel(ylabels[j])
        ax.grid(alpha=0.3)
        ax.legend(fontsize=8)
    fig.suptitle(title)
    fig.tight_layout()
    return fig


def plot(result: Result) -> dict:
    a = result.arrays
    return {
        "states": _series_figure(
            result, ("traj_known", "traj_identified", "traj_lqr_linearization"),
            ("HDP, known dynamics", "HDP, identified model", "LQR of the linearization"),
            ("x1 [-]", "x2 [-]"), "Example 2: closed-loop states (DT samples)"),
        "control": _series_figure(
            result, ("u_known", "u_identified"),
            ("HDP, known dynamics", "HDP, identified model"),
            ("u [-]",), "Example 2: control (DT samples)"),
        "value_weights": weights_figure(
            result, "_known", "_identified", a["p_lin"], a["K_lin"],
            "linearized DARE (exact at x = 0 only)",
            "Example 2: HDP weights, known vs identified model (dashed: DARE of the "
            "linearization)"),
        "identification_error": identification_figure(
            result, "Example 2: identification error, first pass over the data"),
        "phase_plot": trajectory_figure(
            result, "traj_known", "traj_identified", "HDP, known dynamics",
            "HDP, identified model", "Example 2: phase plot from x0 (DT samples)"),
    }


_SEEDS = ("judged over seeds: the exploration data, the identifier and the cost states are "
          "random (quick 3 seeds, full 20); must hold on >= 90 % of them")
_LIN = "seed-spec S0-05b: DARE of the linearization A = [[0, -0.5], [-0.9, 0]], g = [0, 1]"


def checks(config: Config) -> list[Check]:
    A = tuple(map(tuple, A_LIN))
    B = ((0.0,), (1.0,))
    g_tol = input_matrix_tolerance(A, B)
    cost_resolution = gain_box_cost_bound(A, B) - 1.0

    order = ("theory: V* minus its projection is O(|x|^8) (V* even and analytic, basis of "
             "even degree <= 6), so the quadratic/linear weights deviate from the "
             "linearization by O(r^6) on [-r, r]^2; log2 of the error ratio between r = 0.5 "
             "and r = 0.25 must be 6 within 1 (pre-asymptotic terms are O(r^2) relative at "
             "r = 0.5; replaces |error| <= 5e-3, a chosen bound)")
    return [
        Check("a_lin_fd_error", 0.0, 1e-8, "le", basis="theory",
              source="the module's A_LIN (and g) against central differences of the map at 0 "
              "(h = 1e-5: truncation h^2/6 max|third derivative| ~ 2e-11, rounding eps/h ~ "
              "2e-11)"),
        Check("lin_P11", 1.4678, 5e-5, "abs", basis="precision",
              source=f"{_LIN}: P11 = 1.4678 printed to 4 decimals, half a unit"),
        Check("lin_P12", 0.0, 5e-5, "abs", basis="precision",
              source=f"{_LIN}: P printed as diag(1.4678, 1.3669), 4 decimals"),
        Check("lin_P22", 1.3669, 5e-5, "abs", basis="precision",
              source=f"{_LIN}: P22 = 1.3669 printed to 4 decimals, half a unit"),
        Check("lin_K1", 0.5198, 5e-5, "abs", basis="precision",
              source=f"{_LIN}: u = 0.5198 x1 printed to 4 decimals, half a unit"),
        Check("lin_K2", 0.0, 5e-5, "abs", basis="precision",
              source=f"{_LIN}: u = 0.5198 x1 has no x2 term (4 decimals)"),
        Check("known_p_lin_order", 6.0, 1.0, "abs", basis="theory", source=order),
        Check("known_K_lin_order", 6.0, 1.0, "abs", basis="theory", source=order),
        Check("nlp_max_gradient", 0.0, 1e-6, "le", basis="oracle",
              source="the NLP oracle's own convergence: max |dJ/du| <= 1e-6 over the 100 x 20 "
              "controls bounds its cost error by |grad|^2 / (2 lambda_min(Hessian)), "
              "lambda_min >= 2 R near the optimum: <= 1e-9, below the gaps it measures"),
        Check("cost_known_vs_lqr_linearization", 1.0, 0.0, "le",
              source="baseline: HDP with the true f, g (Al-Tamimi 2008) costs no more than the "
              f"LQR of the true linearization from the same initial states; {_SEEDS}",
              pass_rate=PASS_RATE),
        Check("cost_identified_vs_ls_baseline", 1.0, cost_resolution, "le",
              source="baseline (the strongest fair one, from the same exploration data): the "
              "identified-model HDP costs no more than a least-squares linear model + DARE, "
              f"within {cost_resolution:.2e} = B3's cost resolution (the largest cost excess "
              "of a gain within B3's +-0.02 box on the linearization: B3 treats such gains as "
              f"a match); {_SEEDS}", pass_rate=PASS_RATE),
        Check("g_hat_error", g_tol, 0.0, "le",
              source=f"theory: {g_tol:.4f} = the max-abs error of g that moves the "
              "linearization's DARE gain by B3's 0.02 (first-order DARE sensitivity, B3 "
              f"carried over from example 1); {_SEEDS}",
              pass_rate=PASS_RATE),
        Check("ident_error_ratio", 1.0, 0.0, "le",
              source="theory: the tuning laws (8)-(9) make the Lyapunov function (10) "
              f"decrease, so the identification error decreases (S0-03); {_SEEDS}",
              pass_rate=PASS_RATE),
    ]


EXPERIMENT = register(Experiment(
    name="dierks2009_offline_hdp_nonlinear",
    description="Offline HDP on an NN-identified model vs known dynamics, example 2 (S0-05b)",
    config_type=Config, run=run, plot=plot, checks=checks,
    quick={"n_epochs": 40, "mesh_per_axis": 15},
    source="Dierks, Thumati & Jagannathan, Neural Networks 22 (2009) 851-860, example 2 "
    "(Figs. 4-7, not described in the spec); HDP with known dynamics: Al-Tamimi, Lewis & "
    "Abu-Khalaf, IEEE TSMC-B 38(4) 2008; Jagannathan CDC 2011 deck 000, slides 22-30 (S0-05b)",
    published=(
        Published("DARE of the linearization, P", "diag(1.4678, 1.3669)", "seed-spec S0-05b",
                  "lin_P11"),
        Published("DARE of the linearization, gain", "u = 0.5198 x1", "seed-spec S0-05b",
                  "lin_K1"),
        Published("closed-loop results of example 2", "Figs. 4-7 (not described in the "
                  "spec; no numbers)", "source, Figs. 4-7", ""),
    ),
    gaps=(
        Gap("cost_gap_identified", "exact DT optimum from the same 20 initial states (direct "
            "NLP, scipy L-BFGS with the adjoint gradient): cost / optimum - 1"),
        Gap("cost_gap_known", "exact DT optimum (direct NLP): HDP with the true f, g"),
        Gap("known_p_lin_error", "DARE of the linearization (exact at x = 0 only): max "
            "|W_V[:3] - p_lin|, known dynamics"),
        Gap("identified_K_lin_error", "DARE gain of the linearization (exact at x = 0 "
            "only), identified model"),
    ),
    pass_rate_seeds=(3, 20),
))
