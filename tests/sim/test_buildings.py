"""Chapter 4b's floor plans: free space, position checks, held-out pairs, user buildings."""

from __future__ import annotations

import numpy as np
import pytest

from locsafe_core.sim import buildings
from locsafe_core.sim.floorplan import SegmentMap, rectangle
from locsafe_core.sim.lidar import Lidar

ALL = (buildings.training_building(), *buildings.unseen_buildings())


def _box_room() -> SegmentMap:
    """A 4 m x 3 m room with one 1 m box at (3, 1.5)."""
    return buildings.building_from([[(0, 0), (4, 0), (4, 3), (0, 3), (0, 0)], rectangle((3.0, 1.5), (1.0, 1.0))],
                                   name="box room")


@pytest.mark.parametrize("world", ALL, ids=lambda w: w.name)
def test_drawn_points_are_free_and_inside(world):
    pts = buildings.sample_free(world, 300, np.random.default_rng(1))
    assert np.all(world.clearance(pts) >= buildings.DRAW_CLEARANCE)
    enclosed, in_obstacle = buildings.inside_mask(world, pts)
    assert enclosed.all() and not in_obstacle.any()
    x0, y0, x1, y1 = world.bounds
    assert np.all((pts >= (x0, y0)) & (pts <= (x1, y1)))


def test_training_building_has_corridors_at_three_grid_angles():
    world = buildings.training_building()
    seg = world.segments
    length = np.hypot(seg[:, 2] - seg[:, 0], seg[:, 3] - seg[:, 1])
    angle = np.degrees(np.arctan2(seg[:, 3] - seg[:, 1], seg[:, 2] - seg[:, 0])) % 90.0
    long_walls = angle[length > 6.5]   # corridor side walls; room walls are cut by doors
    for target in (0.0, 20.0, 45.0):
        assert np.sum(np.isclose(long_walls, target, atol=0.5) | np.isclose(long_walls, target + 90, atol=0.5)) >= 2


def test_lidar_in_the_training_corridor_sees_only_two_walls():
    world = buildings.training_building()
    scan = Lidar(range_noise_std=0.0).scan(world, np.array([11.0, 5.0, 0.0]))
    ends = scan.endpoints()
    assert np.allclose(np.abs(ends[:, 1]), 0.6, atol=1e-9)   # every hit on a side wall, 0.6 m away


def test_check_position_names_what_is_wrong():
    room = _box_room()
    assert np.allclose(buildings.check_position(room, (1.0, 1.5), "start"), (1.0, 1.5))
    with pytest.raises(ValueError, match="start .* inside a wall or obstacle"):
        buildings.check_position(room, (3.0, 1.5), "start")
    with pytest.raises(ValueError, match="goal .* inside a wall"):
        buildings.check_position(room, (4.0, 1.0), "goal")
    with pytest.raises(ValueError, match="goal .* 0.100 m from a wall"):
        buildings.check_position(room, (0.1, 1.0), "goal")
    with pytest.raises(ValueError, match="start .* outside the map"):
        buildings.check_position(room, (9.0, 1.0), "start")
    with pytest.raises(ValueError, match="start .* outside the building"):
        buildings.check_position(room, (4.3, 1.0), "start")
    with pytest.raises(ValueError, match="finite"):
        buildings.check_position(room, (np.nan, 1.0), "start")


def test_held_out_pairs_are_fixed_and_not_the_training_stream():
    world = buildings.training_building()
    pairs = buildings.held_out_pairs(world, 20, seed=0)
    again = buildings.held_out_pairs(world, 20, seed=0)
    assert all(np.array_equal(s, s2) and np.array_equal(g, g2) for (s, g), (s2, g2) in zip(pairs, again))
    other = buildings.held_out_pairs(world, 20, seed=1)
    assert not np.array_equal(pairs[0][0], other[0][0])
    training = [buildings.draw_pair(world, np.random.default_rng(0)) for _ in range(1)]
    assert not np.array_equal(training[0][0], pairs[0][0])
    for start, goal in pairs:
        assert np.linalg.norm(goal - start[:2]) >= buildings.MIN_PAIR_DISTANCE
        buildings.check_position(world, start, "start")
        buildings.check_position(world, goal, "goal")


def test_building_from_rejects_bad_shapes():
    with pytest.raises(ValueError, match="at least one"):
        buildings.building_from([])
    with pytest.raises(ValueError, match="shape 0"):
        buildings.building_from([np.zeros((3, 3))])
    assert _box_room().n_segments == 8
