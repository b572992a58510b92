"""Lewis-Yesildirek-Liu NN robot-arm tracking controller on the two-link arm (seed-spec S1-01).

Arm m1 = 0.8, m2 = 2.3, a1 = a2 = 1, g = 9.8 (VERIFIED, Selmic-Lewis file), desired
q1d = sin t, q2d = cos t. The NN controller tau = W^T sigma(V^T x) + K_v r - v is compared with
the PD loop alone, tau = K_v r, on the same arm from the same initial state. The deck gives no
figure for this controller, so the checks are the qualitative claims: the NN reduces the tracking
error of the PD loop and its weights stay bounded. The learned f^ is also compared with the
true f(x) = M(qdd_d + Lambda edot) + V_m(qd_d + Lambda e) + G + F of the model (reported only:
tracking does not require f^ = f).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from adpkit.applications.nn_robot_controller import (
    NNRobotController,
    NNRobotControllerOptions,
    sinusoidal_reference,
)
from adpkit.applications.robot_arm import TwoLinkArm
from adpkit.reproductions.base import Check, Experiment, Result, register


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
    }
    return Result(metrics=metrics, arrays={
        "t": nn.t, "q_d": nn.q_d, "q_nn": q, "q_pd": pd.states[:, :n], "e_nn": nn.e,
        "e_pd": pd.e, "norm_W": nn.W_norm, "norm_V": nn.V_norm, "f_true": f_true,
        "f_hat": f_hat}, notes=[
        "tuning laws and the gains F = G = 10, kappa = 0.1, 10 hidden units are UNVERIFIED "
        "(literature, not the slide); K_z = 0.01, Z_B = 10, V(0) ~ U[-1, 1], W(0) = 0, "
        "x0 = 0, t_final = 20 s and no friction are not in the source",
        "the PD comparison is tau = K_v r alone (same K_v, Lambda, arm, x0); the NN run also "
        "has the robust term, which adds K_z (||Z|| + Z_B) < 1 % of K_v",
        "the deck prints no figure or number for this controller: the checks are qualitative",
    ])


def plot(result: Result) -> dict:
    from adpkit.plots import pyplot

    plt = pyplot()
    a = result.arrays
    t = a["t"]
    figs = {}
    fig, axes = plt.subplots(2, 1, figsize=(6, 5), sharex=True)
    for i, ax in enumerate(axes):
        ax.plot(t, a["q_d"][:, i], "k--", lw=1, label=f"q{i + 1}d")
        ax.plot(t, a["q_nn"][:, i], label="NN controller")
        ax.plot(t, a["q_pd"][:, i], label="PD alone")
        ax.set(ylabel=f"q{i + 1} (rad)")
        ax.legend(fontsize=8)
    axes[-1].set(xlabel="t (s)")
    figs["joint_tracking"] = fig
    fig, ax = plt.subplots(figsize=(6, 3.5))
    ax.plot(t, np.linalg.norm(a["e_pd"], axis=1), label="PD alone")
    ax.plot(t, np.linalg.norm(a["e_nn"], axis=1), label="NN controller")
    ax.set(xlabel="t (s)", ylabel="||e|| (rad)", title="Tracking errors", yscale="log")
    ax.legend(fontsize=8)
    figs["tracking_errors"] = fig
    fig, ax = plt.subplots(figsize=(6, 3.5))
    ax.plot(t, a["norm_W"], label="||W||_F")
    ax.plot(t, a["norm_V"], label="||V||_F")
    ax.set(xlabel="t (s)", title="NN weight norms")
    ax.legend(fontsize=8)
    figs["weight_norms"] = fig
    return figs


def checks(config: Config) -> list[Check]:
    return [
        Check("rms_ratio_last_half", 1.0, 0.0, "le",
              source="S1-01: the NN loop reduces the PD tracking error (qualitative)"),
        Check("norm_W_growth_last_half", 1.5, 0.0, "le",
              source="S1-01 UUB weights: the second half may not grow ||W|| by > 50 %"),
        Check("max_norm_W", 1e3, 0.0, "le", source="S1-01 bounded weights (loose bound)"),
        Check("max_norm_V", 1e3, 0.0, "le", source="S1-01 bounded weights (loose bound)"),
    ]


EXPERIMENT = register(Experiment(
    name="lewis1996_nn_robot_arm",
    description="Two-layer NN tracking controller vs the PD loop alone on the two-link arm",
    config_type=Config, run=run, plot=plot, checks=checks,
    quick={"t_final": 10.0, "n_samples": 1001}))
