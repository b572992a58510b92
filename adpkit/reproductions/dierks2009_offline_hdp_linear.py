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

from dataclasses import dataclass
from typing import Literal

import numpy as np

from adpkit.bases import PolynomialBasis, QuadraticBasis
from adpkit.costs.quadratic import QuadraticCost
from adpkit.learners.identifier import IdentifierFit, IdentifierOptions, NNIdentifier
from adpkit.mesh import grid_mesh
from adpkit.oracles.riccati import dare
from adpkit.reproductions.base import Check, Experiment, Result, register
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


def hdp_on_both_models(
    system: DiscreteTimeSystem, cost: QuadraticCost, c: Config, rng: np.random.Generator
) -> BothModels:
    """Identify ``system`` from exploration data, run HDP (15-term even critic, 12-term odd
    actor) on the identified and on the true model, and draw the cost-evaluation states."""
    critic, actor = PolynomialBasis.even(2, 6), PolynomialBasis.odd(2, 5)
    Xm = mesh(c.region_half_width, c.mesh_per_axis)
    ident, fit, X, _, _ = identify(system, c, rng)
    g_hat = ident.g_hat(fit.state, Xm, np.zeros((len(Xm), 1)))
    res_id = hdp(fit.model(), cost, critic, actor, Xm, options=c.hdp)
    res_kn = hdp(system, cost, critic, actor, Xm, options=c.hdp)
    x0s = rng.uniform(-c.region_half_width, c.region_half_width, (c.n_cost_states, 2))
    return BothModels(Xm, fit, len(X), g_hat, res_id, res_kn, x0s)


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
    ]
    arrays = {
        "x_tilde": fit.x_tilde[: min(T, 300)],
        "error_norm": fit.error_norm,
        "traj_nn": tr_nn.states,
        "traj_dare": tr_dare.states,
        "W_V_history": res_id.W_V_history,
        "W_A_history": res_id.W_A_history[:, :, 0],
        "W_V": res_id.W_V,
        "W_A": res_id.W_A[:, 0],
    }
    return Result(metrics=metrics, arrays=arrays, notes=notes)


def plot(result: Result) -> dict:
    from adpkit.plots import phase_plot, pyplot

    plt = pyplot()
    a = result.arrays
    fig2, ax = plt.subplots(figsize=(6, 4))
    k = np.arange(1, len(a["x_tilde"]) + 1)
    ax.plot(k, a["x_tilde"][:, 0], label="x1 error")
    ax.plot(k, a["x_tilde"][:, 1], label="x2 error")
    ax.set_xlabel("k (first pass of the identifier over the data)")
    ax.set_ylabel("state identification error")
    ax.set_title("Fig. 2: identification error (episodes of the exploration data)")
    ax.legend()
    ax.grid(alpha=0.3)
    fig3 = phase_plot({"DARE closed loop": a["traj_dare"],
                       "NN (identified-model HDP)": a["traj_nn"]},
                      title="Fig. 3: phase plot, DARE vs NN policy")
    return {"fig2_identification_error": fig2, "fig3_phase_plot": fig3}


def checks(config: Config) -> list[Check]:
    return [
        Check("K_error", 0.0, 0.02, "abs", source="seed-spec B3 (identifier + HDP -> DARE gain)"),
        Check("known_K_error", 0.0, 1e-8, "abs", source="seed-spec C1"),
        Check("known_p_error", 0.0, 1e-8, "abs", source="seed-spec C1"),
        Check("known_higher_order_max", 0.0, 1e-8, "le", source="seed-spec C1"),
        Check("ident_error_ratio", 0.2, 0.0, "le",
              source="identification error decreases (S0-03); factor 5 is a chosen bound"),
        Check("g_hat_error", 0.1, 0.0, "le", source="S0-04, g_hat ~ g; bound chosen, see tests"),
        Check("cost_ratio", 1.01, 0.0, "le",
              source="NN policy cost within 1% of the DARE cost (B3 gain tolerance implies it)"),
    ]


EXPERIMENT = register(Experiment(
    name="dierks2009_offline_hdp_linear",
    description="Offline HDP on an NN-identified model, linear example 1 (S0-05a, Figs. 2-3)",
    config_type=Config, run=run, plot=plot, checks=checks,
    quick={"n_epochs": 40, "mesh_per_axis": 15},
))
