"""Finite-horizon H-infinity (HJI) control of the RTAC benchmark by NN least squares (S1-06, S1-08).

xdot = f(x) + g(x) u + k(x) d (Bupp-Bernstein-Coppola, eps = 0.2), z^T z = x1^2 + 0.1 x2^2 +
0.1 x3^2 + 0.1 x4^2 + ||u||^2_q (||u||_q the tanh cost W(u) of S1-09 when |u| <= 2), gamma = 10.
The HJI weight ODE uses ghat ghat^T = 1/4 g R^{-1} g^T - 1/(4 gamma^2) k k^T (unconstrained) or the
saturated Hamiltonian (|u| <= 2); feedback u(x, t) and worst disturbance d(x, t). Closed loop with
the disturbance d(t): states, control and the attenuation ratio
int_0^t z^T z / int_0^t d^T d against t, which must stay below gamma^2 (Figs. 9-12, 21-24).

Checks (issue 10): the attenuation below gamma^2 (the dissipation inequality of the HJI
solution from x0 = 0); the HJI residual of the NN value against that of the game Riccati value
x^T P(t) x of the linearization (baseline, same held-out states); and, as an exact check of
the HJI weight ODE with ghat ghat^T, the same solver on the linearization with the quadratic
basis against the game Riccati DE (to 1e-8, like C2). |u| <= 2 is not a check: the tanh
feedback meets it by construction (``u_bound_margin`` stays a metric).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy.integrate import cumulative_trapezoid

from adpkit.bases import PolynomialBasis, QuadraticBasis
from adpkit.costs import QuadraticCost, TanhSaturatedCost
from adpkit.mesh import grid_mesh
from adpkit.oracles.finite_horizon import riccati_de
from adpkit.reproductions.base import Check, Experiment, Gap, Published, Result, register
from adpkit.reproductions.cheng2007_chained import (
    held_out_states,
    relative_residual,
    riccati_value_residual,
)
from adpkit.simulate import simulate_ct
from adpkit.solvers.finite_horizon import FiniteHorizonOptions, solve_finite_horizon
from adpkit.systems.linear import ContinuousLinearSystem
from adpkit.systems.rtac import RTAC

#: options of the exact (linearized) check: tight, as the C2 check of cheng2007_linear
EXACT_SOLVER = FiniteHorizonOptions(method="DOP853", rtol=1e-12, atol=1e-12)


@dataclass(frozen=True)
class Config:
    """eps = 0.2, gamma = 10, |u| <= 2 and the z weights are DECODED (S1-08). UNKNOWN, with
    defaults not in the source: tf = 100 (time axis); x0 = 0 (so the ratio is the L2 gain
    of the run); d(t) = d_amplitude sin(t) exp(-t) with amplitude 5 (literature, unverified);
    basis: all monomials of degrees 2 and 4 (45 terms, literature, unverified); mesh:
    mesh_per_axis^4 grid on [-mesh_half_width, mesh_half_width]^4 (0.5: on [-1, 1]^4 the ODE
    escapes in backward time near t = 91). solver: the weight-ODE options."""

    eps: float = 0.2
    gamma: float = 10.0
    u_bound: float = 2.0
    t_final: float = 100.0
    x0: tuple[float, float, float, float] = (0.0, 0.0, 0.0, 0.0)
    d_amplitude: float = 5.0
    mesh_half_width: float = 0.5
    mesh_per_axis: int = 7
    n_samples: int = 2001
    solver: FiniteHorizonOptions = FiniteHorizonOptions()


def _closed_loop(res, system, cost, config, d_of):  # type: ignore[no-untyped-def]
    traj = simulate_ct(system, res.policy, np.array(config.x0, float), config.t_final, cost,
                       n_samples=config.n_samples, disturbance=d_of)
    zz = cost.stage(traj.states, traj.inputs)
    dd = np.array([float(np.sum(np.asarray(d_of(t)) ** 2)) for t in traj.t])
    Z, D = cumulative_trapezoid(zz, traj.t, initial=0.0), cumulative_trapezoid(dd, traj.t,
                                                                               initial=0.0)
    ratio = np.where(D > 1e-12, Z / np.maximum(D, 1e-300), 0.0)
    return traj, ratio


def run(config: Config, rng: np.random.Generator) -> Result:
    system = RTAC(eps=config.eps)
    Q = np.diag([1.0, 0.1, 0.1, 0.1])
    basis = PolynomialBasis(4, (2, 4))
    mesh = grid_mesh(-config.mesh_half_width, config.mesh_half_width, config.mesh_per_axis, 4)

    def d_of(t: float) -> np.ndarray:
        return np.array([config.d_amplitude * np.sin(t) * np.exp(-t)])

    A, B, E = system.linearization()
    game = riccati_de(A, B, Q, np.eye(1), config.t_final, E=E, gamma=config.gamma)
    w_game = QuadraticBasis(4).weights_from_P(game(0.0))  # same order as degree 2 of `basis`
    metrics: dict[str, float] = {}
    arrays: dict[str, np.ndarray] = {}
    # exact check of the HJI weight ODE: the linearization with the quadratic basis is the game
    # Riccati DE (any mesh of rank 10; 3^4 grid on [-1, 1]^4)
    lin = solve_finite_horizon(ContinuousLinearSystem(A, B, E), QuadraticCost(Q, np.eye(1)),
                               QuadraticBasis(4), grid_mesh(-1.0, 1.0, 3, 4), config.t_final,
                               gamma=config.gamma, options=EXACT_SOLVER)
    w_lin_ref = np.stack([QuadraticBasis(4).weights_from_P(P) for P in game(lin.t)])
    metrics["lin_weight_error_max"] = float(np.max(np.abs(lin.weights - w_lin_ref)))
    arrays.update({"lin_t": lin.t, "lin_weights": lin.weights, "lin_weights_game": w_lin_ref})
    for tag, cost in (("unc", QuadraticCost(Q, np.eye(1))),
                      ("con", TanhSaturatedCost(Q, np.eye(1), [config.u_bound]))):
        res = solve_finite_horizon(system, cost, basis, mesh, config.t_final, gamma=config.gamma,
                                   options=config.solver)
        traj, ratio = _closed_loop(res, system, cost, config, d_of)
        V_held, t_held = held_out_states(res, config.solver)
        rel_game = relative_residual(
            riccati_value_residual(system, cost, A, B, game, E=E, gamma=config.gamma), cost,
            V_held, t_held)
        metrics[f"{tag}_hjb_residual_relative_game_riccati"] = rel_game
        metrics[f"{tag}_hjb_residual_ratio_to_game_riccati"] = float(
            res.stats["hjb_residual_relative"] / rel_game)
        late = traj.t >= 1.0
        metrics.update({
            f"{tag}_attenuation_max": float(np.max(ratio[late])),
            f"{tag}_attenuation_final": float(ratio[-1]),
            f"{tag}_max_abs_u": float(np.max(np.abs(traj.inputs))),
            f"{tag}_max_abs_state": float(np.max(np.abs(traj.states))),
            f"{tag}_hjb_residual_relative": res.stats["hjb_residual_relative"],
            f"{tag}_quadratic_weights_rel_diff_game_riccati": float(
                np.linalg.norm(res.weights[0, :10] - w_game) / np.linalg.norm(w_game)),
            f"{tag}_solve_seconds": res.stats["solve_seconds"],
        })
        x_probe = np.array([0.2, 0.0, -0.2, 0.1])
        arrays.update({f"{tag}_t": res.t, f"{tag}_weights": res.weights,
                       f"{tag}_traj_t": traj.t, f"{tag}_states": traj.states,
                       f"{tag}_inputs": traj.inputs, f"{tag}_ratio": ratio,
                       f"{tag}_worst_d_probe": np.stack(
                           [res.disturbance(x_probe, float(t)) for t in res.t])})
    metrics["u_bound_margin"] = config.u_bound - metrics["con_max_abs_u"]
    notes = [
        f"x0 = {config.x0}, d(t) = {config.d_amplitude} sin(t) exp(-t), the 45-term basis, the "
        f"{config.mesh_per_axis}^4 mesh on [-{config.mesh_half_width}, "
        f"{config.mesh_half_width}]^4 and tf = {config.t_final} are UNKNOWN in the spec "
        "(defaults not in the source); the slide's attenuation values (about 16 "
        "unconstrained, 10 constrained) come from an unknown x0 and d(t) and are not checked",
        "quadratic_weights_rel_diff_game_riccati compares the degree-2 weights at t0 with the "
        "game Riccati DE of the linearization (same gamma): a consistency figure, no check",
        "HJI residual on the solver's held-out states, relative to rms h^T h: NN "
        f"{metrics['unc_hjb_residual_relative']:.3g} (unconstrained), "
        f"{metrics['con_hjb_residual_relative']:.3g} (|u| <= {config.u_bound:g}); the game "
        "Riccati value of the linearization "
        f"{metrics['unc_hjb_residual_relative_game_riccati']:.3g} and "
        f"{metrics['con_hjb_residual_relative_game_riccati']:.3g} (baseline)",
        "exact check: the HJI weight ODE on the linearization with the quadratic basis equals "
        f"the game Riccati DE to {metrics['lin_weight_error_max']:.2g}",
    ]
    return Result(metrics=metrics, arrays=arrays, notes=notes)


def plot(result: Result) -> dict:
    from adpkit.plots import REFERENCE_STYLE, line_styles, match_with_error, pyplot

    plt = pyplot()
    a = result.arrays
    figs = {}
    names = QuadraticBasis(4).feature_names
    figs["hji_ode_vs_game_riccati"] = match_with_error(
        a["lin_t"], a["lin_weights"], a["lin_weights_game"], names, xlabel="t [-]",
        ylabel="weight [-]", reference_label="game Riccati DE",
        title="HJI weight ODE on the linearization vs the game Riccati DE")
    figs["hji_ode_vs_game_riccati"].axes[1].set_ylim(bottom=1e-16)  # both exactly 0 at tf
    for tag, nums, title in (("unc", (9, 10, 11, 12), "unconstrained"),
                             ("con", (21, 22, 23, 24), "|u| <= 2")):
        t = a[f"{tag}_traj_t"]
        X = a[f"{tag}_states"]
        for num, key, cols, labels, what in (
            (nums[0], f"fig{nums[0]}_{tag}_positions", [0, 2], ["r", "theta"], "r, theta"),
            (nums[1], f"fig{nums[1]}_{tag}_velocities", [1, 3], ["r'", "theta'"], "velocities"),
        ):
            fig, ax = plt.subplots(figsize=(6, 4))
            for j, label, st in zip(cols, labels, line_styles(2), strict=True):
                ax.plot(t, X[:, j], label=label, **st)
            ax.set(title=f"Fig. {num}: {what} ({title})", xlabel="t [-]",
                   ylabel=f"{what} [-]")
            ax.legend(fontsize=8)
            ax.grid(alpha=0.3)
            fig.tight_layout()
            figs[key] = fig
        fig, ax = plt.subplots(figsize=(6, 4))
        ax.plot(t, a[f"{tag}_inputs"][:, 0], label="u")
        if tag == "con":
            for sgn in (1.0, -1.0):
                ax.axhline(2.0 * sgn, **(REFERENCE_STYLE | {"label": "|u| <= 2" if sgn > 0
                                                            else None}))
        ax.set(title=f"Fig. {nums[2]}: control ({title})", xlabel="t [-]", ylabel="u [-]")
        ax.legend(fontsize=8)
        ax.grid(alpha=0.3)
        fig.tight_layout()
        figs[f"fig{nums[2]}_{tag}_control"] = fig
        fig, ax = plt.subplots(figsize=(6, 4))
        ax.plot(t, a[f"{tag}_ratio"], label="int z'z / int d'd")
        ax.axhline(100.0, **(REFERENCE_STYLE | {"label": "gamma^2"}))
        ax.set_yscale("log")
        ax.set(title=f"Fig. {nums[3]}: attenuation ({title})", xlabel="t [-]",
               ylabel="attenuation ratio [-]")
        ax.legend(fontsize=8)
        ax.grid(alpha=0.3, which="both")
        fig.tight_layout()
        figs[f"fig{nums[3]}_{tag}_attenuation"] = fig
    return figs


def checks(config: Config) -> list[Check]:
    g2 = config.gamma**2
    dissipation = ("S1-06/S1-08: the HJI solution V >= 0 with V(x, tf) = 0 gives int z'z <= "
                   "gamma^2 int d'd from x0 = 0 (dissipation inequality); gamma = 10 DECODED")
    return [
        Check("unc_attenuation_max", g2, 0.0, "le", basis="theory", source=dissipation),
        Check("con_attenuation_max", g2, 0.0, "le", basis="theory", source=dissipation),
        Check("lin_weight_error_max", 0.0, 1e-8, "abs", basis="oracle",
              source="the HJI weight ODE with the quadratic basis on the linearization is the "
                     "game Riccati DE (S1-06 ghat ghat^T); both integrated by DOP853 at rtol = "
                     "atol = 1e-12, so 1e-8 as tier C2"),
        Check("unc_hjb_residual_ratio_to_game_riccati", 1.0, 0.0, "le", basis="baseline",
              source="NN HJI residual on the solver's held-out states and times no larger than "
                     "that of the game Riccati value x^T P(t) x of the linearization (in the "
                     "basis's span), computed in the run"),
        Check("con_hjb_residual_ratio_to_game_riccati", 1.0, 0.0, "le", basis="baseline",
              source="as unconstrained, with the tanh W(u) and |u| <= 2 in both Hamiltonians"),
    ]


EXPERIMENT = register(Experiment(
    name="cheng2007_rtac_hinf",
    description="S1-08 RTAC finite-horizon H-infinity (HJI) NN controller, with |u| <= 2",
    config_type=Config, run=run, plot=plot, checks=checks,
    quick={"mesh_per_axis": 5, "t_final": 30.0, "n_samples": 601},
    source="Cheng & Lewis, finite-horizon H-infinity by NN least squares, deck 001 slides "
           "29-43 and 48-50, 61 (S1-06, S1-08, S1-09c; Figs. 9-12, 21-24); RTAC of Bupp, "
           "Bernstein & Coppola 1998",
    published=(
        Published("attenuation ratio, unconstrained (x0, d(t) UNKNOWN: not these inputs)",
                  "about 16", "S1-08 Fig. 12", "unc_attenuation_max"),
        Published("attenuation ratio, |u| <= 2 (x0, d(t) UNKNOWN: not these inputs)",
                  "at most about 10", "S1-09c Fig. 24", "con_attenuation_max"),
        Published("|u|, unconstrained (x0, d(t) UNKNOWN)", "within about 0.6", "S1-08 Fig. 11",
                  "unc_max_abs_u"),
        Published("|u|, constrained (x0, d(t) UNKNOWN)", "within 0.5", "S1-09c Fig. 23",
                  "con_max_abs_u"),
        Published("r and theta, unconstrained (x0, d(t) UNKNOWN)", "within ±3",
                  "S1-08 Fig. 9"),
        Published("gamma", "10", "S1-08 (DECODED)"),
    ),
    gaps=(
        Gap("lin_weight_error_max", "game Riccati DE of the linearization (DOP853, rtol 1e-12), "
            "quadratic basis"),
    ),
))
