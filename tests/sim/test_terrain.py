"""Semantic terrain: classes, the grid convention, seeded layouts, hand-made layouts,
static versus time-varying texture, and clear errors."""

from __future__ import annotations

import numpy as np
import pytest

from locsafe_core.sim import terrain as T
from locsafe_core.sim.terrain import (CLASS_NAMES, NONE, Terrain, TerrainMap, generate_terrain, lake_crossing,
                                      uniform_terrain, white_patch_floor)


def test_classes_have_ids_and_names():
    assert [int(c) for c in Terrain] == list(range(7))
    assert [CLASS_NAMES[int(c)] for c in Terrain] == ["grass", "soil", "road", "roof", "water", "tree", "white"]
    assert CLASS_NAMES[NONE] == "none"
    assert set(T.TEXTURED) | set(T.DYNAMIC) | {Terrain.WHITE} == set(Terrain)
    # every class has its own colour and grey level in the semantic images
    assert len({tuple(T.PALETTE[c]) for c in Terrain}) == len(Terrain)
    assert len({int(T.GRAY_LEVELS[c]) for c in Terrain}) == len(Terrain)
    labels = np.array([[0, 1, 2, 3], [4, 5, 6, NONE]], dtype=np.uint8)
    np.testing.assert_array_equal(T.semantic_gray(labels), T.GRAY_LEVELS[labels])
    np.testing.assert_array_equal(T.semantic_gray(labels[0]), T.GRAY_LEVELS[labels[0]])
    assert T.semantic_rgb(labels).shape == (2, 4, 3) and tuple(T.semantic_rgb(labels)[1, 2]) == (255, 255, 255)


def test_grid_convention_and_label_lookup():
    labels = np.zeros((4, 6), dtype=np.uint8)
    labels[1, 2] = Terrain.WATER                   # x in [1 + 2 * 0.5, 1 + 3 * 0.5), y in [-1 + 0.5, -1 + 1.0)
    m = TerrainMap.from_labels(labels, 0.5, (1.0, -1.0), texels_per_cell=4)
    assert m.extent == (1.0, 4.0, -1.0, 1.0)
    assert m.texel_size == 0.125 and m.texture.shape == (16, 24, 3) and m.texel_labels.shape == (16, 24)
    np.testing.assert_array_equal(m.label_at([[2.1, -0.4], [2.49, -0.01], [2.5, -0.4], [2.1, 0.0], [0.9, 0.0], [4.0, 0.0]]),
                                  [Terrain.WATER, Terrain.WATER, Terrain.GRASS, Terrain.GRASS, NONE, NONE])
    assert np.all(m.texel_labels[4:8, 8:12] == Terrain.WATER) and (m.texel_labels == Terrain.WATER).sum() == 16


def test_same_seed_same_terrain_and_different_seeds_differ():
    a, b, c = generate_terrain(5), generate_terrain(5), generate_terrain(6)
    np.testing.assert_array_equal(a.labels, b.labels)
    np.testing.assert_array_equal(a.texture, b.texture)
    np.testing.assert_array_equal(a.rgb(0.37), b.rgb(0.37))
    assert not np.array_equal(a.labels, c.labels)


def test_generated_layouts_hold_the_classes_they_promise():
    for seed in range(6):
        m = generate_terrain(seed, (40.0, 40.0))
        fractions = m.class_fractions()
        assert m.labels.shape == (80, 80)
        for name in ("grass", "road", "roof", "water", "tree"):
            assert fractions[name] > 0.005, (seed, name, fractions)
        assert sum(fractions.values()) == pytest.approx(1.0)
    assert generate_terrain(0, white_patch=True).class_fractions()["white"] > 0
    assert generate_terrain(0, white_patch=False).class_fractions()["white"] == 0


def test_lake_crossing_short_way_over_water_long_way_over_ground():
    m = lake_crossing()
    assert m.name == "lake_crossing" and m.start == (20.0, 4.0) and m.goal == (20.0, 26.0)
    assert m.label_at(m.start) != Terrain.WATER and m.label_at(m.goal) != Terrain.WATER
    straight = np.linspace(m.start, m.goal, 200)
    over_water = (m.label_at(straight) == Terrain.WATER).mean() * np.linalg.norm(np.subtract(m.goal, m.start))
    assert over_water > 10.0
    detour = np.concatenate([np.linspace(m.start, (35.0, 4.0), 100), np.linspace((35.0, 4.0), (35.0, 26.0), 100),
                             np.linspace((35.0, 26.0), m.goal, 100)])
    assert set(np.unique(m.label_at(detour))) <= {int(c) for c in T.TEXTURED}
    # never produced by the generator: no generated map has its labels
    assert not any(np.array_equal(generate_terrain(s, (40.0, 30.0)).labels, m.labels) for s in range(3))


def test_white_patch_floor_and_uniform_maps():
    floor = white_patch_floor()
    assert floor.texel_size == pytest.approx(0.01)
    assert floor.label_at(floor.start) == Terrain.SOIL and floor.label_at(floor.goal) == Terrain.SOIL
    assert floor.label_at((3.0, 2.0)) == Terrain.WHITE
    u = uniform_terrain(Terrain.TREE, (10.0, 6.0))
    assert u.extent == (-5.0, 5.0, -3.0, 3.0) and np.all(u.labels == Terrain.TREE)


def test_textured_ground_is_static_water_and_trees_move_white_is_uniform():
    m = generate_terrain(1, (40.0, 40.0), white_patch=True)
    a, b = m.rgb(0.0), m.rgb(0.25)
    lab = m.texel_labels
    for cls in Terrain:
        mask = lab == cls
        if not mask.any():
            continue
        change = np.abs(a[mask].astype(int) - b[mask].astype(int)).mean()
        if cls in T.DYNAMIC:
            assert change > 3.0, (cls.name, change)
        else:
            assert change == 0.0, (cls.name, change)
    assert np.ptp(m.texture[lab == Terrain.WHITE]) == 0
    # textured classes vary at the texel scale (something for ORB to find)
    for cls in T.TEXTURED:
        assert m.texture[lab == cls].astype(float).std() > 8.0, cls.name


def test_a_texel_does_not_depend_on_the_window_it_is_read_in():
    m = generate_terrain(2, (40.0, 40.0))
    full = m.rgb(1.3)
    for rows, cols in [((0, 200), (0, 200)), ((300, 517), (111, 420)), ((640, 800), (700, 800))]:
        np.testing.assert_array_equal(m.texture_window(1.3, rows, cols), full[rows[0]:rows[1], cols[0]:cols[1]])
    assert m.texture_window(0.0, (10, 10), (0, 5)).shape == (0, 5, 3)


def test_detail_texture_levels():
    m = uniform_terrain(Terrain.GRASS)
    assert m.detail_levels == 5
    level0, level4 = m.detail(0), m.detail(4)
    assert level0.shape == (1024, 1024) and level4.shape == (64, 64)
    assert abs(float(level0.mean())) < 1e-3 and float(level0.std()) == pytest.approx(1.0, rel=1e-3)
    assert float(level4.std()) < float(level0.std())
    np.testing.assert_array_equal(level0[:512, :512], level0[512:, 512:])   # two periods
    with pytest.raises(ValueError, match=r"detail level must be an integer in \[0, 4\], got 5"):
        m.detail(5)


def test_bad_inputs_raise_clear_errors():
    with pytest.raises(ValueError, match=r"labels holds ids \[9\] that are no Terrain class"):
        TerrainMap.from_labels(np.full((3, 3), 9, np.uint8), 0.5)
    with pytest.raises(ValueError, match=r"non-empty 2-D grid.*\(0, 3\)"):
        TerrainMap.from_labels(np.zeros((0, 3), np.uint8), 0.5)
    with pytest.raises(ValueError, match=r"cell_size must be a positive number of metres, got -1.0"):
        TerrainMap.from_labels(np.zeros((3, 3), np.uint8), -1.0)
    with pytest.raises(ValueError, match=r"texels_per_cell must be a positive integer, got 0"):
        TerrainMap.from_labels(np.zeros((3, 3), np.uint8), 0.5, texels_per_cell=0)
    with pytest.raises(ValueError, match=r"too small"):
        generate_terrain(0, (2.0, 2.0))
    with pytest.raises(ValueError, match=r"t must be a finite time in seconds, got inf"):
        uniform_terrain(Terrain.WATER, (4.0, 4.0)).texture_window(float("inf"))
    with pytest.raises(ValueError):
        uniform_terrain(42)
