import numpy as np
import pytest

from locsafe_core.sim.outdoor_world import (LAYOUTS, OutdoorWorld, generate_world,
                                            straight_line_blind_fraction)


@pytest.mark.parametrize("layout", LAYOUTS)
def test_start_and_goal_are_localisable_and_free(layout):
    rng = np.random.default_rng(0)
    for _ in range(20):
        w = generate_world(rng, layout, min_landmarks=2)
        for p in (w.start[:2], w.goal):
            assert w.landmarks_in_range(p, 5.0 - 1.5) >= 2  # a margin to turn on the spot
            assert not w.collides(p)
            assert np.min(w.distances(p)) >= 1.6
        assert np.linalg.norm(w.goal - w.start[:2]) >= 10.0


def test_same_seed_same_world():
    a = generate_world(np.random.default_rng(5))
    b = generate_world(np.random.default_rng(5))
    assert a.layout == b.layout and np.array_equal(a.landmarks, b.landmarks)
    assert np.array_equal(a.start, b.start) and np.array_equal(a.goal, b.goal)


def test_yards_make_the_straight_line_blind():
    """The Fig 4.1 situation: the shortest path crosses ground with no landmark in range."""
    rng = np.random.default_rng(1)
    fractions = [straight_line_blind_fraction(generate_world(rng, "yard"), 5.0, 2) for _ in range(30)]
    assert np.mean(np.array(fractions) > 0) > 0.9


def test_geometry_on_hand_placed_landmarks():
    w = OutdoorWorld(np.array([[0.0, 0.0], [4.0, 0.0]]), start=[0, 2, 0], goal=[9, 9], layout="test")
    assert w.landmarks_in_range(np.array([2.0, 0.0]), 2.0) == 2
    assert w.landmarks_in_range(np.array([[2.0, 0.0], [9.0, 0.0]]), 2.0).tolist() == [2, 0]
    assert w.collides(np.array([0.5, 0.5])) and not w.collides(np.array([2.0, 0.0]))


def test_bad_input():
    with pytest.raises(ValueError, match="unknown layout 'maze'"):
        generate_world(np.random.default_rng(0), "maze")
    with pytest.raises(ValueError, match=r"shape \(L, 2\)"):
        OutdoorWorld(np.zeros((3, 3)), start=[0, 0, 0], goal=[1, 1], layout="x")
    with pytest.raises(ValueError, match="NaN"):
        OutdoorWorld(np.array([[np.nan, 0.0]]), start=[0, 0, 0], goal=[1, 1], layout="x")


def test_every_generated_world_has_a_safe_route():
    from locsafe_core.sim.outdoor_world import safe_cells, safe_route

    rng = np.random.default_rng(2)
    for layout in LAYOUTS:
        w = generate_world(rng, layout)
        route = safe_route(w, 5.0, 2)
        assert route is not None
        # every interior point of the route sees two landmarks and is collision-free
        assert np.all(w.landmarks_in_range(route[1:-1], 5.0) >= 2)
        assert not np.any(w.collides(route))
        assert np.all(np.linalg.norm(np.diff(route, axis=0), axis=1) < 1.0)  # a connected polyline


def test_infeasible_world_has_no_route():
    from locsafe_core.sim.outdoor_world import safe_path_exists, safe_route

    # two landmark pairs 20 m apart: nothing in range in between
    w = OutdoorWorld(np.array([[2.0, 10.0], [2.0, 12.0], [26.0, 10.0], [26.0, 12.0]]),
                     start=[4.0, 11.0, 0.0], goal=[24.0, 11.0], layout="test")
    assert not safe_path_exists(w) and safe_route(w) is None


def test_narrow_gaps_are_found_and_closed():
    from locsafe_core.sim.outdoor_world import close_narrow_gaps, narrow_gaps

    # centres 3 m apart: a 1 m gap (narrow); 6 m apart: a 4 m passage (open)
    lm = np.array([[0.0, 0.0], [3.0, 0.0], [9.0, 0.0]])
    assert narrow_gaps(lm, 1.0, 1.5).tolist() == [[0, 1]]
    closed = close_narrow_gaps(lm, 1.0, 1.5)
    assert len(closed) == 4 and np.allclose(closed[-1], [1.5, 0.0])
    assert len(narrow_gaps(closed, 1.0, 1.5)) == 0
    # a third disc across the segment already closes the gap: nothing to add
    blocked = np.array([[0.0, 0.0], [3.0, 0.0], [1.5, 0.3]])
    assert len(narrow_gaps(blocked, 1.0, 1.5)) == 0


@pytest.mark.parametrize("layout", LAYOUTS)
def test_generated_worlds_have_walls_or_passages(layout):
    from locsafe_core.sim.outdoor_world import narrow_gaps

    rng = np.random.default_rng(3)
    for _ in range(10):
        w = generate_world(rng, layout, min_landmarks=1)
        assert len(narrow_gaps(w.landmarks, w.landmark_radius, 1.5)) == 0


def test_thinning_and_distances_match_their_loop_references():
    """The vectorised ``_thin`` and ``distances`` give the loop references'
    results bit for bit (so the faster world generator draws the same worlds)."""
    from locsafe_core.benchmarks.outdoor_world import reference_distances, reference_thin, references
    from locsafe_core.sim.outdoor_world import _thin

    rng = np.random.default_rng(3)
    for n in (0, 1, 2, 7, 60):
        lm = rng.uniform(0.0, 10.0, size=(n, 2))
        np.testing.assert_array_equal(_thin(lm, 1.2), reference_thin(lm, 1.2))
    world = generate_world(np.random.default_rng(0), "clusters")
    grid = rng.uniform(0.0, 30.0, size=(5, 4, 2))
    np.testing.assert_array_equal(world.distances(grid), reference_distances(world, grid))
    np.testing.assert_array_equal(world.distances(grid[0, 0]), reference_distances(world, grid[0, 0]))
    for seed in range(20):
        fast = generate_world(np.random.default_rng(seed))
        with references():
            slow = generate_world(np.random.default_rng(seed))
        assert fast.layout == slow.layout
        np.testing.assert_array_equal(fast.landmarks, slow.landmarks)
        np.testing.assert_array_equal(fast.start, slow.start)
        np.testing.assert_array_equal(fast.goal, slow.goal)


def test_world_generation_benchmark_runs(monkeypatch, tmp_path):
    from locsafe_core.benchmarks import outdoor_world as bench

    monkeypatch.setenv("LOCSAFE_OUTPUT_DIR", str(tmp_path))
    rows = bench.main(worlds=3)
    assert rows[1]["ratio_vs_reference"] == 1.0 and rows[0]["median_ms"] > 0
    assert (tmp_path / "benchmarks" / "outdoor_world.json").is_file()


def test_path_length_of_a_hand_drawn_polyline():
    from locsafe_core.sim.outdoor_world import path_length

    assert path_length(np.array([[0.0, 0.0], [3.0, 4.0], [3.0, 10.0]])) == 11.0
    assert path_length(np.array([[1.0, 2.0]])) == 0.0
