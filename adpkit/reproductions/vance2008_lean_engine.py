"""Lean SI engine, uncontrolled vs adaptive-critic NN output feedback (seed-spec S0-08, A7, B4).

Vance, He, Kaul, Jagannathan & Drallmeier, IEEE TCST 16(2), 2008 (slides 56-59) on the Daw model
(:mod:`adpkit.applications.engine`, parameters UNVERIFIED, noise UNKNOWN: 1 % Gaussian on AF
and MF).
Figures: COV of heat release vs phi0 (sweep), return maps y(k+1) vs y(k) uncontrolled and
controlled, the heat-release time series around the switch-on and the control u(k). The
hardware numbers (COV 0.3851 -> 0.1364) are NOT reproducible by simulation; A7 checks only
their arithmetic (labelled ``arithmetic``: it is no reproduction).

B4 (controlled COV < uncontrolled) is judged against the fair baselines, computed in the same run
on the same noise, because most of the raw reduction cov_ratio is the 3.9 % fuel enrichment of
the controller's target:

* controller + enrichment against the enrichment alone (open loop at phi0 (1 + enrichment));
* the controller alone (target = the plant's own fixed point) against the uncontrolled engine;
* the controller alone against an open loop given the same net fuel as the controller injects
  (phi0 (1 + mean u / MF)): its reduction is more than a hidden enrichment.

The engine is stochastic (noise, random NN input weights), so each comparison is a pass rate over
seeds (``Experiment.pass_rate_seeds``).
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
from adpkit.reproductions._engine_figures import Y_UNIT, return_maps, switch_on_axes
from adpkit.reproductions.base import Check, Experiment, Published, Result, register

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

    def open_loop(enrichment: float) -> np.ndarray:
        """Heat release of the open loop at phi0 (1 + enrichment), fuel noise scaled with it."""
        rich = DawEngine(phi0=config.phi0 * (1 + enrichment), noise_AF=config.noise,
                         noise_MF=config.noise)
        return rich.rollout(rich.fixed_point(), T, noise=d * [1.0, 1 + enrichment]).heat_release

    res = closed(config.enrichment)
    same_point = closed(0.0)
    unc = eng.rollout(xs, T, noise=d)
    y_rich = open_loop(config.enrichment)
    a = on + config.discard
    # the controller alone injects net fuel mean(u) / MF > 0: the open loop given that fuel
    fuel_alone = float(np.mean(same_point.inputs[a:]) / eng.MF)
    y_same_fuel = open_loop(fuel_alone)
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
        "cov_uncontrolled_enriched": float(coefficient_of_variation(y_rich[a:])),
        "cov_controlled_no_enrichment": float(
            coefficient_of_variation(same_point.heat_release[a:])),
        "mean_u_over_MF": float(np.mean(res.inputs[a:]) / eng.MF),
        "observer_rel_error_x2": float(np.mean(err[a:, 1]) / xs[1]),
        "hardware_reduction": 1.0 - HARDWARE_COV_CONTROLLED / HARDWARE_COV_UNCONTROLLED,
        "max_weight_norm": float(res.weight_norms.max()),
    }
    # the fair comparisons (issue 10): each against the strongest baseline on the same noise
    cov_same_fuel = float(coefficient_of_variation(y_same_fuel[a:]))
    metrics |= {
        "cov_reduction": 1.0 - metrics["cov_ratio"],
        "ratio_controlled_vs_enrichment": cov_c / metrics["cov_uncontrolled_enriched"],
        "ratio_controller_alone": metrics["cov_controlled_no_enrichment"] / cov_u,
        "mean_u_over_MF_no_enrichment": fuel_alone,
        "cov_same_fuel_open_loop": cov_same_fuel,
        "ratio_controller_alone_vs_same_fuel":
            metrics["cov_controlled_no_enrichment"] / cov_same_fuel,
        "max_weight_norm_no_enrichment": float(same_point.weight_norms.max()),
    }
    return Result(metrics=metrics, arrays={
        "y_uncontrolled": unc.heat_release, "y_controlled": res.heat_release, "u": res.inputs,
        "y_enrichment_alone": y_rich, "y_controller_alone": same_point.heat_release,
        "states": res.states, "estimates": res.estimates, "sweep_phi0": np.array(config.sweep_phi0),
        "sweep_cov": np.array(covs), "switch_on": np.array(on)}, notes=[
        "Daw-model parameters are literature values, UNVERIFIED; AF = 1 and the 1 % Gaussian "
        "noise on AF and MF are UNKNOWN in the spec (defaults not in the source)",
        f"phi0 = {config.phi0} instead of the slides' 0.77: with these parameters phi0 = 0.77 "
        "shows no dispersion beyond the noise (see the sweep)",
        "the hardware COVs 0.3851 / 0.1364 are NOT reproducible by simulation; only their "
        "arithmetic (A7, basis 'arithmetic': no reproduction) is checked; B4 is judged against "
        "the fair baselines on the same noise (module docstring), as pass rates over seeds",
        "controller laws DERIVED (not in the spec); its target is the operating point at "
        f"phi0 (1 + {config.enrichment}) after the slide's '0.77 + 3.9 %'. Much of the reduction "
        "comes from that enrichment: compare cov_uncontrolled_enriched (enrichment alone, open "
        "loop) and cov_controlled_no_enrichment (controller at the uncontrolled operating point)",
        f"fair comparisons: controller + enrichment {cov_c:.3g} vs enrichment alone "
        f"{metrics['cov_uncontrolled_enriched']:.3g}; controller alone "
        f"{metrics['cov_controlled_no_enrichment']:.3g} vs uncontrolled {cov_u:.3g} and vs the "
        f"open loop given the controller's net fuel (+{100 * fuel_alone:.2g} % of MF) "
        f"{cov_same_fuel:.3g}",
    ])




def plot(result: Result) -> dict:
    from adpkit.plots import plot_dt, pyplot

    plt = pyplot()
    a = result.arrays
    on = int(a["switch_on"])
    figs = {}
    fig, ax = plt.subplots(figsize=(5, 3.5))
    ax.plot(a["sweep_phi0"], a["sweep_cov"], "o", ms=5, label="uncontrolled, 1 % noise")
    ax.set(xlabel="phi0 (fresh equivalence ratio) [-]", ylabel="COV of heat release [-]",
           title="COV vs phi0 (uncontrolled)")
    ax.legend(fontsize=8)
    ax.grid(alpha=0.3)
    figs["cov_vs_phi0"] = fig
    figs["return_maps"] = return_maps(a, on, "Return map")
    fig, axs, k, w = switch_on_axes(a, on, "upper left")
    plot_dt(axs[1], k[w], a["u"][w], label="u(k), controller + enrichment", color="tab:blue")
    axs[1].set(xlabel="cycle k [cycle]", ylabel=f"u(k) {Y_UNIT}")
    axs[1].legend(fontsize=7, loc="upper left")
    figs["switch_on_series"] = fig
    return figs


#: pass rate of the seed-judged checks: the comparison must hold on >= 90 % of the seeds
PASS_RATE = 0.9
#: (quick, full) number of seeds the pass rates are judged over
PASS_RATE_SEEDS = (3, 20)


def checks(config: Config) -> list[Check]:
    seeds = (f"holds on >= {100 * PASS_RATE:g} % of seeds (quick {PASS_RATE_SEEDS[0]}, full "
             f"{PASS_RATE_SEEDS[1]}): the engine noise "
             "and the NN's random input weights change with the seed")
    return [
        Check("hardware_reduction", 0.6458, 5e-5, "abs", basis="arithmetic",
              source="A7 arithmetic on the two printed hardware COVs (no reproduction): "
                     "1 - 0.1364/0.3851 = 0.6458, tolerance half a unit of the 4th printed "
                     "digit"),
        Check("ratio_controlled_vs_enrichment", 1.0, 0.0, "le", pass_rate=PASS_RATE,
              source="B4, fair form: controller + enrichment no worse than the strongest fair "
                     "baseline, the enrichment alone (open loop at phi0 (1 + enrichment), same "
                     f"noise, same run); {seeds}"),
        Check("ratio_controller_alone", 1.0, 0.0, "le", pass_rate=PASS_RATE,
              source="B4, fair form: the controller alone (target = the plant's fixed point) "
                     f"no worse than the uncontrolled engine on the same noise; {seeds}"),
        Check("ratio_controller_alone_vs_same_fuel", 1.0, 0.0, "le", pass_rate=PASS_RATE,
              source="baseline: the controller alone no worse than an open loop given its "
                     "own net fuel (phi0 (1 + mean u / MF), same noise): its reduction is not "
                     f"a hidden enrichment; {seeds}"),
        Check("cov_uncontrolled", 0.1, 0.0, "ge", pass_rate=PASS_RATE,
              source="S0-08 lesson: lean phi0 disperses far beyond the noise; 0.1 = 10 x the "
                     "COV the 1 % noise alone gives (the sweep's stoichiometric point, ~0.01); "
                     f"{seeds}"),
        Check("max_weight_norm", 100.0, 0.0, "le", pass_rate=PASS_RATE,
              source="UUB of the NN weights (S0-09 Lyapunov analysis; no bound computable for "
                     "the DERIVED laws): 100 = a tenth of the controller's divergence guard "
                     f"weight_bound = 1e3, so drift fails here before the guard stops a run; "
                     f"{seeds}"),
    ]


EXPERIMENT = register(Experiment(
    name="vance2008_lean_engine",
    description="Lean SI engine (Daw model): COV uncontrolled vs adaptive-critic NN controller",
    config_type=Config, run=run, plot=plot, checks=checks,
    quick={"n_steps": 1500, "switch_on": 500, "sweep_steps": 800},
    source="Vance, He, Kaul, Jagannathan & Drallmeier, IEEE TCST 16(2), 2008 (deck slides "
           "56-59, seed-spec S0-08; checks A7, B4)",
    published=(
        Published("uncontrolled COV of heat release, hardware, phi = 0.77", "0.3851",
                  "slide 59 (S0-08)", "cov_uncontrolled"),
        Published("controlled COV, hardware, phi = 0.77 + 3.9 %", "0.1364", "slide 59 (S0-08)",
                  "cov_controlled"),
        Published("reduced cyclic dispersion", "64 % (1 - 0.1364/0.3851 = 0.6458)",
                  "slide 59 (S0-08), A7", "cov_reduction"),
        Published("NOx / HC / CO reduction, fuel efficiency", "> 90 % / 30 % / 10 %, +10 %",
                  "slide 56 (S0-08)", ""),
    ),
    pass_rate_seeds=PASS_RATE_SEEDS))
