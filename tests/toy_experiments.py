"""A tiny experiment registered through ADPKIT_EXPERIMENTS, for the sweep tests (not collected)."""

import os
import time
from dataclasses import dataclass

import numpy as np

from adpkit.reproductions.base import Check, Experiment, Gap, Published, Result, register


@dataclass(frozen=True)
class Config:
    n: int = 5
    scale: float = 1.0
    fail: bool = False  # raise, to test failing sweep points
    sleep: float = 0.0  # seconds to wait, to test killed sweeps
    log: str = ""  # a file to append "start/end <pid> <n> <scale>" lines to


def _log(config: Config, what: str) -> None:
    if config.log:
        with open(config.log, "a") as fh:
            fh.write(f"{what} {os.getpid()} {config.n} {config.scale} {time.time():.6f}\n")


def run(config: Config, rng: np.random.Generator) -> Result:
    _log(config, "start")
    if config.fail:
        raise RuntimeError(f"toy failure for n={config.n}")
    time.sleep(config.sleep)
    _log(config, "end")
    draws = rng.standard_normal(config.n) * config.scale
    return Result(metrics={"sum_sq": float(draws @ draws), "n": config.n}, arrays={"d": draws})


EXPERIMENT = register(
    Experiment(
        name="sweep_toy",
        description="toy experiment for sweep tests",
        config_type=Config,
        run=run,
        checks=lambda c: [Check("n", c.n, 0, "abs", "closed form")],
        quick={"n": 3},
    )
)


# --- a toy with every kind of check, for the report and pass-rate tests ----------------------
@dataclass(frozen=True)
class ReportConfig:
    n: int = 50
    bound: float = 0.5  # the pass-rate check: |mean of n standard normals| <= bound
    gain: float = 0.5  # x(k+1) = gain x(k): the "gap" metric is |gain^n - closed form|
    oracle_missing: bool = True  # list the oracle check as skipped


def _report_run(config: ReportConfig, rng: np.random.Generator) -> Result:
    draws = rng.standard_normal(config.n)
    k = np.arange(config.n + 1)
    x = config.gain ** k
    return Result(
        metrics={"abs_mean": float(abs(draws.mean())), "x_final": float(x[-1]),
                 "x_final_error": float(abs(x[-1] - config.gain ** config.n))},
        arrays={"k": k, "x": x, "draws": draws},
        notes=["the noise level is UNKNOWN in the toy's source (1 assumed)"],
    )


def _report_plot(result: Result) -> dict:
    from adpkit.plots import match_with_error

    a = result.arrays
    return {"decay": match_with_error(a["k"], a["x"], a["x"] * (1 + 1e-12), ["x(k)"],
                                      xlabel="k [step]", ylabel="x [-]", discrete=True)}


def _report_checks(config: ReportConfig) -> list[Check]:
    oracle = (Check.skipped("x_final_error", "the toy oracle is not installed", basis="oracle",
                            source="closed form gain^n")
              if config.oracle_missing else
              Check("x_final_error", 0.0, 1e-12, "abs", "closed form gain^n", basis="oracle"))
    return [
        Check("abs_mean", 0.0, config.bound, "abs", pass_rate=0.6,
              source="|mean| of n normals: sigma = 1/sqrt(n)"),
        Check("x_final", 0.0, 1e-3, "abs", "x(n) -> 0 for |gain| < 1", basis="theory"),
        oracle,
    ]


REPORT_TOY = register(
    Experiment(
        name="report_toy",
        description="toy experiment with pass-rate, theory and skipped checks",
        config_type=ReportConfig,
        run=_report_run,
        plot=_report_plot,
        checks=_report_checks,
        source="toy source, figure 1",
        published=(Published("x after n steps", "0", "figure 1", "x_final"),),
        gaps=(Gap("x_final_error", "closed form gain^n"),),
        pass_rate_seeds=(4, 20),
    )
)
