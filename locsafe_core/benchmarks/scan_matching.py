"""Scan matching and ray casting: the vectorised code against per-beam loop references.

``python -m locsafe_core.benchmarks.scan_matching`` times

- one Hector scan match (Eq 3.34-3.39) of a 72-beam scan on a 3-level map
  pyramid (5, 10, 20 cm) in the feature-rich room, from a start 0.2 m, 0.1 m
  and 5 degrees off, 5 Gauss-Newton steps per level;
- one 72-beam lidar scan of the same room (22 wall segments);

each beside the textbook way of writing it: a Python loop over beams (and,
for the lidar, over segments). The loop references compute the same numbers;
the unit tests use them as independent references.
"""

from __future__ import annotations

import math

import numpy as np

from . import median_seconds, report
from ..sim import floorplan
from ..sim.lidar import Lidar
from ..slam.occupancy_grid import MapPyramid, OccupancyGrid
from ..slam.scan_matcher import DEFAULT_RCOND, match_scan

RESOLUTION, N_LEVELS, ITERATIONS, SIGMA = 0.05, 3, 5, 0.2
POSE = np.array([3.2, 2.2, 0.3])
OFFSET = np.array([0.2, 0.1, math.radians(5.0)])


def reference_cast(segments: np.ndarray, pose: np.ndarray, angles: np.ndarray,
                   max_range: float) -> tuple[np.ndarray, np.ndarray]:
    """Ranges and validity of each beam, one beam and one segment at a time."""
    ranges, valid = np.full(len(angles), max_range), np.zeros(len(angles), dtype=bool)
    ox, oy = float(pose[0]), float(pose[1])
    for b, angle in enumerate(angles):
        dx, dy = math.cos(pose[2] + angle), math.sin(pose[2] + angle)
        best = math.inf
        for x0, y0, x1, y1 in segments:
            ex, ey = x1 - x0, y1 - y0
            denom = dx * ey - dy * ex
            if abs(denom) < 1e-12:
                continue
            qx, qy = x0 - ox, y0 - oy
            t = (qx * ey - qy * ex) / denom
            u = (qx * dy - qy * dx) / denom
            if t >= 0 and 0 <= u <= 1 and t < best:
                best = t
        if best <= max_range:
            ranges[b], valid[b] = best, True
    return ranges, valid


def _reference_interpolate(grid: OccupancyGrid, x: float, y: float) -> tuple[float, float, float]:
    res = grid.resolution
    u, v = (x - grid.origin[0]) / res, (y - grid.origin[1]) / res
    i, j = math.floor(u), math.floor(v)
    ny, nx = grid.values.shape
    if not (0 <= i <= nx - 2 and 0 <= j <= ny - 2):
        return 0.0, 0.0, 0.0
    fx, fy = u - i, v - j
    m = grid.values
    m00, m10, m01, m11 = m[j, i], m[j, i + 1], m[j + 1, i], m[j + 1, i + 1]
    value = (1 - fy) * ((1 - fx) * m00 + fx * m10) + fy * ((1 - fx) * m01 + fx * m11)
    gx = ((1 - fy) * (m10 - m00) + fy * (m11 - m01)) / res
    gy = ((1 - fx) * (m01 - m00) + fx * (m11 - m10)) / res
    return value, gx, gy


def _reference_hessian(grid: OccupancyGrid, pose: np.ndarray,
                       points: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """``H = J^T J`` and ``J^T r`` summed one beam at a time (Eq 3.36-3.37)."""
    c, s = math.cos(pose[2]), math.sin(pose[2])
    hessian, gradient = np.zeros((3, 3)), np.zeros(3)
    for sx, sy in points:
        rx, ry = c * sx - s * sy, s * sx + c * sy
        value, gx, gy = _reference_interpolate(grid, rx + pose[0], ry + pose[1])
        row = np.array([gx, gy, gy * rx - gx * ry])
        hessian += np.outer(row, row)
        gradient += row * (1.0 - value)
    return hessian, gradient


def reference_match(pyramid: MapPyramid, points: np.ndarray, start: np.ndarray, *,
                    sigma: float, iterations: int, rcond: float = DEFAULT_RCOND,
                    step_tolerance: float = 1e-5) -> tuple[np.ndarray, np.ndarray]:
    """Pose and covariance from the same Gauss-Newton schedule, summing over beams in a loop."""
    pose = np.array(start, dtype=float)
    lever = max(math.hypot(px, py) for px, py in points)
    for level in range(pyramid.n_levels - 1, -1, -1):
        grid = pyramid.levels[level]
        for _ in range(iterations):
            hessian, gradient = _reference_hessian(grid, pose, points)
            step = np.linalg.pinv(hessian, rcond=rcond, hermitian=True) @ gradient
            reach = math.hypot(step[0], step[1]) + abs(step[2]) * lever
            if reach > grid.resolution:
                step *= grid.resolution / reach
            pose = pose + step
            if np.abs(step).sum() < step_tolerance:
                break
    hessian, _ = _reference_hessian(pyramid.finest, pose, points)
    return pose, sigma ** 2 * np.linalg.inv(hessian)


def main() -> None:
    room = floorplan.feature_room()
    lidar = Lidar(n_beams=72, max_range=3.5, range_noise_std=0.01)
    pyramid = MapPyramid.from_segments(room, RESOLUTION, N_LEVELS)
    scan = lidar.scan(room, POSE, np.random.default_rng(0))
    points = scan.endpoints()
    start = POSE + OFFSET

    fast = match_scan(pyramid, points, start, sigma=SIGMA, iterations=ITERATIONS)
    slow_pose, slow_cov = reference_match(pyramid, points, start, sigma=SIGMA, iterations=ITERATIONS)
    if not (np.allclose(fast.pose, slow_pose, atol=1e-9) and np.allclose(fast.covariance, slow_cov, rtol=1e-6)):
        raise AssertionError(f"vectorised and loop matchers disagree: {fast.pose} vs {slow_pose}")
    ranges, valid = reference_cast(room.segments, POSE, lidar.angles, lidar.max_range)
    clean = Lidar(n_beams=72, max_range=3.5).scan(room, POSE)
    if not (np.allclose(ranges, clean.ranges) and np.array_equal(valid, clean.valid)):
        raise AssertionError("vectorised and loop ray casts disagree")

    t_match = median_seconds(lambda: match_scan(pyramid, points, start, sigma=SIGMA, iterations=ITERATIONS))
    t_match_ref = median_seconds(lambda: reference_match(pyramid, points, start, sigma=SIGMA,
                                                         iterations=ITERATIONS), repeats=7, warmup=1)
    t_cast = median_seconds(lambda: lidar.scan(room, POSE, np.random.default_rng(0)), repeats=200)
    t_cast_ref = median_seconds(lambda: reference_cast(room.segments, POSE, lidar.angles, lidar.max_range),
                                repeats=20, warmup=2)
    report("scan_matching", [
        {"what": f"scan match, {scan.n_valid} of 72 beams valid, {N_LEVELS} levels, "
                 f"{fast.iterations} GN steps",
         "median_ms": t_match * 1e3, "loop_reference_ms": t_match_ref * 1e3,
         "speedup": t_match_ref / t_match, "target_ms": 2.0},
        {"what": f"lidar scan, 72 beams x {room.n_segments} segments",
         "median_ms": t_cast * 1e3, "loop_reference_ms": t_cast_ref * 1e3,
         "speedup": t_cast_ref / t_cast, "target_ms": None},
    ])


if __name__ == "__main__":
    main()
