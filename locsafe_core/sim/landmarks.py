"""Range-bearing sensor to point landmarks, with known data association.

A measurement ``z = (r, phi)`` of a landmark at ``m = (mx, my)`` from a pose
``(px, py, theta)`` is its distance in metres and its bearing in radians
relative to the heading, wrapped to ``[-pi, pi)``:

    r = |m - p|,   phi = atan2(my - py, mx - px) - theta.

Known data association (thesis Section 3.3.1: UWB anchors, AprilTags) means
the sensor also reports *which* landmark each measurement belongs to. Chapter 4
uses a 5 m range with full 360 degree coverage.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .unicycle import wrap_angle

#: Chapter 4's sensor range (metres).
CH4_MAX_RANGE = 5.0


@dataclass(frozen=True)
class Observation:
    """What the sensor returns in one step.

    ``indices``: ``(M,)`` landmark indices in increasing order (the known
    association); ``measurements``: ``(M, 2)`` rows ``(range m, bearing rad)``.
    """

    indices: np.ndarray
    measurements: np.ndarray

    @property
    def landmarks_in_range(self) -> int:
        return int(self.indices.size)


def range_bearing(poses: np.ndarray, points: np.ndarray) -> np.ndarray:
    """Noise-free measurement model h: ``(..., 2)`` of ``(range, bearing)``.

    ``poses``: ``(..., 3)``; ``points``: ``(..., 2)``; the batch shapes broadcast.
    """
    poses = np.asarray(poses, dtype=float)
    points = np.asarray(points, dtype=float)
    dx = points[..., 0] - poses[..., 0]
    dy = points[..., 1] - poses[..., 1]
    bearing = wrap_angle(np.arctan2(dy, dx) - poses[..., 2])
    return np.stack([np.hypot(dx, dy), bearing], axis=-1)


def inverse_range_bearing(poses: np.ndarray, measurements: np.ndarray) -> np.ndarray:
    """Inverse measurement model: landmark positions ``(..., 2)`` seen at ``measurements``."""
    poses = np.asarray(poses, dtype=float)
    measurements = np.asarray(measurements, dtype=float)
    angle = poses[..., 2] + measurements[..., 1]
    r = measurements[..., 0]
    return np.stack([poses[..., 0] + r * np.cos(angle), poses[..., 1] + r * np.sin(angle)], axis=-1)


def observe(pose: np.ndarray, landmarks: np.ndarray, *, max_range: float = CH4_MAX_RANGE,
            noise_std: np.ndarray = (0.0, 0.0), rng: np.random.Generator | None = None) -> Observation:
    """Measure every landmark within ``max_range`` metres of ``pose`` (360 degrees).

    ``pose``: ``(3,)``; ``landmarks``: ``(L, 2)`` metres; ``noise_std``:
    ``(sigma_range m, sigma_bearing rad)`` of the Gaussian measurement noise
    (``rng`` is required when it is non-zero). Visibility is decided on the
    true distance; noisy ranges are kept positive.
    """
    pose = np.asarray(pose, dtype=float)
    landmarks = np.asarray(landmarks, dtype=float)
    noise_std = np.asarray(noise_std, dtype=float)
    if pose.shape != (3,) or not np.all(np.isfinite(pose)):
        raise ValueError(f"pose must be three finite numbers (x, y, theta), got {pose!r}")
    if landmarks.ndim != 2 or landmarks.shape[1] != 2:
        raise ValueError(f"landmarks must have shape (L, 2), got {landmarks.shape}")
    if not (np.isfinite(max_range) and max_range > 0):
        raise ValueError(f"max_range must be a positive distance, got {max_range!r}")
    if noise_std.shape != (2,) or np.any(noise_std < 0):
        raise ValueError(f"noise_std must be two non-negative numbers, got {noise_std!r}")
    z = range_bearing(pose, landmarks)
    indices = np.flatnonzero(z[:, 0] <= max_range)
    z = z[indices]
    if np.any(noise_std > 0):
        if rng is None:
            raise ValueError("observe: noise_std is non-zero, so an rng is required")
        z = z + noise_std * rng.standard_normal(z.shape)
        z[:, 0] = np.abs(z[:, 0])
        z[:, 1] = wrap_angle(z[:, 1])
    return Observation(indices=indices, measurements=z)


def landmark_field(rng: np.random.Generator, n_landmarks: int, *, xlim: tuple[float, float],
                   ylim: tuple[float, float], min_separation: float = 1.0,
                   max_tries: int = 10_000) -> np.ndarray:
    """``(n_landmarks, 2)`` landmark positions, uniform in a box, at least
    ``min_separation`` metres apart (rejection sampling)."""
    if n_landmarks < 1:
        raise ValueError(f"n_landmarks must be positive, got {n_landmarks!r}")
    if not (xlim[1] > xlim[0] and ylim[1] > ylim[0]):
        raise ValueError(f"empty region xlim={xlim!r}, ylim={ylim!r}")
    points: list[np.ndarray] = []
    for _ in range(max_tries):
        candidate = np.array([rng.uniform(*xlim), rng.uniform(*ylim)])
        if all(np.hypot(*(candidate - p)) >= min_separation for p in points):
            points.append(candidate)
            if len(points) == n_landmarks:
                return np.array(points)
    raise ValueError(f"could not place {n_landmarks} landmarks {min_separation} m apart in "
                     f"xlim={xlim}, ylim={ylim} after {max_tries} tries")
