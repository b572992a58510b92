"""Dierks & Jagannathan CDC 2009, online optimal tracking example (seed-spec S0-07, Figs. 17-20).

x1+ = -sin(0.5 x2) + u1, x2+ = -cos(1.4 x2) sin(0.9 x1) + u2 (g = I; signs RECONSTRUCTED), desired
x_d = [sin(0.25k), cos(0.25k)], 25-RBF feedforward, critic 10 sigmoid units + bias (j = 11),
actor 10 sigmoid units, all weights from zero, alpha_ec = alpha_ea = 0.1, alpha_d = 0.05,
probing noise variance 0.04. Compared with the initial controller u = 0.1 e alone, same noise.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from adpkit.learners.online_tracker import (
    OnlineTrackerOptions,
    rotating_reference,
)
from adpkit.reproductions.base import Check, Experiment, Result, register
from adpkit.reproductions.paper_factories import dierks2009_tracker


@dataclass(frozen=True)
class Config:
    """x0, run length, the sigmoid input weights, the RBF grid and rcond are UNKNOWN in the
    source (defaults not in the source); gains, j, noise and unit counts are the slide's: the
    defaults of :class:`OnlineTrackerOptions` (``tracker``, e.g. ``--set tracker.rcond=0.2``)."""

    n_steps: int = 3000
    tracker: OnlineTrackerOptions = OnlineTrackerOptions()
    x0: tuple[float, float] = (0.0, 0.0)


def run(config: Config, rng: np.random.Generator) -> Result:
    opts = config.tracker
    net_seed, noise_seed = rng.integers(2**32, size=2)
    xd = rotating_reference(config.n_steps)
    res = dierks2009_tracker(np.random.default_rng(net_seed), opts).run(
        config.x0, xd, np.random.default_rng(noise_seed))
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
    return Result(metrics=metrics, arrays={
        "k": np.arange(len(xd)), "x": res.states, "x_d": xd, "e": res.errors,
        "e_initial": base.errors, **{f"norm_{k}": v for k, v in norms.items()}}, notes=[
        "signs of the example's dynamics are RECONSTRUCTED (S0-05b); x0 = (0, 0), 3000 steps, "
        "random fixed sigmoid input weights, a 5x5 RBF grid on [-1.2, 1.2]^2 and the "
        "pseudo-inverse cutoff rcond = 0.1 are not in the source",
        "critic with 10 sigmoid units + a bias unit so that j = 11 = L (a guess of the spec); "
        "u_e = 0.1 e stays in the loop as the initial stabilizing control",
        "noise_std_floor = sqrt(2 * 0.04) is the RMS of the probing noise alone: no causal "
        "controller can push the RMS error much below it",
    ])


def plot(result: Result) -> dict:
    from adpkit.plots import pyplot

    plt = pyplot()
    a = result.arrays
    k = a["k"]
    figs = {}
    for i in range(2):  # Figs. 17-18
        fig, ax = plt.subplots(figsize=(6, 3.5))
        ax.plot(k, a["x"][:, i], label=f"x{i + 1}")
        ax.plot(k, a["x_d"][:, i], "--", label=f"x{i + 1}d")
        ax.set(xlabel="k", title=f"Tracking of x{i + 1}d", xlim=(k[-1] - 200, k[-1]))
        ax.legend(fontsize=8)
        figs[f"tracking_x{i + 1}"] = fig
    fig, ax = plt.subplots(figsize=(6, 3.5))  # Fig. 19
    ax.plot(k, np.linalg.norm(a["e_initial"], axis=1), color="0.6", lw=0.6,
            label="initial controller alone")
    ax.plot(k, np.linalg.norm(a["e"], axis=1), lw=0.6, label="online tracker")
    ax.set(xlabel="k", ylabel="||e||", title="Tracking errors")
    ax.legend(fontsize=8)
    figs["tracking_errors"] = fig
    fig, ax = plt.subplots(figsize=(6, 3.5))  # Fig. 20
    for name in ("theta", "W_ec", "W_ea"):
        ax.plot(k, a[f"norm_{name}"], label=f"||{name}||")
    ax.set(xlabel="k", title="Weight norms")
    ax.legend(fontsize=8)
    figs["weight_norms"] = fig
    return figs


def checks(config: Config) -> list[Check]:
    return [
        Check("rms_ratio", 0.5, 0.0, "le",
              source="S0-07 'tracking is achieved'; vs the initial controller, same noise"),
        Check("max_norm_theta", 100.0, 0.0, "le", source="S0-07 parameters stay bounded"),
        Check("max_norm_W_ec", 100.0, 0.0, "le", source="S0-07 parameters stay bounded"),
        Check("max_norm_W_ea", 100.0, 0.0, "le", source="S0-07 parameters stay bounded"),
    ]


EXPERIMENT = register(Experiment(
    name="dierks2009_online_tracking",
    description="Online near-optimal tracker (RBF feedforward + critic/actor) on S0-07's example",
    config_type=Config, run=run, plot=plot, checks=checks, quick={"n_steps": 1500}))
