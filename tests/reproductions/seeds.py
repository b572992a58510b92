"""One way for the reproduction tests to judge pass-rate checks over seeds in memory."""

from collections.abc import Iterable
from typing import Any

import numpy as np

from adpkit.reproductions._runner import RunRecord, run_experiment


def over_seeds(exp: Any, config: Any, seeds: Iterable[int], **kwargs: Any) -> RunRecord:
    """``run_experiment`` at seed 0, with its pass-rate checks judged over seed 0 and
    ``seeds`` (each run with ``config``; nothing written unless ``kwargs`` say so)."""
    others = list(seeds)
    return run_experiment(exp, config, seed=0, other_seeds=lambda: [
        (s, exp.run(config, np.random.default_rng(s)).metrics) for s in others], **kwargs)
