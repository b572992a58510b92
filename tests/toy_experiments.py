"""A tiny experiment registered through ADPKIT_EXPERIMENTS, for the sweep tests (not collected)."""

import os
import time
from dataclasses import dataclass

import numpy as np

from adpkit.reproductions.base import Check, Experiment, Result, register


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
