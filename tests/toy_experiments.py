"""A tiny experiment registered through ADPKIT_EXPERIMENTS, for the sweep tests (not collected)."""

from dataclasses import dataclass

import numpy as np

from adpkit.reproductions.base import Check, Experiment, Result, register


@dataclass(frozen=True)
class Config:
    n: int = 5
    scale: float = 1.0


def run(config: Config, rng: np.random.Generator) -> Result:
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
