"""2-D lidar: B beams cast against all wall segments at once.

A beam from origin ``o`` along unit direction ``d`` hits segment ``a + u e``
(``0 <= u <= 1``) where ``o + t d = a + u e``; with ``q = a - o`` and the 2-D
cross product ``x``,

    t = (q x e) / (d x e),    u = (q x d) / (d x e).

The range is the smallest ``t >= 0`` over segments. All beams and all
segments are solved in one broadcast ``(..., B, S)`` array; no Python loop
over either. A beam with no hit within ``max_range`` is *invalid*: its range
reads ``max_range`` and ``valid`` is ``False``. The number of valid beams is
the ``N`` of thesis Eq 3.34.

Chapter 4's indoor agent observes 72 beams (thesis Section 4.3.2, a
Turtlebot-3 in Gazebo). The thesis states neither their field of view nor
their range; the defaults here, 360 degrees and 3.5 m, are the Turtlebot-3
LDS-01's specification.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .floorplan import SegmentMap

#: Beams per scan in Chapter 4 (the l_1 ... l_72 of the observation).
CH4_N_BEAMS = 72
#: Default maximum range, metres (Turtlebot-3 LDS-01).
DEFAULT_MAX_RANGE = 3.5


def cast_rays(origins: np.ndarray, angles: np.ndarray, segments: np.ndarray) -> np.ndarray:
    """Distance (m) along each ray to the nearest segment; ``inf`` where nothing is hit.

    Args:
        origins: ``(..., 2)`` ray origins, metres.
        angles: ``(..., B)`` world-frame ray directions, radians (broadcast
            against ``origins[..., None, :]``).
        segments: ``(S, 4)`` walls ``(x0, y0, x1, y1)``.

    Returns:
        ``(..., B)`` ranges.
    """
    origins = np.asarray(origins, dtype=float)
    angles = np.asarray(angles, dtype=float)
    shape = np.broadcast_shapes(origins.shape[:-1] + (1,), angles.shape)
    if segments.shape[0] == 0:
        return np.full(shape, np.inf)
    dx = np.cos(angles)[..., None]                   # (..., B, 1)
    dy = np.sin(angles)[..., None]
    ax = segments[:, 0] - origins[..., 0, None, None]  # (..., 1, S)
    ay = segments[:, 1] - origins[..., 1, None, None]
    ex = segments[:, 2] - segments[:, 0]             # (S,)
    ey = segments[:, 3] - segments[:, 1]
    denom = dx * ey - dy * ex                        # d x e, (..., B, S)
    parallel = np.abs(denom) < 1e-12
    safe = np.where(parallel, 1.0, denom)
    t = (ax * ey - ay * ex) / safe                   # q x e / d x e
    u = (ax * dy - ay * dx) / safe                   # q x d / d x e
    hit = ~parallel & (t >= 0.0) & (u >= 0.0) & (u <= 1.0)
    return np.where(hit, t, np.inf).min(axis=-1).reshape(shape)


@dataclass(frozen=True)
class LidarScan:
    """One scan (or a batch of scans with leading dimensions).

    Attributes:
        angles: ``(B,)`` beam angles in the sensor frame, radians.
        ranges: ``(..., B)`` metres; ``max_range`` where the beam is invalid.
        valid: ``(..., B)`` bool, ``True`` where a wall was hit within range.
        max_range: metres.
    """

    angles: np.ndarray
    ranges: np.ndarray
    valid: np.ndarray
    max_range: float

    @property
    def n_valid(self) -> int | np.ndarray:
        """Number ``N`` of valid beams (thesis Eq 3.34); an array for a batch."""
        n = self.valid.sum(axis=-1)
        return int(n) if np.ndim(n) == 0 else n

    def endpoints(self) -> np.ndarray:
        """``(N, 2)`` sensor-frame end points ``s_i`` of the valid beams (one scan only)."""
        if self.ranges.ndim != 1:
            raise ValueError(f"endpoints() needs a single scan, got ranges of shape {self.ranges.shape}")
        r = self.ranges[self.valid]
        a = self.angles[self.valid]
        return np.stack([r * np.cos(a), r * np.sin(a)], axis=1)


@dataclass(frozen=True)
class Lidar:
    """A planar lidar with ``n_beams`` evenly spaced over ``fov`` radians.

    Beam ``k`` points at ``angle_min + k * fov / n_beams`` in the sensor frame
    (for ``fov = 2 pi`` the beams wrap around without repeating 0 and 2 pi).
    ``range_noise_std`` (m) adds zero-mean Gaussian noise to valid ranges,
    which then stay within ``[0, max_range]``.
    """

    n_beams: int = CH4_N_BEAMS
    max_range: float = DEFAULT_MAX_RANGE
    fov: float = 2 * np.pi
    angle_min: float = 0.0
    range_noise_std: float = 0.0

    def __post_init__(self) -> None:
        if int(self.n_beams) != self.n_beams or self.n_beams < 1:
            raise ValueError(f"n_beams must be a positive integer, got {self.n_beams!r}")
        for name in ("max_range", "fov"):
            value = getattr(self, name)
            if not np.isfinite(value) or value <= 0:
                raise ValueError(f"{name} must be positive and finite, got {value!r}")
        if not np.isfinite(self.range_noise_std) or self.range_noise_std < 0:
            raise ValueError(f"range_noise_std must be >= 0, got {self.range_noise_std!r}")

    @property
    def angles(self) -> np.ndarray:
        """``(B,)`` beam angles in the sensor frame, radians."""
        return self.angle_min + np.arange(self.n_beams) * (self.fov / self.n_beams)

    def scan(self, world: SegmentMap, pose: np.ndarray,
             rng: np.random.Generator | None = None) -> LidarScan:
        """Scan ``world`` from ``pose`` ``(3,)`` or a batch ``(P, 3)`` of ``(x m, y m, psi rad)``.

        ``rng`` is required when ``range_noise_std > 0``.
        """
        pose = np.asarray(pose, dtype=float)
        if pose.shape[-1:] != (3,) or pose.ndim > 2:
            raise ValueError(f"pose must have shape (3,) or (P, 3), got {pose.shape}")
        if not np.all(np.isfinite(pose)):
            raise ValueError(f"pose must be finite, got {pose.tolist()}")
        beams = self.angles
        ranges = cast_rays(pose[..., :2], pose[..., 2, None] + beams, world.segments)
        valid = ranges <= self.max_range
        ranges = np.where(valid, ranges, self.max_range)
        if self.range_noise_std > 0:
            if rng is None:
                raise ValueError("range_noise_std > 0 needs an explicit rng (np.random.Generator)")
            noisy = ranges + rng.normal(0.0, self.range_noise_std, size=ranges.shape)
            ranges = np.where(valid, np.clip(noisy, 0.0, self.max_range), ranges)
        return LidarScan(beams, ranges, valid, float(self.max_range))
