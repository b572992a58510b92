"""Pure plotting helpers returning matplotlib Figures; matplotlib is imported lazily."""

from __future__ import annotations

import re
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


# --- figure conventions for publication-quality figures (the reproductions use these) --------
#: style of an exact or reference curve: dashed black, drawn on top so it stays visible
REFERENCE_STYLE: dict[str, Any] = {"ls": "--", "color": "k", "lw": 1.1, "zorder": 5}


def line_styles(n: int) -> list[dict[str, Any]]:
    """``n`` distinguishable (colour, line style) pairs: tab10 colours, then the same colours
    dashed, dotted and dash-dotted, so that up to 40 lines never repeat a style."""
    plt = pyplot()
    colors = plt.get_cmap("tab10").colors
    dashes = ["-", "--", ":", "-."]
    return [{"color": colors[i % 10], "ls": dashes[(i // 10) % 4]} for i in range(n)]


def plot_dt(ax: Any, k: np.ndarray, y: np.ndarray, label: str | None = None,
            **kwargs: Any) -> Any:
    """A discrete-time series as markers (up to 80 samples) or as a step line (more), so DT
    data is never drawn as if it were continuous. Returns the artist."""
    k = np.asarray(k)
    y = np.asarray(y)
    if k.size <= 80:
        kwargs.setdefault("marker", "o")
        kwargs.setdefault("ms", 3.5)
        kwargs.setdefault("ls", "")
        return ax.plot(k, y, label=label, **kwargs)[0]
    kwargs.setdefault("lw", 0.9)
    return ax.step(k, y, where="post", label=label, **kwargs)[0]


def match_with_error(
    x: np.ndarray,
    values: np.ndarray,
    references: np.ndarray,
    labels: Sequence[str],
    *,
    xlabel: str,
    ylabel: str,
    title: str = "",
    discrete: bool = False,
    reference_label: str = "exact",
) -> Any:
    """Computed curves (solid, or DT markers/steps when ``discrete``) with their references
    dashed on top, and below an error panel |value - reference| on a log axis, for matches too
    close to see (1e-10). ``values``/``references``: (len(x), m) or (len(x),). Returns the
    Figure."""
    plt = pyplot()
    x = np.asarray(x)
    V = np.asarray(values, float).reshape(len(x), -1)
    R = np.asarray(references, float).reshape(len(x), -1)
    fig, (top, low) = plt.subplots(2, 1, figsize=(6.4, 5.6), sharex=True,
                                   gridspec_kw={"height_ratios": [2.2, 1]})
    styles = line_styles(V.shape[1])
    for j in range(V.shape[1]):
        lab = labels[j] if j < len(labels) else None
        if discrete:
            plot_dt(top, x, V[:, j], label=lab, color=styles[j]["color"])
        else:
            top.plot(x, V[:, j], label=lab, **styles[j])
        top.plot(x, R[:, j], **(REFERENCE_STYLE | {"label": reference_label if j == 0 else None}))
        err = np.abs(V[:, j] - R[:, j])
        # exact zeros are left out (a log axis cannot show them; a floor would stretch it)
        low.semilogy(x, np.where(err > 0, err, np.nan), color=styles[j]["color"], lw=0.9,
                     marker="." if discrete else None, ls="" if discrete else "-")
    top.set(ylabel=ylabel, title=title)
    top.legend(fontsize=8, ncol=2 if V.shape[1] > 4 else 1)
    top.grid(alpha=0.3)
    quantity, bracket, unit = ylabel.partition(" [")
    low.set(xlabel=xlabel, ylabel=f"|{quantity} - {reference_label}|" + (f" [{unit}" if bracket
                                                                        else ""))
    low.grid(alpha=0.3, which="both")
    fig.tight_layout()
    return fig


def unlabelled_axes(fig: Any) -> list[str]:
    """Descriptions of the visible axes of ``fig`` that draw data but lack an x or y label, or
    whose label has no unit in square brackets ("t [s]", "k [step]", "x1 [-]" for a
    dimensionless or unit-free quantity); a shared x axis may carry its label on the bottom
    panel only. Empty for a good figure."""
    problems = []
    axes = [ax for ax in fig.get_axes() if ax.get_visible() and ax.axison]
    for i, ax in enumerate(axes):
        if not (ax.lines or ax.collections or ax.images or ax.patches):
            continue
        if getattr(ax, "_colorbar", None) is not None or ax.get_label() == "<colorbar>":
            continue
        name = ax.get_title() or f"axes {i}"
        ylabel = ax.get_ylabel().strip()
        shared = [o for o in ax.get_shared_x_axes().get_siblings(ax) if o is not ax]
        xlabel = ax.get_xlabel().strip() or next(
            (o.get_xlabel().strip() for o in shared if o.get_xlabel().strip()), "")
        for which, label in (("x", xlabel), ("y", ylabel)):
            if not label:
                problems.append(f"{name}: no {which} label")
            elif not _UNIT.search(label):
                problems.append(f"{name}: {which} label {label!r} has no [unit]")
    return problems


_UNIT = re.compile(r"\[[^\]]+\]")
