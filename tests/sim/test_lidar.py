"""Lidar ray casting against hand-placed walls and a closed-form square room."""

from __future__ import annotations

import numpy as np
import pytest

from locsafe_core.sim import floorplan as fp
from locsafe_core.sim.lidar import Lidar, cast_rays

WALL_AT_X2 = fp.SegmentMap(np.array([[2.0, -10.0, 2.0, 10.0]]))


def test_wall_at_x2_reads_2_at_zero_and_diagonal_at_45_degrees():
    lidar = Lidar(n_beams=8, max_range=10.0)
    scan = lidar.scan(WALL_AT_X2, np.zeros(3))
    np.testing.assert_allclose(scan.angles, np.arange(8) * np.pi / 4)
    assert scan.ranges[0] == pytest.approx(2.0)
    assert scan.ranges[1] == pytest.approx(2.0 * np.sqrt(2))
    assert scan.ranges[7] == pytest.approx(2.0 * np.sqrt(2))
    # parallel to the wall (90 degrees) and facing away: no hit, flagged, range = max_range
    assert not scan.valid[2] and not scan.valid[4]
    np.testing.assert_array_equal(scan.valid, [True, True, False, False, False, False, False, True])
    np.testing.assert_allclose(scan.ranges[~scan.valid], 10.0)
    assert scan.n_valid == 3


def test_heading_turns_the_beams():
    # facing +y, the wall at x = 2 is to the right: sensor angle -90 deg (beam 6 of 8)
    scan = Lidar(n_beams=8, max_range=10.0).scan(WALL_AT_X2, np.array([0.0, 0.0, np.pi / 2]))
    assert scan.ranges[6] == pytest.approx(2.0)
    assert scan.ranges[0] == 10.0 and not scan.valid[0]


def test_beams_beyond_max_range_are_invalid():
    scan = Lidar(n_beams=4, max_range=1.5).scan(WALL_AT_X2, np.zeros(3))
    assert not scan.valid.any()
    np.testing.assert_allclose(scan.ranges, 1.5)
    assert scan.endpoints().shape == (0, 2)


def test_square_room_matches_closed_form():
    half = 2.0
    room = fp.SegmentMap(fp.polyline([(-half, -half), (half, -half), (half, half), (-half, half)], closed=True))
    lidar = Lidar(n_beams=72, max_range=10.0)
    scan = lidar.scan(room, np.array([0.0, 0.0, 0.3]))
    world = scan.angles + 0.3
    expected = half / np.maximum(np.abs(np.cos(world)), np.abs(np.sin(world)))
    np.testing.assert_allclose(scan.ranges, expected, rtol=1e-12)
    pts = scan.endpoints()
    np.testing.assert_allclose(np.hypot(pts[:, 0], pts[:, 1]), expected)
    np.testing.assert_allclose(np.arctan2(pts[:, 1], pts[:, 0]) % (2 * np.pi), scan.angles % (2 * np.pi),
                               atol=1e-12)


def test_batch_of_poses_equals_one_by_one():
    room = fp.feature_room()
    poses = np.array([[3.0, 2.0, 0.1], [1.0, 4.0, -2.0], [4.0, 1.0, 3.0]])
    lidar = Lidar()
    batch = lidar.scan(room, poses)
    assert batch.ranges.shape == (3, 72)
    for k, pose in enumerate(poses):
        single = lidar.scan(room, pose)
        np.testing.assert_array_equal(batch.ranges[k], single.ranges)
        np.testing.assert_array_equal(batch.valid[k], single.valid)
    np.testing.assert_array_equal(batch.n_valid, batch.valid.sum(axis=1))


def test_nearest_of_several_walls_wins_and_segment_ends_are_respected():
    walls = np.array([[3.0, -1.0, 3.0, 1.0], [1.0, -1.0, 1.0, 1.0], [0.5, 0.5, 0.5, 2.0]])
    r = cast_rays(np.zeros(2), np.array([0.0, np.pi / 2]), walls)
    np.testing.assert_allclose(r, [1.0, np.inf])  # the segment at x = 0.5 starts above y = 0


def test_noise_is_seeded_gaussian_and_leaves_invalid_beams_alone():
    room = fp.SegmentMap(fp.polyline([(-2, -2), (2, -2), (2, 2), (-2, 2)], closed=True))
    clean = Lidar(n_beams=360, max_range=10.0).scan(room, np.zeros(3))
    noisy = Lidar(n_beams=360, max_range=10.0, range_noise_std=0.05)
    a = noisy.scan(room, np.zeros(3), np.random.default_rng(7))
    b = noisy.scan(room, np.zeros(3), np.random.default_rng(7))
    np.testing.assert_array_equal(a.ranges, b.ranges)
    err = a.ranges - clean.ranges
    assert abs(err.mean()) < 0.01 and 0.04 < err.std() < 0.06
    with pytest.raises(ValueError, match="rng"):
        noisy.scan(room, np.zeros(3))
    far = Lidar(n_beams=4, max_range=1.0, range_noise_std=0.05).scan(room, np.zeros(3), np.random.default_rng(0))
    np.testing.assert_array_equal(far.ranges, 1.0)


@pytest.mark.parametrize("pose, match", [
    (np.array([0.0, np.nan, 0.0]), "finite"),
    (np.zeros(2), "shape"),
    (np.zeros((2, 2, 3)), "shape"),
])
def test_bad_pose_raises(pose, match):
    with pytest.raises(ValueError, match=match):
        Lidar().scan(WALL_AT_X2, pose)


@pytest.mark.parametrize("kwargs, match", [
    ({"n_beams": 0}, "n_beams"),
    ({"max_range": 0.0}, "max_range"),
    ({"range_noise_std": -0.1}, "range_noise_std"),
])
def test_bad_lidar_settings_raise(kwargs, match):
    with pytest.raises(ValueError, match=match):
        Lidar(**kwargs)


def test_vectorised_cast_equals_the_per_beam_loop_reference():
    from locsafe_core.benchmarks.scan_matching import reference_cast

    room = fp.feature_room()
    lidar = Lidar(n_beams=72, max_range=3.5)
    rng = np.random.default_rng(12)
    for pose in np.column_stack([rng.uniform(0.5, 5.0, 5), rng.uniform(0.5, 4.5, 5), rng.uniform(-3, 3, 5)]):
        scan = lidar.scan(room, pose)
        ranges, valid = reference_cast(room.segments, pose, lidar.angles, lidar.max_range)
        np.testing.assert_allclose(scan.ranges, ranges, rtol=1e-12)
        np.testing.assert_array_equal(scan.valid, valid)
