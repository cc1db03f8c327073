"""Pictures of the tabular learners: the cliff grid, cost curves, estimator spreads."""

from __future__ import annotations

import warnings
from typing import Mapping, Sequence

import matplotlib.pyplot as plt
import numpy as np
from matplotlib.colors import ListedColormap
from matplotlib.lines import Line2D

from ..rl.tabular.cliff import MOVES, CliffWalk

_CLIFF_COLOR = "#8c6d4f"


def draw_cliff(ax: plt.Axes, grid: CliffWalk) -> None:
    """The bare grid: cliff cells shaded, start S and goal G marked, row 0 at the top."""
    cells = grid.cliff.reshape(grid.rows, grid.cols).astype(float)
    ax.imshow(cells, cmap=ListedColormap(["#f7f7f2", _CLIFF_COLOR]), vmin=0, vmax=1,
              extent=(-0.5, grid.cols - 0.5, grid.rows - 0.5, -0.5))
    for k in range(grid.rows + 1):
        ax.axhline(k - 0.5, color="0.75", lw=0.6)
    for k in range(grid.cols + 1):
        ax.axvline(k - 0.5, color="0.75", lw=0.6)
    for state, text in ((grid.start_state, "S"), (grid.goal_state, "G")):
        r, c = grid.cell(state)
        ax.text(c, r, text, ha="center", va="center", fontsize=12, weight="bold", color="0.2",
                zorder=5, bbox=dict(boxstyle="circle,pad=0.2", fc="white", ec="0.4", lw=0.8))
    ax.text((grid.cols - 1) / 2, grid.rows - 1, "cliff", ha="center", va="center", color="white",
            fontsize=10)
    ax.set_xticks([])
    ax.set_yticks([])
    ax.set_xlim(-0.5, grid.cols - 0.5)
    ax.set_ylim(grid.rows - 0.5, -0.5)
    ax.set_aspect("equal")


def draw_cliff_routes(ax: plt.Axes, grid: CliffWalk,
                      routes: Mapping[str, Sequence[tuple[Sequence[int], bool, int]]],
                      colors: Mapping[str, str]) -> None:
    """Each method's distinct greedy paths; line width grows with the number of runs taking it.

    ``routes[method]`` lists ``(states, reaches_goal, n_runs)``; paths that do
    not reach the goal are dashed. Methods are offset slightly so that
    shared cells stay readable.
    """
    draw_cliff(ax, grid)
    handles = []
    n_methods = len(routes)
    for i, (name, paths) in enumerate(routes.items()):
        total = sum(c for _, _, c in paths)
        offset = 0.16 * (i - (n_methods - 1) / 2)
        for states, reached, count in paths:
            rc = np.array([grid.cell(s) for s in states], dtype=float) + offset
            ax.plot(rc[:, 1], rc[:, 0], color=colors[name], lw=1.0 + 4.0 * count / total,
                    ls="-" if reached else "--", alpha=0.85, solid_capstyle="round")
        reached = sum(c for _, r, c in paths if r)
        handles.append(Line2D([], [], color=colors[name], lw=2.5,
                              label=f"{name}: {reached}/{total} runs reach G"))
    ax.legend(handles=handles, loc="upper center", bbox_to_anchor=(0.5, -0.02), frameon=False,
              fontsize=8)


def draw_value_map(ax: plt.Axes, grid: CliffWalk, v: np.ndarray, policy: np.ndarray | None = None,
                   *, fmt: str = "{:.0f}") -> None:
    """``v (S,)`` as a heat map with its numbers, and an arrow for the most probable
    action of ``policy (S, A)`` wherever it has one (no arrow where all actions tie)."""
    values = np.where(grid.cliff, np.nan, v).reshape(grid.rows, grid.cols)
    image = ax.imshow(values, cmap="viridis", extent=(-0.5, grid.cols - 0.5, grid.rows - 0.5, -0.5))
    plt.colorbar(image, ax=ax, fraction=0.035, pad=0.02)
    low, high = np.nanmin(values), np.nanmax(values)
    for state in np.flatnonzero(grid.cliff):
        r, c = grid.cell(state)
        ax.add_patch(plt.Rectangle((c - 0.5, r - 0.5), 1, 1, color=_CLIFF_COLOR))
    for state in np.flatnonzero(~grid.cliff):
        r, c = grid.cell(state)
        ink = "black" if v[state] > low + 0.65 * (high - low) else "white"  # readable on viridis
        ax.text(c, r + 0.28, fmt.format(v[state]), ha="center", va="center", fontsize=7, color=ink)
        if policy is not None and state != grid.goal_state and np.ptp(policy[state]) > 1e-9:
            dr, dc = MOVES[int(np.argmax(policy[state]))] * 0.3
            ax.annotate("", (c + dc, r - 0.08 + dr), (c, r - 0.08),
                        arrowprops=dict(arrowstyle="-|>", color=ink, lw=1.2))
    r, c = grid.cell(grid.goal_state)
    ax.text(c, r - 0.1, "G", ha="center", va="center", color="black", weight="bold")
    ax.set_xticks([])
    ax.set_yticks([])
    ax.set_aspect("equal")


def _moving_average(runs: np.ndarray, window: int) -> np.ndarray:
    if window <= 1:
        return runs
    kernel = np.ones(window) / window
    return np.stack([np.convolve(r, kernel, mode="valid") for r in runs])


def cost_curves(ax: plt.Axes, x: Sequence[float], curves: Mapping[str, np.ndarray],
                colors: Mapping[str, str], *, smooth: int = 1, optimum: float | None = None) -> None:
    """Median over runs (line) and interquartile band of positive costs, log scale.

    ``curves[name]`` is ``(B, len(x))``; each run is first smoothed by a
    moving average of ``smooth`` points (plotted at the window's last point).
    ``nan`` (an undefined cost) is left out of the median.
    """
    x = np.asarray(x, dtype=float)
    top = 0.0
    for name, runs in curves.items():
        runs = _moving_average(np.atleast_2d(np.asarray(runs, dtype=float)), smooth)
        xs = x[len(x) - runs.shape[1]:]
        with warnings.catch_warnings():
            warnings.simplefilter("ignore", RuntimeWarning)  # all-nan columns
            lo, mid, hi = np.nanpercentile(runs, [25, 50, 75], axis=0)
        ax.plot(xs, mid, color=colors[name], lw=1.8, label=f"{name} (n={runs.shape[0]})")
        top = max(top, float(np.nanmax(hi)))
        if runs.shape[0] > 1:
            ax.fill_between(xs, lo, hi, color=colors[name], alpha=0.18, lw=0)
    if optimum is not None:
        ax.axhline(optimum, color="0.3", ls=":", lw=1.2, label=f"optimal policy (cost {optimum:g})")
    ax.set_yscale("log")
    ax.set_ylim(top=top * 25)  # room for the legend above the curves
    ax.grid(alpha=0.3, which="both")
    ax.legend(frameon=False, fontsize=7.5, title="median, interquartile band", title_fontsize=7.5,
              loc="upper right")


def value_scatter(ax: plt.Axes, exact: np.ndarray, estimates: Mapping[str, np.ndarray]) -> None:
    """Estimated against exact V per state; states an estimate never visited are left out."""
    lo, hi = np.inf, -np.inf
    for (name, est), marker in zip(estimates.items(), "os^"):
        keep = np.isfinite(est) & np.isfinite(exact)
        rmse = float(np.sqrt(np.mean((est[keep] - exact[keep]) ** 2)))
        ax.scatter(exact[keep], est[keep], marker=marker, s=26, alpha=0.75,
                   label=f"{name}: RMSE {rmse:.2f}")
        lo, hi = min(lo, exact[keep].min(), est[keep].min()), max(hi, exact[keep].max(), est[keep].max())
    ax.plot([lo, hi], [lo, hi], color="0.3", lw=1, ls="--", label="estimate = exact")
    ax.set_xlabel(r"exact $V_\pi(s)$, Eq 3.10 solved")
    ax.set_ylabel(r"estimated $V(s)$")
    ax.grid(alpha=0.3)
    ax.legend(frameon=False, fontsize=8)


def variance_bars(ax: plt.Axes, rows: Sequence, estimators: Sequence[str],
                  colors: Sequence[str]) -> None:
    """Grouped bars of ``total_variance`` per policy (log scale) with ``signal`` marked.

    ``rows`` have ``policy``, ``estimator``, ``total_variance`` and ``signal``.
    Each bar is labelled (inside its top) with its variance relative to the group's first bar.
    """
    policies = list(dict.fromkeys(r.policy for r in rows))
    width = 0.8 / len(estimators)
    for j, (name, color) in enumerate(zip(estimators, colors)):
        values = [next(r.total_variance for r in rows if r.policy == p and r.estimator == name)
                  for p in policies]
        xs = np.arange(len(policies)) + (j - (len(estimators) - 1) / 2) * width
        ax.bar(xs, values, width=width * 0.95, color=color, label=name)
        for i, (xv, value) in enumerate(zip(xs, values)):
            first = next(r.total_variance for r in rows
                         if r.policy == policies[i] and r.estimator == estimators[0])
            ax.text(xv, value / 1.3, f"{value / first:.2g}x", ha="center", va="top", fontsize=7,
                    color="white", rotation=90)
    signal = [next(r.signal for r in rows if r.policy == p) for p in policies]
    ax.scatter(np.arange(len(policies)), signal, marker="_", s=900, color="k", zorder=3,
               label=r"$\|\nabla J\|^2$ (the signal)")
    ax.set_xticks(np.arange(len(policies)), policies, fontsize=8)
    ax.set_yscale("log")
    ax.set_ylabel(r"$\mathrm{E}\,\|g - \mathrm{E}g\|^2$ per episode (log)")
    ax.grid(alpha=0.3, axis="y", which="both")
    ax.set_axisbelow(True)
    ax.margins(y=0.15)
    ax.legend(frameon=False, fontsize=8)


def gradient_scatter(ax: plt.Axes, exact: np.ndarray, means: Mapping[str, np.ndarray],
                     colors: Sequence[str]) -> None:
    """Averaged estimates against the exact gradient, one point per (s, a) that is not zero in both."""
    exact = np.ravel(exact)
    lim = 0.0
    for (name, mean), color in zip(means.items(), colors):
        mean = np.ravel(mean)
        keep = (exact != 0) | (mean != 0)
        ax.scatter(exact[keep], mean[keep], s=18, alpha=0.7, color=color, label=name)
        lim = max(lim, np.abs(exact[keep]).max(), np.abs(mean[keep]).max())
    ax.plot([-lim, lim], [-lim, lim], color="0.3", lw=1, ls="--")
    ax.set_xlim(-1.05 * lim, 1.05 * lim)
    ax.set_ylim(-1.05 * lim, 1.05 * lim)
    ax.set_xlabel(r"exact $\partial J / \partial\theta_{s,a}$ (Eq 3.19)")
    ax.set_ylabel("mean of the sampled estimates")
    ax.grid(alpha=0.3)
    ax.legend(frameon=False, fontsize=8)
