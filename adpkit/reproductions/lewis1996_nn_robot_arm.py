"""Lewis-Yesildirek-Liu NN robot-arm tracking controller on the two-link arm (seed-spec S1-01).

Arm m1 = 0.8, m2 = 2.3, a1 = a2 = 1, g = 9.8 (VERIFIED, Selmic-Lewis file), desired
q1d = sin t, q2d = cos t. The NN controller tau = W^T sigma(V^T x) + K_v r - v is compared with
the PD loop alone, tau = K_v r, on the same arm from the same initial state (the same
filtered-error controller without the NN: the fair baseline). The deck gives no figure for this
controller, so the checks are the claims of the theory: the NN reduces the tracking error of the
PD loop (a pass rate over seeds: V(0) is random) and its weights stay inside the bound the
e-modification of the tuning laws guarantees. The learned f^ is also compared with the
true f(x) = M(qdd_d + Lambda edot) + V_m(qd_d + Lambda e) + G + F of the model (reported only:
tracking does not require f^ = f).

Weight bound of the e-modification (computed along the run). With a = sigma^ - sigma^' V^^T x,
d/dt ||W^||_F^2 / 2 = F (a^T W^ r - kappa ||r|| ||W^||_F^2) <= F ||r|| ||W^||_F (||a|| - kappa
||W^||_F), so ||W^||_F cannot grow past max(||W^(0)||_F, sup ||a|| / kappa); since the logistic
sigma lies in (0, 1) and sigma' <= 1/4, ||a|| <= sqrt(L) + ||V^||_F ||x|| / 4. Likewise
b = sigma^' W^ r gives d/dt ||V^||_F^2 / 2 <= G ||r|| ||V^||_F (||x|| ||W^||_F / 4 - kappa
||V^||_F), so ||V^||_F <= max(||V^(0)||_F, sup ||x|| ||W^||_F / (4 kappa)). These bounds hold
for any trajectory (no unknown constant of the full UUB theorem, whose eps_N and C_0..C_3 are not
computable here); sup is taken over the samples up to t.
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass

import numpy as np

from adpkit.applications.nn_robot_controller import (
    NNRobotController,
    NNRobotControllerOptions,
    sinusoidal_reference,
)
from adpkit.applications.robot_arm import TwoLinkArm
from adpkit.reproductions.base import Check, Experiment, Published, Result, register


@dataclass(frozen=True)
class Config:
    """controller: the NN controller's gains (``--set controller.Kv=...``): K_v, Lambda and the
    arm are the spec's; F, G, kappa and n_hidden are UNVERIFIED suggestions; K_z, Z_B, V_scale,
    x0, t_final and the friction (none) are not in the source."""

    t_final: float = 20.0
    n_samples: int = 2001
    controller: NNRobotControllerOptions = NNRobotControllerOptions()
    F_v: float = 0.0
    F_c: float = 0.0
    x0: tuple[float, float, float, float] = (0.0, 0.0, 0.0, 0.0)


def run(config: Config, rng: np.random.Generator) -> Result:
    arm = TwoLinkArm(F_v=config.F_v, F_c=config.F_c)
    opts = config.controller
    seed = int(rng.integers(2**32))
    runs = {mode: NNRobotController(arm, opts, mode=mode).run(
        config.x0, config.t_final, np.random.default_rng(seed), n_samples=config.n_samples)
        for mode in ("nn", "pd")}
    nn, pd = runs["nn"], runs["pd"]
    # the same controller with learning off (F = G = 0: W = 0, V = V(0), the robust term kept):
    # tau = K_v r - v, the strongest fair baseline without the NN
    frozen = NNRobotController(arm, dataclasses.replace(opts, F=0.0, G=0.0), mode="nn").run(
        config.x0, config.t_final, np.random.default_rng(seed), n_samples=config.n_samples)
    half = 0.5 * config.t_final
    # true f(x) of the filtered-error dynamics along the NN run vs the learned f^ = W^T sigma
    n = 2
    q, qdot = nn.states[:, :n], nn.states[:, n:]
    _, qd_d, qdd_d = sinusoidal_reference(nn.t)
    edot = qd_d - qdot
    f_true = (np.einsum("...ij,...j->...i", arm.inertia(q), qdd_d + opts.Lambda * edot)
              + np.einsum("...ij,...j->...i", arm.coriolis(q, qdot), qd_d + opts.Lambda * nn.e)
              + arm.gravity_vector(q) + arm.friction(qdot))
    Zf = np.sqrt(nn.W_norm**2 + nn.V_norm**2)  # ||Z||_F, Z = diag(W, V)
    f_hat = nn.tau - (opts.Kv + opts.Kz * (Zf + opts.ZB))[:, None] * nn.r  # tau - K_v r + v
    late = nn.t >= half
    f_err = float(np.sqrt(np.mean(np.sum((f_hat[late] - f_true[late]) ** 2, -1))
                          / np.mean(np.sum(f_true[late] ** 2, -1))))
    first = nn.t < half
    # e-modification bounds of ||W^||_F and ||V^||_F (module docstring), running sup
    z = np.concatenate([np.ones((len(nn.t), 1)), nn.e, edot, *sinusoidal_reference(nn.t)], 1)
    z_norm = np.linalg.norm(z, axis=1)
    kappa = max(opts.kappa, 1e-300)
    W_bound = np.maximum.accumulate(
        (np.sqrt(opts.n_hidden) + nn.V_norm * z_norm / 4.0) / kappa)
    V_bound = np.maximum(nn.V_norm[0], np.maximum.accumulate(z_norm * nn.W_norm / (4 * kappa)))
    metrics = {
        "rms_error_nn": nn.rms_error(),
        "rms_error_pd": pd.rms_error(),
        "rms_error_nn_last_half": nn.rms_error(half),
        "rms_error_pd_last_half": pd.rms_error(half),
        "rms_ratio_last_half": nn.rms_error(half) / pd.rms_error(half),
        "max_norm_W": float(nn.W_norm.max()),
        "max_norm_V": float(nn.V_norm.max()),
        "norm_W_growth_last_half": float(nn.W_norm[late].max() / nn.W_norm[first].max()),
        "max_abs_tau_nn": float(np.abs(nn.tau).max()),
        "max_abs_tau_pd": float(np.abs(pd.tau).max()),
        "f_hat_relative_error_last_half": f_err,
        "rms_error_frozen_last_half": frozen.rms_error(half),
        "rms_ratio_vs_best_baseline": nn.rms_error(half) / min(pd.rms_error(half),
                                                                frozen.rms_error(half)),
        "W_bound_emod": float(W_bound[-1]),
        "V_bound_emod": float(V_bound[-1]),
        # max over t of ||W(t)|| / bound(t) (<= 1 by the theory)
        "norm_W_over_emod_bound": float(np.max(nn.W_norm / W_bound)),
        "norm_V_over_emod_bound": float(np.max(nn.V_norm / V_bound)),
    }
    return Result(metrics=metrics, arrays={
        "t": nn.t, "q_d": nn.q_d, "q_nn": q, "q_pd": pd.states[:, :n], "e_nn": nn.e,
        "e_pd": pd.e, "norm_W": nn.W_norm, "norm_V": nn.V_norm, "f_true": f_true,
        "f_hat": f_hat, "W_bound": W_bound, "V_bound": V_bound}, notes=[
        "tuning laws and the gains F = G = 10, kappa = 0.1, 10 hidden units are UNVERIFIED "
        "(literature, not the slide); K_z = 0.01, Z_B = 10, V(0) ~ U[-1, 1], W(0) = 0, "
        "x0 = 0, t_final = 20 s and no friction are not in the source",
        "the PD comparison is tau = K_v r alone (same K_v, Lambda, arm, x0); the NN run also "
        "has the robust term, which adds K_z (||Z|| + Z_B) < 1 % of K_v; the check compares "
        "with the better of PD and the NN controller with learning off (F = G = 0, robust term "
        "kept)",
        "the deck prints no figure or number for this controller: the checks are the NN's gain "
        "over the PD loop (pass rate over seeds) and the e-modification weight bounds (theory)",
        f"||W||_F peaks at {metrics['max_norm_W']:.3g} under its e-modification bound "
        f"{metrics['W_bound_emod']:.3g}; ||V||_F at {metrics['max_norm_V']:.3g} under "
        f"{metrics['V_bound_emod']:.3g} (the full UUB bound of the theorem needs eps_N, not "
        "computable here)",
    ])


def plot(result: Result) -> dict:
    from adpkit.plots import REFERENCE_STYLE, pyplot

    plt = pyplot()
    a = result.arrays
    t = a["t"]
    figs = {}
    fig, axes = plt.subplots(2, 1, figsize=(6, 5), sharex=True)
    for i, ax in enumerate(axes):
        ax.plot(t, a["q_nn"][:, i], color="tab:blue", label="NN controller")
        ax.plot(t, a["q_pd"][:, i], color="tab:orange", label="PD alone")
        ax.plot(t, a["q_d"][:, i], **(REFERENCE_STYLE | {"label": f"q{i + 1}d (desired)"}))
        ax.set(ylabel=f"q{i + 1} [rad]")
        ax.legend(fontsize=8, loc="upper right")
        ax.grid(alpha=0.3)
    axes[-1].set(xlabel="t [s]")
    axes[0].set(title="Joint tracking, two-link arm")
    figs["joint_tracking"] = fig
    fig, ax = plt.subplots(figsize=(6, 3.5))
    ax.plot(t, np.linalg.norm(a["e_pd"], axis=1), color="tab:orange", label="PD alone")
    ax.plot(t, np.linalg.norm(a["e_nn"], axis=1), color="tab:blue", label="NN controller")
    ax.set(xlabel="t [s]", ylabel="||e|| [rad]", title="Tracking errors", yscale="log")
    ax.legend(fontsize=8)
    ax.grid(alpha=0.3, which="both")
    figs["tracking_errors"] = fig
    fig, ax = plt.subplots(figsize=(6, 3.5))
    ax.plot(t, a["norm_W"], color="tab:blue", label="||W||_F")
    ax.plot(t, a["norm_V"], color="tab:green", label="||V||_F")
    ax.plot(t, a["W_bound"], **(REFERENCE_STYLE | {"label": "e-mod bound of ||W||_F"}))
    ax.plot(t, a["V_bound"], **(REFERENCE_STYLE | {"ls": ":", "label": "e-mod bound of ||V||_F"}))
    ax.set(xlabel="t [s]", ylabel="weight norm [-]", title="NN weight norms and their bounds",
           yscale="log")
    ax.legend(fontsize=7)
    ax.grid(alpha=0.3, which="both")
    figs["weight_norms"] = fig
    return figs


#: the NN must beat the PD loop on this fraction of the seeds (V(0) is random)
PASS_RATE = 0.9
#: (quick, full) number of seeds the pass rates are judged over
PASS_RATE_SEEDS = (3, 20)


def checks(config: Config) -> list[Check]:
    return [
        Check("rms_ratio_vs_best_baseline", 1.0, 0.0, "le", pass_rate=PASS_RATE,
              source="S1-01 / Lewis et al. 1996: the NN loop tracks no worse than the strongest "
                     "fair baseline, the better of the PD loop tau = K_v r and the same "
                     "controller with learning off (F = G = 0: tau = K_v r - v), same arm, "
                     "gains and x0, second half of the run; holds on >= "
                     f"{100 * PASS_RATE:g} % of seeds (quick {PASS_RATE_SEEDS[0]}, full "
                     f"{PASS_RATE_SEEDS[1]}: V(0) is drawn per seed)"),
        Check("norm_W_over_emod_bound", 1.0, 0.0, "le", basis="theory",
              source="e-modification bound of the W^ tuning law (module docstring): ||W^(t)||_F"
                     " <= sup ||sigma^ - sigma^' V^^T x|| / kappa, evaluated along the run"),
        Check("norm_V_over_emod_bound", 1.0, 1e-9, "le", basis="theory",
              source="e-modification bound of the V^ tuning law (module docstring): ||V^(t)||_F"
                     " <= max(||V^(0)||_F, sup ||x|| ||W^||_F / (4 kappa)), along the run; the "
                     "ratio is 1 at t = 0 (bound = ||V^(0)||), 1e-9 for its rounding"),
    ]


EXPERIMENT = register(Experiment(
    name="lewis1996_nn_robot_arm",
    description="Two-layer NN tracking controller vs the PD loop alone on the two-link arm",
    config_type=Config, run=run, plot=plot, checks=checks,
    quick={"t_final": 10.0, "n_samples": 1001},
    source="Lewis, Yesildirek & Liu, IEEE TNN 7(2), 1996; Lewis, Jagannathan & Yesildirek 1999 "
           "(deck 001 slide 3, seed-spec S1-01; arm of the Selmic-Lewis file)",
    published=(
        Published("tracking with bounded weights (no figure or number in the deck)",
                  "qualitative", "deck 001 slide 3 (S1-01)", "rms_ratio_vs_best_baseline"),
    ),
    pass_rate_seeds=PASS_RATE_SEEDS))
