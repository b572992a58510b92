"""Shared test configuration: headless plotting, no progress bars, deterministic RNG helper."""

import os

import matplotlib
import numpy as np
import pytest

matplotlib.use("Agg")
os.environ.setdefault("ADPKIT_PROGRESS", "0")


@pytest.fixture
def rng() -> np.random.Generator:
    return np.random.default_rng(12345)
