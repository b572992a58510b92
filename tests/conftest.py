"""Shared test configuration: headless plotting, no progress bars, deterministic RNG helper."""

import os

# small dense problems: BLAS threads only contend on a 2-core machine (set before numpy loads)
os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")
os.environ.setdefault("OMP_NUM_THREADS", "1")

import matplotlib  # noqa: E402
import numpy as np  # noqa: E402
import pytest  # noqa: E402

matplotlib.use("Agg")
os.environ.setdefault("ADPKIT_PROGRESS", "0")


@pytest.fixture
def rng() -> np.random.Generator:
    return np.random.default_rng(12345)
