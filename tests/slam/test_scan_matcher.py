"""Gauss-Newton scan matching (Eq 3.34-3.38) and its covariance (Eq 3.39)."""

from __future__ import annotations

import warnings

import numpy as np
import pytest

from locsafe_core.sim import floorplan as fp
from locsafe_core.sim.lidar import Lidar
from locsafe_core.slam.occupancy_grid import MapPyramid
from locsafe_core.slam.scan_matcher import (covariance, match_scan, residuals_and_jacobian,
                                            transform_points)

RES, LEVELS, SIGMA = 0.05, 3, 0.2
LIDAR = Lidar(n_beams=72, max_range=3.5, range_noise_std=0.01)
OFFSET = np.array([0.2, 0.1, np.radians(5.0)])
ROOM = fp.feature_room()
ROOM_MAP = MapPyramid.from_segments(ROOM, RES, LEVELS)
ROOM_POSES = np.array([[3.2, 2.2, 0.3], [1.2, 3.0, -2.0], [4.0, 1.5, 2.5], [2.5, 2.5, -0.7],
                       [1.0, 0.6, 1.2], [4.6, 3.0, -3.0]])
TILT = np.radians(2.0)
CORRIDOR = fp.symmetric_corridor(heading=TILT)
CORRIDOR_MAP = MapPyramid.from_segments(CORRIDOR, RES, LEVELS)


def _corridor_poses(n: int, rng: np.random.Generator, tilt: float = TILT) -> np.ndarray:
    along, across = rng.uniform(-2, 2, n), rng.uniform(-0.4, 0.4, n)
    c, s = np.cos(tilt), np.sin(tilt)
    return np.stack([c * along - s * across, s * along + c * across, rng.uniform(-np.pi, np.pi, n)], axis=1)


def _angle_error(a: float, b: float) -> float:
    return abs((a - b + np.pi) % (2 * np.pi) - np.pi)


def test_transform_is_eq_3_35():
    pose = np.array([1.0, -2.0, np.pi / 2])
    np.testing.assert_allclose(transform_points(pose, np.array([[1.0, 0.0], [0.0, 2.0]])),
                               [[1.0, -1.0], [-1.0, -2.0]], atol=1e-12)


@pytest.mark.parametrize("pose", ROOM_POSES, ids=lambda p: f"{p[0]:.1f},{p[1]:.1f}")
def test_recovers_a_known_offset_in_the_room(pose):
    scan = LIDAR.scan(ROOM, pose, np.random.default_rng(11))
    result = match_scan(ROOM_MAP, scan.endpoints(), pose + OFFSET, sigma=SIGMA, iterations=5)
    assert result.localisable, result.reason
    # within 2 cm and 0.5 degrees of the truth, from 22 cm and 5 degrees off
    assert np.hypot(*(result.pose - pose)[:2]) < 0.02
    assert _angle_error(result.pose[2], pose[2]) < np.radians(0.5)


def test_jacobian_is_minus_the_derivative_of_the_residuals():
    rng = np.random.default_rng(4)
    pose = ROOM_POSES[0] + (0.013, -0.007, 0.004)
    pts = LIDAR.scan(ROOM, ROOM_POSES[0], rng).endpoints()
    grid = ROOM_MAP.finest
    r, jac = residuals_and_jacobian(grid, pose, pts)
    h = 1e-7
    for k in range(3):
        step = np.zeros(3)
        step[k] = h
        fd = (residuals_and_jacobian(grid, pose + step, pts)[0]
              - residuals_and_jacobian(grid, pose - step, pts)[0]) / (2 * h)
        smooth = np.abs(fd + jac[:, k]) < 1e-3 * (1 + np.abs(jac[:, k]))
        assert smooth.mean() > 0.9   # a few points sit on a cell edge (a kink of the bilinear map)


def test_covariance_is_sigma_squared_times_inverse_hessian():
    scan = LIDAR.scan(ROOM, ROOM_POSES[0], np.random.default_rng(5))
    res = match_scan(ROOM_MAP, scan.endpoints(), ROOM_POSES[0], sigma=SIGMA)
    np.testing.assert_allclose(res.covariance @ res.hessian, SIGMA ** 2 * np.eye(3), atol=1e-10)
    np.testing.assert_allclose(res.det_covariance, SIGMA ** 6 / np.linalg.det(res.hessian), rtol=1e-8)
    twice = match_scan(ROOM_MAP, scan.endpoints(), ROOM_POSES[0], sigma=2 * SIGMA)
    np.testing.assert_allclose(twice.det_covariance, 2 ** 6 * res.det_covariance, rtol=1e-8)


def test_det_covariance_in_the_corridor_is_orders_of_magnitude_above_the_room():
    rng = np.random.default_rng(6)
    room = [match_scan(ROOM_MAP, LIDAR.scan(ROOM, p, rng).endpoints(), p, sigma=SIGMA).det_covariance
            for p in ROOM_POSES]
    corridor = []
    for p in _corridor_poses(6, rng):
        res = match_scan(CORRIDOR_MAP, LIDAR.scan(CORRIDOR, p, rng).endpoints(), p, sigma=SIGMA)
        assert res.localisable, res.reason
        corridor.append(res.det_covariance)
    assert min(corridor) > 100 * max(room)


def test_corridor_uncertainty_lies_along_its_axis():
    rng = np.random.default_rng(7)
    axis = np.array([np.cos(TILT), np.sin(TILT)])
    for p in _corridor_poses(4, rng):
        res = match_scan(CORRIDOR_MAP, LIDAR.scan(CORRIDOR, p, rng).endpoints(), p, sigma=SIGMA)
        eig, vec = np.linalg.eigh(res.covariance[:2, :2])
        assert abs(vec[:, 1] @ axis) > np.cos(np.radians(5.0))   # major axis within 5 degrees
        assert eig[1] > 100 * eig[0]


def test_covariance_is_symmetric_positive_definite_whenever_defined():
    rng = np.random.default_rng(8)
    cases = [(ROOM, ROOM_MAP, p) for p in ROOM_POSES]
    for tilt in (0.0, 0.01, 0.2, 0.785):
        world = fp.symmetric_corridor(heading=tilt)
        pyr = MapPyramid.from_segments(world, RES, LEVELS)
        cases += [(world, pyr, p) for p in _corridor_poses(3, rng, tilt)]
    defined = 0
    for world, pyr, pose in cases:
        start = pose + rng.normal(0, [0.05, 0.05, 0.02])
        res = match_scan(pyr, LIDAR.scan(world, pose, rng).endpoints(), start, sigma=SIGMA)
        assert np.all(np.isfinite(res.pose))
        if res.covariance is None:
            assert not res.localisable and res.reason and res.det_covariance is None
            continue
        defined += 1
        np.testing.assert_array_equal(res.covariance, res.covariance.T)
        assert np.linalg.eigvalsh(res.covariance).min() > 0
        np.linalg.cholesky(res.covariance)
        assert res.det_covariance > 0
    assert defined >= len(ROOM_POSES) + 9   # only the grid-aligned corridor may be undefined


def test_open_space_is_explicitly_not_localisable():
    world = fp.open_space()
    pyr = MapPyramid.from_segments(world, RES, LEVELS)
    scan = LIDAR.scan(world, np.zeros(3), np.random.default_rng(0))
    assert scan.n_valid == 0
    start = np.array([0.5, -0.5, 0.1])
    with warnings.catch_warnings():
        warnings.simplefilter("error")            # no division by zero, no invalid value
        with np.errstate(all="raise"):
            res = match_scan(pyr, scan.endpoints(), start, sigma=SIGMA)
    assert res.localisable is False
    assert "N = 0" in res.reason
    assert res.covariance is None and res.det_covariance is None
    np.testing.assert_array_equal(res.pose, start)
    assert res.n_valid == 0


def test_grid_aligned_corridor_has_a_singular_hessian():
    world = fp.symmetric_corridor(heading=0.0)
    pyr = MapPyramid.from_segments(world, RES, LEVELS)
    pose = np.array([0.3, 0.1, 0.4])
    with np.errstate(all="raise"):
        res = match_scan(pyr, LIDAR.scan(world, pose, np.random.default_rng(1)).endpoints(), pose, sigma=SIGMA)
    assert not res.localisable and "ill-conditioned" in res.reason and res.covariance is None
    # the null direction of H is the corridor axis
    eig, vec = np.linalg.eigh(res.hessian)
    assert abs(vec[0, 0]) > 0.999 and eig[0] < 1e-9 * eig[-1]
    assert np.all(np.isfinite(res.pose)) and abs(res.pose[1] - pose[1]) < 0.02


def test_too_few_beams_are_not_localisable():
    pts = LIDAR.scan(ROOM, ROOM_POSES[0], np.random.default_rng(2)).endpoints()[:2]
    res = match_scan(ROOM_MAP, pts, ROOM_POSES[0], sigma=SIGMA)
    assert not res.localisable and "fewer than the 3" in res.reason and res.covariance is None


def test_steps_stay_within_one_cell_and_history_is_consistent():
    scan = LIDAR.scan(CORRIDOR, np.array([0.0, 0.0, 1.0]), np.random.default_rng(3))
    pts = scan.endpoints()
    res = match_scan(CORRIDOR_MAP, pts, np.array([0.0, 0.0, 1.0]), sigma=SIGMA, iterations=(2, 3, 4))
    lever = np.hypot(pts[:, 0], pts[:, 1]).max()
    steps = np.diff(res.history, axis=0)
    reach = np.hypot(steps[:, 0], steps[:, 1]) + np.abs(steps[:, 2]) * lever
    cell = np.array([CORRIDOR_MAP.levels[k].resolution for k in res.history_level[1:]])
    assert np.all(reach <= cell + 1e-12)
    assert res.iterations <= 9 and len(res.cost) == len(res.history)
    assert list(res.history_level[1:]) == sorted(res.history_level[1:], reverse=True)


def test_iterations_are_given_coarsest_level_first():
    pts = LIDAR.scan(ROOM, ROOM_POSES[0], np.random.default_rng(4)).endpoints()
    res = match_scan(ROOM_MAP, pts, ROOM_POSES[0] + OFFSET, iterations=(3, 0, 0), step_tolerance=0.0)
    np.testing.assert_array_equal(res.history_level, [2, 2, 2, 2])


def test_same_seed_same_numbers():
    def run():
        rng = np.random.default_rng(9)
        scan = LIDAR.scan(ROOM, ROOM_POSES[1], rng)
        return match_scan(ROOM_MAP, scan.endpoints(), ROOM_POSES[1] + OFFSET, sigma=SIGMA)
    a, b = run(), run()
    np.testing.assert_array_equal(a.pose, b.pose)
    np.testing.assert_array_equal(a.covariance, b.covariance)


@pytest.mark.parametrize("endpoints, start, kwargs, match", [
    (np.zeros((5, 2)), [0.0, np.nan, 0.0], {}, "initial_pose"),
    (np.zeros((5, 2)), [0.0, 0.0], {}, "initial_pose"),
    (np.zeros((5, 3)), [0.0, 0.0, 0.0], {}, r"\(N, 2\)"),
    (np.zeros(0), [0.0, 0.0, 0.0], {}, r"\(N, 2\)"),
    (np.full((5, 2), np.inf), [0.0, 0.0, 0.0], {}, "NaN or infinite"),
    (np.zeros((5, 2)), [0.0, 0.0, 0.0], {"sigma": 0.0}, "sigma"),
    (np.zeros((5, 2)), [0.0, 0.0, 0.0], {"iterations": (1, 2)}, "iterations"),
])
def test_bad_input_raises(endpoints, start, kwargs, match):
    with pytest.raises(ValueError, match=match):
        match_scan(ROOM_MAP, endpoints, start, **kwargs)


def test_covariance_helper_symmetrises():
    h = np.array([[4.0, 1.0, 0.0], [1.0, 3.0, 0.5], [0.0, 0.5, 2.0]])
    c = covariance(h, 0.5)
    np.testing.assert_array_equal(c, c.T)
    np.testing.assert_allclose(c @ h, 0.25 * np.eye(3), atol=1e-12)


def test_vectorised_matcher_equals_the_per_beam_loop_reference():
    from locsafe_core.benchmarks.scan_matching import reference_match

    for k, pose in enumerate(ROOM_POSES[:3]):
        pts = LIDAR.scan(ROOM, pose, np.random.default_rng(20 + k)).endpoints()
        fast = match_scan(ROOM_MAP, pts, pose + OFFSET, sigma=SIGMA, iterations=5)
        ref_pose, ref_cov = reference_match(ROOM_MAP, pts, pose + OFFSET, sigma=SIGMA, iterations=5)
        np.testing.assert_allclose(fast.pose, ref_pose, atol=1e-9)
        np.testing.assert_allclose(fast.covariance, ref_cov, rtol=1e-6)
