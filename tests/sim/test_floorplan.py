"""Segment maps: construction, geometry and the Section 3.3.2 generators."""

from __future__ import annotations

import numpy as np
import pytest

from locsafe_core.sim import floorplan as fp


def test_polyline_and_rectangle_geometry():
    square = fp.polyline([(0, 0), (1, 0), (1, 1), (0, 1)], closed=True)
    assert square.shape == (4, 4)
    np.testing.assert_allclose(square[-1], [0, 1, 0, 0])
    assert fp.polyline([(0, 0), (1, 0), (1, 1)]).shape == (2, 4)
    box = fp.rectangle((2.0, 1.0), (2.0, 1.0), angle=np.pi / 2)
    corners = box[:, :2]
    # turned by 90 degrees: 1 m wide in x, 2 m tall in y, centred at (2, 1)
    np.testing.assert_allclose(np.sort(np.unique(corners[:, 0].round(9))), [1.5, 2.5])
    np.testing.assert_allclose(np.sort(np.unique(corners[:, 1].round(9))), [0.0, 2.0])


def test_point_segment_distance_against_hand_values():
    seg = np.array([[0.0, 0.0, 2.0, 0.0]])
    pts = np.array([[1.0, 1.0], [3.0, 0.0], [-1.0, -1.0], [0.5, 0.0]])
    np.testing.assert_allclose(fp.point_segment_distance(pts, seg)[:, 0], [1.0, 1.0, np.sqrt(2), 0.0])
    # a zero-length segment is a point
    np.testing.assert_allclose(fp.point_segment_distance(pts[:1], np.array([[1, 0, 1, 0.0]])), [[1.0]])


def test_clearance_inside_unit_square():
    world = fp.SegmentMap(fp.polyline([(0, 0), (1, 0), (1, 1), (0, 1)], closed=True))
    np.testing.assert_allclose(world.clearance(np.array([[0.5, 0.5], [0.1, 0.6]])), [0.5, 0.1])
    assert np.isinf(fp.open_space().clearance(np.zeros((1, 2))))[0]


def test_corridor_walls_are_parallel_along_heading_and_width_apart():
    heading = 0.4
    cor = fp.symmetric_corridor(length=20.0, width=2.0, heading=heading)
    axis = np.array([np.cos(heading), np.sin(heading)])
    normal = np.array([-axis[1], axis[0]])
    d = cor.ends - cor.starts
    lengths = np.hypot(d[:, 0], d[:, 1])
    side = lengths > 5
    assert side.sum() == 2
    np.testing.assert_allclose(np.abs(d[side] @ axis), 20.0)
    offsets = cor.starts[side] @ normal
    np.testing.assert_allclose(np.sort(offsets), [-1.0, 1.0], atol=1e-12)
    # the middle of the corridor is one metre from both walls
    np.testing.assert_allclose(cor.clearance(np.zeros((1, 2))), [1.0])


def test_room_is_closed_and_bounds_contain_it():
    room = fp.feature_room()
    xmin, ymin, xmax, ymax = room.bounds
    assert xmin < room.segments[:, [0, 2]].min() and xmax > room.segments[:, [0, 2]].max()
    assert ymin < room.segments[:, [1, 3]].min() and ymax > room.segments[:, [1, 3]].max()
    # every end point of the outline is shared by exactly two segments (closed polygon)
    outline = room.segments[:6]
    ends = np.vstack([outline[:, :2], outline[:, 2:]]).round(9)
    _, counts = np.unique(ends, axis=0, return_counts=True)
    assert np.all(counts == 2)


def test_transformed_preserves_lengths():
    room = fp.feature_room()
    moved = room.transformed((1.0, -2.0, 0.7))
    length = lambda m: np.hypot(*(m.ends - m.starts).T)  # noqa: E731
    np.testing.assert_allclose(length(moved), length(room))
    assert not np.allclose(moved.segments, room.segments)


def test_sample_free_points_respects_region_and_clearance_and_seed():
    room = fp.feature_room()
    region = (0.5, 0.5, 5.0, 4.5)
    a = fp.sample_free_points(room, 50, np.random.default_rng(3), region=region, min_clearance=0.4)
    b = fp.sample_free_points(room, 50, np.random.default_rng(3), region=region, min_clearance=0.4)
    np.testing.assert_array_equal(a, b)
    assert a.shape == (50, 2)
    assert np.all(room.clearance(a) >= 0.4)
    assert np.all((a >= region[:2]) & (a <= region[2:]))
    with pytest.raises(ValueError, match="clearance"):
        fp.sample_free_points(room, 5, np.random.default_rng(0), region=(0.0, 0.0, 0.1, 0.1),
                              min_clearance=2.0, max_rounds=3)


@pytest.mark.parametrize("segments, bounds, match", [
    (np.zeros((3, 3)), None, "shape"),
    ([[0, 0, np.nan, 1]], None, "NaN"),
    (np.zeros((0, 4)), None, "bounds"),
    ([[0, 0, 1, 1]], (1, 0, 0, 1), "bounds"),
])
def test_bad_maps_raise(segments, bounds, match):
    with pytest.raises(ValueError, match=match):
        fp.SegmentMap(segments, bounds)


def test_bad_generator_arguments_raise():
    with pytest.raises(ValueError, match="positive"):
        fp.symmetric_corridor(length=-1.0)
    with pytest.raises(ValueError, match="positive"):
        fp.rectangle((0, 0), (0.0, 1.0))
    with pytest.raises(ValueError, match="positive"):
        fp.open_space(0.0)
