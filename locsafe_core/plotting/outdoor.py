"""Plots of the outdoor landmark task (Figs 4.1, 4.7, 4.9-4.11)."""

from __future__ import annotations

import matplotlib.pyplot as plt
import numpy as np
from matplotlib.patches import Circle

from .slam import ESTIMATE_COLOR, TRUE_COLOR

OBSTACLE_COLOR = "#9ec5e8"


def draw_world(ax: plt.Axes, world, *, sensing_range: float | None = None,
               landmark_estimate: np.ndarray | None = None) -> None:
    """Landmarks (dots) with their obstacle discs, start, goal (star), and
    optionally the sensing circle at the start and FastSLAM's landmark
    estimates (red crosses), in the style of thesis Fig 4.7."""
    for p in world.landmarks:
        ax.add_patch(Circle(p, world.landmark_radius, color=OBSTACLE_COLOR, alpha=0.55, lw=0))
    ax.scatter(*world.landmarks.T, s=8, color="black", zorder=3, label="landmarks (1 m discs)")
    ax.plot(*world.start[:2], "o", color="tab:green", ms=7, zorder=6, label="start")
    ax.plot(*world.goal, "*", color="tab:blue", ms=15, mec="navy", zorder=6, label="goal")
    if sensing_range is not None:
        ax.add_patch(Circle(world.start[:2], sensing_range, fill=False, color="tab:green", lw=1.2,
                            label=f"{sensing_range:g} m sensing range"))
    if landmark_estimate is not None:
        seen = ~np.isnan(landmark_estimate[:, 0])
        ax.scatter(*landmark_estimate[seen].T, marker="x", color=ESTIMATE_COLOR, s=28, lw=1.3,
                   zorder=4, label="FastSLAM landmark estimates")
    x0, x1, y0, y1 = world.bounds
    ax.set_xlim(x0, x1)
    ax.set_ylim(y0, y1)
    ax.set_aspect("equal")
    ax.set_xlabel("x (m)")
    ax.set_ylabel("y (m)")


def draw_episode(ax: plt.Axes, world, record, *, outcome: str | None = None,
                 show_estimate: bool = True) -> None:
    """An episode over its world: true path (blue), estimated path (red dashed)."""
    draw_world(ax, world)
    true = np.asarray(record.true_path)
    ax.plot(*true[:, :2].T, color=TRUE_COLOR, lw=1.6, label="true path")
    if show_estimate:
        est = np.asarray(record.estimated_path)
        ax.plot(*est[:, :2].T, color=ESTIMATE_COLOR, lw=1.2, ls="--", label="estimated path")
    ax.plot(*true[-1, :2], "s", color=TRUE_COLOR, ms=5, zorder=6)
    if outcome:
        ax.set_title(outcome.replace("_", " "), fontsize=10)


def episode_grid(worlds, records, outcomes, *, ncols: int = 3, show_estimate: bool = True,
                 suptitle: str = "") -> plt.Figure:
    """Several episodes side by side, one legend for all."""
    n = len(records)
    nrows = int(np.ceil(n / ncols))
    fig, axes = plt.subplots(nrows, ncols, figsize=(4.2 * ncols, 4.2 * nrows), squeeze=False)
    for ax, w, r, o in zip(axes.flat, worlds, records, outcomes):
        draw_episode(ax, w, r, outcome=o, show_estimate=show_estimate)
    for ax in axes.flat[n:]:
        ax.axis("off")
    handles, labels = axes.flat[0].get_legend_handles_labels()
    fig.legend(handles, labels, loc="upper center", ncol=min(len(labels), 3 * ncols), frameon=False,
               fontsize=9)
    if suptitle:
        fig.suptitle(suptitle, y=0.995)
    fig.tight_layout(rect=(0, 0, 1, 0.9 if ncols == 1 else 0.93))
    return fig


#: Colours of the search memory's cell classes (known safe, unknown, blind, blocked).
MEMORY_COLORS = ("#cfe8cf", "#ffffff", "#f3c9c0", "#7f8c99")


def draw_search_memory(ax: plt.Axes, memory, goal: np.ndarray, *, route_length: float = np.inf) -> None:
    """A :class:`~locsafe_core.planning.search_memory.SearchMemory` as an image
    of its cell classes, its mapped landmarks (red crosses) and its route from
    the robot's last pose to ``goal`` (dashed), over which the caller draws."""
    from matplotlib.colors import ListedColormap
    from matplotlib.patches import Patch

    c = memory.config
    cost = memory.cell_costs()
    classes = np.select([cost == 1.0, cost == c.unknown_cost, cost == c.blind_cost], [0, 1, 2], 3)
    h, w = memory.shape
    x0, y0 = memory.origin
    extent = (x0, x0 + w * c.resolution, y0, y0 + h * c.resolution)
    ax.imshow(classes.reshape(h, w), origin="lower", extent=extent, cmap=ListedColormap(MEMORY_COLORS),
              vmin=0, vmax=3, interpolation="nearest", zorder=0)
    if len(memory.landmarks):
        ax.scatter(*memory.landmarks.T, marker="x", color=ESTIMATE_COLOR, s=22, lw=1.1, zorder=4)
    route = memory.route(memory.pose, goal, route_length)
    if len(route):
        ax.plot(*route.T, color="black", ls="--", lw=1.2, zorder=5)
    ax.legend(handles=[Patch(color=col, ec="0.6", label=lab) for col, lab in zip(
        MEMORY_COLORS, ("known safe", "unknown", "blind (seen empty)", "blocked"))],
        loc="lower left", fontsize=7, framealpha=0.8)
