"""Lean SI engine, uncontrolled vs adaptive-critic NN output feedback (seed-spec S0-08, A7, B4).

Vance, He, Kaul, Jagannathan & Drallmeier, IEEE TCST 16(2), 2008 (slides 56-59) on the Daw model
(:mod:`adpkit.applications.engine`, parameters UNVERIFIED, noise UNKNOWN: 1 % Gaussian on AF
and MF).
Figures: COV of heat release vs phi0 (sweep), return maps y(k+1) vs y(k) uncontrolled and
controlled, the heat-release time series around the switch-on and the control u(k). The
hardware numbers (COV 0.3851 -> 0.1364) are NOT reproducible by simulation; A7 checks only
their arithmetic, B4 the qualitative claim controlled < uncontrolled on the same noise.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from adpkit.applications.engine import DawEngine, coefficient_of_variation
from adpkit.applications.engine_controller import (
    ClosedLoopRun,
    EngineController,
    EngineControllerOptions,
    run_closed_loop,
)
from adpkit.reproductions.base import Check, Experiment, Result, register

HARDWARE_COV_UNCONTROLLED = 0.3851
HARDWARE_COV_CONTROLLED = 0.1364


@dataclass(frozen=True)
class Config:
    """phi0 = 0.70 (not the slides' 0.77: with the UNVERIFIED literature parameters the
    dispersion onset lies near phi0 = 0.72 and phi0 = 0.77 disperses no more than the noise;
    0.77 is in the sweep). enrichment: the controller's target is the operating point at
    phi0 (1 + enrichment), 3.9 % as the slide's 'phi = 0.77 + 3.9 %'. Noise 1 % (UNKNOWN).
    controller: the gains of the NN controller (``--set controller.alpha_1=...``); alpha_1 =
    0.01 here (chosen in trials, not in the source), the rest the library defaults."""

    phi0: float = 0.70
    enrichment: float = 0.039
    noise: float = 0.01
    n_steps: int = 3000
    switch_on: int = 1500
    discard: int = 200
    sweep_phi0: tuple[float, ...] = (0.66, 0.68, 0.69, 0.70, 0.71, 0.72, 0.74, 0.77, 0.85, 1.0)
    sweep_steps: int = 2000
    controller: EngineControllerOptions = EngineControllerOptions(alpha_1=0.01)


def run(config: Config, rng: np.random.Generator) -> Result:
    net_seed, noise_seed, sweep_seed = rng.integers(2**32, size=3)
    eng = DawEngine(phi0=config.phi0, noise_AF=config.noise, noise_MF=config.noise)
    xs = eng.fixed_point()
    T, on = config.n_steps, config.switch_on
    d = eng.sample_noise(np.random.default_rng(noise_seed), (T,))

    def closed(enrichment: float) -> ClosedLoopRun:
        xt = DawEngine(phi0=config.phi0 * (1 + enrichment)).fixed_point()
        ctrl = EngineController(eng, xt[0], xt[1], np.random.default_rng(net_seed),
                                config.controller)
        return run_closed_loop(eng, ctrl, xs, d, switch_on=on)

    res = closed(config.enrichment)
    same_point = closed(0.0)
    unc = eng.rollout(xs, T, noise=d)
    rich = DawEngine(phi0=config.phi0 * (1 + config.enrichment), noise_AF=config.noise,
                     noise_MF=config.noise)
    unc_rich = rich.rollout(rich.fixed_point(), T, noise=d * [1.0, 1 + config.enrichment])
    a = on + config.discard
    cov_u = float(coefficient_of_variation(unc.heat_release[a:]))
    cov_c = float(coefficient_of_variation(res.heat_release[a:]))
    # COV vs phi0 sweep, batched over phi0 values with a common noise sequence (relative)
    srng = np.random.default_rng(sweep_seed)
    xi = srng.standard_normal((config.sweep_steps, 2))
    covs = []
    for p in config.sweep_phi0:
        e = DawEngine(phi0=p, noise_AF=config.noise, noise_MF=config.noise)
        r = e.rollout(e.fixed_point(), config.sweep_steps,
                      noise=xi * [e.AF * e.noise_AF, e.MF * e.noise_MF])
        covs.append(float(r.cov(config.discard)))
    err = np.abs(res.states - res.estimates)
    metrics = {
        "cov_uncontrolled": cov_u,
        "cov_controlled": cov_c,
        "cov_ratio": cov_c / cov_u,
        "cov_uncontrolled_enriched": float(coefficient_of_variation(unc_rich.heat_release[a:])),
        "cov_controlled_no_enrichment": float(
            coefficient_of_variation(same_point.heat_release[a:])),
        "mean_u_over_MF": float(np.mean(res.inputs[a:]) / eng.MF),
        "observer_rel_error_x2": float(np.mean(err[a:, 1]) / xs[1]),
        "hardware_reduction": 1.0 - HARDWARE_COV_CONTROLLED / HARDWARE_COV_UNCONTROLLED,
        "max_weight_norm": float(res.weight_norms.max()),
    }
    return Result(metrics=metrics, arrays={
        "y_uncontrolled": unc.heat_release, "y_controlled": res.heat_release, "u": res.inputs,
        "states": res.states, "estimates": res.estimates, "sweep_phi0": np.array(config.sweep_phi0),
        "sweep_cov": np.array(covs), "switch_on": np.array(on)}, notes=[
        "Daw-model parameters are literature values, UNVERIFIED; AF = 1 and the 1 % Gaussian "
        "noise on AF and MF are UNKNOWN in the spec (defaults not in the source)",
        f"phi0 = {config.phi0} instead of the slides' 0.77: with these parameters phi0 = 0.77 "
        "shows no dispersion beyond the noise (see the sweep)",
        "the hardware COVs 0.3851 / 0.1364 are NOT reproducible by simulation; only their "
        "arithmetic (A7) is checked; B4 is the qualitative claim on the same noise",
        "controller laws DERIVED (not in the spec); its target is the operating point at "
        f"phi0 (1 + {config.enrichment}) after the slide's '0.77 + 3.9 %'. Much of the reduction "
        "comes from that enrichment: compare cov_uncontrolled_enriched (enrichment alone, open "
        "loop) and cov_controlled_no_enrichment (controller at the uncontrolled operating point)",
    ])


def plot(result: Result) -> dict:
    from adpkit.plots import pyplot

    plt = pyplot()
    a = result.arrays
    on = int(a["switch_on"])
    figs = {}
    fig, ax = plt.subplots(figsize=(5, 3.5))
    ax.plot(a["sweep_phi0"], a["sweep_cov"], "o-")
    ax.set(xlabel="phi0", ylabel="COV of heat release", title="COV vs phi0 (uncontrolled)")
    figs["cov_vs_phi0"] = fig
    fig, axs = plt.subplots(1, 2, figsize=(8, 4), sharex=True, sharey=True)
    for ax, key, title in ((axs[0], "y_uncontrolled", "uncontrolled"),
                           (axs[1], "y_controlled", "controlled")):
        y = a[key][on:]
        ax.plot(y[:-1], y[1:], ".", ms=2)
        ax.set(xlabel="y(k)", ylabel="y(k+1)", title=f"Return map, {title}")
    figs["return_maps"] = fig
    fig, axs = plt.subplots(2, 1, figsize=(7, 5), sharex=True)
    k = np.arange(len(a["y_controlled"]))
    w = slice(max(on - 500, 0), on + 500)
    axs[0].plot(k[w], a["y_controlled"][w], lw=0.6)
    axs[0].axvline(on, color="k", ls="--")
    axs[0].set(ylabel="y (heat release)", title="Control switched on at the dashed line")
    axs[1].plot(k[w], a["u"][w], lw=0.6)
    axs[1].set(xlabel="k", ylabel="u(k) (fuel)")
    figs["switch_on_series"] = fig
    return figs


def checks(config: Config) -> list[Check]:
    return [
        Check("hardware_reduction", 0.6458, 5e-5, "abs",
              source="A7: 1 - 0.1364/0.3851 (exact arithmetic, 4 digits)"),
        Check("cov_ratio", 1.0, 0.0, "le",
              source="B4 qualitative: controlled COV < uncontrolled, same noise"),
        Check("cov_uncontrolled", 0.1, 0.0, "ge",
              source="S0-08: dispersion at lean phi0 with 1 % noise (measured ~0.3)"),
        Check("max_weight_norm", 100.0, 0.0, "le", source="UUB: weights stay bounded"),
    ]


EXPERIMENT = register(Experiment(
    name="vance2008_lean_engine",
    description="Lean SI engine (Daw model): COV uncontrolled vs adaptive-critic NN controller",
    config_type=Config, run=run, plot=plot, checks=checks,
    quick={"n_steps": 1500, "switch_on": 500, "sweep_steps": 800}))
