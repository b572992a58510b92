"""DT LQR by ADP on online example 1 (seed-spec S0-02, S0-06): PI, VI, actor-critic, Q-learning.

x_{k+1} = A x_k + B u_k, A = [[0, -0.8], [0.8, 1.8]], B = [0, -1]^T, Q = I, R = 1, from
u_0 = [0.5, 1.4] x (K_0 = -[0.5, 1.4] with u = -K x). Six solvers of :mod:`adpkit.solvers.lqr`
side by side: model-based PI (Hewer) and VI (from P_0 = 0), PI and VI from data (least squares
(17)/(19), improvement (18)/(20) with B only), actor-critic TD and Q-learning. Each reports
|P - P_dare|_F / |P_dare|_F, max |K - K_dare|, iterations and samples.

Reference: the DARE solution P = [[1.506329160, 1.004913040], [1.004913040, 3.787880444]],
K = -[0.632911, 1.256141] (checks A1, A2, A4, A6 of seed-spec section VI). The deck prints no
numbers for the iterations themselves, so the iteration counts are checked against A6's bounds.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np

from adpkit.bases import QuadraticBasis
from adpkit.costs import QuadraticCost
from adpkit.oracles import dare, spectral_radius
from adpkit.reproductions.base import Check, Experiment, Gap, Published, Result, register
from adpkit.solvers.lqr import (
    Exploration,
    LQROptions,
    actor_critic,
    policy_iteration,
    q_learning,
    relative_error,
    value_iteration,
)
from adpkit.systems import DiscreteLinearSystem

ALGORITHMS = ("pi_model", "vi_model", "pi_data", "vi_data", "actor_critic", "q_learning")
LABELS = {
    "pi_model": "PI (model)",
    "vi_model": "VI (model)",
    "pi_data": "PI (data, LS)",
    "vi_data": "VI (data, LS)",
    "actor_critic": "actor-critic TD",
    "q_learning": "Q-learning",
}
# overlapping curves (the six agree) stay visible: markers shrink, styles differ
STYLE: dict[str, dict[str, Any]] = {
    name: {"marker": mk, "ms": ms, "ls": ls}
    for name, mk, ms, ls in zip(
        ALGORITHMS, "osD^vx", (9, 8, 6, 5, 4, 5), ("-", "-", "--", "--", ":", "-."), strict=True
    )
}
A6_TOL = 1e-8  # seed-spec A6: 1e-8 relative


@dataclass(frozen=True)
class Config:
    """Parameters. The deck gives no numbers for the iterations (S0-02), so every data
    parameter below is a choice of the reconstruction, not in the source.

    lqr : the solvers' options (:class:`LQROptions`): ``max_iter`` 60, ``tol`` 1e-12 (stop when
        |P_{j+1} - P_j|_F <= tol |P_{j+1}|_F) and ``samples_per_iter`` 20 for the data-driven
        solvers (spec default 20; the minimum is 3 unknowns for V, 6 for Q-learning); its
        ``exploration`` is replaced by the three below
    exploration : PI/VI from data: one-step transitions from states uniform in
        [-state_scale, state_scale]^2 (state_scale UNKNOWN; 1.0)
    ac_exploration : actor-critic: trajectories restarted every 10 steps (the S0-06
        reconstruction; the reset is not in the source)
    q_exploration : Q-learning: one-step transitions with Gaussian probing std 1.0 on u (UNKNOWN)
    """

    lqr: LQROptions = LQROptions(max_iter=60, tol=1e-12, samples_per_iter=20)
    exploration: Exploration = Exploration()
    ac_exploration: Exploration = Exploration(reset_every=10)
    q_exploration: Exploration = Exploration(probe_std=1.0)


def _problem() -> tuple[DiscreteLinearSystem, QuadraticCost, np.ndarray]:
    system = DiscreteLinearSystem([[0.0, -0.8], [0.8, 1.8]], [[0.0], [-1.0]])
    cost = QuadraticCost(np.eye(2), 1.0)
    K0 = -np.array([[0.5, 1.4]])
    return system, cost, K0


def run(config: Config, rng: np.random.Generator) -> Result:
    system, cost, K0 = _problem()
    ref = dare(system.A, system.B, cost.Q, cost.R)
    basis = QuadraticBasis(2)
    seeds = rng.integers(0, 2**63 - 1, size=4)  # one independent stream per data solver

    def opts(ex: Exploration) -> LQROptions:
        return config.lqr.replace(exploration=ex)

    pi_vi = opts(config.exploration)
    results = {
        "pi_model": policy_iteration(system, cost, K0, options=pi_vi),
        "vi_model": value_iteration(system, cost, options=pi_vi),
        "pi_data": policy_iteration(
            system, cost, K0, method="data", rng=np.random.default_rng(seeds[0]), options=pi_vi
        ),
        "vi_data": value_iteration(
            system, cost, method="data", rng=np.random.default_rng(seeds[1]), options=pi_vi
        ),
        "actor_critic": actor_critic(
            system, cost, K0, rng=np.random.default_rng(seeds[2]),
            options=opts(config.ac_exploration),
        ),
        "q_learning": q_learning(
            system, cost, K0, rng=np.random.default_rng(seeds[3]),
            options=opts(config.q_exploration),
        ),
    }
    p_ref = basis.weights_from_P(ref.P)
    metrics: dict[str, float] = {
        "dare_P11": float(p_ref[0]),
        "dare_2P12": float(p_ref[1]),
        "dare_P22": float(p_ref[2]),
        "dare_K1_abs": float(abs(ref.K[0, 0])),
        "dare_K2_abs": float(abs(ref.K[0, 1])),
        "u0_spectral_radius": spectral_radius(system.A - system.B @ K0),
        # added for issue 10: the oracle's own error and the DARE closed loop of S0-02
        "dare_relative_residual": float(ref.relative_residual),
        "dare_spectral_radius": float(np.max(np.abs(ref.closed_loop_eigenvalues))),
    }
    arrays: dict[str, np.ndarray] = {"p_dare": p_ref, "K_dare": ref.K[0]}
    for name, res in results.items():
        errs = np.array([relative_error(P, ref.P) for P in res.P_history])
        hit = np.nonzero(errs <= A6_TOL)[0]
        metrics[f"{name}_P_rel_error"] = relative_error(res.P, ref.P)
        metrics[f"{name}_K_error"] = float(np.max(np.abs(res.K - ref.K)))
        metrics[f"{name}_n_iter"] = float(res.n_iter)
        metrics[f"{name}_n_samples"] = float(res.n_samples)
        metrics[f"{name}_iters_to_1e-8"] = float(hit[0] + 1) if hit.size else float("inf")
        metrics[f"{name}_converged"] = float(res.converged)
        arrays[f"{name}_p_history"] = np.array([basis.weights_from_P(P) for P in res.P_history])
        arrays[f"{name}_K_history"] = res.K_history[:, 0, :]
        arrays[f"{name}_rel_error_history"] = errs
    notes = [
        "System, cost and u0 from S0-06 example 1 with the canonical B = [0, -1]^T (seed-spec 0.4);"
        " K0 = -[0.5, 1.4] in the convention u = -K x.",
        "The deck gives no numbers for the iterations (S0-02): the exploration (one-step "
        "transitions for PI/VI/Q-learning, states uniform in [-s, s]^2 with s = "
        f"{config.exploration.state_scale:g} for PI/VI, {config.q_exploration.state_scale:g} for "
        f"Q-learning, {config.ac_exploration.state_scale:g} for the actor-critic) is a choice of "
        "the reconstruction, not in the source.",
        f"{config.lqr.samples_per_iter} samples per iteration (spec default 20; not in the "
        "source).",
        f"Actor-critic: RLS critic along trajectories restarted every "
        f"{config.ac_exploration.reset_every} "
        "steps (the reset follows the S0-06 reconstruction; not in the source); actor refitted "
        "to the critic's greedy control with B only after each period.",
        f"Q-learning probing noise std {config.q_exploration.probe_std:g} on u (UNKNOWN; not in "
        "the source).",
        "iters_to_1e-8 counts value steps until |P_j - P*|/|P*| <= 1e-8 (check A6); n_iter "
        f"counts steps until the relative change in P is <= {config.lqr.tol:g}.",
    ]
    return Result(metrics=metrics, arrays=arrays, notes=notes)


def _iterates_with_error(top: Any, low: Any, result: Result, key: str, i: int,
                         reference: float, transform: Any = None) -> None:
    """Entry ``i`` of every algorithm's ``key`` history (markers: iterations are discrete)
    with the DARE value dashed on top, and |entry - DARE| on a log axis below."""
    from matplotlib.ticker import MaxNLocator

    from adpkit.plots import REFERENCE_STYLE

    for name in ALGORITHMS:
        h = result.arrays[f"{name}_{key}"][:, i]
        h = np.abs(h) if transform == "abs" else h
        j = np.arange(1, len(h) + 1) if key == "p_history" else np.arange(len(h))
        st = STYLE[name]
        top.plot(j, h, marker=st["marker"], ms=st["ms"], ls="", mfc="none",
                 label=LABELS[name])
        low.semilogy(j, np.maximum(np.abs(h - reference), 1e-17), marker=st["marker"],
                     ms=0.8 * st["ms"], ls="", mfc="none")
    top.axhline(reference, **(REFERENCE_STYLE | {"label": "DARE"}))
    low.axhline(1e-8, color="0.4", ls=":", lw=1.0, label="A6 tolerance 1e-8")
    low.set_ylim(1e-17, None)
    top.grid(alpha=0.3)
    low.grid(alpha=0.3, which="both")
    low.xaxis.set_major_locator(MaxNLocator(integer=True))


def plot(result: Result) -> dict:
    from adpkit.plots import REFERENCE_STYLE, pyplot

    plt = pyplot()
    figs = {}
    p_ref, K_ref = result.arrays["p_dare"], np.abs(result.arrays["K_dare"])
    names = QuadraticBasis(2).feature_names
    fig, axes = plt.subplots(2, 3, figsize=(13, 6.5), sharex="col",
                             gridspec_kw={"height_ratios": [2, 1]})
    for i, (title, feat) in enumerate(zip(("P11", "2 P12", "P22"), names, strict=True)):
        _iterates_with_error(axes[0, i], axes[1, i], result, "p_history", i, float(p_ref[i]))
        axes[0, i].set_title(f"critic weight of {feat} ({title})")
        axes[0, i].set_ylabel(f"{title} [-]")
        axes[1, i].set_ylabel(f"|{title} - DARE| [-]")
        axes[1, i].set_xlabel("iteration j [-]")
    axes[0, 0].legend(fontsize=7)
    axes[1, 0].legend(fontsize=7)
    fig.suptitle("Critic weights p_j = [P11, 2 P12, P22] of the six solvers (dashed: DARE)")
    fig.tight_layout()
    figs["P_entries"] = fig
    fig, axes = plt.subplots(2, 2, figsize=(9, 6.5), sharex="col",
                             gridspec_kw={"height_ratios": [2, 1]})
    for i in range(2):
        _iterates_with_error(axes[0, i], axes[1, i], result, "K_history", i, float(K_ref[i]),
                             transform="abs")
        axes[0, i].set_title(f"gain |K{i + 1}| (u = [|K1|, |K2|] x)")
        axes[0, i].set_ylabel(f"|K{i + 1}| [-]")
        axes[1, i].set_ylabel(f"||K{i + 1}| - DARE| [-]")
        axes[1, i].set_xlabel("iteration j [-]")
    axes[0, 0].legend(fontsize=7)
    fig.suptitle("Gains K_j of the six solvers (j = 0: K0 of u0; dashed: DARE)")
    fig.tight_layout()
    figs["K_entries"] = fig
    fig, ax = plt.subplots(figsize=(6, 4))
    for name in ALGORITHMS:
        e = np.maximum(result.arrays[f"{name}_rel_error_history"], 1e-17)
        st = STYLE[name]
        ax.semilogy(np.arange(1, len(e) + 1), e, marker=st["marker"], ms=st["ms"], ls="",
                    mfc="none", label=LABELS[name])
    ax.axhline(A6_TOL, **(REFERENCE_STYLE | {"label": "A6 tolerance 1e-8"}))
    ax.set_xlabel("iteration j [-]")
    ax.set_ylabel("|P_j - P_dare|_F / |P_dare|_F [-]")
    ax.set_title("Relative error of the value iterates")
    ax.legend(fontsize=7)
    ax.grid(alpha=0.3, which="both")
    fig.tight_layout()
    figs["P_error"] = fig
    return figs


#: the solvers whose answer depends on the random data (judged by pass rate over seeds)
DATA_ALGORITHMS = ("pi_data", "vi_data", "actor_critic", "q_learning")
_SPEC = "seed-spec section VI"
_EXACT_DATA = (
    "noise-free data: the least-squares evaluation equations (17)/(19) are solved exactly for "
    "any full-rank draw of samples (theory), so every seed must pass (pass rate 1)"
)


def checks(config: Config) -> list[Check]:
    out = [
        Check("dare_P11", 1.5063, 5e-5, "abs", basis="precision",
              source=f"{_SPEC} A1: 1.5063 printed to 4 decimals; tolerance half a unit of the "
              "last digit (A1's 5e-5)"),
        Check("dare_2P12", 2.0098, 5e-5, "abs", basis="precision",
              source=f"{_SPEC} A1: 2.0098 printed to 4 decimals; A1's 5e-5"),
        Check("dare_P22", 3.7879, 5e-5, "abs", basis="precision",
              source=f"{_SPEC} A1: 3.7879 printed to 4 decimals; A1's 5e-5"),
        Check("dare_K1_abs", 0.632911, 1e-6, "abs", basis="precision",
              source=f"{_SPEC} A2: 0.632911 printed to 6 decimals; A2's 1e-6 (the slide's "
              "0.6239 is a typo, S0-06 / IV)"),
        Check("dare_K2_abs", 1.256141, 1e-6, "abs", basis="precision",
              source=f"{_SPEC} A2: 1.256141 printed to 6 decimals; A2's 1e-6"),
        Check("u0_spectral_radius", 0.4899, 1e-4, "abs", basis="precision",
              source=f"{_SPEC} A4: 0.4899 printed to 4 decimals; A4's 1e-4"),
        Check("dare_spectral_radius", 0.3656, 5e-5, "abs", basis="precision",
              source="seed-spec S0-02: DARE closed-loop spectral radius 0.3656 printed to 4 "
              "decimals; half a unit of the last digit"),
        Check("dare_relative_residual", 0.0, 1e-12, "le", basis="oracle",
              source="the oracle's own error: relative DARE residual at double precision "
              "(~1e-16 expected; 1e-12 leaves 4 digits for conditioning), so that the 1e-8 "
              "checks below measure the solvers, not the oracle"),
    ]
    pi_rate = ("theory: Hewer's PI converges quadratically from an admissible K0, so 6 steps "
               "take an O(1) error below 1e-8; seed-spec A6 bound PI <= 6")
    vi_rate = ("theory: VI from P0 = 0 converges linearly, error ~ rho(A - B K*)^(2j) = "
               "0.3656^(2j), so 1e-8 takes about 9 steps plus a transient; seed-spec A6 bound "
               "VI <= 20")
    for name, bound, why in (("pi_model", 6, pi_rate), ("pi_data", 6, pi_rate),
                             ("vi_model", 20, vi_rate), ("vi_data", 20, vi_rate)):
        data = name in DATA_ALGORITHMS
        out.append(Check(f"{name}_iters_to_1e-8", bound, 0.0, "le",
                         basis="pass_rate" if data else "theory",
                         pass_rate=1.0 if data else None,
                         source=why + (f"; {_EXACT_DATA}" if data else "")))
    for name in ALGORITHMS:
        data = name in DATA_ALGORITHMS
        spec = ("seed-spec A6 (1e-8 relative)" if name[:2] in ("pi", "vi")
                else "issue 2 (the A6 tolerance 1e-8 for the TD and Q-learning solvers)")
        oracle = ("reference: the DARE (oracle error: dare_relative_residual ~1e-16); the "
                  "solvers stop at relative change 1e-12, so 1e-8 is 1e4 above where they stop "
                  "and 1e8 above the oracle")
        why = f"{spec}; {oracle}" + (f"; {_EXACT_DATA}" if data else "")
        kw: dict[str, Any] = ({"basis": "pass_rate", "pass_rate": 1.0} if data
                              else {"basis": "oracle"})
        out.append(Check(f"{name}_P_rel_error", 0.0, A6_TOL, "le", source=why, **kw))
        out.append(Check(f"{name}_K_error", 0.0, 1e-8, "le", source=f"{why} (gain)", **kw))
    return out


EXPERIMENT = register(
    Experiment(
        name="jagannathan_lqr_pi_vi",
        description="DT LQR on online example 1: model/data PI and VI, actor-critic, Q-learning "
        "vs the DARE (S0-02, S0-06; A1, A2, A4, A6)",
        config_type=Config,
        run=run,
        plot=plot,
        checks=checks,
        quick={"lqr.samples_per_iter": 10},
        source="Jagannathan, CDC 2011 workshop deck (deck 000), slides 8-16 (DT LQR by PI/VI, "
        "S0-02) on online example 1 (slides 34-43, S0-06); seed-spec checks A1, A2, A4, A6",
        published=(
            Published("DARE V* weight P11", "1.5063", "seed-spec A1 (S0-02/S0-06)",
                      "dare_P11"),
            Published("DARE V* weight 2 P12", "2.0098", "seed-spec A1", "dare_2P12"),
            Published("DARE V* weight P22", "3.7879", "seed-spec A1", "dare_P22"),
            Published("DARE gain |K1|", "0.632911 (the slide prints 0.6239, a typo)",
                      "seed-spec A2; deck 000 online example 1", "dare_K1_abs"),
            Published("DARE gain |K2|", "1.256141 (slide 1.2561)",
                      "seed-spec A2; deck 000 online example 1", "dare_K2_abs"),
            Published("spectral radius under u0 = [0.5, 1.4] x", "0.4899", "seed-spec A4",
                      "u0_spectral_radius"),
            Published("DARE closed-loop spectral radius", "0.3656", "seed-spec S0-02",
                      "dare_spectral_radius"),
            Published("PI iterations to 1e-8 (model-based)", "<= 6", "seed-spec A6",
                      "pi_model_iters_to_1e-8"),
            Published("VI iterations to 1e-8 from P0 = 0", "<= 20", "seed-spec A6",
                      "vi_model_iters_to_1e-8"),
        ),
        gaps=tuple(
            g for name in ALGORITHMS for g in (
                Gap(f"{name}_P_rel_error",
                    "DARE (scipy.linalg.solve_discrete_are): |P - P_dare|_F / |P_dare|_F"),
                Gap(f"{name}_K_error", "DARE gain: max |K - K_dare|"),
            )
        ),
    )
)
