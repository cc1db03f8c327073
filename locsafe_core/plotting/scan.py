"""Drawing occupancy grids, walls, lidar scans, poses and covariance ellipses."""

from __future__ import annotations

from typing import Sequence

import matplotlib.pyplot as plt
import numpy as np
from matplotlib.patches import Ellipse

from ..sim.floorplan import SegmentMap
from ..slam.occupancy_grid import OccupancyGrid


def draw_grid(ax: plt.Axes, grid: OccupancyGrid, *, cmap: str = "Greys", alpha: float = 0.9) -> None:
    """The map values ``M`` as an image in world coordinates (white 0, black 1)."""
    ax.imshow(grid.values, origin="lower", extent=grid.extent, cmap=cmap, vmin=0, vmax=1,
              alpha=alpha, interpolation="nearest")
    ax.set_aspect("equal")


def draw_walls(ax: plt.Axes, world: SegmentMap, **kwargs) -> None:
    """The true wall segments as lines."""
    style = {"color": "0.2", "lw": 1.0} | kwargs
    for x0, y0, x1, y1 in world.segments:
        ax.plot([x0, x1], [y0, y1], **style)
    ax.set_aspect("equal")


def draw_scan(ax: plt.Axes, points_world: np.ndarray, **kwargs) -> None:
    """Scan end points ``(N, 2)`` in the world frame."""
    style = {"s": 9, "lw": 0} | kwargs
    ax.scatter(points_world[:, 0], points_world[:, 1], **style)


def draw_pose(ax: plt.Axes, pose: Sequence[float], *, length: float = 0.35, **kwargs) -> None:
    """A pose ``(x, y, psi)`` as an arrow of ``length`` metres along the heading."""
    style = {"color": "k", "width": length * 0.06, "length_includes_head": True,
             "head_width": length * 0.3, "head_length": length * 0.3} | kwargs
    x, y, psi = pose
    ax.arrow(x, y, length * np.cos(psi), length * np.sin(psi), **style)


def ellipse_axes(cov_xy: np.ndarray) -> tuple[float, float, float]:
    """Standard deviations along the major and minor axes (m) and the major axis angle (rad) of a 2 x 2 covariance."""
    eig, vec = np.linalg.eigh(np.asarray(cov_xy, dtype=float))
    major = vec[:, 1]
    return float(np.sqrt(max(eig[1], 0.0))), float(np.sqrt(max(eig[0], 0.0))), float(np.arctan2(major[1], major[0]))


def draw_covariance_ellipse(ax: plt.Axes, centre: Sequence[float], cov_xy: np.ndarray, *,
                            n_std: float = 3.0, **kwargs) -> Ellipse:
    """The ``n_std``-sigma ellipse of a 2 x 2 position covariance (m^2) at ``centre``."""
    major, minor, angle = ellipse_axes(cov_xy)
    style = {"fill": False, "lw": 1.6, "color": "C3"} | kwargs
    patch = Ellipse(tuple(centre), 2 * n_std * major, 2 * n_std * minor, angle=np.degrees(angle), **style)
    ax.add_patch(patch)
    return patch


def draw_log_bars(ax: plt.Axes, labels: Sequence[str], values: Sequence[float | None],
                  missing: Sequence[str], *, colors: Sequence[str] | None = None,
                  ylabel: str = "") -> None:
    """Bars on a log axis; a ``None`` value becomes a hatched bar to the top with ``missing[i]`` written in it."""
    finite = [v for v in values if v is not None]
    if not finite:
        raise ValueError("draw_log_bars needs at least one value that is not None")
    lo, hi = min(finite), max(finite)
    bottom, top = lo / 30, hi * 3e3
    ax.set_yscale("log")
    ax.set_ylim(bottom, top)
    colors = colors or [f"C{i}" for i in range(len(labels))]
    for i, (value, color) in enumerate(zip(values, colors)):
        if value is None:
            ax.bar(i, top - bottom, bottom=bottom, color="none", edgecolor="0.5", hatch="//", lw=0.8)
            ax.text(i, np.sqrt(bottom * top), missing[i], ha="center", va="center", rotation=90,
                    fontsize=8, color="0.25", bbox={"fc": "white", "ec": "none", "pad": 1.5})
        else:
            ax.bar(i, value - bottom, bottom=bottom, color=color)
            ax.text(i, value * 1.6, f"{value:.1e}", ha="center", va="bottom", fontsize=8)
    ax.set_xticks(range(len(labels)), labels)
    ax.set_ylabel(ylabel)
    ax.grid(axis="y", alpha=0.3, which="major")
