"""Occupancy grid with Hector's bilinear map value ``M(p)`` and gradient ``dM/dp``.

The grid stores one value per cell, read at the cell centre: node ``(iy, ix)``
sits at ``origin + (ix, iy) * resolution`` (metres) and holds the occupancy
``M`` in ``[0, 1]`` (1: a beam ended here, thesis Eq 3.34; 0: free or never
seen). Between nodes the map is continuous by bilinear interpolation, which is
what lets Gauss-Newton differentiate it (Hector SLAM, thesis ref [181]). With
``(u, v)`` the map coordinates of ``p`` and ``(fx, fy)`` their fractional
parts in the cell with corner values ``m00, m10, m01, m11``:

    M(p)    = (1-fy) [(1-fx) m00 + fx m10] + fy [(1-fx) m01 + fx m11]
    dM/dx   = [(1-fy) (m10 - m00) + fy (m11 - m01)] / resolution
    dM/dy   = [(1-fx) (m01 - m00) + fx (m11 - m10)] / resolution

Outside the grid ``M = 0`` with zero gradient: such a point pulls on nothing.

A map is built from walls (:meth:`OccupancyGrid.from_segments`) or from
scan end points placed at a pose (:meth:`OccupancyGrid.from_points`; a point
is a wall of length zero). Each node within one cell of a wall gets
``1 - d / resolution`` for its distance ``d``: an end point on a node marks
that node alone, as Hector marks the cell an end point falls in, and a wall
between nodes is shared out by distance (anti-aliased). Marking only the
nearest node would turn a slanted wall into a staircase whose steps, full
height at any angle, the matcher mistakes for features along the wall; the
anti-aliased wall has no steps, only a gentle ripple whose slope along the
wall grows with the wall's angle to the grid (and vanishes for a wall along
a grid axis). A :class:`MapPyramid` holds one grid per
resolution, each rasterised at its own resolution as Hector keeps one map per
level, for coarse-to-fine matching.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Sequence

import numpy as np

from ..sim.floorplan import Bounds, SegmentMap

#: Map value written where a beam ends (thesis Eq 3.34: "1 means the beam detected objects").
OCCUPIED = 1.0


def _check_resolution(resolution: float) -> float:
    if not np.isfinite(resolution) or resolution <= 0:
        raise ValueError(f"resolution must be a positive number of metres, got {resolution!r}")
    return float(resolution)


def _check_points(points: np.ndarray, name: str = "points") -> np.ndarray:
    pts = np.asarray(points, dtype=float)
    if pts.ndim != 2 or pts.shape[1] != 2:
        raise ValueError(f"{name} must have shape (N, 2), got {pts.shape}")
    if not np.all(np.isfinite(pts)):
        raise ValueError(f"{name} contain NaN or infinite coordinates")
    return pts


def sample_segments(segments: np.ndarray, spacing: float, *, with_owner: bool = False):
    """``(K, 2)`` points along each segment ``(S, 4)``, at most ``spacing`` m apart, ends included.

    With ``with_owner``, also the ``(K,)`` index of the segment of each point.
    """
    segs = np.asarray(segments, dtype=float).reshape(-1, 4)
    if len(segs) == 0:
        empty = np.zeros((0, 2))
        return (empty, np.zeros(0, dtype=int)) if with_owner else empty
    length = np.hypot(segs[:, 2] - segs[:, 0], segs[:, 3] - segs[:, 1])
    counts = np.ceil(length / spacing).astype(int) + 1   # 1 for a zero-length segment
    seg = np.repeat(np.arange(len(segs)), counts)
    first = np.repeat(np.cumsum(counts) - counts, counts)
    t = (np.arange(counts.sum()) - first) / np.maximum(counts[seg] - 1, 1)
    a, b = segs[seg, :2], segs[seg, 2:]
    points = a + t[:, None] * (b - a)
    return (points, seg) if with_owner else points


class OccupancyGrid:
    """A 2-D grid of occupancy values with bilinear value and gradient.

    Args:
        values: ``(ny, nx)`` map values in ``[0, 1]``, at least 2 x 2; row
            ``iy`` is ``y``, column ``ix`` is ``x``.
        origin: world position ``(x, y)`` (m) of node ``(0, 0)``.
        resolution: cell side, metres.
    """

    def __init__(self, values: np.ndarray, origin: Sequence[float], resolution: float):
        self.resolution = _check_resolution(resolution)
        vals = np.array(values, dtype=float)
        if vals.ndim != 2 or min(vals.shape) < 2:
            raise ValueError(f"values must be a 2-D array of at least 2 x 2 cells, got {vals.shape}")
        if not np.all(np.isfinite(vals)) or vals.min() < 0 or vals.max() > 1:
            raise ValueError("map values must be finite and within [0, 1]")
        org = np.asarray(origin, dtype=float)
        if org.shape != (2,) or not np.all(np.isfinite(org)):
            raise ValueError(f"origin must be a finite (x, y), got {origin!r}")
        self.values = vals
        self.origin = org
        self._flat = vals.reshape(-1)  # a view: add_points keeps it current

    # ----- construction -------------------------------------------------
    @classmethod
    def empty(cls, bounds: Bounds, resolution: float) -> "OccupancyGrid":
        """An all-zero grid whose nodes cover ``bounds = (xmin, ymin, xmax, ymax)``."""
        res = _check_resolution(resolution)
        xmin, ymin, xmax, ymax = (float(b) for b in bounds)
        if not np.all(np.isfinite([xmin, ymin, xmax, ymax])) or xmax <= xmin or ymax <= ymin:
            raise ValueError(f"bounds must be finite with max > min, got {bounds!r}")
        nx = int(np.ceil((xmax - xmin) / res)) + 1
        ny = int(np.ceil((ymax - ymin) / res)) + 1
        return cls(np.zeros((max(ny, 2), max(nx, 2))), (xmin, ymin), res)

    @classmethod
    def from_points(cls, points: np.ndarray, resolution: float, bounds: Bounds) -> "OccupancyGrid":
        """A grid marking world points ``(N, 2)``, e.g. scan end points placed at a pose."""
        return cls.empty(bounds, resolution).add_points(points)

    @classmethod
    def from_segments(cls, world: SegmentMap, resolution: float) -> "OccupancyGrid":
        """A grid of the walls of ``world`` over its bounds."""
        return cls.empty(world.bounds, resolution).add_segments(world.segments)

    def add_points(self, points: np.ndarray) -> "OccupancyGrid":
        """Mark world points ``(N, 2)`` in place (a point is a zero-length wall); returns self."""
        pts = _check_points(points)
        return self.add_segments(np.hstack([pts, pts]))

    def add_segments(self, segments: np.ndarray) -> "OccupancyGrid":
        """Mark walls ``(S, 4)`` in place, anti-aliased; returns self.

        A node at distance ``d`` from the nearest wall gets
        ``max(M, OCCUPIED * (1 - d / resolution))``: a wall through a node
        marks that node alone, as Hector marks the cell of an end point, and
        a wall between nodes shares itself out by distance (no staircase
        along slanted walls). Nodes outside the grid are dropped.
        """
        segs = np.asarray(segments, dtype=float).reshape(-1, 4)
        if not np.all(np.isfinite(segs)):
            raise ValueError("segments contain NaN or infinite coordinates")
        if len(segs) == 0:
            return self
        res = self.resolution
        samples, owner = sample_segments(segs, res / 2, with_owner=True)
        # Every node within one cell of a wall is a 3 x 3 neighbour of the
        # nearest node of some sample (samples are at most res / 2 apart).
        centre = np.floor((samples - self.origin) / res + 0.5).astype(int)
        offsets = np.array([(i, j) for j in (-1, 0, 1) for i in (-1, 0, 1)])
        nodes = (centre[:, None, :] + offsets[None]).reshape(-1, 2)
        owner = np.repeat(owner, len(offsets))
        ny, nx = self.values.shape
        inside = (nodes[:, 0] >= 0) & (nodes[:, 0] < nx) & (nodes[:, 1] >= 0) & (nodes[:, 1] < ny)
        nodes, owner = nodes[inside], owner[inside]
        xy = self.origin + nodes * res
        seg = segs[owner]
        a, e = seg[:, :2], seg[:, 2:] - seg[:, :2]
        len2 = np.einsum("ij,ij->i", e, e)
        t = np.clip(np.einsum("ij,ij->i", xy - a, e) / np.where(len2 > 0, len2, 1.0), 0.0, 1.0)
        d = np.hypot(*(xy - a - t[:, None] * e).T)
        np.maximum.at(self._flat, nodes[:, 1] * nx + nodes[:, 0], OCCUPIED * np.clip(1 - d / res, 0, 1))
        return self

    # ----- geometry -----------------------------------------------------
    @property
    def shape(self) -> tuple[int, int]:
        return self.values.shape  # type: ignore[return-value]

    @property
    def extent(self) -> tuple[float, float, float, float]:
        """``(left, right, bottom, top)`` of the cells, for ``imshow(..., origin="lower")``."""
        ny, nx = self.values.shape
        h = self.resolution / 2
        x0, y0 = self.origin
        return (x0 - h, x0 + (nx - 1) * self.resolution + h, y0 - h, y0 + (ny - 1) * self.resolution + h)

    # ----- Hector's map access -----------------------------------------
    def interpolate(self, points: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Map value ``M(p)`` ``(N,)`` and gradient ``dM/dp`` ``(N, 2)`` (per metre) at world points ``(N, 2)``."""
        pts = _check_points(points)
        m, gx, gy = self.interpolate_xy(pts[:, 0], pts[:, 1])
        return m, np.stack([gx, gy], axis=1)

    def value(self, points: np.ndarray) -> np.ndarray:
        """``M(p)`` only, ``(N,)``."""
        return self.interpolate(points)[0]

    def interpolate_xy(self, x: np.ndarray, y: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Unchecked fast path of :meth:`interpolate` for the matcher's inner loop.

        ``x``, ``y``: ``(N,)`` world coordinates, metres. Returns ``M``,
        ``dM/dx``, ``dM/dy``, each ``(N,)``.
        """
        inv = 1.0 / self.resolution
        u = (x - self.origin[0]) * inv
        v = (y - self.origin[1]) * inv
        iu = np.floor(u)
        iv = np.floor(v)
        ny, nx = self.values.shape
        inside = (iu >= 0) & (iu <= nx - 2) & (iv >= 0) & (iv <= ny - 2)
        fx = np.where(inside, u - iu, 0.0)
        fy = np.where(inside, v - iv, 0.0)
        k = np.where(inside, iv * nx + iu, 0).astype(np.intp)
        flat = self._flat
        m00 = flat[k]
        m10 = flat[k + 1]
        m01 = flat[k + nx]
        m11 = flat[k + nx + 1]
        lo = m00 + fx * (m10 - m00)      # along x at the lower row
        hi = m01 + fx * (m11 - m01)      # and at the upper row
        m = lo + fy * (hi - lo)
        gx = ((1 - fy) * (m10 - m00) + fy * (m11 - m01)) * inv
        gy = (hi - lo) * inv
        return np.where(inside, m, 0.0), np.where(inside, gx, 0.0), np.where(inside, gy, 0.0)


@dataclass(frozen=True)
class MapPyramid:
    """Grids of one world at resolutions ``r, 2r, 4r, ...``; ``levels[0]`` is the finest."""

    levels: tuple[OccupancyGrid, ...]

    def __post_init__(self) -> None:
        if not self.levels:
            raise ValueError("a map pyramid needs at least one level")
        res = [g.resolution for g in self.levels]
        if any(b <= a for a, b in zip(res, res[1:])):
            raise ValueError(f"pyramid levels must get coarser from levels[0], got resolutions {res}")

    @property
    def n_levels(self) -> int:
        return len(self.levels)

    @property
    def finest(self) -> OccupancyGrid:
        return self.levels[0]

    @staticmethod
    def _resolutions(resolution: float, n_levels: int) -> list[float]:
        res = _check_resolution(resolution)
        if int(n_levels) != n_levels or n_levels < 1:
            raise ValueError(f"n_levels must be a positive integer, got {n_levels!r}")
        return [res * 2 ** k for k in range(int(n_levels))]

    @classmethod
    def from_segments(cls, world: SegmentMap, resolution: float, n_levels: int = 3) -> "MapPyramid":
        """One grid per level, each rasterised from the walls of ``world`` at its own resolution."""
        return cls(tuple(OccupancyGrid.from_segments(world, r)
                         for r in cls._resolutions(resolution, n_levels)))

    @classmethod
    def from_points(cls, points: np.ndarray, resolution: float, bounds: Bounds,
                    n_levels: int = 3) -> "MapPyramid":
        """One grid per level, each marking the cells of world points ``(N, 2)``."""
        return cls(tuple(OccupancyGrid.from_points(points, r, bounds)
                         for r in cls._resolutions(resolution, n_levels)))
