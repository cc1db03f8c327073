"""Where can the robot be, given ranges to known landmarks? (thesis Fig 4.2)

With range-only measurements ``r_k`` to landmarks ``m_k`` and Gaussian range
noise ``sigma``, the likelihood of a position ``x`` is

    p(z | x) = prod_k N(r_k; |x - m_k|, sigma^2).

One landmark leaves a ring, two leave (generically) two points where the
rings cross, three pin the position down: the geometry behind the thesis's
argument that a robot seeing too few landmarks cannot localise.
"""

from __future__ import annotations

import numpy as np


def range_log_likelihood(points: np.ndarray, landmarks: np.ndarray, ranges: np.ndarray,
                         sigma: float) -> np.ndarray:
    """``log p(z | x)`` (up to a constant) at ``points (..., 2)`` for landmarks
    ``(K, 2)`` measured at ``ranges (K,)`` metres with noise ``sigma`` metres."""
    landmarks = np.atleast_2d(np.asarray(landmarks, dtype=float))
    ranges = np.atleast_1d(np.asarray(ranges, dtype=float))
    if landmarks.shape != (ranges.size, 2):
        raise ValueError(f"need one range per landmark, got landmarks {landmarks.shape} and ranges {ranges.shape}")
    if not sigma > 0:
        raise ValueError(f"sigma must be positive, got {sigma!r}")
    d = np.linalg.norm(np.asarray(points, dtype=float)[..., None, :] - landmarks, axis=-1)
    return -0.5 * np.sum(((d - ranges) / sigma) ** 2, axis=-1)


def likelihood_modes(grid: np.ndarray, log_likelihood: np.ndarray, *, threshold: float = -2.0,
                     min_separation: float = 1.0) -> np.ndarray:
    """Separated local maxima of a gridded likelihood: the candidate positions.

    Keeps grid points within ``threshold`` (log units) of the best, then picks
    greedily the best remaining point farther than ``min_separation`` metres
    from those already picked. ``grid (H, W, 2)``, ``log_likelihood (H, W)``;
    returns ``(n, 2)``. For a ring (one landmark) this returns many points.
    """
    flat = log_likelihood.ravel()
    pts = grid.reshape(-1, 2)
    order = np.argsort(flat)[::-1]
    order = order[flat[order] >= flat[order[0]] + threshold]
    picked: list[np.ndarray] = []
    for i in order:
        if all(np.linalg.norm(pts[i] - p) > min_separation for p in picked):
            picked.append(pts[i])
    return np.array(picked)
