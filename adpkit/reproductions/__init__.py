"""Registered reproductions of the seed figures and tables (one module each)."""

from adpkit.reproductions.base import (
    Check,
    Experiment,
    Result,
    get_experiment,
    register,
    registry,
)

__all__ = ["Check", "Experiment", "Result", "get_experiment", "register", "registry"]
