r"""SI engine with exhaust-gas recirculation (EGR = 18 %), adaptive-critic NN fuel control
(seed-spec S0-09, slides 60-61).

Shih, Kaul, Jagannathan & Drallmeier, "Reinforcement-learning-based dual-control methodology for
complex nonlinear discrete-time systems with application to spark engine EGR operation," IEEE TNN
19(8):1369-1388, 2008. The source's EGR model equations are UNKNOWN: the plant is the
RECONSTRUCTION :func:`adpkit.applications.engine.egr_engine` on the Daw map (carry-over fraction
F_E = F + E (1 - F), fresh charge diluted by (1 - E), CE curve shifted by ``phi_shift`` E), at
stoichiometric fresh fueling phi0 = 1 and E = 0.18. The primary controller is the derived
adaptive-critic NN output-feedback controller of :mod:`adpkit.applications.engine_controller` (NN
observer x^1, x^2, y^; action NN1 -> x^_2d; action NN2 -> u; critic); the secondary EGR-loop
controller is not built (the EGR subsystem's dynamics are UNKNOWN; E is held constant).

All runs share one noise sequence d(k) (1 % Gaussian on fresh air and fuel, UNKNOWN in the spec)
and the controller is switched on at ``switch_on``. COV = sigma_y / mu_y of the heat release over
cycles ``switch_on + discard`` onward. To separate the controller's effect from the enrichment's:

* uncontrolled: open loop at phi0 (the EGR plant);
* controller alone: controller with its target at the plant's own fixed point (same phi0);
* enrichment alone: open loop at phi0 (1 + enrichment) (fresh fuel and its noise scaled);
* both: controller with the target at the fixed point of phi0 (1 + enrichment), the slides'
  "phi + 3.9 %" (S0-08).
* same fuel: open loop at phi0 (1 + mean u / MF) with the net fuel the controller alone injects
  (the strongest fair baseline of the controller alone: is its reduction more than its fuel's?).

The checks compare each controlled run with its fair baseline on the same noise and, the engine
being stochastic (noise, random NN input weights), judge them as pass rates over seeds
(``Experiment.pass_rate_seeds``).

Figures: return maps y(k+1) vs y(k) uncontrolled and controlled (the slides' 0-1100 J axis; here
heat release is in normalized fuel-mass units, AF = 1), the heat release around the switch-on,
the control u(k) (relative to MF; the slides' mg range -2..1 has no counterpart) and the observer
estimation errors. The hardware means e_x1 = -4.76e-6, e_x2 = 3.09e-6, e_y = -0.00229 are NOT
reproducible; ours are reported (normalized by the operating point).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from adpkit.applications.engine import DawEngine, coefficient_of_variation, egr_engine
from adpkit.applications.engine_controller import (
    ClosedLoopRun,
    EngineController,
    EngineControllerOptions,
    run_closed_loop,
)
from adpkit.reproductions._engine_figures import return_maps, switch_on_axes
from adpkit.reproductions.base import Check, Experiment, Published, Result, register


@dataclass(frozen=True)
class Config:
    """egr_fraction 0.18 (slides). phi0 = 1 (stoichiometric fresh charge; the operating phi of the
    EGR slides is UNKNOWN: with the reconstruction's phi_shift = 1.75, also UNKNOWN, E = 0.18 is
    past the dilution limit there). enrichment 3.9 % after S0-08's 'phi + 3.9 %' (its use with
    EGR is an assumption). noise 1 % (UNKNOWN). switch_on 5242 as on the slides (quick: 500);
    the hardware's k has no meaning for the simulation beyond 'after a long uncontrolled run'.
    controller: the NN controller's gains, the library defaults (chosen in trials, not in the
    source); ``--set controller.alpha_1=...`` reaches them."""

    egr_fraction: float = 0.18
    phi0: float = 1.0
    phi_shift: float = 1.75
    enrichment: float = 0.039
    noise: float = 0.01
    n_steps: int = 8000
    switch_on: int = 5242
    discard: int = 100
    controller: EngineControllerOptions = EngineControllerOptions()


def _plant(config: Config, phi0: float) -> DawEngine:
    return egr_engine(DawEngine(phi0=phi0, noise_AF=config.noise, noise_MF=config.noise),
                      config.egr_fraction, config.phi_shift)


def run(config: Config, rng: np.random.Generator) -> Result:
    net_seed, noise_seed = rng.integers(2**32, size=2)
    eng = _plant(config, config.phi0)
    rich = _plant(config, config.phi0 * (1.0 + config.enrichment))
    xs, xr = eng.fixed_point(), rich.fixed_point()
    T, on = config.n_steps, config.switch_on
    d = eng.sample_noise(np.random.default_rng(noise_seed), (T,))

    def closed(target: np.ndarray) -> ClosedLoopRun:
        ctrl = EngineController(eng, target[0], target[1], np.random.default_rng(net_seed),
                                config.controller)
        return run_closed_loop(eng, ctrl, xs, d, switch_on=on)

    both = closed(xr)
    alone = closed(xs)
    unc = eng.rollout(xs, T, noise=d)
    # enrichment alone: richer fresh fuel, its 1 % noise scaled with it (same xi)
    unc_rich = rich.rollout(xr, T, noise=d * [1.0, 1.0 + config.enrichment])
    # the controller alone injects net fuel mean(u) / MF: the open loop given that same fuel
    fuel_alone = float(np.mean(alone.inputs[on + config.discard:]) / eng.MF)
    same = _plant(config, config.phi0 * (1.0 + fuel_alone))
    y_same_fuel = same.rollout(same.fixed_point(), T,
                               noise=d * [1.0, 1.0 + fuel_alone]).heat_release
    # the same fueling without EGR: the dispersion is EGR's
    no_egr = DawEngine(phi0=config.phi0, noise_AF=config.noise, noise_MF=config.noise)
    unc_no_egr = no_egr.rollout(no_egr.fixed_point(), T, noise=d / (1.0 - config.egr_fraction))

    a, b = on + config.discard, config.discard

    def cov(y: np.ndarray) -> float:
        return float(coefficient_of_variation(y[a:]))

    cov_u = cov(unc.heat_release)
    cov_rich = cov(unc_rich.heat_release)
    cov_alone, cov_both = cov(alone.heat_release), cov(both.heat_release)
    # observer errors e = x - x^, e_y = y - y^ (controlled run "both"), normalized
    e_x = both.states[:-1] - both.estimates[:-1]
    y_hat = both.output_estimates
    e_y = both.heat_release - y_hat
    y_mean_u = float(np.mean(unc.heat_release[a:]))
    y_star = float(eng.heat_release(xs))
    ar1 = np.array([eng.AF * config.noise, eng.MF * config.noise]) / np.sqrt(1.0 - eng.F**2)
    metrics = {
        "cov_uncontrolled": cov_u,
        "cov_no_egr": cov(unc_no_egr.heat_release),
        "cov_controller_alone": cov_alone,
        "cov_enrichment_alone": cov_rich,
        "cov_controlled": cov_both,
        "ratio_controller_alone": cov_alone / cov_u,
        "ratio_enrichment_alone": cov_rich / cov_u,
        "ratio_controlled": cov_both / cov_u,
        "ratio_controlled_vs_enrichment": cov_both / cov_rich,
        "mean_u_over_MF_controller_alone": float(np.mean(alone.inputs[a:]) / eng.MF),
        "mean_u_over_MF_controlled": float(np.mean(both.inputs[a:]) / eng.MF),
        "mean_e_x1_rel": float(np.mean(e_x[a:, 0]) / xs[0]),
        "mean_e_x2_rel": float(np.mean(e_x[a:, 1]) / xs[1]),
        "mean_e_y_rel": float(np.mean(e_y[a:]) / y_mean_u),
        # with the default injection gains e(k+1) = F_E e(k) + d(k) (AR(1)): its rms is
        # sigma_d / sqrt(1 - F_E^2) per component
        # (the law holds uncontrolled too: rms over cycles discard:, after the initial error)
        "rms_e_x1_over_ar1": float(np.sqrt(np.mean(e_x[b:, 0] ** 2)) / ar1[0]),
        "rms_e_x2_over_ar1": float(np.sqrt(np.mean(e_x[b:, 1] ** 2)) / ar1[1]),
        "std_ratio_controller_alone": float(np.std(alone.heat_release[a:])
                                            / np.std(unc.heat_release[a:])),
        "mean_y_over_fixed_point_uncontrolled": y_mean_u / y_star,
        "mean_y_over_fixed_point_controller_alone": float(np.mean(alone.heat_release[a:]))
        / y_star,
        "max_weight_norm": float(max(both.weight_norms.max(), alone.weight_norms.max())),
    }
    cov_same = cov(y_same_fuel)
    metrics |= {
        # COV of the no-EGR engine over the noise level: y = x2 CE with CE = 1 at phi = 1, so
        # y(k) = MF (1 + noise xi): the COV is the fuel noise itself
        "cov_no_egr_over_noise": metrics["cov_no_egr"] / config.noise,
        "cov_same_fuel_open_loop": cov_same,
        "ratio_controller_alone_vs_same_fuel": cov_alone / cov_same,
    }
    notes = [
        "the EGR model is a RECONSTRUCTION (egr_engine): the source's equations are UNKNOWN; "
        f"phi_shift = {config.phi_shift}, phi0 = {config.phi0}, AF = 1 and the 1 % noise are "
        "UNKNOWN in the spec (defaults not in the source); Daw parameters UNVERIFIED",
        "controller laws DERIVED (not in the spec); the secondary EGR-loop controller of the "
        "dual-control scheme is NOT built (E held constant)",
        f"controller alone (target = the plant's fixed point) takes the COV {cov_u:.3g} -> "
        f"{cov_alone:.3g}; enrichment alone ({100 * config.enrichment:g} % richer, open loop) "
        f"-> {cov_rich:.3g}; both -> {cov_both:.3g}: most of the reduction is the enrichment's",
        f"strongest fair baseline of the controller alone: the open loop given its net fuel "
        f"(+{100 * fuel_alone:.2g} % of MF) has COV {cov_same:.3g} against the controller's "
        f"{cov_alone:.3g} (ratio {cov_alone / cov_same:.3g}): "
        + ("the controller alone does better than its fuel" if cov_alone < cov_same else
           "the controller alone does NOT do better than its extra fuel open loop"),
        "the controller alone lowers sigma_y by the factor "
        f"{metrics['std_ratio_controller_alone']:.3g} and lifts the mean heat release from "
        f"{metrics['mean_y_over_fixed_point_uncontrolled']:.3g} to "
        f"{metrics['mean_y_over_fixed_point_controller_alone']:.3g} of the deterministic fixed "
        f"point's, with net extra fuel {100 * metrics['mean_u_over_MF_controller_alone']:.2g} % "
        "of MF (fewer partial burns): both enter its COV ratio",
        "heat release in normalized fuel-mass units (AF = 1), not the slides' joules "
        "(0-1100 J); u relative to MF, not mg",
        "hardware mean estimation errors e_x1 = -4.76e-6, e_x2 = 3.09e-6, e_y = -0.00229 are NOT "
        "reproducible; ours (relative to the operating point): "
        f"e_x1 {metrics['mean_e_x1_rel']:.3g}, e_x2 {metrics['mean_e_x2_rel']:.3g}, "
        f"e_y {metrics['mean_e_y_rel']:.3g}",
    ]
    arrays = {
        "y_uncontrolled": unc.heat_release, "y_controlled": both.heat_release,
        "y_controller_alone": alone.heat_release, "y_enrichment_alone": unc_rich.heat_release,
        "y_same_fuel": y_same_fuel,
        "u": both.inputs, "u_controller_alone": alone.inputs, "states": both.states,
        "estimates": both.estimates, "y_hat": y_hat,
        "weight_norms": both.weight_norms, "switch_on": np.array(on),
        "operating_point": xs, "MF": np.array(eng.MF),
    }
    return Result(metrics=metrics, arrays=arrays, notes=notes)




def plot(result: Result) -> dict:
    from adpkit.plots import REFERENCE_STYLE, plot_dt, pyplot

    plt = pyplot()
    a = result.arrays
    on = int(a["switch_on"])
    figs = {}
    figs["return_maps"] = return_maps(a, on, "EGR 18 %")
    fig, axs, k, sl = switch_on_axes(a, on, "lower left")
    plot_dt(axs[1], k[sl], a["u"][sl] / float(a["MF"]), label="controller + enrichment",
            color="tab:blue")
    plot_dt(axs[1], k[sl], a["u_controller_alone"][sl] / float(a["MF"]),
            label="controller alone", color="tab:green")
    axs[1].set(xlabel="cycle k [cycle]", ylabel="u(k) / MF [-]")
    axs[1].legend(fontsize=7, loc="lower left")
    figs["switch_on_series"] = fig
    fig, axs = plt.subplots(3, 1, figsize=(7, 6), sharex=True)
    xs = a["operating_point"]
    e = a["states"][:-1] - a["estimates"][:-1]
    y_mean = float(np.mean(a["y_uncontrolled"]))
    for ax, v, lab in ((axs[0], e[:, 0] / xs[0], "e_x1 / x1* [-]"),
                       (axs[1], e[:, 1] / xs[1], "e_x2 / x2* [-]"),
                       (axs[2], (a["y_controlled"] - a["y_hat"]) / y_mean, "e_y / mean y [-]")):
        plot_dt(ax, k[sl], v[sl], label=lab.split(" [")[0], color="tab:blue")
        ax.axvline(on, **(REFERENCE_STYLE | {"label": "control switched on"}))
        ax.set(ylabel=lab)
        ax.legend(fontsize=7, loc="upper right")
        ax.grid(alpha=0.3)
    axs[2].set(xlabel="cycle k [cycle]")
    axs[0].set(title="Observer estimation errors (controller + enrichment)")
    figs["estimation_errors"] = fig
    return figs


#: pass rate of the seed-judged checks: the comparison must hold on >= 90 % of the seeds
PASS_RATE = 0.9
#: (quick, full) number of seeds the pass rates are judged over
PASS_RATE_SEEDS = (3, 20)


def _sampling_sigmas(config: Config) -> tuple[float, float]:
    """Relative standard errors of (the sample std of N iid cycles, the sample rms of the
    AR(1) observer error over N' cycles): 1/sqrt(2N) and sqrt((1 + F^2)/(2 N' (1 - F^2))),
    F = F_E the carry-over fraction (the AR(1) coefficient of the error)."""
    n_cov = max(config.n_steps - config.switch_on - config.discard, 1)
    n_rms = max(config.n_steps - config.discard, 1)
    f = DawEngine().F + config.egr_fraction * (1.0 - DawEngine().F)
    return (1.0 / np.sqrt(2.0 * n_cov),
            float(np.sqrt((1.0 + f**2) / (2.0 * n_rms * (1.0 - f**2)))))


def checks(config: Config) -> list[Check]:
    seeds = (f"holds on >= {100 * PASS_RATE:g} % of seeds (quick {PASS_RATE_SEEDS[0]}, full "
             f"{PASS_RATE_SEEDS[1]}): the engine noise "
             "and the NN's random input weights change with the seed")
    se_cov, se_rms = _sampling_sigmas(config)
    return [
        Check("cov_uncontrolled", 0.1, 0.0, "ge", pass_rate=PASS_RATE,
              source="S0-09: EGR 18 % disperses (the reconstruction is calibrated so); 0.1 = "
                     f"10 x the COV of the noise alone (cov_no_egr = 1 %); {seeds}"),
        Check("cov_no_egr_over_noise", 1.0, 5 * se_cov, "rel", basis="theory",
              source="closed form: without EGR at phi = 1 CE = 1, so y(k) = MF (1 + noise xi) "
                     "and COV = the 1 % fuel noise; tolerance 5 sampling sigmas 1/sqrt(2N) of "
                     "a sample std over the N cycles measured"),
        Check("ratio_controller_alone", 1.0, 0.0, "le", pass_rate=PASS_RATE,
              source="baseline: the controller alone (target = the plant's fixed point) no "
                     f"worse than the uncontrolled engine on the same noise; {seeds}"),
        Check("ratio_controller_alone_vs_same_fuel", 1.0, 0.0, "le", pass_rate=PASS_RATE,
              source="strongest fair baseline of the controller alone: an open loop given its "
                     "net fuel (phi0 (1 + mean u / MF), same noise); below 1 means its "
                     f"reduction is more than a hidden enrichment; {seeds}",
              known_failure="NOT reproduced on the reconstructed EGR model: the controller "
                            "alone adds ~0.6 % of MF and does worse than an open loop given "
                            "the same fuel (ratio 1.12-1.24 over 20 seeds)"),
        Check("ratio_controlled_vs_enrichment", 1.0, 0.0, "le", pass_rate=PASS_RATE,
              source="baseline: control + enrichment no worse than the enrichment alone (open "
                     f"loop at phi0 (1 + enrichment), same noise); {seeds}"),
        Check("rms_e_x1_over_ar1", 1.0, 5 * se_rms, "rel", basis="theory",
              source="observer closed form: e(k+1) = F_E e(k) + d(k) (default gains), rms = "
                     "sigma_d / sqrt(1 - F_E^2); tolerance 5 sampling sigmas of the rms of an "
                     "AR(1) series, sqrt((1 + F_E^2) / (2N (1 - F_E^2)))"),
        Check("rms_e_x2_over_ar1", 1.0, 5 * se_rms, "rel", basis="theory",
              source="as rms_e_x1_over_ar1, fuel component"),
        Check("max_weight_norm", 100.0, 0.0, "le", pass_rate=PASS_RATE,
              source="UUB of the NN weights (S0-09 Lyapunov analysis; no bound computable for "
                     "the DERIVED laws): 100 = a tenth of the controller's divergence guard "
                     f"weight_bound = 1e3, so drift fails here before the guard stops a run; "
                     f"{seeds}"),
    ]


EXPERIMENT = register(Experiment(
    name="shih2008_egr",
    description="SI engine at EGR 18 % (reconstructed model): COV uncontrolled vs NN controller, "
                "controller and enrichment effects separated",
    config_type=Config, run=run, plot=plot, checks=checks,
    quick={"n_steps": 1500, "switch_on": 500},
    source="Shih, Kaul, Jagannathan & Drallmeier, IEEE TNN 19(8):1369-1388, 2008 (deck slides "
           "60-61, seed-spec S0-09)",
    published=(
        Published("mean estimation error e_x1, hardware, EGR 18 %", "-4.76e-6",
                  "slide 61 (S0-09)", "mean_e_x1_rel"),
        Published("mean estimation error e_x2, hardware, EGR 18 %", "3.09e-6",
                  "slide 61 (S0-09)", "mean_e_x2_rel"),
        Published("mean output estimation error e_y, hardware, EGR 18 %", "-0.00229",
                  "slide 61 (S0-09)", "mean_e_y_rel"),
        Published("controller switched on at cycle", "k = 5242", "slide 61 (S0-09)", ""),
        Published("return maps uncontrolled / controlled", "0-1100 J (figure only)",
                  "slide 61 (S0-09)", ""),
    ),
    pass_rate_seeds=PASS_RATE_SEEDS))
