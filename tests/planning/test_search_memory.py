"""The search memory: cell classes, the optimistic cost-to-go and the waypoint."""

from __future__ import annotations

import numpy as np
import pytest

from locsafe_core.benchmarks import search_memory as search_memory_benchmark
from locsafe_core.benchmarks.search_memory import DenseSearchMemory
from locsafe_core.planning.search_memory import SearchMemory, SearchMemoryConfig

BOUNDS = (0.0, 30.0, 0.0, 30.0)


def _cost_of(memory: SearchMemory, xy) -> float:
    return float(memory.cell_costs()[memory.cell_of(np.asarray(xy, dtype=float))])


def test_cells_are_blocked_known_safe_blind_or_unknown():
    c = SearchMemoryConfig()
    memory = SearchMemory(BOUNDS, c)
    memory.update(np.array([5.0, 5.0, 0.0]), np.array([[8.0, 5.0]]))
    assert _cost_of(memory, [8.0, 5.6]) >= 1e9  # inside the mapped landmark's clearance
    assert _cost_of(memory, [5.0, 5.0]) == 1.0  # 3 m from it: known safe
    assert _cost_of(memory, [1.2, 5.2]) == c.blind_cost  # looked at, 6.8 m from any landmark
    assert _cost_of(memory, [25.0, 25.0]) == c.unknown_cost  # never within range
    # the robot's own cell is never blocked, even hugging a landmark
    memory.update(np.array([7.2, 5.0, 0.0]), np.array([[8.0, 5.0]]))
    assert _cost_of(memory, [7.2, 5.0]) == 1.0


def test_cell_costs_match_the_dense_reference():
    # the stencil shortcut against the cells x landmarks matrix it replaces
    rng = np.random.default_rng(3)
    memory, dense = SearchMemory(BOUNDS), DenseSearchMemory(BOUNDS)
    for _ in range(5):
        pose, landmarks = rng.uniform(0.0, 30.0, size=3), rng.uniform(-2.0, 32.0, size=(40, 2))
        memory.update(pose, landmarks)
        dense.update(pose, landmarks)
        np.testing.assert_array_equal(memory.cell_costs(), dense.cell_costs())
        assert {1.0, memory.config.blind_cost} <= set(memory.cell_costs().tolist())


def test_search_memory_benchmark_runs(monkeypatch, tmp_path):
    monkeypatch.setenv("LOCSAFE_OUTPUT_DIR", str(tmp_path))
    rows = search_memory_benchmark.main(steps=5)
    assert rows[1]["ratio_vs_dense"] == 1.0 and rows[0]["median_ms"] > 0


def test_nan_rows_of_unmapped_landmarks_are_skipped():
    memory = SearchMemory(BOUNDS)
    memory.update(np.array([5.0, 5.0]), np.array([[np.nan, np.nan], [8.0, 5.0]]))
    assert memory.landmarks.shape == (1, 2)


def test_with_nothing_known_the_cost_to_go_is_the_grid_distance_at_the_unknown_cost():
    # a sensor that sees no further than its own cell
    c = SearchMemoryConfig(resolution=1.0, sensing_range=0.6)
    memory = SearchMemory((0.0, 10.0, 0.0, 10.0), c)
    memory.update(np.array([0.5, 0.5]), np.empty((0, 2)))
    dist, _ = memory.cost_to_go(np.array([9.5, 9.5]))
    # The start cell was looked at (blind), no other was. Leaving it costs the
    # mean of the two cells' costs per metre, cheapest by a 1 m straight edge;
    # then 8 diagonal steps and 1 straight one over unknown cells.
    start = memory.cell_of(np.array([0.5, 0.5]))
    leave = 0.5 * (c.blind_cost + c.unknown_cost)
    assert dist[start] == pytest.approx(leave + (8 * np.sqrt(2) + 1) * c.unknown_cost)


def test_the_route_goes_round_a_known_wall_and_swings_when_one_side_is_seen_closed():
    # A wall of landmarks at y = 10 from x = 4 to x = 26; the robot below it at
    # x = 12, the goal above it at x = 12. Knowing only the part from x = 9 to
    # x = 19, the route heads for the nearer end of what it knows: the left.
    wall = np.stack([np.arange(4.0, 26.1, 1.0), np.full(23, 10.0)], axis=1)
    memory = SearchMemory(BOUNDS)
    robot, goal = np.array([12.0, 7.0]), np.array([12.0, 14.0])
    memory.update(robot, wall[(wall[:, 0] > 8) & (wall[:, 0] < 20)])
    route = memory.route(robot, goal)
    assert len(route) and np.all(route[:, 0] < 12.5)  # round the left
    assert memory.route(robot, goal)[-1] == pytest.approx(goal, abs=0.5)
    # Told that the wall goes on to x = 0 on the left (a second wall closes it
    # to the edge of the arena), it turns round and goes right instead.
    closed = np.vstack([wall, np.stack([np.arange(0.0, 4.0, 1.0), np.full(4, 10.0)], axis=1)])
    memory.update(robot, closed)
    assert np.max(memory.route(robot, goal)[:, 0]) > 26.0


def test_waypoint_is_lookahead_down_the_route_or_the_goal():
    memory = SearchMemory(BOUNDS)
    memory.update(np.array([5.0, 5.0, 0.0]), np.array([[5.0, 8.0], [9.0, 8.0]]))
    goal = np.array([15.0, 5.0])
    waypoint = memory.waypoint(goal, 2.0)
    assert 1.5 <= np.linalg.norm(waypoint - [5.0, 5.0]) <= 3.0
    np.testing.assert_array_equal(memory.waypoint(np.array([6.0, 5.0]), 2.0), [6.0, 5.0])
    # enclosed by mapped landmarks: no route, so the goal itself
    ring = np.stack([20 + 3 * np.cos(a := np.linspace(0, 2 * np.pi, 40)), 20 + 3 * np.sin(a)], axis=1)
    memory.update(np.array([20.0, 20.0]), ring)
    np.testing.assert_array_equal(memory.waypoint(goal, 2.0), goal)


def test_waypoint_needs_an_update_first():
    with pytest.raises(RuntimeError, match="update"):
        SearchMemory(BOUNDS).waypoint(np.array([1.0, 1.0]), 2.0)


@pytest.mark.parametrize("field, value", [("resolution", 0.0), ("keep_range", np.nan),
                                          ("unknown_cost", 0.5), ("blind_cost", 1.5),
                                          ("min_landmarks", 0), ("free_radius", -1.0)])
def test_bad_settings_are_refused_by_name(field, value):
    with pytest.raises(ValueError, match=field):
        SearchMemoryConfig(**{field: value})


def test_bad_bounds_and_poses_are_refused():
    with pytest.raises(ValueError, match="bounds"):
        SearchMemory((0.0, 0.0, 0.0, 10.0))
    with pytest.raises(ValueError, match="pose"):
        SearchMemory(BOUNDS).update(np.array([np.nan, 1.0]), np.empty((0, 2)))
