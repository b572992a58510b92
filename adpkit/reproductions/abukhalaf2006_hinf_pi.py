"""CT H-infinity policy iteration on the RTAC (Abu-Khalaf, Lewis & Huang 2006; S1-07, S1-08).

Three runs of :func:`adpkit.solvers.hinf_pi.hinf_policy_iteration` (Algorithm 1):

1. LQ: the RTAC linearization (eps = 0.2) with the quadratic basis, u_0 = the LQR gain. The
   outer loop reaches the game-ARE solution (:func:`adpkit.oracles.game.game_care`), inner values
   nondecreasing, outer values nonincreasing (tier C3); the gains match S1-08's printed
   u = [0.9543, 0.5704, -0.3177, -0.9281] x and d = [0.0004, 0.0719, 0.0030, 0.0068] x.
2. LQ from the pole-placement u_0 (poles -1, -1.5, -2, -2.5; S1-07 caveat): disturbance iterates
   destabilize the loop, inner monotonicity fails, the outer loop still reaches the game ARE.
3. Nonlinear RTAC with the even polynomial basis of degrees 2 and 4 (45 terms; from the
   literature, unverified), unconstrained and with |u| <= 2 (tanh W(u), S1-09c). The resulting
   feedback is simulated under d(t) = 5 sin(t) e^{-t} (literature, unverified) from x0 = 0, and
   the attenuation ratio int_0^t (h^T h + W(u)) / int_0^t |d|^2 is compared with gamma^2.

Checks (issue 10): each has a basis (the game ARE as oracle, the S1-07 properties as theory,
S1-08's 4-decimal gains as precision). |u| <= 2 of the constrained run is no longer a check
(the tanh feedback meets it by construction; ``con_max_abs_u`` stays a metric); instead the
HJI residual of the nonlinear values is compared with that of the game-ARE value x^T P x of the
linearization on the same evaluation states (baseline: it lies in the basis's span).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import scipy.signal as ss

from adpkit.bases.polynomial import PolynomialBasis, QuadraticBasis
from adpkit.costs.quadratic import QuadraticCost
from adpkit.costs.saturated import TanhSaturatedCost
from adpkit.errors import ConvergenceWarning
from adpkit.oracles.game import game_care
from adpkit.oracles.riccati import care
from adpkit.reproductions.base import Check, Experiment, Gap, Published, Result, register
from adpkit.simulate import simulate_ct
from adpkit.solvers.hinf_pi import (
    HinfPIOptions,
    HinfPIResult,
    hinf_policy_iteration,
    hji_residual,
)
from adpkit.systems.linear import ContinuousLinearSystem
from adpkit.systems.rtac import RTAC

PRINTED_U = np.array([0.9543, 0.5704, -0.3177, -0.9281])  # S1-08, u = -K x
PRINTED_D = np.array([0.0004, 0.0719, 0.0030, 0.0068])  # S1-08, d = L x


@dataclass(frozen=True)
class Config:
    """Parameters. DECODED in the spec: eps, gamma, Q, R, |u| <= 2 (S1-08).

    UNKNOWN in the spec (documented defaults, not in the source): the mesh region and size
    (``region`` half-width 0.5 of a box in the state space, uniform random samples: on [-1, 1]^4
    the 45-term least squares oscillates and the outer loop does not settle), x0 = 0 (so the
    attenuation ratio is the L2-gain ratio), the simulation horizon (100 s from the figure axes)
    and the disturbance d(t) = 5 sin(t) e^{-t} and basis (Abu-Khalaf's papers, unverified).

    ``lq``: the options of the two LQ runs (exact evaluation, default tolerances); ``nl``: of the
    two nonlinear runs (region, mesh size, and a looser tolerance: the nonlinear least-squares
    fixed point is approached linearly and slowly, and 1e-8 is enough for the feedback).
    """

    eps: float = 0.2
    gamma: float = 10.0
    q_diag: tuple[float, float, float, float] = (1.0, 0.1, 0.1, 0.1)
    r: float = 1.0
    input_bound: float = 2.0
    pole_placement: tuple[float, float, float, float] = (-1.0, -1.5, -2.0, -2.5)
    basis_degrees: tuple[int, ...] = (2, 4)
    lq: HinfPIOptions = HinfPIOptions(n_mesh=200, max_outer=60, max_inner=40)
    nl: HinfPIOptions = HinfPIOptions(region=0.5, n_mesh=1200, max_outer=60, max_inner=40,
                                      tol_outer=1e-8, tol_inner=1e-8)
    disturbance_amplitude: float = 5.0
    x0: tuple[float, float, float, float] = (0.0, 0.0, 0.0, 0.0)
    t_final: float = 100.0
    n_samples: int = 4001


def _closed_loop_hinf_norm(A, B, E, Q, R, K, n_freq: int = 4000) -> float:  # type: ignore[no-untyped-def]
    """sup_w |C (jw I - A + B K)^{-1} E| with z = [Q^{1/2} x; R^{1/2} u], u = -K x (freq. grid)."""
    Acl = A - B @ K
    C = np.vstack([np.linalg.cholesky(Q).T, np.linalg.cholesky(R).T @ (-K)])
    w = np.concatenate([[0.0], np.logspace(-3, 3, n_freq)])
    n = A.shape[0]
    gains = [
        np.linalg.norm(C @ np.linalg.solve(1j * wi * np.eye(n) - Acl, E), 2) for wi in w
    ]
    return float(np.max(gains))


def _attenuation(result: HinfPIResult, rtac: RTAC, cost, cfg: Config):  # type: ignore[no-untyped-def]
    """Simulate u = result.policy under d(t); return t, X, U, d(t) and the ratio rho(t)."""
    amp = cfg.disturbance_amplitude

    def d_of(t: float) -> np.ndarray:
        return np.array([amp * np.sin(t) * np.exp(-t)])

    traj = simulate_ct(
        rtac, result.policy, np.asarray(cfg.x0, float), cfg.t_final,
        cost, n_samples=cfg.n_samples, disturbance=d_of, rtol=1e-9, atol=1e-11,
    )
    t = traj.t
    r = traj.require_costs()[0]
    num = np.concatenate([[0.0], np.cumsum(0.5 * np.diff(t) * (r[1:] + r[:-1]))])
    dd = (amp * np.sin(t) * np.exp(-t)) ** 2
    den = np.concatenate([[0.0], np.cumsum(0.5 * np.diff(t) * (dd[1:] + dd[:-1]))])
    with np.errstate(divide="ignore", invalid="ignore"):
        ratio = np.where(den > 1e-12, num / den, 0.0)
    return t, traj.states, traj.inputs, ratio


def run(config: Config, rng: np.random.Generator) -> Result:
    import warnings

    cfg = config
    rtac = RTAC(eps=cfg.eps)
    A, B, E = rtac.linearization()
    Q, R = np.diag(cfg.q_diag), np.array([[cfg.r]])
    lin = ContinuousLinearSystem(A, B, E)
    exact = game_care(A, B, E, Q, R, cfg.gamma)
    K_lqr = care(A, B, Q, R).K
    qb = QuadraticBasis(4)

    # 1. LQ from the LQR gain (C3)
    lq = hinf_policy_iteration(lin, QuadraticCost(Q, R), qb, cfg.gamma, K_lqr,
                               options=cfg.lq, rng=rng)
    # 2. LQ from the pole-placement gain (S1-07 caveat): losses are expected and recorded
    K_pp = ss.place_poles(A, B, list(cfg.pole_placement)).gain_matrix
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", ConvergenceWarning)
        pp = hinf_policy_iteration(lin, QuadraticCost(Q, R), qb, cfg.gamma, K_pp,
                                   options=cfg.lq, rng=rng)
    pp_norm = _closed_loop_hinf_norm(A, B, E, Q, R, K_pp)
    lqr_norm = _closed_loop_hinf_norm(A, B, E, Q, R, K_lqr)

    # 3. nonlinear RTAC, 45-term even polynomial basis, unconstrained and |u| <= bound
    basis = PolynomialBasis(4, cfg.basis_degrees)
    cost_nl = QuadraticCost(Q, R)
    nl = hinf_policy_iteration(rtac, cost_nl, basis, cfg.gamma, K_lqr, options=cfg.nl, rng=rng)
    t, X_nl, U_nl, rho_nl = _attenuation(nl, rtac, cost_nl, cfg)

    a = float(cfg.input_bound)
    cost_c = TanhSaturatedCost(Q, R, [a])
    con = hinf_policy_iteration(
        rtac, cost_c, basis, cfg.gamma, lambda x: -a * np.tanh(x @ K_lqr.T / a),
        options=cfg.nl, rng=rng,
    )
    _, X_c, U_c, rho_c = _attenuation(con, rtac, cost_c, cfg)

    # baseline of the nonlinear HJI residuals: the game-ARE value of the linearization,
    # x^T P x (its quadratic monomials are the first 10 of the basis), on the same states
    w_are = qb.weights_from_P(exact.P)
    nl_res_are = hji_residual(rtac, cost_nl, qb, w_are, cfg.gamma, nl.eval_states)
    con_res_are = hji_residual(rtac, cost_c, qb, w_are, cfg.gamma, con.eval_states)
    # the learned saddle gains of the LQ run, per outer iteration (u = -K_j x, d = L_j x)
    P_outer = np.stack([qb.P_from_weights(w) for w in lq.outer_weights])
    K_outer = np.einsum("mn,jnk->jmk", np.linalg.solve(R, B.T), P_outer)[:, 0]
    L_outer = np.einsum("qn,jnk->jqk", E.T, P_outer)[:, 0] / cfg.gamma**2

    P_nl = qb.P_from_weights(nl.weights[: qb.n_features])
    P_c = qb.P_from_weights(con.weights[: qb.n_features])
    scale = float(np.max(np.abs(exact.P)))

    def mean_values(res: HinfPIResult) -> np.ndarray:
        """(iteration, outer j, mean V over the evaluation states) for every inner step."""
        rows = [(j, v.mean(axis=1)) for j, v in enumerate(res.inner_values)]
        return np.concatenate([np.column_stack([np.full(len(m), j), m]) for j, m in rows])

    metrics = {
        "lq_P_error": float(np.max(np.abs(lq.P - exact.P))),
        "lq_inner_monotone": float(lq.inner_monotone),
        "lq_outer_monotone": float(lq.outer_monotone),
        "lq_n_outer": float(lq.n_outer),
        "lq_n_inner_total": float(sum(lq.n_inner)),
        "lq_stability_losses": float(len(lq.stability_losses)),
        "lq_u_gain_error_vs_S1_08": float(np.max(np.abs(-exact.K[0] - PRINTED_U))),
        "lq_d_gain_error_vs_S1_08": float(np.max(np.abs(exact.L[0] - PRINTED_D))),
        "lqr_u0_closed_loop_hinf_norm": lqr_norm,
        "pp_P_error": float(np.max(np.abs(pp.P - exact.P))),
        "pp_stability_losses": float(len(pp.stability_losses)),
        "pp_inner_monotone": float(pp.inner_monotone),
        "pp_u0_closed_loop_hinf_norm": pp_norm,
        "nl_converged": float(nl.converged),
        "nl_n_outer": float(nl.n_outer),
        "nl_outer_monotone": float(nl.outer_monotone),
        "nl_inner_monotone": float(nl.inner_monotone),
        "nl_hji_residual": nl.stats["hji_residual"],
        "nl_quadratic_part_rel_error": float(np.max(np.abs(P_nl - exact.P)) / scale),
        "nl_attenuation_final": float(rho_nl[-1]),
        "nl_attenuation_max": float(np.max(rho_nl)),
        "nl_max_abs_u": float(np.max(np.abs(U_nl))),
        "nl_max_abs_state": float(np.max(np.abs(X_nl))),
        "con_converged": float(con.converged),
        "con_n_outer": float(con.n_outer),
        "con_hji_residual": con.stats["hji_residual"],
        "con_quadratic_part_rel_error": float(np.max(np.abs(P_c - exact.P)) / scale),
        "con_attenuation_final": float(rho_c[-1]),
        "con_attenuation_max": float(np.max(rho_c)),
        "con_max_abs_u": float(np.max(np.abs(U_c))),
        "gamma_squared": cfg.gamma**2,
        "nl_hji_residual_game_are": nl_res_are,
        "nl_hji_residual_ratio_to_game_are": float(nl.stats["hji_residual"] / nl_res_are),
        "con_hji_residual_game_are": con_res_are,
        "con_hji_residual_ratio_to_game_are": float(con.stats["hji_residual"] / con_res_are),
    }
    metrics.update({f"lq_u_gain_{i + 1}": float(-K_outer[-1, i]) for i in range(4)})
    metrics.update({f"lq_d_gain_{i + 1}": float(L_outer[-1, i]) for i in range(4)})
    notes = [
        "Sign convention: u = -K x and d = +L x; S1-08 prints the feedbacks -K and L themselves.",
        f"Pole-placement u0: H-infinity norm of its closed loop (d -> z) is {pp_norm:.4g}, "
        f"{'above' if pp_norm > cfg.gamma else 'below'} gamma = {cfg.gamma:g}, so the first "
        "inner loop (the worst case of a fixed u0) has no stabilizing solution: disturbance "
        f"iterates destabilize the loop ({len(pp.stability_losses)} times) and it stops at "
        f"max_inner; the LQR u0 has norm {lqr_norm:.4g}.",
        f"Nonlinear runs: region [-{cfg.nl.region:g}, {cfg.nl.region:g}]^4 with {cfg.nl.n_mesh} "
        "uniform random mesh points (UNKNOWN in the spec; a larger region makes the outer loop "
        "oscillate with this basis); the 45-term even basis of degrees 2 and 4 and "
        "d(t) = 5 sin(t) e^{-t} are from the literature, unverified; x0 = 0 is a choice.",
        f"The simulated states reach |x| = {np.max(np.abs(X_nl)):.3g}, outside the mesh region "
        f"(half-width {cfg.nl.region:g}): there the feedback extrapolates the polynomial value.",
        "The nonlinear values are least-squares approximations: their monotonicity is reported, "
        "not required (the proofs are for the exact value functions).",
        f"HJI residual (max over the evaluation states): nonlinear {nl.stats['hji_residual']:.3g}"
        f" and constrained {con.stats['hji_residual']:.3g}, against {nl_res_are:.3g} and "
        f"{con_res_are:.3g} for the game-ARE value x^T P x of the linearization (baseline).",
        "S1-08 reports attenuation ~16 (unconstrained) and ~10 (constrained) for its own, "
        "unknown x0 and d(t); the ratios here are for the choices above, not the paper's.",
    ]
    arrays = {
        "lq_values": mean_values(lq),
        "pp_values": mean_values(pp),
        "nl_values": mean_values(nl),
        "t": t,
        "nl_states": X_nl,
        "nl_inputs": U_nl,
        "nl_attenuation": rho_nl,
        "con_states": X_c,
        "con_inputs": U_c,
        "con_attenuation": rho_c,
        "lq_P": lq.P,
        "game_P": exact.P,
        "nl_weights": nl.weights,
        "con_weights": con.weights,
        "lq_outer_u_gains": -K_outer,
        "lq_outer_d_gains": L_outer,
        "game_u_gain": -exact.K[0],
        "game_d_gain": exact.L[0],
        "input_bound": np.array(a),
    }
    return Result(metrics=metrics, arrays=arrays, notes=notes)


def plot(result: Result) -> dict:
    from adpkit.plots import REFERENCE_STYLE, line_styles, match_with_error, pyplot

    plt = pyplot()
    a = result.arrays
    figs = {}

    fig, axes = plt.subplots(1, 3, figsize=(13, 3.8))
    for ax, key, title in zip(
        axes, ("lq_values", "pp_values", "nl_values"),
        ("LQ, LQR u0", "LQ, pole-placement u0", "nonlinear RTAC, 45 terms"), strict=True,
    ):
        v = a[key]
        ax.plot(np.arange(len(v)), v[:, 1], ".-", lw=0.8, label="inner V_i^j")
        ends = np.r_[np.nonzero(np.diff(v[:, 0]))[0], len(v) - 1]
        ax.plot(ends, v[ends, 1], "o", label="outer V_inf^j")
        ax.set_title(title)
        ax.set_xlabel("policy evaluation # [-]")
        ax.set_ylabel("mean V over evaluation states [-]")
        if key == "pp_values":
            ax.set_yscale("symlog")
        ax.legend(fontsize=8)
        ax.grid(alpha=0.3)
    fig.tight_layout()
    figs["values_vs_iteration"] = fig

    j = np.arange(len(a["lq_outer_u_gains"]))
    gains = np.hstack([a["lq_outer_u_gains"], a["lq_outer_d_gains"]])
    refs = np.tile(np.r_[a["game_u_gain"], a["game_d_gain"]], (len(j), 1))
    labels = [f"u gain on {s}" for s in ("r", "r'", "theta", "theta'")] + [
        f"d gain on {s}" for s in ("r", "r'", "theta", "theta'")]
    figs["lq_gains_vs_game_are"] = match_with_error(
        j, gains, refs, labels, xlabel="outer iteration j [-]", ylabel="gain [-]",
        title="LQ policy iteration: saddle gains vs the game ARE", discrete=True,
        reference_label="game ARE")

    names = ["r", "r'", "theta", "theta'"]
    fig, axes = plt.subplots(2, 1, figsize=(8, 6), sharex=True)
    for ax, key, title in zip(axes, ("nl_states", "con_states"),
                              ("unconstrained", "|u| <= bound"), strict=True):
        for i, st in enumerate(line_styles(4)):
            ax.plot(a["t"], a[key][:, i], label=names[i], **st)
        ax.set_title(f"closed-loop states under d(t) = 5 sin(t) e^-t, {title}")
        ax.set_ylabel("state [-]")
        ax.legend(fontsize=8, ncol=4)
        ax.grid(alpha=0.3)
    axes[-1].set_xlabel("t [-]")
    fig.tight_layout()
    figs["states"] = fig

    fig, ax = plt.subplots(figsize=(8, 3.2))
    ax.plot(a["t"], a["nl_inputs"][:, 0], label="unconstrained")
    ax.plot(a["t"], a["con_inputs"][:, 0], "--", label="constrained")
    bound = float(a["input_bound"])
    for sgn in (1.0, -1.0):
        ax.axhline(sgn * bound, **(REFERENCE_STYLE | {"label": "input bound" if sgn > 0
                                                      else None}))
    ax.set_xlabel("t [-]")
    ax.set_ylabel("u [-]")
    ax.legend(fontsize=8)
    ax.grid(alpha=0.3)
    fig.tight_layout()
    figs["control"] = fig

    fig, ax = plt.subplots(figsize=(8, 3.2))
    ax.plot(a["t"], a["nl_attenuation"], label="unconstrained")
    ax.plot(a["t"], a["con_attenuation"], "--", label="constrained")
    ax.axhline(result.metrics["gamma_squared"], **(REFERENCE_STYLE | {"label": "gamma^2"}))
    ax.set_yscale("log")
    ax.set_xlabel("t [-]")
    ax.set_ylabel("int (h'h + W(u)) / int |d|^2 [-]")
    ax.legend(fontsize=8)
    ax.grid(alpha=0.3, which="both")
    fig.tight_layout()
    figs["attenuation"] = fig
    return figs


def checks(config: Config) -> list[Check]:
    g2 = config.gamma**2
    dissipation = ("S1-06/S1-08: the HJI solution V >= 0 gives int (h'h + W(u)) <= gamma^2 "
                   "int |d|^2 from x0 = 0 (dissipation inequality); gamma = 10 DECODED")
    out = [
        Check("lq_P_error", 0.0, 1e-9, "abs", basis="oracle",
              source="seed-spec C3: the game ARE (scipy, residual ~1e-13), tolerance 1e-9"),
        Check("lq_inner_monotone", 1.0, mode="true", basis="theory",
              source="S1-07 slide 34 (Abu-Khalaf et al. 2006): V_i^j nondecreasing in i from a "
                     "stabilizing u0 (C3)"),
        Check("lq_outer_monotone", 1.0, mode="true", basis="theory",
              source="S1-07 slide 34: V_inf^j nonincreasing in j (C3)"),
        Check("lq_u_gain_error_vs_S1_08", 0.0, 5e-5, "abs", basis="precision",
              source="S1-08 prints the game-ARE gains to 4 decimals: half a unit, 5e-5"),
        Check("lq_d_gain_error_vs_S1_08", 0.0, 5e-5, "abs", basis="precision",
              source="S1-08 prints the game-ARE gains to 4 decimals: half a unit, 5e-5"),
        Check("pp_P_error", 0.0, 1e-9, "abs", basis="oracle",
              source="S1-07 trials: the outer loop still reaches the game ARE (tolerance of C3)"),
        Check("pp_stability_losses", 1.0, mode="ge", basis="theory",
              source="S1-07 caveat (RAS shrinks, needs Omega* in Omega0): the pole-placement "
                     "u0's closed loop has an H-infinity norm above gamma "
                     "(pp_u0_closed_loop_hinf_norm), so its worst-case inner game has no "
                     "stabilizing solution and a disturbance iterate must destabilize the loop"),
        Check("nl_converged", 1.0, mode="true", basis="theory",
              source="S1-07 Algorithm 1 converges on Omega0 (nonlinear RTAC)"),
        Check("nl_attenuation_max", g2, mode="le", basis="theory", source=dissipation),
        Check("con_attenuation_max", g2, mode="le", basis="theory", source=dissipation),
        Check("nl_hji_residual_ratio_to_game_are", 1.0, 0.0, "le", basis="baseline",
              source="HJI residual of the 45-term value on the evaluation states no larger than "
                     "that of the game-ARE value x^T P x of the linearization (in the basis's "
                     "span), computed in the run"),
        Check("con_hji_residual_ratio_to_game_are", 1.0, 0.0, "le", basis="baseline",
              source="as nl, with the tanh W(u) and |u| <= 2 in both Hamiltonians"),
    ]
    return out


EXPERIMENT = register(
    Experiment(
        name="abukhalaf2006_hinf_pi",
        description="CT H-infinity policy iteration on the RTAC: game ARE (LQ) and 45-term "
        "polynomial value (nonlinear, constrained)",
        config_type=Config,
        run=run,
        plot=plot,
        checks=checks,
        quick={"nl.n_mesh": 600, "lq.max_outer": 40, "nl.max_outer": 40, "t_final": 30.0,
               "n_samples": 1201},
        source="Abu-Khalaf, Lewis & Huang, IEEE TAC 51(12) 2006, Algorithm 1; deck 001 slides "
        "33-34 and 48-50 (S1-07, S1-08)",
        published=tuple(
            Published(f"game-ARE control gain on {s} (u = [..] x)", f"{v:.4f}", "S1-08",
                      f"lq_u_gain_{i + 1}")
            for i, (s, v) in enumerate(zip(("r", "r'", "theta", "theta'"), PRINTED_U,
                                           strict=True))
        ) + tuple(
            Published(f"game-ARE disturbance gain on {s} (d = [..] x)", f"{v:.4f}", "S1-08",
                      f"lq_d_gain_{i + 1}")
            for i, (s, v) in enumerate(zip(("r", "r'", "theta", "theta'"), PRINTED_D,
                                           strict=True))
        ) + (
            Published("attenuation ratio, unconstrained (x0, d(t) UNKNOWN: not these inputs)",
                      "about 16", "S1-08 Fig. 12", "nl_attenuation_max"),
            Published("attenuation ratio, |u| <= 2 (x0, d(t) UNKNOWN: not these inputs)",
                      "at most about 10", "S1-09c Fig. 24", "con_attenuation_max"),
        ),
        gaps=(
            Gap("lq_P_error", "game ARE (adpkit.oracles.game.game_care, scipy), LQR u0"),
            Gap("pp_P_error", "game ARE, pole-placement u0"),
        ),
    )
)
