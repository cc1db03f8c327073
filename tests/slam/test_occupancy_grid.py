"""Occupancy grid: bilinear value and gradient (Hector), rasterisation, pyramid."""

from __future__ import annotations

import numpy as np
import pytest

from locsafe_core.sim import floorplan as fp
from locsafe_core.slam.occupancy_grid import MapPyramid, OccupancyGrid, sample_segments


def _grid_with(values_fn, shape=(12, 15), origin=(-1.0, 2.0), res=0.1) -> OccupancyGrid:
    ny, nx = shape
    x = origin[0] + np.arange(nx) * res
    y = origin[1] + np.arange(ny) * res
    X, Y = np.meshgrid(x, y)
    return OccupancyGrid(values_fn(X, Y), origin, res)


def _interior_points(grid: OccupancyGrid, n: int, rng: np.random.Generator) -> np.ndarray:
    left, right, bottom, top = grid.extent
    h = grid.resolution
    return rng.uniform([left + h, bottom + h], [right - h, top - h], size=(n, 2))


def test_bilinear_reproduces_a_linear_field_and_its_gradient_exactly():
    a, b, c = 0.2, 0.3, 0.25   # stays within [0, 1] on the grid below
    grid = _grid_with(lambda X, Y: a + b * (X + 1.0) + c * (Y - 2.0))
    pts = _interior_points(grid, 500, np.random.default_rng(0))
    m, g = grid.interpolate(pts)
    np.testing.assert_allclose(m, a + b * (pts[:, 0] + 1.0) + c * (pts[:, 1] - 2.0), atol=1e-12)
    np.testing.assert_allclose(g, np.tile([b, c], (len(pts), 1)), atol=1e-9)


def test_bilinear_reproduces_the_xy_term_too():
    # bilinear interpolation is exact for u * v within a cell, hence everywhere
    grid = _grid_with(lambda X, Y: (X + 1.0) * (Y - 2.0) / 1.6)
    pts = _interior_points(grid, 200, np.random.default_rng(1))
    m, g = grid.interpolate(pts)
    u, v = pts[:, 0] + 1.0, pts[:, 1] - 2.0
    np.testing.assert_allclose(m, u * v / 1.6, atol=1e-12)
    np.testing.assert_allclose(g, np.stack([v, u], axis=1) / 1.6, atol=1e-9)


def test_gradient_matches_finite_differences_on_a_random_map():
    rng = np.random.default_rng(2)
    grid = OccupancyGrid(rng.uniform(size=(20, 30)), (0.5, -0.5), 0.05)
    pts = _interior_points(grid, 300, rng)
    # keep away from cell edges, where the bilinear map has kinks
    frac = (pts - grid.origin) / grid.resolution % 1.0
    pts = pts[np.all((frac > 0.05) & (frac < 0.95), axis=1)]
    _, g = grid.interpolate(pts)
    h = 1e-6
    for k in range(2):
        step = np.zeros(2)
        step[k] = h
        fd = (grid.value(pts + step) - grid.value(pts - step)) / (2 * h)
        np.testing.assert_allclose(g[:, k], fd, rtol=1e-5, atol=1e-6)


def test_values_at_nodes_are_the_stored_values_and_outside_is_zero():
    rng = np.random.default_rng(3)
    grid = OccupancyGrid(rng.uniform(size=(6, 7)), (1.0, 1.0), 0.5)
    iy, ix = np.meshgrid(np.arange(5), np.arange(6), indexing="ij")
    nodes = np.stack([1.0 + ix.ravel() * 0.5, 1.0 + iy.ravel() * 0.5], axis=1)
    np.testing.assert_allclose(grid.value(nodes), grid.values[iy.ravel(), ix.ravel()], atol=1e-12)
    m, g = grid.interpolate(np.array([[-5.0, 1.5], [1.5, 99.0]]))
    np.testing.assert_array_equal(m, 0.0)
    np.testing.assert_array_equal(g, 0.0)


def test_wall_rasterisation_matches_distance_to_wall():
    # anti-aliased: every node gets max(0, 1 - d / resolution) for its distance d to the wall
    world = fp.SegmentMap(np.array([[0.33, 0.21, 2.71, 1.64], [0.4, 2.0, 2.5, 2.0]]),
                          bounds=(0.0, 0.0, 3.0, 2.5))
    grid = OccupancyGrid.from_segments(world, 0.1)
    ny, nx = grid.shape
    X, Y = np.meshgrid(grid.origin[0] + np.arange(nx) * 0.1, grid.origin[1] + np.arange(ny) * 0.1)
    d = fp.point_segment_distance(np.stack([X.ravel(), Y.ravel()], axis=1), world.segments).min(axis=1)
    np.testing.assert_allclose(grid.values.ravel(), np.clip(1 - d / 0.1, 0, 1), atol=1e-12)


def test_slanted_wall_has_no_staircase_along_it():
    # On a wall 2 degrees off the grid, the slope of M *along* the wall stays a small
    # ripple (rms below 0.05 per cell); marking nearest nodes instead leaves
    # full-height steps (rms about 0.13 per cell here).
    angle, res = np.radians(2.0), 0.05
    seg = np.array([[0.0, 0.5, 4.0 * np.cos(angle), 0.5 + 4.0 * np.sin(angle)]])
    grid = OccupancyGrid.from_segments(fp.SegmentMap(seg, bounds=(-0.5, 0.0, 4.5, 1.5)), res)
    t = np.linspace(0.1, 0.9, 4000)
    m, g = grid.interpolate(seg[0, :2] + t[:, None] * (seg[0, 2:] - seg[0, :2]))
    along = g @ np.array([np.cos(angle), np.sin(angle)])
    assert np.sqrt(np.mean(along ** 2)) < 0.05 / res
    assert m.min() >= 0.5 - 1e-9   # the wall never fades below half


def test_from_points_marks_a_node_alone_when_the_point_is_on_it():
    grid = OccupancyGrid.from_points(np.array([[1.0, 1.0]]), 0.25, (0.0, 0.0, 2.0, 2.0))
    assert grid.values[4, 4] == 1.0
    assert grid.values.sum() == pytest.approx(1.0)
    # a point between nodes is shared out by distance
    grid2 = OccupancyGrid.from_points(np.array([[1.125, 1.0]]), 0.25, (0.0, 0.0, 2.0, 2.0))
    np.testing.assert_allclose(grid2.values[4, 4:6], [0.5, 0.5])


def test_add_points_updates_the_interpolation_in_place():
    grid = OccupancyGrid.empty((0.0, 0.0, 1.0, 1.0), 0.1)
    assert grid.value(np.array([[0.5, 0.5]]))[0] == 0.0
    grid.add_points(np.array([[0.5, 0.5], [50.0, 50.0]]))   # the far point is dropped
    assert grid.value(np.array([[0.5, 0.5]]))[0] == pytest.approx(1.0)


def test_sample_segments_spacing_and_ends():
    pts, owner = sample_segments(np.array([[0, 0, 1, 0], [2, 2, 2, 2.0]]), 0.3, with_owner=True)
    first = pts[owner == 0]
    np.testing.assert_allclose(first[[0, -1]], [[0, 0], [1, 0]])
    assert np.diff(first[:, 0]).max() <= 0.3 + 1e-12
    assert (owner == 1).sum() == 1


def test_pyramid_resolutions_double_and_all_levels_see_the_walls():
    room = fp.feature_room()
    pyr = MapPyramid.from_segments(room, 0.05, 3)
    assert [g.resolution for g in pyr.levels] == [0.05, 0.1, 0.2]
    for g in pyr.levels:
        assert g.values.max() > 0.5
    with pytest.raises(ValueError, match="coarser"):
        MapPyramid(tuple(reversed(pyr.levels)))
    with pytest.raises(ValueError, match="n_levels"):
        MapPyramid.from_segments(room, 0.05, 0)


@pytest.mark.parametrize("resolution", [0.0, -0.1, np.nan])
def test_bad_resolution_raises(resolution):
    with pytest.raises(ValueError, match="resolution"):
        OccupancyGrid.empty((0, 0, 1, 1), resolution)
    with pytest.raises(ValueError, match="resolution"):
        OccupancyGrid(np.zeros((3, 3)), (0, 0), resolution)


def test_bad_grid_inputs_raise():
    with pytest.raises(ValueError, match="within"):
        OccupancyGrid(np.full((3, 3), 1.5), (0, 0), 0.1)
    with pytest.raises(ValueError, match="2 x 2"):
        OccupancyGrid(np.zeros((1, 5)), (0, 0), 0.1)
    with pytest.raises(ValueError, match="origin"):
        OccupancyGrid(np.zeros((3, 3)), (0, np.nan), 0.1)
    grid = OccupancyGrid.empty((0, 0, 1, 1), 0.1)
    with pytest.raises(ValueError, match="shape"):
        grid.interpolate(np.zeros(2))
    with pytest.raises(ValueError, match="NaN"):
        grid.interpolate(np.array([[np.nan, 0.0]]))
    with pytest.raises(ValueError, match="bounds"):
        OccupancyGrid.empty((1, 0, 0, 1), 0.1)
