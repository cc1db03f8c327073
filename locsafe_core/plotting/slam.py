"""Plots for particle-filter SLAM: particles, landmark ellipses, paths, N_eff, pose error."""

from __future__ import annotations

import matplotlib.pyplot as plt
import numpy as np
from matplotlib.patches import Circle, Ellipse

from .curves import plot_mean_band

#: Landmark ellipses are drawn at this many standard deviations.
ELLIPSE_SIGMA = 3.0

TRUE_COLOR, ESTIMATE_COLOR, LANDMARK_COLOR = "tab:blue", "tab:red", "black"
BLIND_COLOR = "0.85"


def covariance_ellipse(mean: np.ndarray, cov: np.ndarray, n_std: float = ELLIPSE_SIGMA,
                       **kwargs) -> Ellipse:
    """The ``n_std``-sigma ellipse of a 2-D Gaussian, as a matplotlib patch."""
    values, vectors = np.linalg.eigh(cov)
    values = np.clip(values, 0.0, None)
    angle = np.degrees(np.arctan2(vectors[1, 1], vectors[0, 1]))
    width, height = 2 * n_std * np.sqrt(values[1]), 2 * n_std * np.sqrt(values[0])
    return Ellipse(tuple(mean), width, height, angle=angle, **kwargs)


def plot_landmark_map(ax: plt.Axes, true_landmarks: np.ndarray, estimate: np.ndarray,
                      cov: np.ndarray, n_std: float = ELLIPSE_SIGMA, magnify: float = 1.0) -> None:
    """True landmarks (dots), estimates (crosses) and their ``n_std``-sigma ellipses.

    ``estimate (L, 2)`` holds NaN for landmarks never seen; those get no cross.
    ``magnify`` scales the ellipses (not the crosses) when they are too small to
    see at the map's scale; the legend says so.
    """
    seen = ~np.isnan(estimate[:, 0])
    ellipses = f"{n_std:g}-sigma ellipses" + (f" drawn x{magnify:g}" if magnify != 1.0 else "")
    ax.scatter(*true_landmarks.T, s=14, color=LANDMARK_COLOR, zorder=3, label="true landmarks")
    ax.scatter(*estimate[seen].T, marker="x", s=22, lw=1.0, color=ESTIMATE_COLOR, zorder=4,
               label=f"estimated landmarks ({ellipses})")
    for mean, c in zip(estimate[seen], cov[seen]):
        ax.add_patch(covariance_ellipse(mean, c, n_std * magnify, fill=False, lw=0.9,
                                        color=ESTIMATE_COLOR, zorder=4))
    ax.set_aspect("equal")
    ax.set_xlabel("x (m)")
    ax.set_ylabel("y (m)")


def plot_paths(ax: plt.Axes, true_poses: np.ndarray, estimates: np.ndarray) -> None:
    """True and estimated paths (``(T, 3)`` poses), start marked."""
    ax.plot(*true_poses[:, :2].T, color=TRUE_COLOR, lw=1.4, label="true path")
    ax.plot(*estimates[:, :2].T, color=ESTIMATE_COLOR, lw=1.1, ls="--", label="estimated path")
    ax.plot(*true_poses[0, :2], marker="o", ms=6, color=TRUE_COLOR, mfc="white", zorder=5, label="start")


def plot_particles(ax: plt.Axes, poses: np.ndarray, *, label: str, color: str) -> None:
    """Particle positions ``(N, 3)`` as small dots."""
    ax.scatter(*poses[:, :2].T, s=5, color=color, alpha=0.6, lw=0, zorder=5, label=label)


def sensor_range(ax: plt.Axes, pose: np.ndarray, max_range: float) -> None:
    """The sensor's range circle around ``pose``."""
    ax.add_patch(Circle(tuple(pose[:2]), max_range, fill=False, ls=":", lw=0.9, color="tab:green",
                        label=f"{max_range:g} m sensor range"))


def shade_blind(ax: plt.Axes, t: np.ndarray, blind: np.ndarray, label: str = "no landmark in range") -> None:
    """Shade the time spans where ``blind`` (same length as ``t``) is true."""
    blind = np.asarray(blind, dtype=bool)
    edges = np.flatnonzero(np.diff(np.concatenate([[0], blind.view(np.int8), [0]])))
    dt = t[1] - t[0] if len(t) > 1 else 1.0
    for i, (start, stop) in enumerate(zip(edges[::2], edges[1::2])):
        ax.axvspan(t[start] - dt / 2, t[stop - 1] + dt / 2, color=BLIND_COLOR, lw=0, zorder=0,
                   label=label if i == 0 else None)


def plot_n_eff(ax: plt.Axes, t: np.ndarray, n_eff: np.ndarray, n_particles: int,
               resampled: np.ndarray, threshold_fraction: float = 0.5) -> None:
    """N_eff over time (Eq 3.33), the resampling threshold and the resampling events."""
    ax.plot(t, n_eff, color="tab:blue", lw=0.7, label=r"$N_\mathrm{eff}$ after the weight update")
    ax.axhline(threshold_fraction * n_particles, color="black", ls="--", lw=1.0,
               label=f"threshold N/2 = {threshold_fraction * n_particles:g}")
    events = np.flatnonzero(resampled)
    ax.plot(t[events], n_eff[events], ".", color="tab:red", ms=3.5,
            label=f"resampled here ({events.size} events)")
    ax.set_ylim(0, 1.05 * n_particles)
    ax.set_xlabel("time (s)")
    ax.set_ylabel(r"$N_\mathrm{eff}$ (particles)")


def plot_pose_error(ax: plt.Axes, t: np.ndarray, errors: np.ndarray, spreads: np.ndarray) -> None:
    """Position error (m) and particle spread over seeds: ``(n_seeds, T)`` arrays."""
    plot_mean_band(ax, t, errors, label="position error |estimate - truth|", color="tab:red")
    plot_mean_band(ax, t, spreads, label="particle spread (weighted std)", color="tab:purple", band="none")
    ax.set_xlabel("time (s)")
    ax.set_ylabel("metres")
    ax.set_ylim(bottom=0)
    ax.grid(alpha=0.3)
    ax.legend(loc="upper left", fontsize=8, frameon=True, framealpha=0.9)
