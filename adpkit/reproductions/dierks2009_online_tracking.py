"""Dierks & Jagannathan CDC 2009, online optimal tracking example (seed-spec S0-07, Figs. 17-20).

x1+ = -sin(0.5 x2) + u1, x2+ = -cos(1.4 x2) sin(0.9 x1) + u2 (g = I; signs RECONSTRUCTED), desired
x_d = [sin(0.25k), cos(0.25k)], 25-RBF feedforward, critic 10 sigmoid units + bias (j = 11),
actor 10 sigmoid units, all weights from zero, alpha_ec = alpha_ea = 0.1, alpha_d = 0.05,
probing noise variance 0.04.

Baselines, all on the same probing-noise sequence (recovered from the learned run as
w_k = x_{k+1} - f(x_k) - g u_k) and judged by the tracking cost (34) of the same weights,
r_e = e^T Q_e e + u_e^T R_e u_e with u_e = u - u_d and the TRUE feedforward u_d of (37):

* the known-model LQ tracker (the strongest fair reference): the exact feedforward (37)
  u_d = g^{-1}(x_{d,k+1} - f(x_{d,k})) plus the LQ feedback u_e = -K_k e_k of the error dynamics
  linearized along the reference, e+ = J_f(x_{d,k}) e + g u_e, with the time-varying Riccati
  recursion for Q_e = R_e = I (run backward over the run plus a margin, so that no gain of the
  run feels the end of the horizon);
* the known-model feedforward with the learner's initial feedback only, u = u_d + K0 e;
* the initial controller alone, u = K0 e (no feedforward; what the learner starts from).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np

from adpkit.learners.online_tracker import (
    OnlineTrackerOptions,
    rotating_reference,
)
from adpkit.reproductions.base import Check, Experiment, Gap, Published, Result, register
from adpkit.reproductions.paper_factories import dierks2009_tracker

#: per-seed bound on the learned tracker's cost over the known-model LQ tracker's
LQ_FACTOR = 2.0
#: fraction of seeds on which it must hold (the sigmoid input weights and the noise are random)
PASS_RATE = 0.9
#: extra backward steps of the Riccati recursion beyond the run (its gains converge in ~10)
RICCATI_MARGIN = 200


@dataclass(frozen=True)
class Config:
    """x0, run length, the sigmoid input weights, the RBF grid and rcond are UNKNOWN in the
    source (defaults not in the source); gains, j, noise and unit counts are the slide's: the
    defaults of :class:`OnlineTrackerOptions` (``tracker``, e.g. ``--set tracker.rcond=0.2``).
    The costs are compared over the last ``cost_fraction`` of the run (the RMS error's window)."""

    n_steps: int = 3000
    tracker: OnlineTrackerOptions = OnlineTrackerOptions()
    x0: tuple[float, float] = (0.0, 0.0)
    cost_fraction: float = 0.25


def lq_tracker_gains(system: Any, desired: np.ndarray, Q: np.ndarray, R: np.ndarray,
                     margin: int = RICCATI_MARGIN) -> np.ndarray:
    """Time-varying LQ gains K_k (T, m, n), u_e = -K_k e_k, of the error dynamics linearized
    along ``desired`` (T+1+margin, n): A_k = J_f(x_{d,k}), B_k = g(x_{d,k}); backward Riccati
    recursion P_k = Q + A_k^T P_{k+1} (A_k - B_k K_k), K_k = (R + B_k^T P_{k+1} B_k)^{-1}
    B_k^T P_{k+1} A_k from P = Q at the end of the margin. Returns the first T = len - 1 -
    margin gains."""
    xd = np.asarray(desired, float)
    A = system.f_jacobian(xd[:-1])
    B = np.asarray(system.g(xd[:-1]), float)
    n_all = len(xd) - 1
    P = np.array(Q, float)
    K = np.empty((n_all, B.shape[-1], A.shape[-1]))
    for k in range(n_all - 1, -1, -1):
        Ak, Bk = A[k], B[k]
        K[k] = np.linalg.solve(R + Bk.T @ P @ Bk, Bk.T @ P @ Ak)
        P = Q + Ak.T @ P @ (Ak - Bk @ K[k])
    return K[: n_all - margin]


def simulate_tracker(system: Any, desired: np.ndarray, noise: np.ndarray, x0: np.ndarray,
                     feedback: Any, feedforward: bool = True) -> tuple[np.ndarray, np.ndarray]:
    """States (T+1, n) and inputs (T, m) of u_k = u_{d,k} + feedback(k, e_k) (``feedforward``
    False: feedback only), x_{k+1} = f(x_k) + g(x_k) u_k + w_k, u_d of (37) from the model."""
    T = len(noise)
    xs = np.empty((T + 1, len(x0)))
    xs[0] = x0
    us = np.empty((T, system.n_inputs))
    for k in range(T):
        x, xd = xs[k], desired[k]
        u = feedback(k, x - xd)
        if feedforward:
            u = u + np.linalg.solve(system.g(x), desired[k + 1] - system.f(xd))
        us[k] = u
        xs[k + 1] = system.step(x, u) + noise[k]
    return xs, us


def tracking_cost(system: Any, desired: np.ndarray, states: np.ndarray, inputs: np.ndarray,
                  Q: np.ndarray, R: np.ndarray) -> np.ndarray:
    """r_{e,k} = e_k^T Q e_k + u_{e,k}^T R u_{e,k} per step (T,), u_e = u - u_d with the true
    feedforward u_{d,k} = g(x_k)^{-1}(x_{d,k+1} - f(x_{d,k})) of (37)."""
    e = states[:-1] - desired[:-1]
    rhs = (desired[1:] - system.f(desired[:-1]))[..., None]
    u_d = np.linalg.solve(np.asarray(system.g(states[:-1])), rhs)[..., 0]
    u_e = inputs - u_d
    return np.einsum("ki,ij,kj->k", e, Q, e) + np.einsum("ki,ij,kj->k", u_e, R, u_e)


def run(config: Config, rng: np.random.Generator) -> Result:
    opts = config.tracker
    net_seed, noise_seed = rng.integers(2**32, size=2)
    xd = rotating_reference(config.n_steps)
    learner = dierks2009_tracker(np.random.default_rng(net_seed), opts)
    res = learner.run(config.x0, xd, np.random.default_rng(noise_seed))
    base = dierks2009_tracker(np.random.default_rng(net_seed), opts, learn=False).run(
        config.x0, xd, np.random.default_rng(noise_seed))
    norms = {
        "theta": np.linalg.norm(res.theta_hist.reshape(len(xd), -1), axis=1),
        "W_ec": np.linalg.norm(res.W_ec_hist, axis=1),
        "W_ea": np.linalg.norm(res.W_ea_hist.reshape(len(xd), -1), axis=1),
    }
    metrics = {
        "rms_error_last_quarter": res.rms_error(0.25),
        "rms_error_initial_controller": base.rms_error(0.25),
        "rms_ratio": res.rms_error(0.25) / base.rms_error(0.25),
        "noise_std_floor": float(np.sqrt(2 * opts.noise_variance)),
        **{f"max_norm_{k}": float(v.max()) for k, v in norms.items()},
    }

    # known-model baselines on the same noise, judged by the same cost (34)
    system, Q, R = learner.system, learner.cost.Q, learner.cost.R
    w = res.states[1:] - system.step(res.states[:-1], res.inputs)  # the probing noise w_k
    T = config.n_steps
    K = lq_tracker_gains(system, rotating_reference(T + RICCATI_MARGIN), Q, R)
    x0 = np.asarray(config.x0, float)
    runs = {
        "learned": (res.states, res.inputs),
        "lq": simulate_tracker(system, xd, w, x0, lambda k, e: -K[k] @ e),
        "ff_initial_feedback": simulate_tracker(system, xd, w, x0, lambda k, e: opts.K0 * e),
        "initial": (base.states, base.inputs),
    }
    n_tail = max(int(round(config.cost_fraction * T)), 1)
    costs = {name: tracking_cost(system, xd, xs, us, Q, R) for name, (xs, us) in runs.items()}
    for name, r in costs.items():
        metrics[f"cost_{name}"] = float(r[-n_tail:].mean())
    e_lq = runs["lq"][0] - xd
    metrics.update({
        "rms_error_lq": float(np.sqrt(np.mean(np.sum(e_lq[-n_tail:] ** 2, axis=1)))),
        "cost_ratio_learned_lq": metrics["cost_learned"] / metrics["cost_lq"],
        "cost_ratio_ff_initial_feedback_lq": metrics["cost_ff_initial_feedback"]
        / metrics["cost_lq"],
        "cost_ratio_initial_lq": metrics["cost_initial"] / metrics["cost_lq"],
        "cost_gap_closed": (metrics["cost_initial"] - metrics["cost_learned"])
        / (metrics["cost_initial"] - metrics["cost_lq"]),
        "cost_noise_floor": float(np.trace(Q) * opts.noise_variance),
        "noise_variance_sample": float(np.var(w)),
    })
    return Result(metrics=metrics, arrays={
        "k": np.arange(len(xd)), "x": res.states, "x_d": xd, "e": res.errors,
        "e_initial": base.errors, "e_lq": e_lq,
        **{f"cost_{name}": r for name, r in costs.items()},
        **{f"norm_{k}": v for k, v in norms.items()}}, notes=[
        "signs of the example's dynamics are RECONSTRUCTED (S0-05b); x0 = (0, 0), 3000 steps, "
        "random fixed sigmoid input weights, a 5x5 RBF grid on [-1.2, 1.2]^2 and the "
        "pseudo-inverse cutoff rcond = 0.1 are not in the source",
        "critic with 10 sigmoid units + a bias unit so that j = 11 = L (a guess of the spec); "
        "u_e = 0.1 e stays in the loop as the initial stabilizing control",
        "noise_std_floor = sqrt(2 * 0.04) is the RMS of the probing noise alone: no causal "
        "controller can push the RMS error much below it (cost_noise_floor = tr(Q_e) * 0.04 "
        "per step likewise for the cost)",
        "baselines on the same noise, over the last "
        f"{n_tail} steps, cost (34) per step with the true feedforward (37): known-model LQ "
        f"tracker {metrics['cost_lq']:.4f} (exact feedforward + time-varying Riccati feedback "
        "along x_d), known-model feedforward with the initial feedback 0.1 e "
        f"{metrics['cost_ff_initial_feedback']:.4f}, initial controller alone "
        f"{metrics['cost_initial']:.4f}; learned tracker {metrics['cost_learned']:.4f} "
        f"({metrics['cost_ratio_learned_lq']:.2f} x the LQ tracker)",
    ])


def plot(result: Result) -> dict:
    from adpkit.plots import REFERENCE_STYLE, line_styles, plot_dt, pyplot

    plt = pyplot()
    a = result.arrays
    k = a["k"]
    figs = {}
    last = slice(max(len(k) - 200, 0), None)
    for i in range(2):  # Figs. 17-18
        fig, ax = plt.subplots(figsize=(6.4, 3.6), layout="constrained")
        plot_dt(ax, k[last], a["x"][last, i], label=f"x{i + 1} (online tracker)",
                color="tab:blue")
        plot_dt(ax, k[last], a["x_d"][last, i], label=f"x{i + 1}d (desired)",
                **(REFERENCE_STYLE | {"ls": "--"}))
        ax.set(xlabel="k [step]", ylabel=f"x{i + 1} [-]",
               title=f"Tracking of x{i + 1}d (last {len(k[last])} steps)")
        ax.legend(fontsize=8)
        ax.grid(alpha=0.3)
        figs[f"tracking_x{i + 1}"] = fig
    fig, ax = plt.subplots(figsize=(6.4, 3.8), layout="constrained")  # Fig. 19
    st = line_styles(3)
    for key, lab, s in (("e_initial", "initial controller 0.1 e alone", st[1]),
                        ("e", "online tracker", st[0]),
                        ("e_lq", "known-model LQ tracker", st[2])):
        plot_dt(ax, k, np.linalg.norm(a[key], axis=1), label=lab, color=s["color"], lw=0.5)
    ax.axhline(result.metrics["noise_std_floor"], **(REFERENCE_STYLE | {
        "label": "noise floor sqrt(2 * 0.04)"}))
    ax.set(xlabel="k [step]", ylabel="||e|| [-]", title="Tracking errors (same noise)")
    ax.set_yscale("log")
    ax.legend(fontsize=8)
    ax.grid(alpha=0.3, which="both")
    figs["tracking_errors"] = fig
    # tracking cost (34), running mean over 100 steps, against the baselines
    fig, ax = plt.subplots(figsize=(6.4, 3.8), layout="constrained")
    kk = k[:-1]
    width = min(100, len(kk))
    kernel = np.ones(width) / width
    st = line_styles(4)
    for (key, lab), s in zip((("cost_learned", "online tracker"),
                              ("cost_ff_initial_feedback", "known f: feedforward + 0.1 e"),
                              ("cost_initial", "initial controller 0.1 e alone"),
                              ("cost_lq", "known-model LQ tracker")), st, strict=True):
        avg = np.convolve(a[key], kernel, mode="valid")
        style = (REFERENCE_STYLE | {"lw": 0.9}) if key == "cost_lq" else {"color": s["color"]}
        plot_dt(ax, kk[width - 1:], avg, label=lab, **style)
    ax.axhline(result.metrics["cost_noise_floor"], color="0.4", ls=":", lw=1.2,
               label="noise floor tr(Q_e) 0.04")
    ax.set_yscale("log")
    ax.set(xlabel="k [step]", ylabel="r_e, 100-step mean [-]",
           title="Tracking cost (34) per step (dashed: known-model LQ tracker)")
    ax.legend(fontsize=7)
    ax.grid(alpha=0.3, which="both")
    figs["tracking_cost"] = fig
    fig, ax = plt.subplots(figsize=(6.4, 3.6), layout="constrained")  # Fig. 20
    st = line_styles(3)
    for (name, lab), s in zip((("theta", "feedforward theta (25 RBF x 2)"),
                               ("W_ec", "critic W_ec (10 sigmoid + bias)"),
                               ("W_ea", "actor W_ea (10 sigmoid x 2)")), st, strict=True):
        plot_dt(ax, k, a[f"norm_{name}"], label=f"||{lab}||", color=s["color"])
    ax.set(xlabel="k [step]", ylabel="weight norm [-]", title="Weight norms")
    ax.legend(fontsize=8)
    ax.grid(alpha=0.3)
    figs["weight_norms"] = fig
    return figs


def checks(config: Config) -> list[Check]:
    window = f"cost (34) per step over the last {config.cost_fraction:.0%} of the run"
    return [
        Check("cost_ratio_learned_lq", LQ_FACTOR, 0.0, "le", pass_rate=PASS_RATE, source=(
            "strongest fair baseline, computed in the run on the same noise: the known-model "
            "LQ tracker (exact feedforward (37) + time-varying Riccati feedback on the error "
            f"linearized along x_d, Q_e = R_e = I); {window}. Per seed the learned tracker "
            f"costs at most {LQ_FACTOR:g} x the LQ tracker, i.e. its excess over the known-model "
            "optimum is at most that optimum's own cost (S0-07 claims near-optimal tracking "
            "without a number: the factor is adpkit's reading of 'near-optimal', not the "
            "source's, and the learned tracker also stays above known feedforward + 0.1 e, "
            f"see the notes); must hold on >= {PASS_RATE:.0%} of the seeds (random sigmoid "
            "input weights and noise)")),
        Check("cost_gap_closed", 0.5, 0.0, "ge", basis="baseline", source=(
            "baselines computed in the run on the same noise: the initial controller u = 0.1 e "
            "alone (what the learner starts from) and the known-model LQ tracker; "
            f"{window}. (J_initial - J_learned) / (J_initial - J_LQ) >= 0.5: the learned "
            "tracker's cost is closer to the known-model optimum than to its start")),
    ]


EXPERIMENT = register(Experiment(
    name="dierks2009_online_tracking",
    description="Online near-optimal tracker (RBF feedforward + critic/actor) on S0-07's example",
    config_type=Config, run=run, plot=plot, checks=checks, quick={"n_steps": 1500},
    source="Dierks & Jagannathan, CDC 2009 pp. 6750-6755, tracking example (deck 000 slides "
           "51-54, Figs. 17-20; seed-spec S0-07)",
    published=(
        Published("tracking of x_d = [sin 0.25k, cos 0.25k]", "achieved (Figs. 17-19, no "
                  "numbers)", "slides 51-54", "rms_error_last_quarter"),
        Published("all parameters", "bounded, converge to constants (Fig. 20, no numbers)",
                  "slide 54", "max_norm_theta"),
        Published("probing noise variance", "0.04", "slides 51-54", "noise_variance_sample"),
    ),
    gaps=(Gap("cost_ratio_learned_lq", "known-model LQ tracker (exact feedforward + "
                                       "time-varying Riccati feedback of the linearized error "
                                       "dynamics; the LQ optimum of the linearization)"),),
    pass_rate_seeds=(3, 30)))
