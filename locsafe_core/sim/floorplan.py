"""2-D worlds made of wall line segments (floor plans).

A :class:`SegmentMap` is the ground truth that the lidar (:mod:`.lidar`) casts
rays against and that an occupancy grid can be rasterised from. It is a plain
``(S, 4)`` array of segments ``(x0, y0, x1, y1)`` in metres plus the
rectangular bounds ``(xmin, ymin, xmax, ymax)`` of the world, so maps compose
by concatenation: Chapter 4's indoor maps are built from the same pieces.

Generators used in Section 3.3.2:

- :func:`feature_room`: an L-shaped room with boxes and pillars; every beam
  sees a corner or a face at a different angle, so a scan pins the pose down.
- :func:`symmetric_corridor`: two long parallel walls with nothing along them;
  a scan constrains the cross-corridor position and the heading, but not the
  position along the axis.
- :func:`open_space`: no walls at all; every beam runs out of range.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Sequence

import numpy as np

Bounds = tuple[float, float, float, float]


def _as_segments(segments: np.ndarray | Sequence[Sequence[float]]) -> np.ndarray:
    arr = np.asarray(segments, dtype=float)
    if arr.size == 0:
        return np.zeros((0, 4))
    if arr.ndim != 2 or arr.shape[1] != 4:
        raise ValueError(f"segments must have shape (S, 4) as (x0, y0, x1, y1), got {arr.shape}")
    if not np.all(np.isfinite(arr)):
        raise ValueError("segments contain NaN or infinite coordinates")
    return arr


def _bounds_of(segments: np.ndarray, margin: float) -> Bounds:
    xs = segments[:, [0, 2]]
    ys = segments[:, [1, 3]]
    return (float(xs.min() - margin), float(ys.min() - margin),
            float(xs.max() + margin), float(ys.max() + margin))


@dataclass(frozen=True)
class SegmentMap:
    """Walls as line segments.

    Attributes:
        segments: ``(S, 4)`` rows ``(x0, y0, x1, y1)``, metres. ``S = 0`` is
            allowed (open space).
        bounds: ``(xmin, ymin, xmax, ymax)`` of the world, metres; required
            when there are no segments, otherwise the segments' extent plus
            a 0.5 m margin.
        name: shown in plots and error messages.
    """

    segments: np.ndarray
    bounds: Bounds | None = None
    name: str = ""

    def __post_init__(self) -> None:
        segs = _as_segments(self.segments)
        segs.setflags(write=False)
        object.__setattr__(self, "segments", segs)
        if self.bounds is None:
            if len(segs) == 0:
                raise ValueError(f"map {self.name!r} has no segments: give its bounds explicitly")
            object.__setattr__(self, "bounds", _bounds_of(segs, 0.5))
        b = tuple(float(v) for v in self.bounds)  # type: ignore[union-attr]
        if len(b) != 4 or not all(np.isfinite(b)) or b[2] <= b[0] or b[3] <= b[1]:
            raise ValueError(f"bounds must be finite (xmin, ymin, xmax, ymax) with max > min, got {self.bounds}")
        object.__setattr__(self, "bounds", b)

    @property
    def n_segments(self) -> int:
        return int(self.segments.shape[0])

    @property
    def starts(self) -> np.ndarray:
        """``(S, 2)`` first end points."""
        return self.segments[:, :2]

    @property
    def ends(self) -> np.ndarray:
        """``(S, 2)`` second end points."""
        return self.segments[:, 2:]

    def clearance(self, points: np.ndarray) -> np.ndarray:
        """Distance (m) from each of ``points`` ``(P, 2)`` to the nearest wall; ``inf`` without walls."""
        pts = np.asarray(points, dtype=float)
        if pts.ndim != 2 or pts.shape[1] != 2:
            raise ValueError(f"points must have shape (P, 2), got {pts.shape}")
        if self.n_segments == 0:
            return np.full(len(pts), np.inf)
        return point_segment_distance(pts, self.segments).min(axis=1)

    def transformed(self, pose: Sequence[float], name: str | None = None) -> "SegmentMap":
        """The map rotated by ``pose[2]`` (rad) about the origin, then moved by ``pose[:2]`` (m)."""
        px, py, psi = (float(v) for v in pose)
        c, s = np.cos(psi), np.sin(psi)
        rot = np.array([[c, -s], [s, c]])
        pts = self.segments.reshape(-1, 2) @ rot.T + (px, py)
        segs = pts.reshape(-1, 4)
        corners = np.array([[self.bounds[0], self.bounds[1]], [self.bounds[2], self.bounds[1]],
                            [self.bounds[2], self.bounds[3]], [self.bounds[0], self.bounds[3]]])
        moved = corners @ rot.T + (px, py)
        bounds = (*moved.min(axis=0), *moved.max(axis=0))
        return SegmentMap(segs, bounds, self.name if name is None else name)


def point_segment_distance(points: np.ndarray, segments: np.ndarray) -> np.ndarray:
    """``(P, S)`` Euclidean distances (m) from ``points`` ``(P, 2)`` to ``segments`` ``(S, 4)``.

    Zero-length segments are points. Vectorised over both axes.
    """
    p = np.asarray(points, dtype=float)[:, None, :]
    a = segments[None, :, :2]
    e = segments[None, :, 2:] - a
    len2 = np.einsum("...i,...i->...", e, e)
    t = np.einsum("...i,...i->...", p - a, e) / np.where(len2 > 0, len2, 1.0)
    t = np.clip(t, 0.0, 1.0)
    d = p - (a + t[..., None] * e)
    return np.sqrt(np.einsum("...i,...i->...", d, d))


def polyline(points: Sequence[Sequence[float]], *, closed: bool = False) -> np.ndarray:
    """``(S, 4)`` segments joining consecutive ``points`` ``(K, 2)``; ``closed`` adds the last-to-first one."""
    pts = np.asarray(points, dtype=float)
    if pts.ndim != 2 or pts.shape[1] != 2 or len(pts) < 2:
        raise ValueError(f"a polyline needs at least 2 points of shape (K, 2), got {pts.shape}")
    nxt = np.roll(pts, -1, axis=0) if closed else pts[1:]
    first = pts if closed else pts[:-1]
    return np.hstack([first, nxt])


def rectangle(centre: Sequence[float], size: Sequence[float], angle: float = 0.0) -> np.ndarray:
    """``(4, 4)`` segments of a ``size = (width, height)`` box at ``centre``, rotated by ``angle`` rad."""
    w, h = (float(v) for v in size)
    if w <= 0 or h <= 0:
        raise ValueError(f"rectangle size must be positive, got {size}")
    half = np.array([[-w, -h], [w, -h], [w, h], [-w, h]]) / 2
    c, s = np.cos(angle), np.sin(angle)
    corners = half @ np.array([[c, s], [-s, c]]) + np.asarray(centre, dtype=float)
    return polyline(corners, closed=True)


def combine(*maps: SegmentMap, name: str = "", bounds: Bounds | None = None) -> SegmentMap:
    """One map holding all segments of ``maps``; bounds cover all of theirs unless given."""
    if not maps:
        raise ValueError("combine needs at least one map")
    segs = np.vstack([m.segments for m in maps])
    if bounds is None:
        b = np.array([m.bounds for m in maps])
        bounds = (b[:, 0].min(), b[:, 1].min(), b[:, 2].max(), b[:, 3].max())
    return SegmentMap(segs, bounds, name)


def feature_room() -> SegmentMap:
    """An L-shaped 7 m x 5 m room with two boxes and two pillars (metres).

    The inner corner of the L, the rotated box and the pillars give walls in
    many directions at many distances, which is what a scan matcher needs.
    """
    outline = polyline([(0.0, 0.0), (7.0, 0.0), (7.0, 3.4), (5.4, 3.4), (5.4, 5.0), (0.0, 5.0)],
                       closed=True)
    clutter = [
        rectangle((1.4, 1.1), (0.8, 0.6), angle=0.35),   # a crate, turned
        rectangle((5.0, 1.0), (0.5, 1.1)),                # a cabinet
        rectangle((2.3, 3.9), (0.3, 0.3)),                # pillars
        rectangle((4.4, 2.6), (0.25, 0.25)),
    ]
    return SegmentMap(np.vstack([outline, *clutter]), name="feature-rich room")


def symmetric_corridor(length: float = 30.0, width: float = 2.0, *, heading: float = 0.0,
                       centre: Sequence[float] = (0.0, 0.0)) -> SegmentMap:
    """Two parallel walls ``length`` m long and ``width`` m apart, closed at both ends.

    The corridor axis points along ``heading`` (rad) through ``centre``. With
    ``length`` well beyond twice the lidar's range, a robot near the middle
    sees only the two side walls: nothing along the axis tells one place from
    another.
    """
    if length <= 0 or width <= 0:
        raise ValueError(f"corridor length and width must be positive, got {length}, {width}")
    half_l, half_w = length / 2, width / 2
    walls = SegmentMap(polyline([(-half_l, -half_w), (half_l, -half_w), (half_l, half_w),
                                 (-half_l, half_w)], closed=True),
                       bounds=(-half_l - 0.5, -half_w - 0.5, half_l + 0.5, half_w + 0.5))
    return walls.transformed((*centre, heading), name="symmetric corridor")


def open_space(half_size: float = 10.0) -> SegmentMap:
    """A ``2 half_size`` m square world with no walls at all."""
    if half_size <= 0:
        raise ValueError(f"half_size must be positive, got {half_size}")
    return SegmentMap(np.zeros((0, 4)), (-half_size, -half_size, half_size, half_size), "open space")


def sample_free_points(world: SegmentMap, n: int, rng: np.random.Generator, *,
                       region: Bounds, min_clearance: float, max_rounds: int = 100) -> np.ndarray:
    """``(n, 2)`` points drawn uniformly from ``region`` at least ``min_clearance`` m from every wall.

    ``region = (xmin, ymin, xmax, ymax)`` must lie inside the walls (the map
    has no notion of inside and outside); boxes thinner than twice
    ``min_clearance`` are excluded by the clearance test.
    """
    if n < 0:
        raise ValueError(f"n must be >= 0, got {n}")
    lo, hi = np.array(region[:2], dtype=float), np.array(region[2:], dtype=float)
    if not np.all(hi > lo):
        raise ValueError(f"region must have max > min, got {region}")
    kept = np.zeros((0, 2))
    for _ in range(max_rounds):
        if len(kept) >= n:
            return kept[:n]
        cand = rng.uniform(lo, hi, size=(max(2 * (n - len(kept)), 16), 2))
        kept = np.vstack([kept, cand[world.clearance(cand) >= min_clearance]])
    if len(kept) >= n:
        return kept[:n]
    raise ValueError(f"found only {len(kept)} of {n} points with clearance >= {min_clearance} m "
                     f"in region {region} of {world.name!r}")
