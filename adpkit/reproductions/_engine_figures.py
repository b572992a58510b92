"""Figures shared by the two engine reproductions (vance2008 lean, shih2008 EGR)."""

from __future__ import annotations

from typing import Any

import numpy as np

from adpkit.plots import REFERENCE_STYLE, plot_dt, pyplot

#: heat release and fuel are in normalized fuel-mass units (AF = 1), not the slides' J / mg
Y_UNIT = "[fuel mass, AF = 1]"

#: the four runs both experiments compare, with their legend names and colours
RUNS = (("y_uncontrolled", "uncontrolled", "tab:gray"),
        ("y_controlled", "controller + enrichment", "tab:blue"),
        ("y_controller_alone", "controller alone", "tab:green"),
        ("y_enrichment_alone", "enrichment alone", "tab:orange"))


def return_maps(arrays: dict[str, np.ndarray], on: int, title_prefix: str) -> Any:
    """y(k+1) against y(k) from the switch-on onward for the four runs, as markers (a return
    map is a set of points, never a curve). Returns the Figure."""
    plt = pyplot()
    fig, axs = plt.subplots(2, 2, figsize=(8, 7.5), sharex=True, sharey=True)
    for ax, (key, title, color) in zip(axs.flat, RUNS, strict=True):
        y = arrays[key][on:]
        ax.plot(y[:-1], y[1:], ".", ms=2, color=color, label=title)
        ax.set(xlabel=f"y(k) {Y_UNIT}", ylabel=f"y(k+1) {Y_UNIT}",
               title=f"{title_prefix}, {title}")
        ax.legend(fontsize=7, loc="upper left", markerscale=4)
        ax.grid(alpha=0.3)
    fig.tight_layout()
    return fig


def switch_on_axes(arrays: dict[str, np.ndarray], on: int,
                   legend_loc: str) -> tuple[Any, Any, np.ndarray, slice]:
    """The two-panel series around the switch-on: heat release (uncontrolled and controlled)
    drawn on top, the switch-on dashed in both panels. Returns (figure, axes, k, window); the
    caller draws the control in ``axes[1]``."""
    plt = pyplot()
    n = len(arrays["y_controlled"])
    k = np.arange(n)
    w = slice(max(on - 500, 0), min(on + 500, n))
    fig, axs = plt.subplots(2, 1, figsize=(7, 5), sharex=True)
    for key, label, color in RUNS[:2]:
        plot_dt(axs[0], k[w], arrays[key][w], label=label, color=color)
    for ax in axs:
        ax.axvline(on, **(REFERENCE_STYLE | {"label": "control switched on"}))
        ax.grid(alpha=0.3)
    axs[0].set(ylabel=f"y(k) {Y_UNIT}", title="Heat release around the switch-on")
    axs[0].legend(fontsize=7, loc=legend_loc)
    return fig, axs, k, w
