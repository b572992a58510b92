"""Pure plotting helpers returning matplotlib Figures; matplotlib is imported lazily."""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

import numpy as np

from adpkit.errors import missing_dependency


def pyplot() -> Any:
    """matplotlib.pyplot with the non-interactive Agg backend, or a clear error."""
    try:
        import matplotlib

        matplotlib.use("Agg", force=False)
        import matplotlib.pyplot as plt
    except ImportError as exc:
        raise missing_dependency("matplotlib", "plots") from exc
    return plt


def lines_with_references(
    x: np.ndarray,
    series: np.ndarray,
    labels: Sequence[str],
    references: Sequence[float] | None = None,
    *,
    title: str = "",
    xlabel: str = "iteration",
    ylabel: str = "",
    ax: Any = None,
) -> Any:
    """Plot each column of ``series`` against ``x`` with optional dashed reference lines.

    Returns the Figure.
    """
    plt = pyplot()
    if ax is None:
        fig, ax = plt.subplots(figsize=(6, 4))
    else:
        fig = ax.figure
    series = np.asarray(series)
    series = series.reshape(len(x), -1)
    for j in range(series.shape[1]):
        (line,) = ax.plot(x, series[:, j], label=labels[j] if j < len(labels) else None)
        if references is not None and j < len(references):
            ax.axhline(references[j], color=line.get_color(), ls="--", lw=0.9)
    ax.set_title(title)
    ax.set_xlabel(xlabel)
    ax.set_ylabel(ylabel)
    if labels:
        ax.legend(fontsize=8)
    ax.grid(alpha=0.3)
    return fig


def phase_plot(trajectories: dict[str, np.ndarray], *, title: str = "") -> Any:
    """x2 against x1 for each named (T+1, 2) trajectory; returns the Figure."""
    plt = pyplot()
    fig, ax = plt.subplots(figsize=(5, 5))
    for label, X in trajectories.items():
        ax.plot(X[:, 0], X[:, 1], marker=".", ms=3, label=label)
    ax.set_xlabel("x1")
    ax.set_ylabel("x2")
    ax.set_title(title)
    ax.legend(fontsize=8)
    ax.grid(alpha=0.3)
    return fig


def weight_history(
    k: np.ndarray,
    W: np.ndarray,
    labels: Sequence[str],
    references: Sequence[float] | np.ndarray,
    *,
    title: str,
    xlabel: str = "k",
    other_references: Sequence[float] | np.ndarray | None = None,
) -> Any:
    """Learned weights against time: the first ``len(labels)`` weights with their exact values
    (dashed; ``other_references`` dotted) on top, the remaining (higher-order) weights on a
    symlog axis below, so that a large transient of the small weights does not hide the main
    ones. Returns the Figure."""
    plt = pyplot()
    W = np.asarray(W).reshape(len(k), -1)
    n_main = len(labels)
    rows = 2 if W.shape[1] > n_main else 1
    fig, axes = plt.subplots(rows, 1, figsize=(6, 2.6 * rows + 1), sharex=True, squeeze=False)
    ax = axes[0, 0]
    for i, label in enumerate(labels):
        (line,) = ax.plot(k, W[:, i], label=label)
        ax.axhline(references[i], color=line.get_color(), ls="--", lw=0.9)
        if other_references is not None:
            ax.axhline(other_references[i], color=line.get_color(), ls=":", lw=1.2)
    # robust limits: short transients beyond the 1st/99th percentiles are clipped, not rescaled
    vals = np.concatenate(
        [np.nanpercentile(W[:, :n_main], [1, 99]), W[0, :n_main], np.asarray(references)]
    )
    if other_references is not None:
        vals = np.concatenate([vals, np.asarray(other_references)[:n_main]])
    lo, hi = float(vals.min()), float(vals.max())
    pad = 0.1 * max(hi - lo, 1e-12)
    ax.set_ylim(lo - pad, hi + pad)
    ax.set(ylabel="main weights", title=title)
    ax.legend(fontsize=8)
    ax.grid(alpha=0.3)
    if rows == 2:
        low = axes[1, 0]
        low.plot(k, W[:, n_main:], color="0.5", lw=0.5)
        low.set_yscale("symlog", linthresh=1e-2)
        low.set(ylabel="higher-order weights")
        low.grid(alpha=0.3)
    axes[-1, 0].set_xlabel(xlabel)
    return fig
