"""Offline HDP on an identified NN model, linear example 1 (S0-05a; Dierks, Thumati &
Jagannathan, Neural Networks 22 (2009) 851-860, Figs. 2-3).

x_{k+1} = A x_k + B u_k, A = [[0.3, -0.8], [0.8, 1.8]], B = [0, -1]^T, Q = I, R = 1.
1. Identification (S0-03): the NN identifier (5)-(9) learns x_{k+1} from short exploratory
   episodes; g_hat (11) is its input Jacobian.
2. HDP (S0-05, eqs. 13-19) with the 15-term even critic and 12-term odd actor on the mesh of
   [-0.5, 0.5]^2, using only the identifier (x_hat_{k+1} and g_hat).
3. The same HDP with the true A, B (Al-Tamimi et al. 2008) as the exact reference (Tier C1).
Reported: identification error, |W_A[:2] - K_dare| (Tier B3, +-0.02), |W_V[:3] - p_dare|, and
the NN policy's cost against the DARE cost from a set of initial states.
"""

from __future__ import annotations

import functools
from dataclasses import dataclass
from typing import Any, Literal

import numpy as np

from adpkit.bases import PolynomialBasis, QuadraticBasis
from adpkit.costs.quadratic import QuadraticCost
from adpkit.learners.identifier import IdentifierFit, IdentifierOptions, NNIdentifier
from adpkit.mesh import grid_mesh
from adpkit.oracles.riccati import dare, dt_policy_cost
from adpkit.reproductions.base import Check, Experiment, Gap, Published, Result, register
from adpkit.simulate import linear_policy, simulate
from adpkit.solvers.hdp import HDPOptions, HDPSolution, hdp
from adpkit.systems.base import DiscreteTimeSystem
from adpkit.systems.jagannathan import offline_example1


@dataclass(frozen=True)
class Config:
    """Parameters. UNKNOWN in the spec (defaults not in the source): the identifier size,
    activation, input-weight scale, C_s, lambda_0, the exploration data, the number of passes,
    the mesh density (21 x 21), the minimization box (``hdp.u_bounds``), and x0 of Fig. 3
    ((1, 1), S0-05a). ``identifier`` holds the tuning-law options (alpha_s, beta_s: decoded;
    C_s, lambda_0: UNKNOWN, library defaults), ``hdp`` the HDP options.

    n_hidden = 100 and input_scale = 0.03 come from the conditioning analysis in
    :mod:`adpkit.learners.identifier`: the LMS rule (8) leaves a model slope bias ~ scale^2
    (K_error 0.018 at 30 units, scale 0.3), and many small-scale units keep the linear
    directions fast. ``identifier_method="lstsq"`` replaces the LMS passes by one batch least
    squares of w_s (not the paper's method); it needs a full-rank feature matrix, which the
    100 units at scale 0.03 do not give (rank 82 of 101; use e.g. ``n_hidden=30,
    input_scale=0.1`` with it)."""

    n_hidden: int = 100
    input_scale: float = 0.03
    identifier_method: Literal["lms", "lstsq"] = "lms"
    activation: Literal["tanh", "sigmoid"] = "tanh"
    identifier: IdentifierOptions = IdentifierOptions()
    n_episodes: int = 400
    episode_length: int = 5
    explore_x_range: float = 0.5
    explore_u_noise: float = 1.0
    explore_gain: tuple[float, float] = (0.5, 1.4)
    n_epochs: int = 200
    mesh_per_axis: int = 21
    region_half_width: float = 0.5
    hdp: HDPOptions = HDPOptions(u_bounds=(-1.5, 1.5))
    x0: tuple[float, float] = (1.0, 1.0)
    n_steps: int = 30
    n_cost_states: int = 20
    cost_horizon: int = 100


def mesh(half: float, per_axis: int) -> np.ndarray:
    """The (per_axis^2, 2) training mesh of [-half, half]^2."""
    return grid_mesh(-half, half, per_axis, 2)


def exploration_data(
    system: DiscreteTimeSystem, config: Config, rng: np.random.Generator
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Short episodes x0 ~ U[-r, r]^2, u = gain x + U[-noise, noise] (batched over episodes)."""
    c = config
    E, T = int(c.n_episodes), int(c.episode_length)
    x = rng.uniform(-c.explore_x_range, c.explore_x_range, (E, 2))
    gain = np.asarray(c.explore_gain, float)
    X, U, Xn = np.empty((E, T, 2)), np.empty((E, T, 1)), np.empty((E, T, 2))
    for k in range(T):
        u = (x @ gain)[:, None] + rng.uniform(-c.explore_u_noise, c.explore_u_noise, (E, 1))
        X[:, k], U[:, k] = x, u
        x = system.step(x, u)
        Xn[:, k] = x
    return X.reshape(-1, 2), U.reshape(-1, 1), Xn.reshape(-1, 2)


def identify(
    system: DiscreteTimeSystem, config: Config, rng: np.random.Generator
) -> tuple[NNIdentifier, IdentifierFit, np.ndarray, np.ndarray, np.ndarray]:
    """Identifier + fit on exploration data; returns (identifier, fit, X, U, Xn)."""
    c = config
    ident = NNIdentifier.random(
        2, 1, rng, n_hidden=c.n_hidden, scale=c.input_scale, activation=c.activation,
        options=c.identifier,
    )
    X, U, Xn = exploration_data(system, config, rng)
    lms = c.identifier_method == "lms"
    fit = ident.fit(X, U, Xn, n_epochs=c.n_epochs if lms else 1, method=c.identifier_method)
    return ident, fit, X, U, Xn


@dataclass(frozen=True, eq=False)
class BothModels:
    """HDP on the identified model and on the known dynamics, on the same mesh (S0-05a/b)."""

    mesh: np.ndarray
    fit: IdentifierFit
    n_samples: int
    g_hat: np.ndarray
    identified: HDPSolution
    known: HDPSolution
    cost_states: np.ndarray
    #: the exploration data (X, U, X_next) the identifier was trained on (for baselines)
    data: tuple[np.ndarray, np.ndarray, np.ndarray]


def hdp_on_both_models(
    system: DiscreteTimeSystem, cost: QuadraticCost, c: Config, rng: np.random.Generator
) -> BothModels:
    """Identify ``system`` from exploration data, run HDP (15-term even critic, 12-term odd
    actor) on the identified and on the true model, and draw the cost-evaluation states."""
    critic, actor = PolynomialBasis.even(2, 6), PolynomialBasis.odd(2, 5)
    Xm = mesh(c.region_half_width, c.mesh_per_axis)
    ident, fit, X, U, Xn = identify(system, c, rng)
    g_hat = ident.g_hat(fit.state, Xm, np.zeros((len(Xm), 1)))
    res_id = hdp(fit.model(), cost, critic, actor, Xm, options=c.hdp)
    res_kn = hdp(system, cost, critic, actor, Xm, options=c.hdp)
    x0s = rng.uniform(-c.region_half_width, c.region_half_width, (c.n_cost_states, 2))
    return BothModels(Xm, fit, len(X), g_hat, res_id, res_kn, x0s, (X, U, Xn))


# --- tolerances derived from seed-spec B3 (+-0.02 on the gain) -------------------------------
#: seed-spec B3: the identified-model HDP's linear actor weights within 0.02 of the DARE gain
B3_TOL = 0.02
#: the fraction of seeds on which a check of a random (identifier-dependent) result must hold
PASS_RATE = 0.9


def _dare_gain(A: np.ndarray, B: np.ndarray) -> np.ndarray:
    return dare(A, B, np.eye(A.shape[0]), np.eye(B.shape[1])).K[0]


@functools.lru_cache(maxsize=8)
def input_matrix_tolerance(A: tuple, B: tuple, gain_tol: float = B3_TOL) -> float:
    """The max-abs error of the input matrix B (Q = I, R = 1) that moves the DARE gain by at
    most ``gain_tol`` (max-abs), to first order: gain_tol / ||dK/dB||_inf, with the Jacobian
    dK/dB by central differences. A g_hat within it gives a certainty-equivalent gain within
    B3's tolerance (the identified A adds its own error)."""
    A_, B_ = np.asarray(A, float), np.asarray(B, float)
    h = 1e-6
    J = np.zeros((A_.shape[0], B_.size))
    for j in range(B_.size):
        e = np.zeros(B_.size)
        e[j] = h
        d = e.reshape(B_.shape)
        J[:, j] = (_dare_gain(A_, B_ + d) - _dare_gain(A_, B_ - d)) / (2 * h)
    return float(gain_tol / np.max(np.abs(J).sum(axis=1)))


@functools.lru_cache(maxsize=8)
def gain_box_cost_bound(A: tuple, B: tuple, gain_tol: float = B3_TOL, n: int = 21) -> float:
    """The largest cost ratio x0^T P_K x0 / x0^T P* x0 over every x0 and every linear gain K
    within ``gain_tol`` (max-abs, a box) of the DARE gain (Q = I, R = 1): max over a
    ``n`` x ``n`` grid of the box of lambda_max(P*^-1 P_K), P_K the discrete Lyapunov cost of
    K. A policy whose cost ratio exceeds it is worse than every gain B3 accepts."""
    A_, B_ = np.asarray(A, float), np.asarray(B, float)
    sol = dare(A_, B_, np.eye(2), np.eye(1))
    P_inv = np.linalg.inv(sol.P)
    worst = 1.0
    grid = np.linspace(-gain_tol, gain_tol, n)
    for d1 in grid:
        for d2 in grid:
            K = sol.K + np.array([[d1, d2]])
            P_K = dt_policy_cost(A_, B_, np.eye(2), np.eye(1), K)
            worst = max(worst, float(np.max(np.linalg.eigvals(P_inv @ P_K).real)))
    return worst


def run(config: Config, rng: np.random.Generator) -> Result:
    c = config
    system = offline_example1()
    cost = QuadraticCost(np.eye(2), 1.0)
    sol = dare(system.A, system.B, cost.Q, cost.R)
    p_dare = QuadraticBasis(2).weights_from_P(sol.P)
    K_dare = -sol.K[0]  # u = K_dare x (magnitudes of S0-05a)
    b = hdp_on_both_models(system, cost, c, rng)
    fit, T, g_hat, res_id, res_true, x0s = (b.fit, b.n_samples, b.g_hat, b.identified,
                                            b.known, b.cost_states)
    J_nn = simulate(system, res_id.policy, x0s, c.cost_horizon, cost)
    J_dare = simulate(system, linear_policy(sol.K), x0s, c.cost_horizon, cost)
    x0 = np.asarray(c.x0, float)
    tr_nn = simulate(system, res_id.policy, x0, c.n_steps)
    tr_dare = simulate(system, linear_policy(sol.K), x0, c.n_steps)

    metrics = {
        "ident_error_first100": float(fit.error_norm[:100].mean()),
        "lambda_final": float(fit.state.lam),
        "ident_error_final": float(fit.error_norm[-T:].mean()),
        "ident_error_ratio": float(fit.error_norm[-T:].mean() / fit.error_norm[:100].mean()),
        "g_hat_error": float(np.max(np.abs(g_hat - system.B))),
        "K_error": float(np.max(np.abs(res_id.W_A[:2, 0] - K_dare))),
        "p_error": float(np.max(np.abs(res_id.W_V[:3] - p_dare))),
        "W_A1": float(res_id.W_A[0, 0]),
        "W_A2": float(res_id.W_A[1, 0]),
        "hdp_converged": float(res_id.converged),
        "hdp_iterations": float(res_id.n_iter),
        "cost_nn": float(J_nn.require_costs()[1].mean()),
        "cost_dare": float(J_dare.require_costs()[1].mean()),
        "cost_ratio": float(J_nn.require_costs()[1].mean() / J_dare.require_costs()[1].mean()),
        "known_K_error": float(np.max(np.abs(res_true.W_A[:2, 0] - K_dare))),
        "known_p_error": float(np.max(np.abs(res_true.W_V[:3] - p_dare))),
        "known_higher_order_max": float(
            max(np.max(np.abs(res_true.W_V[3:])), np.max(np.abs(res_true.W_A[2:])))
        ),
        # added for issue 10: the DARE oracle against the printed numbers (A3, S0-05a) and its
        # own error; the identified critic's higher-order weights (reported)
        "dare_K1_abs": float(abs(K_dare[0])),
        "dare_K2_abs": float(abs(K_dare[1])),
        "dare_P11": float(sol.P[0, 0]),
        "dare_P12": float(sol.P[0, 1]),
        "dare_P22": float(sol.P[1, 1]),
        "dare_spectral_radius": float(np.max(np.abs(sol.closed_loop_eigenvalues))),
        "dare_relative_residual": float(sol.relative_residual),
        "higher_order_max": float(
            max(np.max(np.abs(res_id.W_V[3:])), np.max(np.abs(res_id.W_A[2:])))
        ),
    }
    notes = [
        f"Identifier: {c.n_hidden} {c.activation} units, input weights and biases "
        f"U[-{c.input_scale}, {c.input_scale}], C_s = {c.identifier.C_s}, lambda_0 = "
        f"{c.identifier.lambda0} are UNKNOWN "
        "in the spec (defaults not in the source; chosen by the conditioning analysis of "
        "adpkit.learners.identifier: the LMS slope bias grows like scale^2); alpha_s = "
        f"{c.identifier.alpha_s}, beta_s = {c.identifier.beta_s} (decoded values 0.09, 0.0027, "
        "S0-03). Training: "
        + ("the paper's LMS rule (8)-(9)." if c.identifier_method == "lms" else
           "batch least squares of w_s (identifier_method='lstsq', NOT the paper's rule)."),
        f"Exploration data (not in the source): {c.n_episodes} episodes of {c.episode_length} "
        f"steps from U[-{c.explore_x_range}, {c.explore_x_range}]^2 with u = "
        f"{list(c.explore_gain)} x + U[-{c.explore_u_noise}, {c.explore_u_noise}] (example 1 is "
        f"open-loop unstable), {c.n_epochs} passes of the tuning laws (8)-(9).",
        f"Mesh {c.mesh_per_axis}x{c.mesh_per_axis} on [-0.5, 0.5]^2 (density UNKNOWN), bounded "
        f"minimization box u in {c.hdp.u_bounds} (III note 3), x0 = {list(c.x0)} for Fig. 3 "
        "(UNKNOWN; default of S0-05a).",
        f"DARE gain K = {np.round(K_dare, 6).tolist()}; identified-model HDP gives "
        f"{np.round(res_id.W_A[:2, 0], 4).tolist()} ({res_id.message}).",
        "Fig. 2 of the source settles within about 50 steps; here the error over the first "
        "pass does not settle (the data are short episodes restarted from random states, not "
        "one trajectory), it falls over the passes of the tuning laws (right panel).",
    ]
    arrays = {
        "x_tilde": fit.x_tilde[: min(T, 300)],
        "error_norm": fit.error_norm,
        "traj_nn": tr_nn.states,
        "traj_dare": tr_dare.states,
        "W_V_history": res_id.W_V_history,
        "W_A_history": res_id.W_A_history[:, :, 0],
        "W_V_history_known": res_true.W_V_history,
        "W_A_history_known": res_true.W_A_history[:, :, 0],
        "p_dare": p_dare,
        "K_dare": K_dare,
        "epoch_error": fit.error_norm[: len(fit.error_norm) // T * T].reshape(-1, T).mean(1),
        "W_V": res_id.W_V,
        "W_A": res_id.W_A[:, 0],
    }
    return Result(metrics=metrics, arrays=arrays, notes=notes)


def identification_figure(result: Result, title: str) -> Any:
    """Fig. 2 style: the identification error over the first pass (DT steps) and the mean
    ||x_tilde|| of every pass over the data (markers, log axis)."""
    from adpkit.plots import line_styles, plot_dt, pyplot

    plt = pyplot()
    a = result.arrays
    fig, (ax, ax2) = plt.subplots(1, 2, figsize=(11, 4))
    k = np.arange(1, len(a["x_tilde"]) + 1)
    for j, st in enumerate(line_styles(2)):
        plot_dt(ax, k, a["x_tilde"][:, j], label=f"x{j + 1} - x_hat{j + 1}", color=st["color"])
    ax.set_xlabel("sample k of the first pass [step]")
    ax.set_ylabel("identification error x - x_hat [-]")
    ax.set_title(title, fontsize=10)
    ax.legend(fontsize=8)
    ax.grid(alpha=0.3)
    e = a["epoch_error"]
    plot_dt(ax2, np.arange(1, len(e) + 1), e, label="mean over the pass", color="C3")
    ax2.set_yscale("log")
    ax2.set_xlabel("pass over the exploration data [-]")
    ax2.set_ylabel("mean ||x - x_hat|| [-]")
    ax2.set_title("tuning laws (8)-(9): error per pass", fontsize=10)
    ax2.grid(alpha=0.3, which="both")
    ax2.legend(fontsize=8)
    fig.tight_layout()
    return fig


def weights_figure(result: Result, known: str, identified: str, p_ref: np.ndarray,
                   K_ref: np.ndarray, ref_label: str, title: str) -> Any:
    """The quadratic critic weights and the linear actor weights of both HDP runs against
    their reference (dashed), each iteration a marker; below, |weight - reference| and the
    largest higher-order weight on a log axis."""
    from matplotlib.ticker import MaxNLocator

    from adpkit.plots import REFERENCE_STYLE, line_styles, pyplot

    plt = pyplot()
    a = result.arrays
    critic = PolynomialBasis.even(2, 6).feature_names
    actor = PolynomialBasis.odd(2, 5).feature_names
    fig, axs = plt.subplots(2, 2, figsize=(12, 6.5), sharex="col",
                            gridspec_kw={"height_ratios": [2, 1.2]})
    runs = (("known", known, "o", 5), ("identified", identified, "x", 5))
    for col, (kind, names, n_main, ref) in enumerate((("V", critic, 3, p_ref),
                                                      ("A", actor, 2, K_ref))):
        top, low = axs[0, col], axs[1, col]
        styles = line_styles(n_main)
        for run, suffix, marker, ms in runs:
            W = a[f"W_{kind}_history{suffix}"]
            i = np.arange(len(W))
            for j in range(n_main):
                top.plot(i, W[:, j], marker=marker, ms=ms, ls="", color=styles[j]["color"],
                         mfc="none", label=f"{names[j]} ({run} model)")
                low.semilogy(i, np.maximum(np.abs(W[:, j] - ref[j]), 1e-17), marker=marker,
                             ms=ms - 1, ls="", color=styles[j]["color"], mfc="none")
            low.semilogy(i, np.maximum(np.max(np.abs(W[:, n_main:]), axis=1), 1e-17),
                         marker=marker, ms=ms - 1, ls="", color="0.45", mfc="none",
                         label=f"max |higher-order| ({len(names) - n_main} weights, {run})")
        for j in range(n_main):
            top.axhline(ref[j], **(REFERENCE_STYLE | {"label": ref_label if j == 0 else None}))
        top.grid(alpha=0.3)
        low.grid(alpha=0.3, which="both")
        low.set_ylim(1e-17, None)
        low.set_xlabel("HDP iteration i [-]")
        low.xaxis.set_major_locator(MaxNLocator(integer=True))
        low.legend(fontsize=7)
        top.legend(fontsize=7, ncol=2)
    axs[0, 0].set_title("critic W_V: quadratic weights", fontsize=10)
    axs[0, 0].set_ylabel("critic weight [-]")
    axs[1, 0].set_ylabel("|W_V - reference| [-]")
    axs[0, 1].set_title("actor W_A: linear weights (u = W_A^T sigma(x))", fontsize=10)
    axs[0, 1].set_ylabel("actor weight [-]")
    axs[1, 1].set_ylabel("|W_A - reference| [-]")
    fig.suptitle(title, fontsize=11)
    fig.tight_layout()
    return fig


def trajectory_figure(result: Result, reference: str, other: str, ref_label: str,
                      other_label: str, title: str) -> Any:
    """Phase plot x2 against x1 of two DT closed loops (markers; the reference dashed)."""
    from adpkit.plots import REFERENCE_STYLE, pyplot

    plt = pyplot()
    a = result.arrays
    fig, ax = plt.subplots(figsize=(5.5, 5))
    R, X = a[reference], a[other]
    ax.plot(R[:, 0], R[:, 1], **(REFERENCE_STYLE | {"label": ref_label}))
    ax.plot(R[:, 0], R[:, 1], "s", ms=6, mfc="none", color="k", zorder=4)
    ax.plot(X[:, 0], X[:, 1], "o", ms=3.5, color="C1", label=other_label)
    ax.set_xlabel("x1 [-]")
    ax.set_ylabel("x2 [-]")
    ax.set_title(title, fontsize=10)
    ax.legend(fontsize=8)
    ax.grid(alpha=0.3)
    fig.tight_layout()
    return fig


def plot(result: Result) -> dict:
    a = result.arrays
    return {
        "fig2_identification_error": identification_figure(
            result, "Fig. 2: identification error, first pass over the exploration data"),
        "fig3_phase_plot": trajectory_figure(
            result, "traj_dare", "traj_nn", "DARE closed loop (exact)",
            "NN policy (identified-model HDP)",
            "Fig. 3: phase plot from x0, DARE vs NN policy (DT samples)"),
        "hdp_weights": weights_figure(
            result, "_known", "", a["p_dare"], a["K_dare"], "DARE (exact)",
            "Example 1: HDP weights on the known and on the identified model (dashed: DARE)"),
    }


_SPEC = "seed-spec section VI"
_B3 = ("seed-spec B3: identifier + HDP reach the DARE gain within +-0.02 (slide Fig. 3 "
       "overlays DARE and NN)")
_SEEDS = ("judged over seeds: the identifier's data and weights are random (quick 3 seeds, "
          "full 20); must hold on >= 90 % of them")
_C1 = (f"{_SPEC} C1 (1e-8): with the true A, B the 15/12 polynomial bases contain the DARE "
       "solution exactly, HDP stops at relative change 1e-11 and the DARE oracle's residual is "
       "~1e-16 (dare_relative_residual)")


def _plant() -> tuple[tuple, tuple]:
    s = offline_example1()
    return tuple(map(tuple, s.A)), tuple(map(tuple, s.B))


def checks(config: Config) -> list[Check]:
    A, B = _plant()
    g_tol = input_matrix_tolerance(A, B)
    cost_bound = gain_box_cost_bound(A, B)

    return [
        Check("dare_K1_abs", 0.690966, 1e-6, "abs", basis="precision",
              source=f"{_SPEC} A3: 0.690966 printed to 6 decimals; A3's 1e-6"),
        Check("dare_K2_abs", 1.340499, 1e-6, "abs", basis="precision",
              source=f"{_SPEC} A3: 1.340499 printed to 6 decimals; A3's 1e-6"),
        Check("dare_K1_abs", 0.691, 5e-4, "abs", basis="precision",
              source="slide 29 (S0-05a) prints u = [0.691, 1.3405] x: 3 decimals, half a unit"),
        Check("dare_K2_abs", 1.3405, 5e-5, "abs", basis="precision",
              source="slide 29 (S0-05a): 1.3405, 4 decimals, half a unit"),
        Check("dare_P11", 1.733707, 5e-7, "abs", basis="precision",
              source="seed-spec S0-05a: P11 = 1.733707 printed to 6 decimals, half a unit"),
        Check("dare_P12", 0.761247, 5e-7, "abs", basis="precision",
              source="seed-spec S0-05a: P12 = 0.761247 printed to 6 decimals, half a unit"),
        Check("dare_P22", 4.242634, 5e-7, "abs", basis="precision",
              source="seed-spec S0-05a: P22 = 4.242634 printed to 6 decimals, half a unit"),
        Check("dare_spectral_radius", 0.4744, 5e-5, "abs", basis="precision",
              source="seed-spec S0-05a: DARE closed-loop spectral radius 0.4744 (4 decimals)"),
        Check("dare_relative_residual", 0.0, 1e-12, "le", basis="oracle",
              source="the oracle's own error: relative DARE residual at double precision "
              "(~1e-16 expected; 1e-12 leaves 4 digits), far below the 1e-8 of C1"),
        Check("K_error", 0.0, B3_TOL, "le", source=f"{_B3}; {_SEEDS}",
              pass_rate=PASS_RATE),
        Check("cost_ratio", gain_box_cost_bound(A, B), 0.0, "le",
              source=f"B3 in cost terms: {cost_bound:.6f} = the largest cost ratio over every "
              "x0 of any linear gain within B3's +-0.02 box around the DARE gain (max of "
              "lambda_max(P*^-1 P_K) on a 21x21 grid of the box); the NN policy (with its "
              f"higher-order terms) must cost no more; {_SEEDS}",
              pass_rate=PASS_RATE),
        Check("cost_ratio", 1.0, 1e-12, "ge", basis="theory",
              source="the DARE policy is optimal: no policy costs less from the same x0 (the "
              "100-step truncation changes the ratio by ~rho^200, rounding by ~1e-15)"),
        Check("g_hat_error", g_tol, 0.0, "le",
              source=f"theory: {g_tol:.4f} = the max-abs error of B that moves the DARE gain "
              "by B3's 0.02 (first-order DARE sensitivity, 0.02 / ||dK/dB||_inf); g_hat "
              f"(eq. 11) must stay inside it; {_SEEDS}",
              pass_rate=PASS_RATE),
        Check("ident_error_ratio", 1.0, 0.0, "le",
              source="theory: the tuning laws (8)-(9) make the Lyapunov function (10) "
              "decrease, so the identification error decreases (S0-03; mean of the last pass "
              f"over the first 100 updates <= 1); {_SEEDS}",
              pass_rate=PASS_RATE),
        Check("known_K_error", 0.0, 1e-8, "abs", basis="oracle", source=_C1),
        Check("known_p_error", 0.0, 1e-8, "abs", basis="oracle", source=_C1),
        Check("known_higher_order_max", 0.0, 1e-8, "le", basis="oracle",
              source=f"{_C1}: the exact answer has no higher-order terms"),
    ]


EXPERIMENT = register(Experiment(
    name="dierks2009_offline_hdp_linear",
    description="Offline HDP on an NN-identified model, linear example 1 (S0-05a, Figs. 2-3)",
    config_type=Config, run=run, plot=plot, checks=checks,
    quick={"n_epochs": 40, "mesh_per_axis": 15},
    source="Dierks, Thumati & Jagannathan, Neural Networks 22 (2009) 851-860, example 1, Figs. "
    "2-3; Jagannathan CDC 2011 deck 000, slides 22-30 (S0-03 to S0-05a)",
    published=(
        Published("DARE gain u = K x", "[0.691, 1.3405]", "slide 29 (S0-05a)", "dare_K1_abs"),
        Published("DARE gain |K2|", "1.3405", "slide 29 (S0-05a)", "dare_K2_abs"),
        Published("DARE gain (verified)", "[0.690966, 1.340499]", "seed-spec A3",
                  "dare_K1_abs"),
        Published("DARE P11", "1.733707", "seed-spec S0-05a", "dare_P11"),
        Published("DARE closed-loop spectral radius", "0.4744", "seed-spec S0-05a",
                  "dare_spectral_radius"),
        Published("NN action weights vs DARE gain", "overlaid in the phase plot (Fig. 3)",
                  "slide Fig. 3 (seed-spec B3: +-0.02)", "K_error"),
        Published("state identification error", "settles within about 50 steps (Fig. 2)",
                  "slide Fig. 2 (S0-05a)", "ident_error_ratio"),
        Published("identifier rates alpha_s, beta_s", "0.09, 0.0027", "slides 17-20 (S0-03)",
                  ""),
    ),
    gaps=(
        Gap("K_error", "DARE gain (scipy.linalg.solve_discrete_are): max |W_A[:2] - K_dare|"),
        Gap("p_error", "DARE: max |W_V[:3] - [P11, 2 P12, P22]|"),
        Gap("cost_ratio", "DARE policy's cost from the same 20 initial states (the exact "
            "optimum)"),
        Gap("known_K_error", "DARE gain, HDP with the true A, B (C1)"),
        Gap("known_p_error", "DARE, HDP with the true A, B (C1)"),
    ),
    pass_rate_seeds=(3, 20),
))
