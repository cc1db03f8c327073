"""Learning curves: mean over seeds with a spread band (the cleanrl habit)."""

from __future__ import annotations

from typing import Mapping, Sequence

import matplotlib.pyplot as plt
import numpy as np


def plot_mean_band(ax: plt.Axes, x: Sequence[float], runs: np.ndarray, *, label: str,
                   color: str | None = None, band: str = "std", log_y: bool = False):
    """Plot the mean of ``runs`` (shape ``(n_seeds, len(x))``) with a band;
    returns the mean's line (so callers can match its colour).

    ``band``: ``"std"`` (mean ± one standard deviation over seeds),
    ``"minmax"`` (range over seeds) or ``"none"``. The label carries the
    number of seeds so a reader knows how much the band means.
    """
    runs = np.atleast_2d(np.asarray(runs, dtype=float))
    x = np.asarray(x, dtype=float)
    if runs.shape[1] != len(x):
        raise ValueError(f"runs has {runs.shape[1]} points per seed but x has {len(x)}")
    mean = np.nanmean(runs, axis=0)
    (line,) = ax.plot(x, mean, label=f"{label} (n={runs.shape[0]})", color=color, lw=1.8)
    if runs.shape[0] > 1 and band != "none":
        if band == "std":
            sd = np.nanstd(runs, axis=0)
            lo, hi = mean - sd, mean + sd
        elif band == "minmax":
            lo, hi = np.nanmin(runs, axis=0), np.nanmax(runs, axis=0)
        else:
            raise ValueError(f"band must be 'std', 'minmax' or 'none', got {band!r}")
        ax.fill_between(x, lo, hi, color=line.get_color(), alpha=0.2, lw=0)
    if log_y:
        ax.set_yscale("log")
    return line


def learning_curves(x: Sequence[float], curves: Mapping[str, np.ndarray], *, xlabel: str,
                    ylabel: str, title: str = "", ax: plt.Axes | None = None,
                    band: str = "std", log_y: bool = False) -> plt.Figure:
    """One axes with a mean-and-band curve per entry of ``curves``."""
    if ax is None:
        fig, ax = plt.subplots(figsize=(6.4, 4.0))
    else:
        fig = ax.figure
    for label, runs in curves.items():
        plot_mean_band(ax, x, runs, label=label, band=band, log_y=log_y)
    ax.set_xlabel(xlabel)
    ax.set_ylabel(ylabel)
    if title:
        ax.set_title(title)
    ax.grid(alpha=0.3)
    ax.legend(frameon=False)
    return fig
