"""Registered reproductions of the seed figures and tables (one module each)."""

from adpkit.reproductions.base import (
    BASES,
    Check,
    Experiment,
    Gap,
    Published,
    Result,
    get_experiment,
    register,
    registry,
)

__all__ = [
    "BASES", "Check", "Experiment", "Gap", "Published", "Result",
    "get_experiment", "register", "registry",
]
